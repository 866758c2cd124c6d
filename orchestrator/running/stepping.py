"""Stepping strategies behind one small interface, and the value store they share.

A strategy turns a ``Schedule`` into call lists (``Calls``); each call takes no
argument and returns an FMI status, so the master's loop is the same for all:

* ``ZeroDelay`` (the product): at ``t_k`` the phases of the schedule in order, so an
  output that reflects an input sees the value of the same ``t_k``; the remaining
  inputs are set before the step.
* ``Jacobi``: every unit steps on the values of the last exchange and the values
  are transferred afterwards, as libcosim's fixed-step algorithm does, its
  initialization included (one step of delay per wire, so no algebraic loop).
* ``JacobiZeroStart``: Jacobi with every input 0 in the first step, as fmpy's
  ``simulate_ssp`` does.

``Values`` holds the outputs of one time point: numbers (Real, Integer, Boolean as
0/1, Enumeration) in one float64 array in column order, Strings in a list. Its
``reads`` and ``writes`` build the typed, batched FMI calls of one visit on
preallocated ctypes arrays; a write whose values did not change since its last call
is left out (FMI keeps an input's value until it is set). A unit whose
``pusher(names, values, cols)`` gives a call (a plain block run in process) gets its
Real inputs straight from the array of outputs, set at every call: for it the
comparison would cost more than the set. Each call is listed with its unit and its
neutral name (``Call.get("Real")``, ``Call.set("Real")``), which the unit's ``fail``
says as its own call.
"""
from __future__ import annotations

import ctypes
import operator
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import SimulationError, fmt_time
from ..fmi.unit import Call, StatusCall, Unit
from .schedule import Loop, Schedule, Visit

__all__ = ["Calls", "Values", "ZeroDelay", "Jacobi", "JacobiZeroStart", "STRATEGIES",
           "strategy", "LoopDiverged"]

#: fixed-point iteration of an algebraic loop: sweeps and tolerance on the outputs
LOOP_SWEEPS, LOOP_TOL = 100, 1e-12

#: one call of a list: (fn() -> status, its unit, the call's neutral name)
Planned = Tuple[StatusCall, Optional[Unit], Call]
#: the name of a loop's sweep (no unit of its own: it raises rather than fails)
SWEEP = Call("iterate")


class LoopDiverged(SimulationError):
    """Fixed-point iteration of an algebraic loop did not settle."""


@dataclass
class Calls:
    """What a strategy asks of the master at each time point ``t_k``."""

    init: List[Planned]                   # once, in initialization mode
    read_first: List[Planned]             # at k = 0, before the row is recorded
    read: List[Planned]                   # at k > 0
    advance_first: List[Planned]          # before the first step
    advance: List[Planned]                # before every other step
    per_step: int = 0                     # calls per step, the steps included
    #: the time grid: ``grid(t_0, h)`` gives t_k of k (t_0 + k h when None)
    grid: Optional[Callable[[float, float], Callable[[int], float]]] = None


def _group(names: Sequence[str], table) -> Dict[str, List[str]]:
    groups: Dict[str, List[str]] = {}
    for n in names:
        groups.setdefault(table[n].call_type, []).append(n)
    return groups


