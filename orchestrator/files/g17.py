"""``%.17g`` of a whole array with numpy's vector operations: the bytes that
``np.savetxt(fh, rows, fmt="%.17g", delimiter=",")`` writes, about three times faster
(one Python ``%`` per value is most of a recorded run's time otherwise).

``format_17g(rows, delimiter=",")``: the lines of ``rows`` (a 2-D float64 array),
each value as C's and Python's ``"%.17g" % x`` gives it, ending in ``\\n``.

How: a finite non-zero ``x`` has 17 significant digits ``D`` (``10**16 <= D <
10**17``) and a decimal exponent ``E``, ``|x|`` nearest to ``D * 10**(E - 16)``.
``D = round(|x| * 10**(16 - E))`` is computed in long double (a 64-bit mantissa on
x86-64 Linux): ``|x|`` is exact in it, ``10**k`` comes correctly rounded from a
table, and the product rounds once, so the computed product is within ``2**-63`` of
itself of the exact one. Where that bound cannot tell which way the exact product
rounds (within it of a half: about 1 value in 50), and for ``inf`` and ``nan``,
Python's ``"%.17g" %`` formats the value. The digits and ``E`` then become text the
way ``%g`` lays them out: fixed notation for ``-4 <= E < 17`` (``"0.00123"``,
``"12.5"``, ``"100"``), exponent notation otherwise (``"1.5e-07"``, ``"1e+17"``),
trailing zeros of the fraction and a bare decimal point left out.

Each value's text is assembled in six 8-byte words from tables (the sign and the
leading digit, four groups of four digits with the decimal point where it falls, the
exponent and the delimiter), padded with zero bytes that are then dropped (``bytes.translate``).

Where long double is no wider than double (Windows, macOS on arm64), or where the
check at the first use finds any value formatted otherwise than Python formats it,
every value takes ``np.savetxt``'s path instead (``fast_path()`` says which).
"""
from __future__ import annotations

import functools
import io
import threading
from typing import Optional

import numpy as np

__all__ = ["format_17g", "format_17g_slow", "fast_path"]

_LD = np.longdouble
_K0 = -400                                   # the table holds 10**k for k >= _K0
_LOG10_2 = 0.30102999566398120
_EPS = 2.0 ** -62                            # twice the product's relative error


def format_17g_slow(rows: np.ndarray, delimiter: str = ",", fmt: str = "%.17g") -> bytes:
    """The same text through ``np.savetxt`` (one ``%`` per row); ``fmt`` another
    format for every value."""
    buf = io.StringIO()
    np.savetxt(buf, rows, delimiter=delimiter, fmt=fmt)
    data = buf.getvalue().encode("ascii")
    # numpy's savetxt leaves buf in a reference cycle (its writer wrapper), so only the
    # cyclic collector would free the chunk's text: free it here, or a long run holds
    # tens of chunks at a time
    buf.close()
    return data


def _words(texts) -> np.ndarray:
    """Each text (bytes of at most 8) as one 8-byte word, padded with zero bytes."""
    return np.array(texts, dtype="S8").view(np.uint64)


