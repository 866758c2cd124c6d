"""``strings.csv``: a run's String outputs, which are not numbers and so not in the
results file: ``"time","variable","value"``, one row at ``t_0`` for each output and one
whenever its text changes. Numbers bare (``repr``, so they read back exactly), text in
double quotes (``csv.QUOTE_NONNUMERIC``), UTF-8, ``\\n`` line ends.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Iterable, List, Tuple

from .atomic import PathLike, write_text

__all__ = ["strings_csv", "write_strings", "read_strings", "STRINGS_FILE"]

STRINGS_FILE = "strings.csv"

Change = Tuple[float, str, str]


def strings_csv(result) -> str:
    """The text of strings.csv for ``result.strings``: ``(t, "inst.var", text)``."""
    return _text(result.strings)


def _text(changes: Iterable[Change]) -> str:
    fh = io.StringIO()
    w = csv.writer(fh, quoting=csv.QUOTE_NONNUMERIC, lineterminator="\n")
    w.writerow(["time", "variable", "value"])
    for t, name, text in changes:
        w.writerow([t, name, text])
    return fh.getvalue()


def write_strings(filename: PathLike, result) -> Path:
    """Write strings.csv for ``result`` whole (``files.atomic``)."""
    return write_text(filename, strings_csv(result))


def read_strings(filename: PathLike) -> List[Change]:
    """The changes in a strings.csv: ``[(t, "inst.var", text), ...]``."""
    with open(filename, encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh, quoting=csv.QUOTE_NONNUMERIC))
    return [(float(t), str(name), str(text)) for t, name, text in rows[1:]]