class Values:
    """The outputs of one time point, and the typed calls that move them."""

    def __init__(self, sched: Schedule) -> None:
        self.sched = sched
        self.y = np.zeros(len(sched.columns))
        self.yc = (ctypes.c_double * max(1, len(self.y))).from_buffer(
            self.y if len(self.y) else np.zeros(1))
        self.strings: List[bytes] = [b""] * len(sched.string_columns)
        self.num = {c: k for k, c in enumerate(sched.columns)}
        self.str = {c: k for k, c in enumerate(sched.string_columns)}
        self.skipped = [0]
        self.now = [0.0]                  # the time point, for loops' messages

    # -- reads -----------------------------------------------------------------------
    def reads(self, unit: Unit, names: Sequence[str]) -> List[Planned]:
        itf = unit.interface
        calls = []
        for typ, outs in _group(names, itf.outputs).items():
            what = Call.get(typ)
            if typ == "String":
                get, buf = unit.reader(typ, outs)
                cols = [self.str[f"{unit.name}.{o}"] for o in outs]
                call = self._scatter_strings(get, buf, cols)
            else:
                cols = [self.num[f"{unit.name}.{o}"] for o in outs]
                if typ == "Real" and cols == list(range(cols[0], cols[0] + len(cols))):
                    # consecutive columns: read straight into them
                    call, _ = unit.reader(typ, outs, self.y[cols[0]:cols[0] + len(cols)])
                else:
                    get, buf = unit.reader(typ, outs)
                    call = self._scatter(get, buf, cols, typ == "Boolean")
            calls.append((call, unit, what))
        return calls

    def _scatter(self, get, buf, cols, boolean):
        yc, pairs = self.yc, list(enumerate(cols))

        def read():
            status = get()
            if status <= 1:
                for j, c in pairs:
                    v = buf[j]
                    yc[c] = (1.0 if v else 0.0) if boolean else v
            return status
        return read

    def _scatter_strings(self, get, buf, cols):
        strings, pairs = self.strings, list(enumerate(cols))

        def read():
            status = get()
            if status <= 1:
                for j, c in pairs:
                    strings[c] = buf[j] or b""
            return status
        return read

    # -- writes ----------------------------------------------------------------------
    def writes(self, unit: Unit, names: Sequence[str], zero: bool = False) -> List[Planned]:
        """Set the inputs ``names`` of ``unit`` from their wires' sources (``zero``:
        to 0, false or the empty text)."""
        itf = unit.interface
        calls = []
        for typ, ins in _group(names, itf.inputs).items():
            what = Call.set(typ)
            srcs = [self.sched.sources[(unit.name, i)] for i in ins]
            if typ == "String":
                cols = [self.str[f"{s}.{o}"] for s, o in srcs]
            else:
                cols = [self.num[f"{s}.{o}"] for s, o in srcs]
            # a plain block: its Real inputs set straight from the outputs, unless a
            # wire transforms its value
            tf = self.sched.transforms
            transform = ([tf.get((unit.name, i), (1.0, 0.0)) for i in ins]
                         if typ == "Real" and any((unit.name, i) in tf for i in ins) else None)
            call = (unit.pusher(ins, self.yc, cols)
                    if typ == "Real" and not zero and transform is None else None)
            if call is None:
                set_, buf = unit.writer(typ, ins)
                if zero:
                    call = self._zero(set_, buf, typ)
                elif typ == "String":
                    call = self._push_strings(set_, buf, cols)
                else:
                    call = self._push(set_, buf, cols, typ != "Real", transform)
            calls.append((call, unit, what))
        return calls

    def _push(self, set_, bc, cols, integral, transform=None):
        """Gather ``y[cols]`` into ``bc`` through ctypes (faster than ``np.take`` on
        the few values one unit takes), each through its wire's ``(factor, offset)``
        where ``transform`` gives them (``offset + factor * y``, as libcosim computes
        it); set them unless unchanged, compared bit for bit (so ``-0.0`` after ``0.0``
        and every NaN count as changes)."""
        yc, skipped, last = self.yc, self.skipped, [None]
        pick = operator.itemgetter(*cols)
        if transform is not None:
            moved = [(j, c) for j, (c, t) in enumerate(zip(cols, transform))
                     if t == (1.0, 0.0)]                 # bit for bit, -0.0 included
            terms = [(j, c, f, o) for j, (c, (f, o)) in enumerate(zip(cols, transform))
                     if (f, o) != (1.0, 0.0)]

            def gather():
                for j, c in moved:
                    bc[j] = yc[c]
                for j, c, f, o in terms:
                    bc[j] = o + f * yc[c]
        elif integral:
            def gather():
                v = pick(yc)
                bc[:] = [int(x) for x in v] if len(cols) > 1 else [int(v)]
        elif len(cols) == 1:
            c = cols[0]

            def gather():
                bc[0] = yc[c]
        else:
            def gather():
                bc[:] = pick(yc)

        def push():
            gather()
            now = bytes(bc)
            if now == last[0]:
                skipped[0] += 1
                return 0
            last[0] = now
            return set_()
        return push

    def _push_strings(self, set_, bc, cols):
        strings, skipped, last = self.strings, self.skipped, [None]

        def push():
            now = [strings[c] for c in cols]
            if now == last[0]:
                skipped[0] += 1
                return 0
            last[0] = now
            bc[:] = now
            return set_()
        return push

    @staticmethod
    def _zero(set_, bc, typ):
        def push():
            bc[:] = [b""] * len(bc) if typ == "String" else [0] * len(bc)
            return set_()
        return push

    # -- inputs from a table ----------------------------------------------------------
    def table_writes(self, unit, signals, names: Sequence[str],
                     after_event: bool) -> List[Call]:
        """Set the inputs ``names`` of ``unit`` from ``signals`` (fmpy's input array)
        at the time point ``now``, as fmpy's ``Input.apply`` does, through its own
        ``Input.interpolate``: a Real input of continuous variability interpolated,
        the others held; ``after_event``: the value after an event at ``now``."""
        itf, calls = unit.interface, []
        t = signals[signals.dtype.names[0]]
        for typ, ins in _group(names, itf.inputs).items():
            for continuous in (True, False):
                group = [i for i in ins if continuous == (
                    itf.inputs[i].type == "Real"
                    and itf.inputs[i].variability not in ("discrete", "tunable"))]
                if not group:
                    continue
                table = np.asarray(np.stack([signals[i] for i in group]),
                                   dtype=np.float64 if typ == "Real" else np.int32)
                set_, buf = unit.writer(typ, group)
                calls.append((self._apply(set_, buf, t, table, not continuous,
                                          after_event), unit, f"fmi2Set{typ}"))
        return calls

    def _apply(self, set_, buf, t, table, discrete, after_event):
        from fmpy.simulation import Input
        now = self.now

        def apply():
            values, _ = Input.interpolate(time=now[0], t=t, table=table,
                                          discrete=discrete, after_event=after_event)
            buf[:] = values.tolist()
            return set_()
        return apply

    def with_tables(self, calls: "Calls", units) -> "Calls":
        """``calls`` with the schedule's tables applied as fmpy's ``simulate_fmu``
        applies its input: at ``t_0`` before the initialization's reads, and at every
        ``t_k`` after the row is read, before the step."""
        if not self.sched.tables:
            return calls
        def writes(after):
            return [c for n, (signals, names) in self.sched.tables.items()
                    for c in self.table_writes(units[n], signals, names, after)]
        step = writes(True)
        return Calls(writes(False) + calls.init, calls.read_first, calls.read,
                     calls.advance_first + step, calls.advance + writes(True),
                     calls.per_step + len(step), calls.grid)

    # -- a schedule's visits -----------------------------------------------------------
    def visit(self, unit: Unit, v: Visit) -> List[Planned]:
        return self.writes(unit, v.sets) + self.reads(unit, v.gets)

    def loop(self, units, lp: Loop) -> Planned:
        """One call that sweeps the loop's visits until its numeric outputs settle
        (``LOOP_TOL``) and its Strings repeat."""
        calls = [c for v in lp.visits for c in self.visit(units[v.unit], v)]
        cols = np.array([self.num[f"{v.unit}.{o}"] for v in lp.visits for o in v.gets
                         if f"{v.unit}.{o}" in self.num], dtype=np.intp)
        scols = [self.str[f"{v.unit}.{o}"] for v in lp.visits for o in v.gets
                 if f"{v.unit}.{o}" in self.str]
        y, strings, now = self.y, self.strings, self.now
        names = ", ".join(lp.units)

        def sweep():
            for _ in range(LOOP_SWEEPS):
                before = y[cols]
                sb = [strings[c] for c in scols]
                for fn, u, what in calls:
                    status = fn()
                    if status > 1:
                        u.fail(what, status, now[0])
                with np.errstate(invalid="ignore"):
                    settled = not len(cols) or np.max(np.abs(y[cols] - before)) <= LOOP_TOL
                if settled and sb == [strings[c] for c in scols]:
                    return 0
            raise LoopDiverged(f"algebraic loop {names}: fixed-point iteration did not "
                               f"converge in {LOOP_SWEEPS} sweeps at t = {fmt_time(now[0])} s")
        return sweep, None, SWEEP

    def zero_delay(self, units) -> List[Planned]:
        calls: List[Planned] = []
        for phase in self.sched.phases:
            for item in phase:
                if isinstance(item, Loop):
                    calls.append(self.loop(units, item))
                else:
                    calls += self.visit(units[item.unit], item)
        return calls


