"""The FMI 3.0 unit: an FMI 3.0 co-simulation FMU, on fmpy's ``FMU3Slave``.

It instantiates without event mode and without early return, passes the start and
stop time to ``fmi3EnterInitializationMode`` with the tolerance of the FMU's
``DefaultExperiment`` when it has one (the master has none of its own), and steps with
``fmi3DoStep``; a step that sets ``terminateSimulation`` ends the run there
(``UnitTerminated``), one that asks for event handling or returns early fails the run
with a line naming what it asked. The master's calls
name the kinds FMI 2.0 calls by (``Call.get("Real")``); this unit maps them onto its
own types (Float64; Int32 and Int64 behind one Integer; Enumeration as Int64), and
its messages name the FMI 3.0 calls (``fmi3GetFloat64``, ``fmi3DoStep``).

fmpy is imported inside the functions that use it: a run of plain blocks in process
never loads it (about 0.1 s of start-up).
"""
from __future__ import annotations

import ctypes
import math
import os
from functools import partial
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import fmt_time
from .cache import FmuCache
from .fmu import FmuUnit
from .model import Status, Variable
from .native import fmi3_log_callback
from .unit import Call, FmiCallError, UnitTerminated

__all__ = ["Fmi3Unit"]

#: FMI 3.0 type -> the type of its fmi3Get/Set call (Enumeration travels as Int64)
_FMI3_CALL = {"Float64": "Float64", "Int32": "Int32", "Int64": "Int64",
              "Enumeration": "Int64", "Boolean": "Boolean", "String": "String"}
#: the ctypes type of the values of each fmi3Get/Set call
_CTYPE3 = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Int64": ctypes.c_int64,
           "Boolean": ctypes.c_bool, "String": ctypes.c_char_p}


def _number(text) -> Optional[float]:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) and value > 0 else None


