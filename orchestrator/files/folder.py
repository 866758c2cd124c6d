"""A run folder read back, whatever format its rows were written in.

A run writes its rows to one of ``results.csv``, ``results.parquet`` or
``results.npz`` (``--format``) and names it in ``summary.json`` (``"results"``).
``RunFolder(path)`` finds that file (the one the summary names, else the only results
file there) and reads it through the format's module, so ``plot``, ``animate`` and any
other reader get the same ``(names, rows)`` from every format: the names with
``"time"`` first, the rows a 2-D float64 array, bit for bit what the run computed.

>>> run = RunFolder("results/kinematic")                  # doctest: +SKIP
>>> names, rows = run.read(["j_ctrl.e_L"])                # doctest: +SKIP
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import OrchestratorError
from .atomic import PathLike
from .columns import MissingColumn
from .csv import read_csv
from .npz import read_npz
from .parquet import read_parquet
from .strings import STRINGS_FILE, read_strings

__all__ = ["RunFolder", "ResultsError", "read_results", "read_json", "format_of",
           "FORMATS", "RESULT_FILES", "SUMMARY_FILE"]

#: format name -> its reader; the recorder writes exactly these
FORMATS: Dict[str, Callable] = {"csv": read_csv, "parquet": read_parquet, "npz": read_npz}
RESULT_FILES = {f: f"results.{f}" for f in FORMATS}
SUMMARY_FILE = "summary.json"
_LABEL = {"csv": "CSV", "parquet": "Parquet", "npz": "NPZ"}
_ANY = ", ".join(list(RESULT_FILES.values())[:-1]) + f" or {RESULT_FILES['npz']}"


class ResultsError(OrchestratorError, ValueError):
    """A run folder or a results file that cannot be read."""


def read_json(path: PathLike) -> Optional[dict]:
    """The JSON object in ``path``; ``None`` when there is no such file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, OSError) as exc:
        raise ResultsError(f"{path}: unreadable JSON ({exc})") from None


def format_of(path: PathLike) -> str:
    """``"csv"``, ``"parquet"`` or ``"npz"``, from the file's extension."""
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ResultsError(f"{path}: not a results file (a run writes {_ANY})")
    return fmt


def read_results(path: PathLike, variable_names: Optional[Sequence[str]] = None
                 ) -> Tuple[List[str], np.ndarray]:
    """``(names, rows)`` of a results file, or of the run folder ``path`` (see
    ``RunFolder``); ``variable_names``: ``"time"`` and these only."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower().lstrip(".") not in FORMATS:
        return RunFolder(path).read(variable_names)
    fmt = format_of(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such file; give a results file or the folder a "
                           "run wrote")
    try:
        names, rows = FORMATS[fmt](path, variable_names)
    except MissingColumn:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ResultsError(f"{path}: not a results {_LABEL[fmt]} file ({exc})") from None
    if not names or names[0] != "time" or rows.ndim != 2 or rows.shape[1] != len(names):
        raise ResultsError(f"{path}: not a results {_LABEL[fmt]} file (its first column "
                           "must be \"time\")")
    return names, rows


class RunFolder:
    """A folder a run wrote: ``summary`` (its summary.json, ``{}`` without one),
    ``results`` (the file of its rows) and ``format``; ``read()`` gives the rows,
    ``strings()`` the String outputs (strings.csv)."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise ResultsError(f"{self.path}: no such run folder; give the folder a run "
                               f"wrote (it holds {_ANY})")
        self.summary = read_json(self.path / SUMMARY_FILE) or {}
        self.results = self._results_file()
        self.format = format_of(self.results)

    def _results_file(self) -> Path:
        named = self.summary.get("results") if isinstance(self.summary, dict) else None
        if named in RESULT_FILES.values() and (self.path / named).is_file():
            return self.path / named
        present = [n for n in RESULT_FILES.values() if (self.path / n).is_file()]
        if not present:
            raise ResultsError(f"{self.path}: no {_ANY} in this folder; give the folder "
                               "a run wrote (formation-cosim run ... prints it)")
        if len(present) > 1:
            raise ResultsError(f"{self.path}: holds {' and '.join(present)}, and no "
                               f"{SUMMARY_FILE} says which is the run's; remove the "
                               "others")
        return self.path / present[0]

    def read(self, variable_names: Optional[Sequence[str]] = None
             ) -> Tuple[List[str], np.ndarray]:
        return read_results(self.results, variable_names)

    def strings(self) -> List[Tuple[float, str, str]]:
        path = self.path / STRINGS_FILE
        return read_strings(path) if path.is_file() else []