class ZeroDelay:
    name = "zero-delay"

    def bind(self, sched: Schedule, values: Values, units) -> Calls:
        read = values.zero_delay(units)
        advance = [c for n in sched.names for c in values.writes(units[n], sched.late[n])]
        return values.with_tables(Calls(values.zero_delay(units), read, read, advance,
                                        advance, len(read) + len(advance) + len(sched.names)),
                                  units)


class Jacobi:
    """libcosim's fixed-step algorithm (``fixed_step_algorithm``): in initialization
    mode every unit's outputs are read, then, as many times as there are units,
    every unit's inputs are set from the last exchange and its outputs read (N
    iterations, which carry an initial value along a chain of N units); the inputs
    are set once more and initialization ends. The row at ``t_0`` is the outputs read
    after it. At each step every unit is set from the last exchange, steps and is
    read, and then the values move: no unit sees another's output of the same time
    point, so there is no algebraic loop to refuse. The calls are listed by kind
    (every set, every step, every read): each unit gets its own calls in libcosim's
    order, and no unit reads what another wrote in the same exchange."""

    name = "jacobi"
    zero_start = False

    def bind(self, sched: Schedule, values: Values, units) -> Calls:
        def reads():
            return [c for n in sched.names
                    for c in values.reads(units[n], list(units[n].interface.outputs))]

        def writes(zero=False):
            return [c for n in sched.names
                    for c in values.writes(units[n], sched.connected_inputs(n), zero=zero)]
        read, advance = reads(), writes()
        if self.zero_start:
            # fmpy's simulate_ssp: the initialization's values by the schedule, no
            # row read after it, every input 0 in the first step
            init, read_first, first = values.zero_delay(units), [], writes(zero=True)
        else:
            init = reads()
            for _ in range(len(sched.names) - 1):
                init += writes() + reads()
            init += writes()
            read_first, first = reads(), advance
        return values.with_tables(Calls(init, read_first, read, first, advance,
                                        len(read) + len(advance) + len(sched.names),
                                        None if self.zero_start else nanosecond_grid),
                                  units)


def nanosecond_grid(t0: float, h: float) -> Callable[[int], float]:
    """libcosim's time points: start and step truncated to whole nanoseconds
    (``cosim::to_duration``), ``t_k`` their integer sum in seconds
    (``to_double_time_point``: the count divided by 1e9), so that every step's
    ``t_k`` and ``t_k+1 - t_k`` are the very doubles libcosim gives its units."""
    start, step = int(t0 * 1e9), int(h * 1e9)
    if step <= 0:
        raise SimulationError(f"step {h!r} s is less than a nanosecond, libcosim's "
                              "time resolution (--stepping jacobi)")

    def at(k: int) -> float:
        return (start + k * step) / 1e9
    return at


class JacobiZeroStart(Jacobi):
    """Jacobi as fmpy's ``simulate_ssp`` steps it: the initialization's values by the
    schedule, every input 0 in the first step."""

    name = "jacobi-zero-start"
    zero_start = True


STRATEGIES = {s.name: s for s in (ZeroDelay, Jacobi, JacobiZeroStart)}


def strategy(name: str):
    return STRATEGIES[name]()