class Fmi3Unit(FmuUnit):
    """One FMI 3.0 co-simulation instance."""

    PREFIX, VERSION = "fmi3", "3.0"

    def __init__(self, name: str, path: Path, cache: FmuCache) -> None:
        super().__init__(name, path, cache)
        self._log_cb = fmi3_log_callback(name)      # referenced as long as the instance
        self._start = self._stop = 0.0
        #: the master's (verb, kind) -> the FMI 3.0 calls of its newest reader or writer
        self._names: Dict[Tuple[str, str], str] = {}
        self._step_problem = ""
        self._ended: Optional[Tuple[float, float]] = None    # (from t, reached t)
        # the tolerance of the FMU's DefaultExperiment, when it gives one
        de = cache.model_description(path).defaultExperiment
        self._tolerance = _number(de.tolerance) if de is not None else None

    def instantiate(self, start: float, stop: float) -> None:
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3ValueReference
        resources = str(Path(self.fmu.unzipDirectory, "resources")) + os.sep
        comp = self.library.fn("fmi3InstantiateCoSimulation")(
            self.name.encode(), self.fmu.guid.encode(), resources.encode(),
            False, True, False, False, (fmi3ValueReference * 0)(), 0, None,
            self._log_cb, fmi3IntermediateUpdateCallback())
        self._instantiated(comp, "fmi3InstantiateCoSimulation", "an instantiation token "
                           "that does not match its library, or the FMU refused to start "
                           "without saying why")
        self._start, self._stop = float(start), float(stop)

    def _set_name(self, var: Variable) -> str:
        return f"fmi3Set{_FMI3_CALL[var.fmi_type]}"

    def enter_initialization(self) -> None:
        tol = self._tolerance
        self._check("fmi3EnterInitializationMode",
                    self.library.fn("fmi3EnterInitializationMode")(
                        self._comp, tol is not None, tol or 0.0, self._start, True,
                        self._stop))

    def exit_initialization(self) -> None:
        self._check("fmi3ExitInitializationMode",
                    self.library.fn("fmi3ExitInitializationMode")(self._comp))
        self.initialized = True

    # -- the hot calls ---------------------------------------------------------------
    def _calls(self, verb: str, kind: str, names: Sequence[str],
               table: Dict[str, Variable], out: Optional[np.ndarray]):
        """``(call, buf)`` for ``fmi3{verb}<T>`` on ``names``: one raw call when they
        share one FMI 3.0 type (always so for Real: Float64), else one per type through
        a buffer of their common kind (Int32 and Int64 behind one Integer)."""
        from fmpy.fmi3 import fmi3ValueReference
        groups: Dict[str, List[int]] = {}
        for k, n in enumerate(names):
            groups.setdefault(_FMI3_CALL[table[n].fmi_type], []).append(k)
        self._names[(verb.lower(), kind)] = "/".join(f"fmi3{verb}{t}" for t in groups)
        comp = self._comp
        parts = []
        for typ, ks in groups.items():
            vrs = (fmi3ValueReference * len(ks))(*[table[names[k]].vr for k in ks])
            if len(groups) == 1 and out is not None:
                buf = (ctypes.c_double * len(ks)).from_buffer(out)
            else:
                buf = (_CTYPE3[typ] * len(ks))()
            parts.append((partial(self.library.hot(f"fmi3{verb}{typ}"), comp, vrs, len(ks),
                                  buf, len(ks)), buf, ks))
        if len(parts) == 1:
            return parts[0][0], parts[0][1]
        whole = (ctypes.c_int64 * len(names))()
        if verb == "Get":
            def call():
                worst = 0
                for fn, buf, ks in parts:
                    status = fn()
                    worst = max(worst, status)
                    for j, k in enumerate(ks):
                        whole[k] = buf[j]
                return worst
        else:
            def call():
                worst = 0
                for fn, buf, ks in parts:
                    buf[:] = [whole[k] for k in ks]
                    worst = max(worst, fn())
                return worst
        return call, whole

    def reader(self, kind: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        return self._calls("Get", kind, names, self.interface.outputs, out)

    def writer(self, kind: str, names: Sequence[str],
               table: Optional[Dict[str, Variable]] = None):
        return self._calls("Set", kind, names, table or self.interface.inputs, None)

    def stepper(self):
        """``step(t, h, flag)`` returning the status of ``fmi3DoStep``; a step that
        returns OK but asks for what this master does not do returns ``ERROR`` (and
        ``fail`` says what it asked)."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        fn, comp = self.library.hot("fmi3DoStep"), self._comp
        event, terminate, early = fmi3Boolean(), fmi3Boolean(), fmi3Boolean()
        last = fmi3Float64()
        r_event, r_terminate, r_early, r_last = (ctypes.byref(event), ctypes.byref(terminate),
                                                 ctypes.byref(early), ctypes.byref(last))

        def step(t, h, flag=1):
            status = fn(comp, t, h, flag, r_event, r_terminate, r_early, r_last)
            if status <= Status.DISCARD and terminate.value:
                # FMI 3.0: the simulation ends; the step reached t + h, or where it
                # returned early (fmpy's simulate_fmu samples there and stops)
                self._ended = (t, last.value if early.value else t + h)
                return Status.DISCARD
            if status <= 1 and (event.value or early.value):
                self._step_problem = (
                    "it asked for event mode (eventHandlingNeeded = true), which this "
                    "master does not provide" if event.value else
                    f"it returned early at t = {fmt_time(last.value)} s, which this master "
                    "did not allow (earlyReturnAllowed = false)")
                return Status.ERROR
            return status
        return step

    def call_name(self, call: Call) -> str:
        if call == Call.DO_STEP:
            return "fmi3DoStep"
        return self._names.get((call.verb, call.kind),
                               f"fmi3{call.verb.capitalize()}{call.kind}")

    def fail(self, call: Call, status: int, t: float) -> None:
        if call == Call.DO_STEP and self._ended is not None:
            (start, last), self._ended = self._ended, None
            raise UnitTerminated(
                f"{self._where()} asked to end the simulation at t = {fmt_time(last)} s "
                f"(fmi3DoStep from t = {fmt_time(start)} s set terminateSimulation); the "
                "run ends there", last)
        if call == Call.DO_STEP and self._step_problem:
            problem, self._step_problem = self._step_problem, ""
            raise FmiCallError(f"{self._where()}: fmi3DoStep at t = {fmt_time(t)} s: "
                               f"{problem}", fatal=False)
        super().fail(call, status, t)
