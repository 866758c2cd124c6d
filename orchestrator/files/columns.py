"""What every results reader shares: the error for a column that is not there, and
the choice of columns by name (``variable_names``, as ``fmpy.util.read_csv`` takes)."""
from __future__ import annotations

from typing import List, Optional, Sequence

__all__ = ["MissingColumn", "chosen"]


class MissingColumn(KeyError, ValueError):
    """A column that the run did not record."""

    def __str__(self) -> str:
        return f"no column {self.args[0]!r} in the results"


def chosen(names: Sequence[str], variable_names: Optional[Sequence[str]]) -> List[int]:
    """The indices in ``names`` (``"time"`` first) of ``"time"`` and then of each of
    ``variable_names`` (every column when it is ``None``, as fmpy does); a name that
    is not there raises ``MissingColumn``."""
    if variable_names is None:
        return list(range(len(names)))
    index = {n: k for k, n in enumerate(names)}
    out = []
    for n in ["time", *variable_names]:
        if n not in index:
            raise MissingColumn(n)
        out.append(index[n])
    return out
