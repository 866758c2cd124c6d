"""The results table of a study: one row per run, written as runs finish.

Columns: ``run`` (index in expansion order), ``hash`` (the content hash ``--resume``
looks up), one column per factor, ``sample`` (draw index, -1 without random factors),
``status`` (``ok``, ``failed`` or ``crashed``) and ``reason``, every metric of
``summary.json`` flattened (``rms.j.L``, ``chattering.i.v.tv_per_s``, ``guard_hits.l`` ...) with
``rms.mean.L``/``rms.mean.Psi`` over the followers, the followers' mean total variation
``chattering.followers.v.tv_per_s``/``...omega...``, each follower's settling time
``settle.j`` and ``settle.max``, the flags raised (``flags``), the last time reached
(``t_end``) and the run's wall time ``wall_s``.

``runs.csv`` is the journal and the one source of the table: each finished run is
appended and flushed to disk at once, so a killed study loses nothing finished; a row
whose hash is in it twice is kept once. ``runs.parquet`` is made from the same rows
(atomically) every few seconds, and at every end of the study both are rewritten
atomically from them, so the two agree. At the end both are sorted by run, so
the same study gives the same table whatever the number of workers and the order in
which runs finished (but for ``wall_s``, which measures the machine).
"""
from __future__ import annotations

import csv
import io
import math
import os
import time
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..files.atomic import atomic_path, write_text
from .spec import StudyError

__all__ = ["metric_columns", "columns_for", "flatten_summary", "settling_times",
           "TableWriter", "read_journal", "read_parquet", "TABLE_CSV", "TABLE_PARQUET"]

TABLE_CSV = "runs.csv"
TABLE_PARQUET = "runs.parquet"
_HEAD = ("run", "hash")
_TAIL_STATUS = ("sample", "status", "reason")
_END = ("flags", "t_end", "wall_s")
_INT = {"run", "sample"}
_TEXT = {"hash", "status", "reason", "controller"}
_NOT_METRICS = {"network", "status", "reason", "backend", "stepping", "steps", "rows",
                "wall_s", "experiment", "t_settle", "flags"}


def _flatten(d: dict, prefix: str = "") -> Dict[str, float]:
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, f"{name}."))
        else:
            out[name] = v
    return out


def settling_times(column, followers: Sequence[str], band: Tuple[float, float]) -> Dict[str, float]:
    """Per follower, the first time after which ``|e_L| <= band[0]`` and
    ``|e_Psi| <= band[1]`` hold until the end [s]; NaN when the last row is outside
    the bands (not settled). ``settle.max`` is the formation's: the latest of them."""
    t = column("time")
    out = {}
    for f in followers:
        e_L, e_Psi = column(f"{f}_ctrl.e_L"), column(f"{f}_ctrl.e_Psi")
        with np.errstate(invalid="ignore"):
            outside = ((np.abs(e_L) > band[0]) | (np.abs(e_Psi) > band[1])
                       | ~np.isfinite(e_L) | ~np.isfinite(e_Psi))
        if not len(t) or outside[-1]:
            out[f] = float("nan")
        else:
            idx = np.flatnonzero(outside)
            out[f] = float(t[idx[-1] + 1]) if len(idx) else float(t[0])
    values = list(out.values())
    out["max"] = float("nan") if not values or any(math.isnan(v) for v in values) else max(values)
    return out


def flatten_summary(s: dict, followers: Sequence[str]) -> Dict[str, float]:
    """The metrics of one ``summary.json`` as flat columns, with the means over the
    followers added."""
    metrics = _flatten({k: v for k, v in s.items() if k not in _NOT_METRICS})
    if followers and "rms" in s:
        for q in ("L", "Psi"):
            metrics[f"rms.mean.{q}"] = _mean(s["rms"][f][q] for f in followers)
        for ch in ("v", "omega"):
            metrics[f"chattering.followers.{ch}.tv_per_s"] = _mean(
                s["chattering"][f][ch]["tv_per_s"] for f in followers)
    return {k: (float("nan") if v is None else float(v)) for k, v in metrics.items()}


def _mean(values: Iterable) -> float:
    xs = [float("nan") if v is None else float(v) for v in values]
    return float(np.mean(xs)) if xs else float("nan")


def metric_columns(formation) -> List[str]:
    """The metric columns of a network with this ``[formation]`` (none without one),
    found by computing the metrics on three rows of zeros, so that this list and the
    summary can never disagree."""
    if formation is None:
        return []
    from ..formation.metrics import formation_metrics

    def column(name):
        return np.arange(3.0) if name == "time" else np.zeros(3)
    followers = list(formation.followers)
    cols = list(flatten_summary(formation_metrics(column, formation, 0.0), followers))
    return cols + [f"settle.{f}" for f in followers] + ["settle.max"]