def _tables() -> dict:
    t = {"pow": np.array([f"1e{k}" for k in range(_K0, -_K0)], dtype=_LD)}
    four = np.array([[ord(c) for c in f"{g:04d}"] for g in range(10000)], dtype=np.uint8)
    t["tz"] = np.array([4 - len(f"{g:04d}".rstrip("0")) for g in range(10000)],
                       dtype=np.int64)
    # group words: index (keep * 5 + dot) * 10000 + g; the first `keep` digits of g,
    # with "." after its digit dot - 1 (dot 0, or dot > keep: none)
    group = np.zeros((5, 5, 10000, 8), np.uint8)
    for keep in range(5):
        for dot in range(5):
            if 0 < dot <= keep:
                group[keep, dot, :, :dot] = four[:, :dot]
                group[keep, dot, :, dot] = ord(".")
                group[keep, dot, :, dot + 1:keep + 1] = four[:, dot:keep]
            else:
                group[keep, dot, :, :keep] = four[:, :keep]
    t["group"] = group.reshape(-1, 8).view(np.uint64).ravel()
    # head words: index ((sign * 5 + lead) * 10 + d0) * 2 + dot0; lead 0: none, lead
    # 1 + z: "0." and z zeros before the digits (-4 <= E < 0)
    head = []
    for sign in ("", "-"):
        for lead in range(5):
            for d0 in range(10):
                for dot0 in ("", "."):
                    pre = "" if lead == 0 else "0." + "0" * (lead - 1)
                    head.append(f"{sign}{pre}{d0}{dot0}".encode())
    t["head"] = _words(head)
    # tail words: index (E - _K0) * 2 + last: "e+XX" where %g takes exponent
    # notation (E < -4 or E >= 17), then the delimiter
    tail = []
    for e in range(_K0, -_K0):
        ex = "" if -4 <= e < 17 else f"e{e:+03d}"
        tail += [f"{ex},".encode(), f"{ex}\n".encode()]
    t["tail"] = _words(tail)
    # the significant digits L of D from its groups: max(1, sig[j][g_j])
    g = np.arange(10000)
    t["sig"] = [np.where(g > 0, 1 + 4 * j + 4 - t["tz"], 0).astype(np.int8)
                for j in range(4)]
    # the layout of a value from its class of E (0..16 "123.4": E itself; 17..20
    # "0.001": 16 - E; 21: exponent notation) and L: code = class * 17 + L - 1
    t["eclass"] = np.array([21] + [16 - e for e in range(-4, 0)] + list(range(17)) + [21],
                           dtype=np.int64)        # index clip(E, -5, 17) + 5
    head_base = np.zeros(22 * 17, np.int64)
    group_base = np.zeros((4, 22 * 17), np.int64)
    for ec in range(22):
        for L in range(1, 18):
            code = ec * 17 + L - 1
            if ec <= 16:                          # E = ec: the point after digit E
                keep, dp, dot, lead = max(L, ec + 1), ec, L > ec + 1, 0
            elif ec <= 20:                        # "0." and ec - 17 zeros
                keep, dp, dot, lead = L, 0, False, ec - 16
            else:
                keep, dp, dot, lead = L, 0, L > 1, 0
            head_base[code] = lead * 20 + (dot and dp == 0)
            for j in range(4):
                first = 1 + 4 * j
                kj = min(max(keep - first, 0), 4)
                pj = dp - first
                dj = pj + 1 if dot and 0 <= pj < 4 else 0
                group_base[j, code] = (kj * 5 + dj) * 10000
    t["head_base"], t["group_base"] = head_base, group_base
    return t


@functools.lru_cache(maxsize=None)
def _state() -> Optional[dict]:
    """The tables, made at the first use, or ``None`` where the fast path is not
    exact (``fast_path``)."""
    if np.finfo(_LD).nmant < 63:
        return None
    tables = _tables()
    return tables if _check(tables) else None


def fast_path() -> bool:
    """Whether ``format_17g`` takes the vectorised path on this machine."""
    return _state() is not None


