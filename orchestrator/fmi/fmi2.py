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

from .fmu import FmuUnit
from .model import Variable
from .native import fmi2_callbacks
from .unit import Call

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
