"""``results.parquet``: one float64 column per name (``"time"`` first), written one
row group per chunk while a run goes on, and read back. Needs pyarrow.

- ``ParquetStream(fh, columns)``: a ``pyarrow.parquet.ParquetWriter`` on the open
  binary file ``fh``; each ``write(rows)`` is one row group, handed to the operating
  system at once; ``close()`` writes the footer (a file without it is not readable);
- ``write_parquet(filename, result, columns=None)``: a finished result whole;
- ``read_parquet(filename, variable_names=None)``: ``(names, rows)`` as ``read_csv``
  gives them.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..errors import OrchestratorError
from .atomic import PathLike, atomic_write
from .columns import chosen

__all__ = ["ParquetStream", "write_parquet", "read_parquet", "pyarrow"]


def pyarrow(what: str):
    """``(pyarrow, pyarrow.parquet)``, or one line saying how to get them."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise OrchestratorError(f"{what} needs pyarrow: pip install pyarrow, or use "
                                "--format csv or npz") from None
    return pa, pq


class ParquetStream:
    """See the module's text."""

    def __init__(self, fh, columns: Sequence[str]) -> None:
        self._pa, pq = pyarrow("--format parquet")
        self._fh = fh
        self._schema = self._pa.schema([(c, self._pa.float64()) for c in ["time", *columns]])
        self._writer = pq.ParquetWriter(fh, self._schema)

    def write(self, rows: np.ndarray) -> None:
        pa = self._pa
        self._writer.write_table(pa.Table.from_arrays(
            [pa.array(rows[:, j]) for j in range(rows.shape[1])], schema=self._schema))
        self._fh.flush()

    def close(self) -> None:
        self._writer.close()


def write_parquet(filename: PathLike, result, columns: Optional[Sequence[str]] = None) -> Path:
    """Write ``result`` (``rows`` and ``columns``, as ``write_csv`` takes) whole, one
    row group; ``columns``: only these (``None``: all)."""
    names = ["time", *result.columns]
    pick = chosen(names, columns)

    def write(fh):
        stream = ParquetStream(fh, [names[k] for k in pick[1:]])
        stream.write(result.rows[:, pick])
        stream.close()
    return atomic_write(filename, write, binary=True)


def read_parquet(filename: PathLike, variable_names: Optional[Sequence[str]] = None
                 ) -> Tuple[List[str], np.ndarray]:
    """``(names, rows)`` of a results Parquet file: ``"time"`` and then
    ``variable_names`` (``None``: every column), the rows as a 2-D float64 array."""
    _, pq = pyarrow(f"reading {Path(filename).name}")
    names = pq.read_schema(filename).names
    names = [names[k] for k in chosen(names, variable_names)]
    table = pq.read_table(filename, columns=names)
    rows = np.empty((table.num_rows, len(names)), dtype=np.float64)
    for k, name in enumerate(names):
        rows[:, k] = table.column(name).to_numpy()
    return names, rows
