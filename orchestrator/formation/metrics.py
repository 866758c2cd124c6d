"""Metrics of docs/metrics.md, computed from the recorded columns alone, so that
``summary.json`` can be recomputed from the CSV.

- RMS of ``e_L`` and ``e_Psi`` per follower over all N+1 rows (Tables 2 and 3);
- leader tracking error ``|p_ref - q_i|``: RMS and final;
- chattering of ``v`` and ``omega`` per robot over ``[t_settle, t_end]``: total
  variation per second, sign changes of the increments, and the share of the
  command's power above 5 Hz.
"""
from __future__ import annotations

from typing import Callable, Dict, Iterable, Iterator, List, Optional, Tuple

import numpy as np

from controllers.paper import T_SETTLE

__all__ = ["rms", "chattering", "formation_metrics", "metric_columns", "window_is_empty", "min_clearance", "fft_length", "HF_CUTOFF_HZ",
           "T_SETTLE"]

HF_CUTOFF_HZ = 5.0


def rms(x: np.ndarray) -> float:
    return _rms_of([x])


def chattering(t: np.ndarray, u: np.ndarray, t_settle: float = T_SETTLE) -> Dict[str, float]:
    return _chattering(lambda: [u], len(u), *_window(t, t_settle))


def _window(t: np.ndarray, t_settle: float):
    """``(first row, dt, span)`` of the window ``[t_settle, end]`` (``t`` increasing)."""
    start = int(np.searchsorted(t, t_settle - 1e-9, side="left"))
    if len(t) - start < 3:
        return start, float("nan"), float("nan")
    return start, float(t[start + 1] - t[start]), float(t[-1] - t[start])


def window_is_empty(t: np.ndarray, t_settle: float) -> bool:
    """Whether the chattering window ``[t_settle, end]`` holds too few rows (under 3)
    for any chattering metric: a run that stops at or before ``t_settle``."""
    return bool(np.isnan(_window(t, t_settle)[1]))        # (first row, dt NaN, span NaN)


#: rows per chunk of the total variation and the sign changes (their temporaries)
CHUNK = 1 << 14


def _chattering(chunks: Callable[[], Iterable[np.ndarray]], rows: int, start: int,
                dt: float, span: float) -> Dict[str, float]:
    """The chattering of one column of ``rows`` rows given as consecutive chunks
    (``chunks()`` starts them anew: two passes), over rows ``start ..``; the memory is
    a chunk and the spectrum's two halves, whatever the length."""
    nan = {"tv_per_s": float("nan"), "sign_changes": 0, "hf_power_ratio": float("nan")}
    first_pass = chunks()                 # (a column that is not there says so here)
    if rows - start < 3:
        return nan
    n = fft_length(rows - start)          # the spectrum takes rows ts .. rows-1
    ts = rows - n
    tv_sum, changes, last_sign, prev, tail_sum, at = 0.0, 0, 0.0, None, 0.0, 0
    for c in first_pass:                  # pass 1: finite, increments, the tail's sum
        a, at = at, at + len(c)
        w = c[max(start - a, 0):]
        if not len(w):
            continue
        if not np.isfinite(w).all():
            return nan
        du = np.diff(w) if prev is None else np.diff(np.concatenate(([prev], w)))
        prev = w[-1]
        sg = np.sign(du)
        np.abs(du, out=du)
        tv_sum += float(du.sum())
        sg = sg[sg != 0]
        if len(sg):
            changes += int(np.count_nonzero(sg[1:] != sg[:-1])) + int(
                last_sign != 0 and sg[0] != last_sign)
            last_sign = sg[-1]
        tail = c[max(ts - a, 0):]
        tail_sum += float(tail.sum()) if len(tail) else 0.0
    tv = tv_sum / span if span > 0 else float("nan")
    mean = tail_sum / n
    k0 = _first_above(n, dt, HF_CUTOFF_HZ)
    if n < 4 or n % 2:
        tail = np.concatenate([c[max(ts - a, 0):] for a, c in _offsets(chunks())])
        total, hf = band_powers(tail, mean, k0)
    else:
        # passes 2 and 3: each half of the samples, mean removed, and its transform
        # (one half in memory at a time)
        even, odd = (np.fft.rfft(_half(chunks(), ts, n, mean, parity)) for parity in (0, 1))
        total, hf = _band_powers_of_spectra(even, odd, n, k0)
    return {"tv_per_s": float(tv), "sign_changes": changes,
            "hf_power_ratio": float(hf / total) if total > 0 else 0.0}


