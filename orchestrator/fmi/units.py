"""The units layer's public names, for the rest of the orchestrator.

Each is defined in the module of its concern (this module defines nothing):

* ``unit``: ``Unit``, the one interface every unit implements, with its call order;
  ``Call``, the neutral names of the loop's calls; ``FmiCallError``;
* ``factory``: ``make_unit``, the unit of a block for a backend; ``fmu_unit``;
* ``fmi2``, ``fmi3``, ``inprocess``, ``isolate``: ``Fmi2Unit``, ``Fmi3Unit``,
  ``InProcessUnit``, ``IsolatedUnit``;
* ``cache``: ``FmuCache``, the run's checked and extracted FMU files;
* ``resolve``: ``resolve_fmu``, ``interface_of``, ``BUILTIN_BLOCKS``;
* ``messages``: ``fmu_logger``, ``fmu_messages``, ``LOG_TAIL``;
* ``model``: ``Interface``, ``interface_from_block`` (the typed variables).
"""
from __future__ import annotations

from .cache import FmuCache
from .factory import fmu_unit, make_unit
from .fmi2 import Fmi2Unit
from .fmi3 import Fmi3Unit
from .inprocess import InProcessUnit
from .isolate import IsolatedUnit
from .messages import LOG_TAIL, fmu_logger, fmu_messages
from .model import Interface, interface_from_block
from .resolve import BUILTIN_BLOCKS, interface_of, resolve_fmu
from .unit import Call, FmiCallError, Unit

__all__ = ["Unit", "Call", "FmiCallError", "make_unit", "fmu_unit", "Fmi2Unit", "Fmi3Unit",
           "InProcessUnit", "IsolatedUnit", "FmuCache", "resolve_fmu", "interface_of",
           "BUILTIN_BLOCKS", "fmu_logger", "fmu_messages", "LOG_TAIL", "Interface",
           "interface_from_block"]
