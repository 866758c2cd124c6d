"""The unit of one block for a backend: an FMU in this process (``Fmi2Unit`` or
``Fmi3Unit`` by its FMI version), an FMU in a child process of its own
(``--isolate``), or the plain-Python block. Every one is a ``unit.Unit``."""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

from .cache import FmuCache
from .inprocess import InProcessUnit
from .isolate import IsolatedUnit
from .resolve import resolve_fmu
from .unit import Unit
from .versions import fmu_unit

__all__ = ["make_unit", "fmu_unit"]


def make_unit(name: str, ref: str, *, cache: FmuCache, backend: str = "fmu",
              fmu_dir: Optional[Path] = None, base: Optional[Path] = None,
              isolate: bool = False, step_timeout: Optional[float] = None,
              interrupted: Optional[Callable[[], bool]] = None) -> Unit:
    """The unit of the block ``ref`` as instance ``name``, for ``backend`` (``"fmu"``
    or ``"inprocess"``); with ``isolate``, an FMU runs in a child process of its own
    (``fmi.isolate``), each wait on it bounded by ``step_timeout`` and stopped when
    ``interrupted()`` says so. ``fmu_dir``, ``base`` and ``cache`` resolve ``ref`` as
    ``resolve.resolve_fmu`` does."""
    if backend == "inprocess":
        return InProcessUnit(name, ref)
    path = resolve_fmu(ref, where=f"block {name!r}", fmu_dir=fmu_dir, cache=cache, base=base)
    if isolate:
        return IsolatedUnit(name, path, cache, step_timeout=step_timeout,
                            interrupted=interrupted)
    return fmu_unit(name, path, cache)
