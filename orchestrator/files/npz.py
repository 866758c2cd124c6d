"""``results.npz``: one ``.npy`` array per column (``"time"`` first), the archive
NumPy's ``np.load`` opens; written at the end of a run from its columns, and read back.

- ``write_columns(fh, names, column)``: the archive into the open binary file ``fh``,
  ``column(name)`` giving each column whole (the recorder gives them from its spill,
  one at a time, so a run's memory holds one column);
- ``write_npz(filename, result, columns=None)``: a finished result whole;
- ``read_npz(filename, variable_names=None)``: ``(names, rows)`` as ``read_csv`` gives
  them.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from .atomic import PathLike, atomic_write
from .columns import chosen

__all__ = ["write_columns", "write_npz", "read_npz"]


def write_columns(fh, names: Sequence[str], column: Callable[[str], np.ndarray]) -> None:
    """One member ``NAME.npy`` per name, in order, uncompressed (zip64 allowed, so a
    column may pass 4 GiB)."""
    with zipfile.ZipFile(fh, "w") as z:
        for name in names:
            with z.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, column(name))


def write_npz(filename: PathLike, result, columns: Optional[Sequence[str]] = None) -> Path:
    """Write ``result`` (``rows`` and ``columns``, as ``write_csv`` takes) whole;
    ``columns``: only these (``None``: all)."""
    names = ["time", *result.columns]
    pick = chosen(names, columns)
    index = {names[k]: k for k in pick}
    return atomic_write(filename, lambda fh: write_columns(
        fh, list(index), lambda n: np.ascontiguousarray(result.rows[:, index[n]],
                                                        dtype=np.float64)), binary=True)


def read_npz(filename: PathLike, variable_names: Optional[Sequence[str]] = None
             ) -> Tuple[List[str], np.ndarray]:
    """``(names, rows)`` of a results NPZ: ``"time"`` and then ``variable_names``
    (``None``: every column, in the archive's order, ``"time"`` first as the recorder
    writes it), the rows as a 2-D float64 array."""
    with np.load(filename, allow_pickle=False) as z:
        names = [z.files[k] for k in chosen(z.files, variable_names)]
        columns = [z[n] for n in names]
    rows = np.empty((len(columns[0]) if columns else 0, len(names)), dtype=np.float64)
    for k, c in enumerate(columns):
        rows[:, k] = c
    return names, rows
