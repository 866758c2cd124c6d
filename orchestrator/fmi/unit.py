"""The one interface of a co-simulation unit: one running instance of a block.

The master drives every unit through ``Unit`` and knows nothing of what is behind it:
an FMI 2.0 FMU (``fmi2.Fmi2Unit``), an FMI 3.0 FMU (``fmi3.Fmi3Unit``), either of
them in a child process of its own (``isolate.IsolatedUnit``), or a plain-Python
block run in this process (``inprocess.InProcessUnit``). ``factory.make_unit`` picks
the class; no class stands in for another.

The call order, the same for every unit (FMI's state machine, as libcosim's
``slave`` and FMPy's ``simulate_fmu`` follow it):

1. ``instantiate(start, stop)``: the instance exists, for a run from ``start`` to
   ``stop`` [s];
2. ``set_parameters(values)``: the typed parameter values (checked already);
3. ``enter_initialization()``;
4. ``reader``, ``writer`` and ``pusher``: each made once, before the loop, on
   preallocated buffers; the calls they return take no argument, return the status
   and may be called any number of times from here on (in initialization mode: the
   consistent initial outputs);
5. ``exit_initialization()``;
6. ``stepper()``: made once; its ``step(t, h, flag)`` is called at every step;
7. ``fail(call, status, t)``: whenever a call returned a status above
   ``Status.WARNING``; it raises the unit's error, which names the instance, the
   real call (``fmi2DoStep``, ``fmi3DoStep``, a block's ``step``) and the time;
8. ``close()``: once, whatever happened before (also after a failure, or when
   ``instantiate`` was never called).

The master names the calls neutrally (``Call.DO_STEP``, ``Call.get("Real")``); each
unit says them as its own calls in its messages (``call_name``).
"""
from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Callable, ClassVar, Dict, Optional, Sequence, Tuple

import numpy as np

from ..errors import SimulationError
from .model import Interface, Variable

__all__ = ["Unit", "Call", "FmiCallError", "UnitTerminated", "StatusCall", "StepCall"]

#: a call of the loop: no argument, returns the status (``Status``)
StatusCall = Callable[[], int]
#: a unit's step: ``step(t, h, flag)`` from ``t`` to ``t + h`` [s], returns the status;
#: ``flag`` is FMI's noSetFMUStatePriorCurrentPoint (the master passes 1)
StepCall = Callable[[float, float, int], int]


class FmiCallError(SimulationError):
    """A unit's call failed; ``fatal``: the unit allows no further call (not even
    ``close``'s terminate and free)."""

    def __init__(self, message: str, fatal: bool) -> None:
        super().__init__(message)
        self.fatal = fatal


class UnitTerminated(SimulationError):
    """A unit asked to end the simulation (FMI 2.0: ``fmi2DoStep`` returned
    ``fmi2Discard`` and ``fmi2Terminated`` is true; FMI 3.0: ``terminateSimulation``):
    the run ends there, as a run that reached its stop time. ``last`` [s] is the time
    the unit reached (``fmi2LastSuccessfulTime``), where the last row is read."""

    def __init__(self, message: str, last: float) -> None:
        super().__init__(message)
        self.last = last


@dataclass(frozen=True)
class Call:
    """A call of the loop, by what it does: ``get`` or ``set`` values of one kind
    (``Real``, ``Integer``, ``Boolean``, ``String``: the kinds FMI 2.0 calls by; an
    FMI 3.0 unit maps them onto its own types), or ``do_step``."""

    verb: str
    kind: str = ""

    DO_STEP: ClassVar["Call"]

    @classmethod
    def get(cls, kind: str) -> "Call":
        return cls("get", kind)

    @classmethod
    def set(cls, kind: str) -> "Call":
        return cls("set", kind)


Call.DO_STEP = Call("do_step")


class Unit(abc.ABC):
    """One running instance of a block, driven in the documented call order (see the
    module). ``name`` is the instance's name, ``interface`` its typed variables,
    ``shown`` what it runs as the user wrote it (a file or a block reference)."""

    name: str
    shown: str
    interface: Interface

    @abc.abstractmethod
    def instantiate(self, start: float, stop: float) -> None:
        """Make the instance, for a run from ``start`` to ``stop`` [s]."""

    @abc.abstractmethod
    def set_parameters(self, values: Dict[str, object]) -> None:
        """Set the parameters ``values`` (name -> typed value, checked already)."""

    @abc.abstractmethod
    def enter_initialization(self) -> None:
        """Enter initialization mode."""

    @abc.abstractmethod
    def reader(self, kind: str, names: Sequence[str], out: Optional[np.ndarray] = None
               ) -> Tuple[StatusCall, object]:
        """``(get, buf)``: ``get()`` reads the outputs ``names`` (all of ``kind``) into
        ``buf`` and returns the status. A Real ``out`` (a contiguous float64 view) is
        ``buf``'s memory: the values are read straight into it."""

    @abc.abstractmethod
    def writer(self, kind: str, names: Sequence[str],
               table: Optional[Dict[str, Variable]] = None) -> Tuple[StatusCall, object]:
        """``(set, buf)``: ``set()`` sets the variables ``names`` (all of ``kind``; the
        inputs, or those of ``table``) from ``buf`` and returns the status."""

    def pusher(self, names: Sequence[str], values, cols: Sequence[int]
               ) -> Optional[StatusCall]:
        """A call that sets the Real inputs ``names`` to ``values[cols]`` (the master's
        array of outputs) with no buffer between, or ``None`` when the unit has no
        such path (then the master sets them through ``writer``)."""
        return None

    @abc.abstractmethod
    def exit_initialization(self) -> None:
        """Leave initialization mode: the loop starts."""

    @abc.abstractmethod
    def stepper(self) -> StepCall:
        """``step(t, h, flag)``: one step from ``t`` to ``t + h`` [s]; the status."""

    @abc.abstractmethod
    def call_name(self, call: Call) -> str:
        """``call`` as this unit's own call, in messages (``fmi2GetReal``,
        ``fmi3DoStep``, a block's ``step``)."""

    @abc.abstractmethod
    def fail(self, call: Call, status: int, t: float) -> None:
        """Raise the error of ``call`` having returned ``status`` (above warning) at
        ``t`` [s]: one line naming the instance, the call and the time."""

    @abc.abstractmethod
    def close(self) -> None:
        """Free what the unit holds; called once, whatever happened before."""
