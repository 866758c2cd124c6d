"""The unit of an FMU file in this process, by the FMI version its model description
declares: ``Fmi2Unit`` for ``fmiVersion="2.0"``, ``Fmi3Unit`` for ``"3.0"`` (``check_fmu``
refuses any other)."""
from __future__ import annotations

from pathlib import Path

from .cache import FmuCache
from .check import is_fmi3
from .fmi2 import Fmi2Unit
from .fmi3 import Fmi3Unit
from .fmu import FmuUnit

__all__ = ["fmu_unit"]


def fmu_unit(name: str, path: Path, cache: FmuCache) -> FmuUnit:
    """The instance ``name`` of the FMU ``path``, its library loaded."""
    cls = Fmi3Unit if is_fmi3(cache.model_description(path)) else Fmi2Unit
    return cls(name, path, cache)
