"""The checks ``run`` makes before its first step, for the commands that do not run:
``validate`` and ``export-ssp`` refuse exactly what ``run`` would refuse.

Every FMU is checked (``orchestrator.fmi.check``) and each distinct FMU file is
instantiated once and freed (its library loads, its GUID matches); then the network
is planned (names, types, causality, parameters, algebraic loops).
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, Optional

from ..errors import NetworkError, SimulationError
from ..fmi.units import FmuCache, fmu_unit, resolve_fmu
from ..networks.network import Network
from .master import interfaces_of
from .schedule import Schedule, plan

__all__ = ["Checked", "check_network", "probe"]


@dataclass
class Checked:
    paths: Dict[str, Path]          # instance -> FMU file
    schedule: Schedule
    cache: FmuCache


def probe(path: Path, cache: FmuCache, name: str = "probe") -> None:
    """Load the FMU's library, instantiate it and free it: what ``run`` does first. An
    FMU that will not start (a GUID that does not match its library ...) is refused
    input here, ``NetworkError`` (exit 2), as every other refusal of a check."""
    unit = fmu_unit(name, path, cache)
    try:
        unit.instantiate(0.0, 1.0)
    except SimulationError as exc:
        raise NetworkError(str(exc)) from None
    finally:
        unit.close()


@contextlib.contextmanager
def check_network(net: Network, fmu_dir: Optional[Path] = None,
                  algebraic_loops: str = "refuse", instantiate: bool = True
                  ) -> Iterator[Checked]:
    """Check ``net`` as ``run`` would (FMU backend); yield what was found. The FMU
    files stay available (extracted where needed) until the block ends."""
    cache = FmuCache()
    try:
        paths = {n: resolve_fmu(b.fmu, fmu_dir=fmu_dir, where=f"block {n!r}", cache=cache,
                                base=net.base)
                 for n, b in net.blocks.items()}
        itfs = interfaces_of(net, fmu_dir=fmu_dir, cache=cache)
        sched = plan(net, itfs, algebraic_loops, delayed=net.stepping == "jacobi")
        if instantiate:
            first: Dict[Path, str] = {}
            for name, path in paths.items():
                first.setdefault(path.resolve(), name)
            for path, name in first.items():      # each FMU file once, as its first block
                probe(path, cache, name)
        yield Checked(paths, sched, cache)
    finally:
        cache.close()
