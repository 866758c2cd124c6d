"""The disk recorder: what a run keeps, written while it runs.

``DiskRecorder`` receives the rows of a run in chunks (time first, then every output
column, rows ``k`` in order) and writes, into an ``OutputFolder``:

- the chosen columns (``variables``: globs such as ``"*_ctrl.e_L"``; default all),
- every ``interval``-th row (``k = 0, n, 2n, ...``) and always the last one,
- as CSV (fmpy's layout, streamed), Parquet (one row group per chunk, streamed) or
  NPZ (one array per column, assembled from the spill at the end), each written by
  its module in ``orchestrator.files`` and read back by ``files.folder.RunFolder``;

and keeps, for the metrics, every row of the columns they need in a ``ColumnSpill``,
so the metrics see the whole run whatever was chosen for the file, and a run's memory
does not grow with its length.
"""
from __future__ import annotations

import fnmatch
import functools
import os
from pathlib import Path
from typing import Iterable, List, Optional, Sequence

import numpy as np

from ..errors import NetworkError
from ..files import npz, parquet
from ..files.csv import CsvStream
from ..files.folder import RESULT_FILES
from .store import ColumnSpill, OutputFolder

__all__ = ["DiskRecorder", "FORMATS", "select_columns", "RESULT_FILES", "check_interval"]

FORMATS = tuple(RESULT_FILES)


def select_columns(columns: Sequence[str], patterns: Optional[Iterable[str]]) -> List[str]:
    """The columns matching any of ``patterns`` (globs), in the run's order; all when
    ``patterns`` is empty. A pattern that matches nothing is refused, naming it."""
    patterns = [p for p in (patterns or []) if p]
    if not patterns:
        return list(columns)
    chosen = set()
    for p in patterns:
        hits = [c for c in columns if fnmatch.fnmatchcase(c, p)]
        if not hits and p != "time":
            raise NetworkError(f"--output-variables {p!r}: matches no output of the "
                               "network; see `formation-cosim info NETWORK` for the names")
        chosen.update(hits)
    return [c for c in columns if c in chosen]


def check_interval(interval) -> None:
    """``--output-interval``: a whole number >= 1, or one ``NetworkError``."""
    if not isinstance(interval, int) or isinstance(interval, bool) or interval < 1:
        raise NetworkError(f"--output-interval {interval!r}: use a whole number >= 1 "
                           "(record every n-th row)")


class DiskRecorder:
    """See the module's docstring. ``rows(chunk)`` for each chunk, then ``close()``."""

    def __init__(self, out: OutputFolder, columns: Sequence[str],
                 variables: Optional[Iterable[str]] = None, interval: int = 1,
                 fmt: str = "csv", metric_columns: Iterable[str] = ()) -> None:
        if fmt not in FORMATS:
            raise NetworkError(f"--format {fmt!r}: use one of {', '.join(FORMATS)}")
        check_interval(interval)
        self.out, self.fmt, self.interval = out, fmt, interval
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
        ks = np.arange(self.k, self.k + n)
        keep = chunk[ks % self.interval == 0]
        self._last = chunk[-1].copy()
        self.k += n
        self._last_kept = (self.k - 1) % self.interval == 0
        if len(keep):
            self._write(keep if self._all else keep[:, self._pick])

    def _write(self, rows: np.ndarray) -> None:
        self.kept += len(rows)
        if self._stream is not None:
            self._stream.write(rows)
        elif self._parquet is not None:
            self._parquet.write(rows)
        else:
            self._npz_spill.write(rows)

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
        finally:
            self.spill.close()
            if self._npz_spill is not None:
                self._npz_spill.close()
