"""The FMI 2.0 unit: any FMI 2.0 co-simulation FMU, on fmpy's ``FMU2Slave``.

It calls fmpy's raw ``fmi2*`` functions (``native.Library``) on preallocated ctypes
arrays: ``fmi2Instantiate`` with the process's one set of callbacks (messages go to
``messages.FmuMessages``), ``fmi2SetupExperiment`` with the start and stop time and
no tolerance, ``fmi2Get<T>``/``fmi2Set<T>`` batched per type (Enumeration as
Integer), ``fmi2DoStep``. Messages name these calls.

fmpy is imported inside the functions that use it: a run of plain blocks in process
never loads it (about 0.1 s of start-up).
"""
from __future__ import annotations

import ctypes
from functools import partial
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np

from ..errors import fmt_time
from .fmu import FmuUnit
from .model import Status, Variable
from .native import fmi2_callbacks
from .unit import Call, FmiCallError, UnitTerminated

__all__ = ["Fmi2Unit", "CTYPES"]

#: the ctypes type of each FMI 2.0 variable type (Enumeration goes as Integer)
CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
          "String": ctypes.c_char_p}


class Fmi2Unit(FmuUnit):
    """One FMI 2.0 co-simulation instance."""

    PREFIX, VERSION = "fmi2", "2.0"

    def instantiate(self, start: float, stop: float) -> None:
        from fmpy.fmi2 import fmi2CoSimulation, fmi2True
        uri = Path(self.fmu.unzipDirectory, "resources").as_uri()
        callbacks = fmi2_callbacks()
        comp = self.library.fn("fmi2Instantiate")(
            self.name.encode(), fmi2CoSimulation, self.fmu.guid.encode(), uri.encode(),
            callbacks, 0, fmi2True)
        self._instantiated(comp, "fmi2Instantiate", "a GUID that does not match its "
                           "library, or the FMU refused to start without saying why")
        self._check("fmi2SetupExperiment", self.library.fn("fmi2SetupExperiment")(
            comp, 0, 0.0, start, 1, stop))

    def _set_name(self, var: Variable) -> str:
        return f"fmi2Set{var.call_type}"

    def enter_initialization(self) -> None:
        self._check("fmi2EnterInitializationMode",
                    self.library.fn("fmi2EnterInitializationMode")(self._comp))

    def exit_initialization(self) -> None:
        self._check("fmi2ExitInitializationMode",
                    self.library.fn("fmi2ExitInitializationMode")(self._comp))
        self.initialized = True

    # -- the hot calls ---------------------------------------------------------------
    def _vrs(self, names: Sequence[str], table: Dict[str, Variable]):
        from fmpy.fmi2 import fmi2ValueReference
        return (fmi2ValueReference * len(names))(*[table[n].vr for n in names])

    def reader(self, kind: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        if out is not None:
            buf = (ctypes.c_double * len(names)).from_buffer(out)
        else:
            buf = (CTYPES[kind] * len(names))()
        fn = self.library.hot(f"fmi2Get{kind}")
        return partial(fn, self._comp, self._vrs(names, self.interface.outputs),
                       len(names), buf), buf

    def writer(self, kind: str, names: Sequence[str],
               table: Optional[Dict[str, Variable]] = None):
        buf = (CTYPES[kind] * len(names))()
        fn = self.library.hot(f"fmi2Set{kind}")
        return partial(fn, self._comp, self._vrs(names, table or self.interface.inputs),
                       len(names), buf), buf

    def stepper(self):
        return partial(self.library.hot("fmi2DoStep"), self._comp)

    def call_name(self, call: Call) -> str:
        if call == Call.DO_STEP:
            return "fmi2DoStep"
        return f"fmi2{call.verb.capitalize()}{call.kind}"

    def fail(self, call: Call, status: int, t: float) -> None:
        """As FMI 2.0 means the statuses of ``fmi2DoStep``: ``fmi2Discard`` with
        ``fmi2Terminated`` true ends the simulation at ``fmi2LastSuccessfulTime``
        (``UnitTerminated``, as fmpy's ``simulate_fmu`` ends it); ``fmi2Discard``
        without it is a step the FMU could not complete, which this master cannot
        retry; ``fmi2Pending`` answers an asynchronous step it never asks for."""
        if call == Call.DO_STEP and status == Status.DISCARD:
            last = self._terminated_at(t)
            if last is not None:
                raise UnitTerminated(
                    f"{self._where()} asked to end the simulation at t = {fmt_time(last)} s "
                    f"(fmi2DoStep from t = {fmt_time(t)} s returned discard with "
                    "fmi2Terminated); the run ends there", last)
            reason = self._messages.last_problem(self.name)
            raise FmiCallError(
                f"{self._where()}: fmi2DoStep returned discard at t = {fmt_time(t)} s "
                "without fmi2Terminated: the FMU could not complete the step, and this "
                "master does not retry steps (try a smaller --step)"
                + (f": {reason}" if reason else ""), fatal=False)
        if call == Call.DO_STEP and status == Status.PENDING:
            raise FmiCallError(
                f"{self._where()}: fmi2DoStep returned pending at t = {fmt_time(t)} s: an "
                "asynchronous step, which this master never asks for (FMI 2.0 allows "
                "pending only where the master can wait for fmi2StepFinished); the FMU "
                "is not usable here", fatal=False)
        super().fail(call, status, t)

    def _terminated_at(self, t: float) -> Optional[float]:
        """``fmi2LastSuccessfulTime`` when ``fmi2Terminated`` is true, else None."""
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        flag, last = ctypes.c_int(0), ctypes.c_double(t)
        try:
            status = self.library.fn("fmi2GetBooleanStatus")(
                self._comp, fmi2Terminated, ctypes.byref(flag))
            if status > Status.WARNING or not flag.value:
                return None
            if self.library.fn("fmi2GetRealStatus")(
                    self._comp, fmi2LastSuccessfulTime, ctypes.byref(last)) > Status.WARNING:
                last.value = t
        except (AttributeError, OSError):       # no such function in the library
            return None
        return last.value
