"""A run's result (``RunResult``: its rows, columns and facts) and its summary. The
files it is written to and read back from are ``orchestrator.files``' (one module per
format, ``files.atomic`` for writing a file whole)."""
from __future__ import annotations

import math
from pathlib import Path
from dataclasses import dataclass, field
from typing import Callable, Iterable, List, Optional, Tuple

import numpy as np

from ..errors import OutputExistsError
from ..files.columns import MissingColumn
from ..networks.network import annotation_kind

__all__ = ["RunResult", "MissingColumn", "summary", "prepare_out_dir"]


@dataclass
class RunResult:
    """Rows ``k = 0..N`` (fewer after a failure), columns ``time`` + ``inst.var``.

    ``rows`` holds the numeric outputs (Real, Integer, Enumeration, Boolean as 0/1);
    String outputs are in ``strings``: ``(t, "inst.var", text)`` at t_0 and whenever
    the text changes. ``steps`` is the number of steps whose row was kept, so
    ``steps == len(rows) - 1`` after any stop."""

    rows: np.ndarray            # 2-D float array, column 0 = time
    columns: List[str]          # without "time"
    status: str = "ok"
    reason: str = ""
    steps: int = 0
    wall_s: float = 0.0
    backend: str = "fmu"
    stepping: str = "zero-delay"
    calls_per_step: int = 0
    loop_s: float = 0.0         # the stepping loop alone, without instantiation
    sets_skipped: int = 0       # fmi2Set* calls left out: inputs unchanged
    plan: Optional[object] = None
    warnings: List[str] = field(default_factory=list)
    strings: List[Tuple[float, str, str]] = field(default_factory=list)
    recorded: int = 0           # rows the observers received (in memory or not)
    #: the columns of a run recorded to disk (``running.job``): name -> every row
    reader: Optional[Callable[[str], np.ndarray]] = None
    #: and the same columns in consecutive pieces, for metrics in bounded memory
    chunks: Optional[Callable[[str], Iterable[np.ndarray]]] = None

    def column(self, name: str) -> np.ndarray:
        if self.reader is not None and not len(self.rows):
            return self.reader(name)
        if name == "time":
            return self.rows[:, 0]
        try:
            return self.rows[:, 1 + self.columns.index(name)]
        except ValueError:
            raise MissingColumn(name) from None

    def structured(self) -> np.ndarray:
        dtype = [("time", np.float64)] + [(c, np.float64) for c in self.columns]
        out = np.empty(len(self.rows), dtype=dtype)
        for k, name in enumerate(dtype):
            out[name[0]] = self.rows[:, k]
        return out

    def to_pandas(self):
        """The rows as a ``pandas.DataFrame``, ``time`` first, one column per
        ``inst.var`` (a run recorded to disk: the columns read back whole). Needs pandas,
        the optional extra ``pip install -e ".[pandas]"``."""
        try:
            import pandas
        except ImportError:
            raise ImportError('RunResult.to_pandas needs pandas: pip install -e ".[pandas]" '
                              "(or use .column(name) and .structured(), which need "
                              "only numpy)") from None
        names = ["time"] + list(self.columns)
        return pandas.DataFrame({name: self.column(name) for name in names})


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    return x


def summary(result: RunResult, net, t_settle: Optional[float] = None) -> dict:
    """The run's facts, then each annotation's part (``Annotation.summary``: a
    formation's metrics, from ``t_settle`` on, its own default when None) when rows
    were recorded."""
    rows = int(len(result.rows)) if result.reader is None else result.recorded
    s = {"network": net.name, "status": result.status, "reason": result.reason,
         "backend": result.backend, "stepping": result.stepping,
         "steps": max(rows - 1, 0), "rows": rows,
         "wall_s": round(result.wall_s, 4),
         "experiment": vars(net.experiment).copy(), "flags": list(result.warnings)}
    for name, value in net.annotations.items():
        part = annotation_kind(name).summary(value, result, t_settle, rows)
        s["flags"] += part.pop("flags", [])       # the annotation's flags join the run's
        s.update(part)
    return _clean(s)


def prepare_out_dir(out: Path, force: bool, create: bool = True) -> Path:
    """Refuse a non-empty ``out`` without ``force``; make it (``create``)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not force:
        raise OutputExistsError(f"{out}: the output folder is not empty; pass --force to "
                                "overwrite it or choose another --out")
    if create:
        out.mkdir(parents=True, exist_ok=True)
    return out