def columns_for(factors: Sequence[str], formation) -> List[str]:
    return [*_HEAD, *factors, *_TAIL_STATUS, *metric_columns(formation), *_END]


# -- writing --------------------------------------------------------------------------
def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _parse(name: str, text: str):
    if name in _TEXT:
        return text
    if text == "":
        return None
    return int(text) if name in _INT else float(text)


class TableWriter:
    """Appends rows to ``runs.csv`` as they come, rewrites ``runs.parquet`` from them."""

    def __init__(self, out: Path, columns: List[str], rows: Sequence[dict] = (),
                 parquet_every: float = 2.0) -> None:
        self.out = Path(out)
        self.columns = list(columns)
        self.rows: List[dict] = []
        self.hashes = set()
        for r in rows:             # a row twice in the journal (by hand, or a copy) is one
            if r["hash"] not in self.hashes:
                self.hashes.add(r["hash"])
                self.rows.append(r)
        self.parquet_every = parquet_every
        self._last_parquet = 0.0
        self._rewrite_csv()        # a clean journal: the header and the rows kept
        self.write_parquet()       # and the table the same, from the first row on
        self._fh = open(self.out / TABLE_CSV, "a", encoding="utf-8", newline="")
        self._csv = csv.writer(self._fh, lineterminator="\n")

    def add(self, row: dict) -> bool:
        """Append one run's row; False (and nothing written) when its hash is in the
        table already: nothing runs twice into the results."""
        if row["hash"] in self.hashes:
            return False
        self.hashes.add(row["hash"])
        self.rows.append(row)
        self._csv.writerow([_cell(row.get(c)) for c in self.columns])
        self._fh.flush()
        os.fsync(self._fh.fileno())
        if time.monotonic() - self._last_parquet >= self.parquet_every:
            self.write_parquet()
        return True

    def write_parquet(self) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq
        rows = self.rows
        arrays = []
        for c in self.columns:
            values = [r.get(c) for r in rows]
            if c in _TEXT:
                arrays.append(pa.array([None if v is None else str(v) for v in values],
                                       pa.string()))
            elif c in _INT:
                arrays.append(pa.array(values, pa.int64()))
            else:
                arrays.append(pa.array([None if v is None else float(v) for v in values],
                                       pa.float64()))
        table = pa.table(dict(zip(self.columns, arrays)))
        target = self.out / TABLE_PARQUET
        with atomic_path(target) as tmp:
            pq.write_table(table, tmp)
        self._last_parquet = time.monotonic()
        return target

    def finish(self) -> None:
        """Both files sorted by run."""
        self.close()
        self.rows.sort(key=lambda r: r["run"])
        self._rewrite_csv()
        self.write_parquet()

    def close(self) -> None:
        if self._fh is not None and not self._fh.closed:
            self._fh.close()

    def _rewrite_csv(self) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for r in self.rows:
            w.writerow([_cell(r.get(c)) for c in self.columns])
        write_text(self.out / TABLE_CSV, buf.getvalue())


def read_journal(path: Path, columns: Optional[List[str]] = None) -> Tuple[List[str], List[dict]]:
    """``(columns, rows)`` of a ``runs.csv``; a last line cut short by a killed study
    (too few cells, or a cell that is not a number where one belongs) is left out."""
    path = Path(path)
    if not path.exists():
        return list(columns or []), []
    if not path.is_file():
        raise StudyError(f"{path}: the study's journal is not a file; move it away, or "
                         "choose another --out")
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            lines = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error, OSError) as exc:
        raise StudyError(f"{path}: the study's journal cannot be read ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}); start the study again with --force "
                         "(without --resume), or choose another --out") from None
    if not lines:
        return list(columns or []), []
    header = lines[0]
    rows = []
    for cells in lines[1:]:
        if len(cells) != len(header):
            continue
        try:
            row = {c: _parse(c, v) for c, v in zip(header, cells)}
        except ValueError:
            continue
        if row.get("run") is None or not row.get("hash"):
            continue
        rows.append(row)
    return header, rows


def read_parquet(path: Path) -> Tuple[List[str], List[dict]]:
    """``(columns, rows)`` of a ``runs.parquet``."""
    import pyarrow.parquet as pq
    table = pq.read_table(path)
    return table.column_names, table.to_pylist()
