"""The disk recorder: what a run keeps, written while it runs.

``DiskRecorder`` receives the rows of a run in chunks (time first, then every output
column, rows ``k`` in order) and writes, into an ``OutputFolder``:

- the chosen columns (``variables``: globs such as ``"*_ctrl.e_L"``; default all),
- every ``interval``-th row (``k = 0, n, 2n, ...``), every row whose time is inside
  one of the ``whole`` windows, and always the last one,
- as CSV (fmpy's layout, streamed), Parquet (one row group per chunk, streamed) or
  NPZ (one array per column, assembled from the spill at the end), each written by
  its module in ``orchestrator.files`` and read back by ``files.folder.RunFolder``;

and keeps, for the metrics, every row of the columns they need in a ``ColumnSpill``,
so the metrics see the whole run whatever was chosen for the file, and a run's memory
does not grow with its length.

``recording(record, variables, interval, suggested)`` says what a run records when
asked ``--record reader`` (the default: what the network's annotations suggest,
``Annotation.recording``: for a formation, the columns its readers use every 10th
row), ``--record all`` (every output at every row) or ``--output-variables``
(exactly those); a network whose annotations suggest nothing records every output.
Whenever rows are thinned, the windows the suggestion names are kept at every row
(``kept``: the one rule of which rows a thinned recording keeps).
"""
from __future__ import annotations

import fnmatch
import functools
import os
from pathlib import Path
from typing import Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import NetworkError
from ..files import npz, parquet
from ..files.csv import CsvStream
from ..files.folder import RESULT_FILES
from .store import ColumnSpill, OutputError, OutputFolder, write_error

__all__ = ["DiskRecorder", "FORMATS", "RECORDS", "select_columns", "recording", "kept",
           "names_matching", "RESULT_FILES", "check_interval"]

FORMATS = tuple(RESULT_FILES)
#: ``--record``: what a reader uses (the default), or every output at every row
RECORDS = ("reader", "all")

Window = Tuple[float, float]


def check_interval(interval) -> int:
    """``interval`` if it is a whole number >= 1; refused otherwise, naming it."""
    if not isinstance(interval, int) or isinstance(interval, bool) or interval < 1:
        raise NetworkError(f"--output-interval {interval!r}: use a whole number >= 1 "
                           "(record every n-th row)")
    return interval


def names_matching(names: Sequence[str], pattern: str) -> List[str]:
    """The names ``pattern`` means, in their order: the name itself where one is
    ``pattern``, brackets and all (``CraneController.p_Crane.e[1]``: Modelica, 20-sim
    and OSP write array elements so); else the names that match it as a glob
    (``*_ctrl.e_L``, ``j.[xy]``). The one rule wherever a user names variables."""
    if pattern in names:
        return [pattern]
    return [n for n in names if fnmatch.fnmatchcase(n, pattern)]


def kept(k: np.ndarray, t: np.ndarray, every: int,
         whole: Sequence[Window] = ()) -> np.ndarray:
    """Which of the rows ``k`` (their indices in the run) at times ``t`` [s] a thinned
    recording keeps: every ``every``-th, and every one inside a ``whole`` window (the
    recorder adds the run's last row)."""
    mask = np.asarray(k) % every == 0
    for a, b in whole:
        mask |= (t >= a - 1e-9) & (t <= b + 1e-9)
    return mask


def recording(record: str, variables: Sequence[str], interval: Optional[int],
              suggested: Optional[Tuple[Sequence[str], int, Sequence[Window]]]
              ) -> Tuple[List[str], int, List[Window]]:
    """``(variables, interval, whole)`` for ``DiskRecorder`` (see the module):
    ``suggested`` is the annotations' ``(columns, every, whole)`` or None; ``interval``
    ``None`` is the record's own (the suggestion's ``every`` for its columns, 1
    otherwise)."""
    if record not in RECORDS:
        raise NetworkError(f"--record {record!r}: use one of {', '.join(RECORDS)}")
    variables = [v for v in variables or [] if v]
    if variables and record == "all":
        raise NetworkError("--record all and --output-variables: give one of them "
                           "(--output-variables records exactly what it names)")
    if not variables and record == "reader" and suggested is not None:
        variables = list(suggested[0])          # exact names (names_matching)
        interval = suggested[1] if interval is None else interval
    interval = check_interval(1 if interval is None else interval)
    whole = list(suggested[2]) if suggested is not None and interval > 1 else []
    return variables, interval, whole

