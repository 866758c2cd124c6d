"""The in-process unit: a plain-Python block run in this process, no FMI.

Every variable is Real. The unit calls the block's own methods (``set_parameter``,
``initialize``, ``outputs``, ``set_inputs``, ``step``), and its messages name them.
An exception raised by the block ends the run as an FMU's error status does, the rows
until then kept (in its step, initialization: one line naming the instance, the call
and the time). So does ``sys.exit()`` called in any of the block's calls: the
``SystemExit`` becomes the unit's failure, one line naming the instance, the call and
the time, instead of ending the process. Outputs that are not one number per declared
output (``fmus.adapter.output_problem``, the check behind FMI too) end it in one line
naming the instance, the output, the time, what was returned and what was expected.
"""
from __future__ import annotations

import ctypes
import operator
from typing import Dict, Optional, Sequence

import numpy as np

from fmus.adapter import output_problem

from ..errors import fmt_time
from .model import Status, interface_from_block
from .resolve import block_class
from .unit import Call, FmiCallError, Unit

__all__ = ["InProcessUnit"]

#: the block's method behind each of the master's calls, in messages
_CALLS = {"get": "outputs", "set": "set_inputs", "do_step": "step"}


class InProcessUnit(Unit):
    """A plain-Python block behind the unit interface (every variable Real)."""

    def __init__(self, name: str, ref: str) -> None:
        self.name = name
        self.shown = ref
        self.cls = block_class(ref, where=f"instance {name!r}")
        self.interface = interface_from_block(self.cls)
        self.block = self.cls(name=name)
        self._index = {o.name: k for k, o in enumerate(self.cls.OUTPUTS)}
        self._start = 0.0
        #: what a block's call raised (a SystemExit), said by ``fail``
        self._exits: Dict[Call, SystemExit] = {}
        #: what was wrong with the outputs a block returned, said by ``fail``
        self._bad: Dict[Call, str] = {}

    def _failed(self, what: str, exc: BaseException) -> FmiCallError:
        return FmiCallError(f"instance {self.name!r}: {what} failed: {exc!r}", fatal=False)

    def _exited(self, call: Call, exc: SystemExit) -> int:
        """Keep what ``call`` raised for ``fail``; the status that makes the master
        call it."""
        self._exits[call] = exc
        return Status.ERROR

    def _bad_outputs(self, call: Call, out) -> int:
        """Keep what is wrong with the outputs ``out`` for ``fail``; the status that
        makes the master call it (the exception of a check, when nothing is: a bug
        of ours, not the block's)."""
        problem = output_problem(self.cls, out)
        if problem is None:
            raise
        self._bad[call] = problem
        return Status.ERROR

    def instantiate(self, start: float, stop: float) -> None:
        self._start = start

    def set_parameters(self, values: Dict[str, float]) -> None:
        for k, v in values.items():
            try:
                self.block.set_parameter(k, v)
            except SystemExit as exc:
                raise self._failed(f"set_parameter({k} = {v!r})", exc) from None

    def enter_initialization(self) -> None:
        try:
            self.block.initialize(self._start)
        except SystemExit as exc:
            raise self._failed("initialization", exc) from None
        except Exception as exc:
            raise FmiCallError(f"instance {self.name!r}: initialization failed: {exc}",
                               fatal=False) from None

    def exit_initialization(self) -> None:
        pass

    def reader(self, kind: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        buf = ((ctypes.c_double * len(names)).from_buffer(out) if out is not None
               else (ctypes.c_double * len(names))())
        idx = [self._index[n] for n in names]
        block, exited, call = self.block, self._exited, Call.get(kind)
        bad, n = self._bad_outputs, len(self.cls.OUTPUTS)
        if idx == list(range(n)):
            def get():
                try:
                    out_ = block.outputs()
                except SystemExit as exc:
                    return exited(call, exc)
                try:
                    buf[:] = out_
                except (TypeError, ValueError):
                    return bad(call, out_)
                return 0
        else:
            def get():
                try:
                    out_ = block.outputs()
                except SystemExit as exc:
                    return exited(call, exc)
                try:
                    if len(out_) != n:
                        raise ValueError
                    buf[:] = [out_[k] for k in idx]
                except (TypeError, ValueError):
                    return bad(call, out_)
                return 0
        return get, buf

    def writer(self, kind: str, names: Sequence[str], table=None):
        """``(set, buf)``: ``set()`` sets the inputs ``names`` from ``buf``."""
        buf = (ctypes.c_double * len(names))()
        return self.pusher(names, buf, range(len(names))), buf

    def pusher(self, names: Sequence[str], values, cols: Sequence[int]):
        """Set the inputs ``names`` to ``values[cols]`` (the master's array of outputs)
        straight away: no buffer between, and no check whether they changed, since
        setting a plain block's inputs costs less than comparing them (a block's
        outputs are a function of its state and inputs, so setting a value again only
        makes it evaluate them again)."""
        block, exited, call = self.block, self._exited, Call.set("Real")
        names = list(names)
        cols = list(cols)
        pick = operator.itemgetter(*cols)
        if names == [i.name for i in self.cls.INPUTS]:
            set_inputs = block.set_inputs          # every input, in order: one call
            if len(cols) == 1:
                c = cols[0]

                def push():
                    try:
                        set_inputs((values[c],))
                        return 0
                    except SystemExit as exc:
                        return exited(call, exc)
            else:
                def push():
                    try:
                        set_inputs(pick(values))
                        return 0
                    except SystemExit as exc:
                        return exited(call, exc)
            return push
        invalidate = block.invalidate
        if len(cols) == 1:
            name, c = names[0], cols[0]

            def push():
                setattr(block, name, values[c])
                invalidate()
                return 0
            return push

        def push():
            for name, value in zip(names, pick(values)):
                setattr(block, name, value)
            invalidate()
            return 0
        return push

    def stepper(self):
        block, failed = self.block, self._failed

        def step(t, h, _flag=1):
            try:
                block.step(t, h)
                return 0
            except (Exception, SystemExit) as exc:
                raise failed(f"step at t = {fmt_time(t)} s", exc) from None
        return step

    def call_name(self, call: Call) -> str:
        return _CALLS[call.verb]

    def fail(self, call: Call, status: int, t: float) -> None:
        """A block that called ``sys.exit`` in ``call``: that. Otherwise a plain block
        raises rather than returning a status; a status above warning here came from a
        wrapper of its calls, and is said as an FMU's is."""
        problem = self._bad.pop(call, None)
        if problem is not None:
            raise FmiCallError(f"instance {self.name!r} ({self.shown}): outputs() at "
                               f"t = {fmt_time(t)} s {problem}", fatal=False)
        exc = self._exits.pop(call, None)
        if exc is not None:
            raise self._failed(f"{self.call_name(call)} at t = {fmt_time(t)} s", exc)
        raise FmiCallError(f"instance {self.name!r}: {self.call_name(call)} returned "
                           f"{Status.label(status)} at t = {fmt_time(t)} s", fatal=False)

    def close(self) -> None:
        pass