def format_17g(rows: np.ndarray, delimiter: str = ",") -> bytes:
    """The lines of ``rows`` (2-D, float64), ``%.17g`` each value (see the module)."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.ndim != 2 or not rows.size:
        return format_17g_slow(rows, delimiter)
    tables = _state()
    if tables is None or delimiter != ",":
        return format_17g_slow(rows, delimiter)
    step = max(1, _BLOCK // rows.shape[1])
    scratch = _scratch(step * rows.shape[1])
    return b"".join(_fast(rows[i:i + step], tables, scratch)
                    for i in range(0, len(rows), step))


_LOCAL = threading.local()


def _scratch(values: int) -> bytearray:
    """The words of ``values`` values, kept between calls (one per thread): a fresh
    buffer of that size each time costs the kernel a page fault per 4 KiB, more
    than filling it."""
    buf = getattr(_LOCAL, "words", None)
    if buf is None or len(buf) != values * 48:
        buf = _LOCAL.words = bytearray(values * 48)
    return buf


#: values formatted at a time: the temporaries stay in the processor's cache
_BLOCK = 16384


def _fast(rows: np.ndarray, T: dict, scratch: Optional[bytearray] = None) -> bytes:
    n_rows, n_cols = rows.shape
    x = rows.ravel()
    n = x.size
    a = np.abs(x)
    finite = (a > 0) & (a < np.inf)              # False for 0, inf and nan
    a = np.where(finite, a, 1.0)
    # E: from the binary exponent (at most one too small), then the product
    _, e2 = np.frexp(a)
    e = np.floor((e2 - 1) * _LOG10_2).astype(np.int64)
    al = a.astype(_LD)
    s = al * T["pow"][16 - e - _K0]
    up = np.flatnonzero(s >= _LD(1e17))
    e[up] += 1
    s[up] = al[up] * T["pow"][16 - e[up] - _K0]
    r = np.rint(s)
    d = r.astype(np.int64)
    # within the product's error of a half: the exact product may round the other way
    slow = np.abs((s - r).astype(np.float64)) > 0.5 - d * _EPS
    over = np.flatnonzero(d == 10 ** 17)         # 9.99...95e16 rounds up: 1e(E + 1)
    d[over] = 10 ** 16
    e[over] += 1
    slow |= (d < 10 ** 16) | (d >= 10 ** 17)
    slow &= finite
    slow |= ~finite & (np.abs(x) != 0)           # inf, nan
    d[~finite] = 0
    e[~finite] = 0
    # D as its leading digit g0 and four groups of four
    q4 = d // 10000
    g4 = d - q4 * 10000
    q3 = q4 // 10000
    g3 = q4 - q3 * 10000
    q2 = q3 // 10000
    g2 = q3 - q2 * 10000
    g0 = q2 // 10000
    g1 = q2 - g0 * 10000
    sig = T["sig"]
    L = np.maximum(np.maximum(sig[0][g1], sig[1][g2]), np.maximum(sig[2][g3], sig[3][g4]))
    np.maximum(L, 1, out=L)                      # significant digits (1 for zero)
    code = T["eclass"][np.clip(e, -5, 17) + 5] * 17 + (L - 1).astype(np.int64)
    if scratch is None or len(scratch) < n * 48:
        scratch = bytearray(n * 48)
    out = np.frombuffer(scratch, dtype=np.uint64, count=n * 6).reshape(n, 6)
    out[:, 0] = T["head"][T["head_base"][code] + np.signbit(x) * 100 + g0 * 2]
    for j, g in enumerate((g1, g2, g3, g4)):
        out[:, 1 + j] = T["group"][T["group_base"][j][code] + g]
    last = np.zeros((n_rows, n_cols), np.int64)
    last[:, -1] = 1
    last = last.ravel()
    out[:, 5] = T["tail"][(e - _K0) * 2 + last]
    k = np.flatnonzero(slow)
    if len(k):
        # one % for all of them, each left-justified in 24 characters (no text of
        # %.17g is longer, none has a space), the spaces then zero bytes
        text = np.frombuffer(("%-24.17g" * len(k) % tuple(x[k].tolist())).encode("ascii"),
                             dtype=np.uint8).reshape(len(k), 24)
        out[k, :3] = np.where(text == 32, 0, text).astype(np.uint8).view(np.uint64)
        out[k, 3:5] = 0
        out[k, 5] = T["tail"][-_K0 * 2 + last[k]]
    # the padding dropped: translate deletes in one pass, faster than a mask
    del out
    return (scratch if len(scratch) == n * 48 else scratch[:n * 48]).translate(None, b"\0")


def _check(tables: dict) -> bool:
    """Whether the fast path gives Python's text for a spread of values: random bit
    patterns (every binary exponent), powers of ten and their neighbours, halves,
    multiples of a step, zeros, inf, nan, the extremes."""
    rng = np.random.default_rng(17)
    bits = rng.integers(0, 2 ** 63, size=2048, dtype=np.uint64).view(np.float64)
    tens = 10.0 ** np.arange(-30, 30)
    x = np.concatenate([
        bits, -bits, tens, np.nextafter(tens, 0), np.arange(-20, 21) * 0.5,
        np.arange(0, 2000) * 0.005,
        [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.7976931348623157e308, 1e16, 1e17,
         9.9999999999999995e-5, 1e-4, 99999999999999999.0]])
    x = x[: len(x) // 4 * 4].reshape(-1, 4)
    try:
        return _fast(x, tables) == format_17g_slow(x)
    except Exception:  # noqa: BLE001 - any failure: the slow path serves
        return False