def _half(chunks: Iterable[np.ndarray], ts: int, n: int, mean: float,
          parity: int) -> np.ndarray:
    """The samples ``ts + parity, ts + parity + 2, ...`` of the column, minus ``mean``."""
    out = np.empty(n // 2)
    for a, c in _offsets(chunks):
        first = max(ts - a, 0)
        if first >= len(c):
            continue
        q = a + first - ts                # the tail index of c[first]
        k = first + (parity - q) % 2      # the chunk's first sample of this parity
        part = c[k::2]
        at = (a + k - ts) // 2
        np.subtract(part, mean, out=out[at:at + len(part)])
    return out


def _offsets(chunks: Iterable[np.ndarray]) -> Iterator[Tuple[int, np.ndarray]]:
    at = 0
    for c in chunks:
        yield at, c
        at += len(c)


def band_powers(x: np.ndarray, mean: float, k0: int) -> Tuple[float, float]:
    """``(sum of |X_k|^2 for k >= 1, the same for k >= k0)`` over the bins ``k = 0 ..
    n/2`` of ``np.fft.rfft(x - mean)``, without that spectrum: for an even ``n`` the
    bins come from the half-length transforms of the even and the odd samples, ``X_k =
    E_k + exp(-2 pi i k / n) O_k``, in chunks, so the memory is a quarter of the
    window's twice rather than the window's three or four times."""
    n = len(x)
    if n < 4 or n % 2:
        p = np.abs(np.fft.rfft(x - mean)) ** 2
        return float(p[1:].sum()), float(p[k0:].sum())
    return _band_powers_of_spectra(np.fft.rfft(x[0::2] - mean), np.fft.rfft(x[1::2] - mean),
                                   n, k0)


def _band_powers_of_spectra(even: np.ndarray, odd: np.ndarray, n: int,
                            k0: int) -> Tuple[float, float]:
    """The band sums from ``even = rfft(x[0::2])``, ``odd = rfft(x[1::2])`` (E_k for
    k = 0 .. m/2, E_m-k = conj E_k, m = n / 2)."""
    m = n // 2
    total = hf = 0.0
    for a in range(0, m + 1, CHUNK // 8):
        k = np.arange(a, min(a + CHUNK // 8, m + 1))
        j = np.minimum(k, m - k) % m          # the half-spectrum index of k mod m
        mirror = k % m > m // 2               # E_k = conj(E_m-k) there
        e, o = even[j], odd[j]
        e[mirror] = np.conj(e[mirror])
        o[mirror] = np.conj(o[mirror])
        X = e + np.exp(-2j * np.pi * k / n) * o
        p = X.real ** 2 + X.imag ** 2
        total += float(p[k >= 1].sum())
        hf += float(p[k >= k0].sum())
    return total, hf


#: the largest prime factor an FFT length may have (see ``fft_length``)
FFT_MAX_PRIME = 97
_SMALL_PRIMES = [p for p in range(2, FFT_MAX_PRIME + 1)
                 if all(p % q for q in range(2, int(p ** 0.5) + 1))]


def fft_length(n: int) -> int:
    """The largest length ``m <= n`` whose prime factors are all at most 97.

    The spectrum of the high-frequency share uses the last ``m`` rows of the window:
    at most about 100 rows (0.5 s at h = 5 ms) fewer than the window. An FFT of a
    length with a large prime factor (316,001 = 7^2 x 6449 for a 1,600 s run) goes
    through Bluestein's algorithm, which needs about fifteen copies of the window
    (46 MB there); these lengths need two, so a summary's memory stays flat in the
    run's length."""
    for m in range(n, 0, -1):
        r = m
        for p in _SMALL_PRIMES:
            while r % p == 0:
                r //= p
            if r == 1:
                return m
    return n


def _first_above(n: int, dt: float, cutoff: float) -> int:
    """The first index ``k`` of ``np.fft.rfftfreq(n, dt)`` above ``cutoff``, computed
    as numpy computes those frequencies (``k * (1 / (n dt))``), without the array."""
    if not n * dt > 0:               # a window of no length: every bin but 0 is "above"
        return 1
    val = 1.0 / (n * dt)
    last = n // 2
    k = min(max(int(cutoff / val) - 1, 0), last + 1)
    while k <= last and not float(k) * val > cutoff:
        k += 1
    while k > 0 and float(k - 1) * val > cutoff:
        k -= 1
    return k


def metric_columns(formation) -> List[str]:
    """The columns ``formation_metrics`` reads, so that a recorder can keep exactly
    these whatever the user chose to write."""
    lead, ref = formation.leader, formation.reference
    cols = ["time", f"{ref}.x", f"{ref}.y", f"{lead}.x", f"{lead}.y"]
    for f in formation.followers:
        cols += [f"{f}_ctrl.e_L", f"{f}_ctrl.e_Psi"]
    for r in [lead, *formation.followers]:
        cols += [f"{r}_ctrl.v", f"{r}_ctrl.omega", f"{r}_ctrl.guard_hits"]
    return cols


def formation_metrics(column: Callable[[str], np.ndarray], formation,
                      t_settle: float = T_SETTLE,
                      chunks: Optional[Callable[[str], Iterable[np.ndarray]]] = None) -> dict:
    """``column(name)`` returns a recorded column (``"time"``, ``"j_ctrl.e_L"`` ...);
    ``chunks(name)``, when given, the same column as consecutive pieces (a run read
    back from disk), so that no metric needs more than a piece of it at a time."""
    if chunks is None:
        def chunks(name):
            return [column(name)]
    t = column("time")
    rows, window = len(t), _window(t, t_settle)
    del t
    out = {"rms": {}, "chattering": {}, "guard_hits": {}}
    for f in formation.followers:
        out["rms"][f] = {"L": _rms_of(chunks(f"{f}_ctrl.e_L")),
                         "Psi": _rms_of(chunks(f"{f}_ctrl.e_Psi"))}
    lead, ref = formation.leader, formation.reference
    squares, count, final = 0.0, 0, float("nan")
    for rx, lx, ry, ly in zip(chunks(f"{ref}.x"), chunks(f"{lead}.x"),
                              chunks(f"{ref}.y"), chunks(f"{lead}.y")):
        err = np.hypot(rx - lx, ry - ly)
        with np.errstate(over="ignore", invalid="ignore"):
            squares += float(np.sum(np.square(err)))
        count += len(err)
        if len(err):
            final = float(err[-1])
    out["leader_rms"] = float(np.sqrt(squares / count)) if count else float("nan")
    out["leader_final"] = final
    for r in [lead, *formation.followers]:
        out["chattering"][r] = {
            ch: _chattering(lambda c=f"{r}_ctrl.{ch}": chunks(c), rows, *window)
            for ch in ("v", "omega")}
        try:   # an optional diagnostic: a controller without a guard has none
            g = column(f"{r}_ctrl.guard_hits")
        except (KeyError, ValueError):
            continue
        out["guard_hits"][r] = int(g[-1]) if len(g) else 0
    return out


def _rms_of(chunks: Iterable[np.ndarray]) -> float:
    squares, count = 0.0, 0
    with np.errstate(over="ignore", invalid="ignore"):   # a diverged run gives inf
        for c in chunks:
            squares += float(np.sum(np.square(c)))
            count += len(c)
        return float(np.sqrt(squares / count)) if count else float("nan")


def _segment_distance(px, py, ax, ay, bx, by):
    """Distance [m] from the points ``p`` to the segments ``a -> b`` (arrays)."""
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    s = np.clip(((px - ax) * dx + (py - ay) * dy) / np.maximum(len2, 1e-300), 0.0, 1.0)
    return np.hypot(ax + s * dx - px, ay + s * dy - py)


def min_clearance(column: Callable[[str], np.ndarray], robots, obstacles,
                  d: Optional[Dict[str, float]] = None) -> dict:
    """Smallest clearances over a run, from the recorded poses alone.

    ``robots`` are plant instance names (columns ``ROBOT.x``, ``.y``, ``.theta`` of the
    look-ahead point), ``obstacles`` circles ``(x, y, radius)`` [m], ``d`` each robot's
    look-ahead distance [m] (default 0). Returns ``{"obstacles": {robot: [clearance to
    each obstacle]}, "robots": {"a-b": distance}}``: the clearance is the distance from
    the obstacle's boundary to the robot's body line, the segment from its axle
    midpoint to its look-ahead point (negative: the robot entered the obstacle); the
    distance between two robots is that of their look-ahead points.
    """
    d = d or {}
    out = {"obstacles": {}, "robots": {}}
    pts = {}
    for r in robots:
        x, y, th = column(f"{r}.x"), column(f"{r}.y"), column(f"{r}.theta")
        dr = d.get(r, 0.0)
        pts[r] = (x, y, x - dr * np.cos(th), y - dr * np.sin(th))
        out["obstacles"][r] = [
            float(np.min(_segment_distance(ox, oy, pts[r][2], pts[r][3], x, y)) - o_r)
            if len(x) else float("nan") for ox, oy, o_r in obstacles]
    names = list(robots)
    for a_i, a in enumerate(names):
        for b in names[a_i + 1:]:
            dist = np.hypot(pts[a][0] - pts[b][0], pts[a][1] - pts[b][1])
            out["robots"][f"{a}-{b}"] = float(np.min(dist)) if len(dist) else float("nan")
    return out
