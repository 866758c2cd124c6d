"""``results.csv``: fmpy's layout, streamed while a run goes on, and read back.

The layout is the one ``fmpy.util.write_csv`` writes and ``fmpy.util.read_csv`` reads
(the FMI cross-check rules): a header of double-quoted names, ``"time"`` first, then
one ``"instance.variable"`` per column; one line per row, the values separated by
commas and written with ``%.17g``, so every float64 reads back bit for bit.

- ``CsvStream(write, columns)``: the header at once, then each ``write(rows)`` as
  whole lines in one call of ``write`` (the recorder streams a run through it, so a
  process killed at any moment leaves a file of complete rows);
- ``write_csv(filename, result, columns=None)``: a finished result whole, through a
  temporary name (``files.atomic``); ``columns`` chooses the columns as fmpy's does;
- ``read_csv(filename, variable_names=None)``: ``(names, rows)``, the names with
  ``"time"`` first and the rows as a 2-D float64 array (``fmpy.util.read_csv`` reads
  the same file into a structured array);
- ``csv_header``, ``header_problem``: the header line, and why a name cannot be in it.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from .atomic import PathLike, atomic_write
from .columns import chosen
from .g17 import format_17g, format_17g_slow

__all__ = ["CsvStream", "write_csv", "read_csv", "csv_header", "header_problem",
           "format_rows", "FMT"]

#: 17 significant digits: every float64 reads back exactly
FMT = "%.17g"


def header_problem(name: str) -> str:
    """Why ``name`` cannot be a column of results.csv, or ``""``. fmpy's ``read_csv``
    (and ours) split the header at every comma and strip the quotes at both ends, so a
    name with a comma, a line break, or a quote at either end would not read back."""
    if any(ch in name for ch in ",\n\r\0"):
        return "a comma or a line break"
    if name.startswith('"') or name.endswith('"'):
        return "a quote at its start or end"
    return ""


def csv_header(columns: Sequence[str]) -> str:
    """The header line: ``"time"`` and every name in double quotes (names are refused
    before a run when they would not read back, see ``header_problem``)."""
    return ",".join(f'"{c}"' for c in ["time", *columns])


def format_rows(rows: np.ndarray, fmt: str = FMT) -> bytes:
    """The lines of ``rows`` (a 2-D array, time first), each ending in ``\\n``: the
    bytes ``np.savetxt(fmt=fmt, delimiter=",")`` writes, through ``files.g17``'s
    vectorised ``%.17g`` when ``fmt`` is ``FMT``."""
    if fmt == FMT:
        return format_17g(rows)
    return format_17g_slow(rows, fmt=fmt)


class CsvStream:
    """results.csv through ``write`` (a function that takes bytes and writes them
    all): the header now, then the rows of each ``write(rows)`` in one call."""

    def __init__(self, write: Callable[[bytes], object], columns: Sequence[str],
                 fmt: str = FMT) -> None:
        self._write, self.fmt = write, fmt
        self.rows = 0
        write((csv_header(columns) + "\n").encode("utf-8"))

    def write(self, rows: np.ndarray) -> None:
        if not len(rows):
            return
        self._write(format_rows(rows, self.fmt))
        self.rows += len(rows)


def write_csv(filename: PathLike, result, columns: Optional[Sequence[str]] = None) -> Path:
    """Write ``result`` (its ``rows``, time first, and its ``columns``, without time:
    a ``RunResult``) to ``filename`` whole; ``columns``: only these (``None``: all)."""
    names = ["time", *result.columns]
    pick = chosen(names, columns)
    rows = result.rows if columns is None else result.rows[:, pick]

    def write(fh):
        stream = CsvStream(fh.write, [names[k] for k in pick[1:]])
        stream.write(rows)
    return atomic_write(filename, write, binary=True)


def read_csv(filename: PathLike, variable_names: Optional[Sequence[str]] = None
             ) -> Tuple[List[str], np.ndarray]:
    """``(names, rows)`` of a results CSV: ``"time"`` and then ``variable_names``
    (``None``: every column), the rows as a 2-D float64 array."""
    with open(filename, encoding="utf-8") as fh:
        header = [c.strip('"') for c in fh.readline().rstrip("\n").split(",")]
        with warnings.catch_warnings():          # a header alone: no rows, said below
            warnings.simplefilter("ignore", UserWarning)
            rows = np.loadtxt(fh, delimiter=",", ndmin=2)
    if not rows.size:
        rows = rows.reshape(0, len(header))
    if variable_names is None:
        return header, rows
    pick = chosen(header, variable_names)
    return [header[k] for k in pick], rows[:, pick]
