"""Writing results: CSV like fmpy's (``"time"``, then ``"instance.variable"``) and
``summary.json``. Files are written to a temporary name and renamed when complete, so
a result is never half-written."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from dataclasses import dataclass, field
from typing import Callable, Iterable, List, Optional, Tuple

import numpy as np

from ..errors import OutputExistsError
from ..networks.network import annotation_kind

__all__ = ["RunResult", "MissingColumn", "write_csv", "write_strings", "strings_csv", "read_csv",
           "summary", "write_summary", "prepare_out_dir", "csv_header", "header_problem"]


class MissingColumn(KeyError, ValueError):
    """A column that the run did not record."""

    def __str__(self) -> str:
        return f"no column {self.args[0]!r} in the results"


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


def header_problem(name: str) -> str:
    """Why ``name`` cannot be a column of results.csv, or ``""``. fmpy's ``read_csv``
    (and ours) split the header at every comma and strip the quotes at both ends, so a
    name with a comma, a line break, or a quote at either end would not read back."""
    if any(ch in name for ch in ",\n\r\0"):
        return "a comma or a line break"
    if name.startswith('"') or name.endswith('"'):
        return "a quote at its start or end"
    return ""


def csv_header(columns) -> str:
    """The header line: each name in quotes (see ``header_problem``)."""
    return ",".join(f'"{c}"' for c in ["time"] + list(columns))


def _atomic_write(path: Path, write) -> None:
    """Write through a temporary file of a name of its own, created exclusively and
    without following a link (``mkstemp``), renamed into place when complete: two
    writers never share it, and a link planted at ``path`` is replaced, not followed."""
    import tempfile
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with open(fd, "w", encoding="utf-8", newline="\n") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_csv(result: RunResult, path: Path) -> None:
    header = csv_header(result.columns)

    def write(fh):
        fh.write(header + "\n")
        np.savetxt(fh, result.rows, delimiter=",", fmt="%.17g")
    _atomic_write(Path(path), write)


def strings_csv(result: RunResult) -> str:
    """The String outputs as CSV: ``"time","variable","value"``, one row per change."""
    import csv
    import io
    fh = io.StringIO()
    w = csv.writer(fh, quoting=csv.QUOTE_NONNUMERIC, lineterminator="\n")
    w.writerow(["time", "variable", "value"])
    for t, name, text in result.strings:
        w.writerow([t, name, text])
    return fh.getvalue()


def write_strings(result: RunResult, path: Path) -> None:
    _atomic_write(Path(path), lambda fh: fh.write(strings_csv(result)))


def read_csv(path: Path):
    """``(columns, rows)`` of a CSV written by ``write_csv``."""
    with open(path, encoding="utf-8") as fh:
        header = [c.strip('"') for c in fh.readline().rstrip("\n").split(",")]
        rows = np.loadtxt(fh, delimiter=",", ndmin=2)
    return header, rows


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
        s.update(annotation_kind(name).summary(value, result, t_settle, rows))
    return _clean(s)


def write_summary(data: dict, path: Path) -> None:
    _atomic_write(Path(path), lambda fh: json.dump(data, fh, indent=2))


def prepare_out_dir(out: Path, force: bool, create: bool = True) -> Path:
    """Refuse a non-empty ``out`` without ``force``; make it (``create``)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not force:
        raise OutputExistsError(f"{out}: the output folder is not empty; pass --force to "
                                "overwrite it or choose another --out")
    if create:
        out.mkdir(parents=True, exist_ok=True)
    return out