def select_columns(columns: Sequence[str], patterns: Optional[Iterable[str]]) -> List[str]:
    """The columns any of ``patterns`` names (``names_matching``: a column's exact
    name, else a glob), in the run's order; all when ``patterns`` is empty. A pattern
    that matches nothing is refused, naming it."""
    patterns = [p for p in (patterns or []) if p]
    if not patterns:
        return list(columns)
    chosen = set()
    for p in patterns:
        hits = names_matching(columns, p)
        if not hits and p != "time":
            raise NetworkError(f"--output-variables {p!r}: matches no output of the "
                               "network; see `formation-cosim info NETWORK` for the names")
        chosen.update(hits)
    return [c for c in columns if c in chosen]


class DiskRecorder:
    """See the module's docstring. ``rows(chunk)`` for each chunk, then ``close()``."""

    def __init__(self, out: OutputFolder, columns: Sequence[str],
                 variables: Optional[Iterable[str]] = None, interval: int = 1,
                 fmt: str = "csv", metric_columns: Iterable[str] = (),
                 whole: Sequence[Window] = ()) -> None:
        if fmt not in FORMATS:
            raise NetworkError(f"--format {fmt!r}: use one of {', '.join(FORMATS)}")
        self.out, self.fmt, self.interval = out, fmt, check_interval(interval)
        self.whole = [(float(a), float(b)) for a, b in whole]
        self.columns = list(columns)
        self.chosen = select_columns(self.columns, variables)
        index = {c: k for k, c in enumerate(["time", *self.columns])}
        self._pick = np.array([0] + [index[c] for c in self.chosen], dtype=np.intp)
        self._all = len(self.chosen) == len(self.columns)
        self.k = 0                   # rows seen
        self.kept = 0                # rows written
        self._last: Optional[np.ndarray] = None
        self._last_kept = True       # whether the newest row seen was written
        self.spill = ColumnSpill(self.columns, metric_columns)
        self.file = self.out.path / RESULT_FILES[fmt]
        self._stream = None          # CSV: its CsvStream over the descriptor _fd
        self._parquet = None         # Parquet: its ParquetStream over the file _fh
        self._npz_spill = None       # NPZ: the chosen columns, until close()
        if fmt == "csv":
            self._tmp, self._fd = out.create(self.file.name)
            self._stream = CsvStream(functools.partial(out.append, self._fd), self.chosen)
        elif fmt == "parquet":
            parquet.pyarrow("--format parquet")          # before any file is made
            self._tmp, fd = out.create(self.file.name)
            self._fh = open(fd, "wb", closefd=True)
            self._parquet = parquet.ParquetStream(self._fh, self.chosen)
        else:
            # the rows it receives are the chosen ones already
            self._npz_spill = ColumnSpill(self.chosen, ["time", *self.chosen])

    def rows(self, chunk: np.ndarray) -> None:
        """The next rows of the run: ``chunk[:, 0]`` is time, then every column."""
        n = len(chunk)
        if not n:
            return
        self.spill.write(chunk)
        mask = kept(np.arange(self.k, self.k + n), chunk[:, 0], self.interval, self.whole)
        keep = chunk[mask]
        self._last = chunk[-1].copy()
        self.k += n
        self._last_kept = bool(mask[-1])
        if len(keep):
            self._write(keep if self._all else keep[:, self._pick])

    def _write(self, rows: np.ndarray) -> None:
        self.kept += len(rows)
        try:
            if self._stream is not None:
                self._stream.write(rows)
            elif self._parquet is not None:
                self._parquet.write(rows)
            else:
                self._npz_spill.write(rows)
        except OutputError:
            raise
        except OSError as exc:          # Parquet's and NPZ's writers: the same line
            raise write_error(exc) from None

    def column(self, name: str) -> np.ndarray:
        """Every row of a metric column (or ``"time"``), read back from the spill."""
        return self.spill.column(name)

    def chunks(self, name: str):
        """The same column in consecutive pieces (``ColumnSpill.chunks``)."""
        return self.spill.chunks(name)

    def close(self, commit: bool = True) -> Optional[Path]:
        """Write the last row if the interval skipped it, close the file and rename it
        into place (``commit``); the spill goes in every case. Returns the file."""
        try:
            if self._last is not None and not self._last_kept:
                last = self._last[None, :]
                self._write(last if self._all else last[:, self._pick])
            if self._stream is not None:
                os.close(self._fd)
            elif self._parquet is not None:
                self._parquet.close()
                self._fh.close()
            else:
                self._tmp, fd = self.out.create(self.file.name)
                with open(fd, "wb", closefd=True) as fh:
                    npz.write_columns(fh, ["time", *self.chosen], self._npz_spill.column)
            return self.out.commit(self._tmp, self.file.name) if commit else self._tmp
        except OutputError:
            raise
        except OSError as exc:          # a file-size limit met while closing, say
            raise write_error(exc) from None
        finally:
            self.spill.close()
            if self._npz_spill is not None:
                self._npz_spill.close()
