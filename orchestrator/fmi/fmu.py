"""What the FMI 2.0 and FMI 3.0 units share: the FMU's library, the status check and
its message, setting parameters, and freeing the instance (``close``).

``FmuUnit`` is abstract: ``fmi2.Fmi2Unit`` and ``fmi3.Fmi3Unit`` write what differs
between the versions (instantiation, initialization, the typed get/set calls, the
step); ``factory.fmu_unit`` picks one by the model description's ``fmiVersion``.
Every call goes through fmpy's raw ctypes functions (``native.Library``) on
preallocated ctypes arrays.
"""
from __future__ import annotations

import abc
import logging
from pathlib import Path
from typing import Dict, Optional

from ..errors import fmt_time
from .cache import FmuCache
from .messages import fmu_logger
from .model import Status, Variable
from .native import Library
from .unit import Call, FmiCallError, Unit

__all__ = ["FmuUnit"]

log = logging.getLogger(__name__)


class FmuUnit(Unit):
    """One FMU instance. ``PREFIX`` (``fmi2``, ``fmi3``) names its calls and
    ``VERSION`` its FMI version, in messages."""

    PREFIX = ""
    VERSION = ""

    def __init__(self, name: str, path: Path, cache: FmuCache) -> None:
        self.name, self.path = name, Path(path)
        self.shown = cache.shown_as(path)
        self.interface = cache.interface(path)
        self._messages = fmu_logger()
        md = cache.model_description(path)
        folder, lib = cache.library(path)
        self.library: Optional[Library] = Library(md, folder, lib, name, self.shown)
        self.fmu = self.library.slave
        self._comp = None
        self.instantiated = self.initialized = self.fatal = False

    def _where(self) -> str:
        return f"instance {self.name!r} ({Path(self.shown).name})"

    def _check(self, call: str, status: int, t: Optional[float] = None) -> None:
        """Raise the error of ``call`` when ``status`` is above warning, with the
        FMU's own newest message about it."""
        if status <= Status.WARNING:
            return
        if status == Status.FATAL:
            self.fatal = True
        reason = self._messages.last_problem(self.name)
        when = "" if t is None else f" at t = {fmt_time(t)} s"
        raise FmiCallError(f"{self._where()}: {call} returned {Status.label(status)}{when}"
                           + (f": {reason}" if reason else ""),
                           fatal=status == Status.FATAL)

    def _instantiated(self, comp, call: str, silent: str) -> None:
        """Keep the instance ``comp`` that ``call`` returned; a null one fails with
        the FMU's message, or ``silent`` when it said nothing."""
        if not comp:
            reason = self._messages.last_problem(self.name)
            raise FmiCallError(f"{self._where()}: {call} failed"
                               + (f": {reason}" if reason else f" ({silent})"), fatal=False)
        self.fmu.component = self._comp = comp
        self.instantiated = True

    def set_parameters(self, values: Dict[str, object]) -> None:
        """Typed values (already checked by ``coerce_value``)."""
        for pname, value in values.items():
            var = self.interface.parameters[pname]
            call, buf = self.writer(var.call_type, [pname], self.interface.parameters)
            buf[0] = value.encode("utf-8") if var.type == "String" else value
            self._check(f"{self._set_name(var)}({pname} = {value!r})", call())

    @abc.abstractmethod
    def _set_name(self, var: Variable) -> str:
        """The call that sets the variable ``var`` (``fmi2SetInteger`` ...)."""

    def fail(self, call: Call, status: int, t: float) -> None:
        self._check(self.call_name(call), status, t)

    def close(self) -> None:
        """Terminate and free; skipped after a fatal status, when FMI allows no
        further call. fmpy's handle of the library is dropped (``native.Library``)."""
        p = self.PREFIX
        try:
            if not self.instantiated:
                return
            if self.fatal:
                log.warning("instance %r reported %sFatal: not calling %sTerminate or "
                            "%sFreeInstance on it (FMI %s allows no further call)",
                            self.name, p, p, p, self.VERSION)
                self.instantiated = False
                return
            try:
                if self.initialized:
                    self.library.fn(f"{p}Terminate")(self._comp)
                self.library.fn(f"{p}FreeInstance")(self._comp)
            finally:
                self.instantiated = False
        finally:
            if not self.fatal and self.library is not None:
                self.library.free()
                self.library = self.fmu = None
            self._messages.forget(self.name)
