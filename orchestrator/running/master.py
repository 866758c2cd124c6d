"""The master: the life cycle of the units and the loop over a stepping strategy and
its observers.

At each ``t_k = t_0 + k h`` the strategy's ``read`` calls bring the outputs of
``t_k`` (for the zero-delay strategy: in the schedule's phases, so a controller sees
its leader's command of the same ``t_k``), the row is recorded, the strategy's
``advance`` calls set the remaining inputs, and every unit steps from ``t_k`` to
``t_k+1`` (a step of ``t_k+1 - t_k``, as fmpy's ``simulate_fmu`` takes, so the units
stay on the grid). Rows go to the observers in chunks (``observers.py``). Every
failure, whatever raised it, ends in ``Master._failed``: the rows computed so far are
checked and kept, and the error carries them.
"""
from __future__ import annotations

import contextlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional

import numpy as np

from ..errors import (NetworkError, OrchestratorError, RunInterrupted, SimulationError,
                      fmt_time)
from ..fmi.cache import FmuCache
from ..fmi.factory import make_unit
from ..fmi.resolve import interface_of
from ..fmi.unit import Call, Unit, UnitTerminated
from ..fmi.model import Interface
from ..networks.network import Network, annotation_kind
from .observers import (CHUNK_ROWS, Bound, FiniteCheck, Limits, MemoryRecorder, Observer,
                        Progress, RunInfo, Stop)
from .results import RunResult
from .schedule import Loop, Schedule, plan
from .signals import stop_signals
from .stepping import STRATEGIES, Values, strategy

__all__ = ["RunOptions", "Master", "plan", "simulate", "RunResult", "interfaces_of",
           "STEPPINGS", "Schedule", "watched"]

log = logging.getLogger(__name__)

#: zero-delay: the product. jacobi: step all, then transfer (libcosim), no loop check.
#: jacobi-zero-start: jacobi, with every input 0 in the first step (fmpy simulate_ssp).
STEPPINGS = tuple(STRATEGIES)


@dataclass(kw_only=True)
class RunOptions:
    """How to run a network, typed and checked; given by name, as ``simulate``'s
    keyword arguments or one object (``simulate(net, options)``). Nothing that runs
    changes it: a caller that adds to it works on a copy (``dataclasses.replace``)."""

    backend: str = "fmu"
    fmu_dir: Optional[Path] = None
    algebraic_loops: str = "refuse"
    stepping: str = "zero-delay"
    step_timeout: Optional[float] = None
    limits: Dict[str, float] = field(default_factory=dict)
    on_limit: str = "stop"
    progress: Optional[Callable[[int, int], None]] = None
    observers: List[Observer] = field(default_factory=list)   # e.g. a streaming recorder
    keep_rows: bool = True             # record the rows in memory (RunResult.rows)
    isolate: bool = False              # each FMU in a child process (fmi.isolate)

    def check(self) -> None:
        if self.backend not in ("fmu", "inprocess"):
            raise NetworkError(f"unknown backend {self.backend!r}: use fmu or inprocess")
        if self.stepping not in STEPPINGS:
            raise NetworkError(f"unknown stepping {self.stepping!r}: use "
                               f"{' or '.join(STEPPINGS)}")
        if self.on_limit not in ("stop", "flag"):
            raise NetworkError(f"on_limit = {self.on_limit!r}: use stop or flag")
        if self.algebraic_loops not in ("refuse", "iterate"):
            raise NetworkError(f"algebraic_loops = {self.algebraic_loops!r}: use refuse "
                               "or iterate")
        t = self.step_timeout
        if t is not None and not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0):
            raise NetworkError(f"--step-timeout {t!r}: give a positive number of seconds")
        for col, bound in self.limits.items():
            if not (isinstance(bound, (int, float)) and not isinstance(bound, bool)
                    and bound > 0 and math.isfinite(bound)):
                raise NetworkError(f"--limit {col}={bound}: the bound must be a positive "
                                   "number")


def interfaces_of(net: Network, *, fmu_dir: Optional[Path], cache: FmuCache,
                  backend: str = "fmu") -> Dict[str, Interface]:
    """The checked interface of every block of ``net``, by instance name."""
    return {name: interface_of(b.fmu, fmu_dir=fmu_dir, cache=cache,
                               where=f"block {name!r}", backend=backend, base=net.base)
            for name, b in net.blocks.items()}


def watched(net: Network, sched: Schedule, opts: RunOptions) -> Limits:
    """The bounds and counters watched: those of the network's annotations
    (``Annotation.watch``: the formation's divergence bound and guard counters), then
    the user's ``limits``, which replace a bound on the same column; an annotation's
    ``describe`` says what a column past its bound means."""
    kinds = [(annotation_kind(name), value) for name, value in net.annotations.items()]
    bounds: Dict[str, Bound] = {}
    counters = []
    for kind, value in kinds:
        b, c = kind.watch(net, value, sched.columns)
        bounds.update((x.column, x) for x in b)
        counters += c
    for col, bound in opts.limits.items():
        if col not in sched.columns:
            raise NetworkError(f"--limit {col}={bound}: no numeric output {col!r} in the "
                               "network; use INSTANCE.OUTPUT, for example j_ctrl.e_L")
        said = next((d for d in (k.describe(v, col) for k, v in kinds) if d), None)
        bounds[col] = Bound(col, float(bound), *(said or ()))
    return Limits(list(bounds.values()), counters, stop=opts.on_limit == "stop")


class _Stopped(Exception):
    def __init__(self, stop: Stop) -> None:
        super().__init__(stop.message)
        self.stop = stop


class Master:
    """One run of ``net``: ``Master(net, opts).run()``."""

    def __init__(self, net: Network, opts: RunOptions) -> None:
        opts.check()
        self.net, self.opts = net, opts
        self.n_steps = net.experiment.steps()

    def _interrupted(self) -> bool:
        """Whether a signal asked the run to stop (an isolated unit looks while it
        waits for its process)."""
        return bool(getattr(self, "stop", None))

    def run(self) -> RunResult:
        with self.opened():
            for _ in self.steps():
                pass
            return self.result

    @contextlib.contextmanager
    def opened(self) -> Iterator["Master"]:
        """The units of the network made (``self.units``, ``self.sched``) and freed on
        leaving; ``steps()`` runs inside."""
        cache = FmuCache()
        self.units: Dict[str, Unit] = {}
        try:
            itfs = interfaces_of(self.net, fmu_dir=self.opts.fmu_dir, cache=cache,
                                 backend=self.opts.backend)
            self.sched = plan(self.net, itfs, self.opts.algebraic_loops,
                              delayed=self.opts.stepping == "jacobi")
            for u in self.sched.unconnected:
                log.debug("input %s is not connected: it keeps its start value", u)
            base = getattr(self.net, "base", None)
            for name, b in self.net.blocks.items():
                self.units[name] = make_unit(name, b.fmu, cache=cache,
                                             backend=self.opts.backend,
                                             fmu_dir=self.opts.fmu_dir, base=base,
                                             isolate=self.opts.isolate,
                                             step_timeout=self.opts.step_timeout,
                                             interrupted=self._interrupted)
            yield self
        finally:
            problems = []
            for name, unit in self.units.items():
                try:
                    unit.close()
                except Exception as exc:  # noqa: BLE001 - keep freeing the others
                    problems.append(f"{name}: {exc}")
            cache.close()
            for pr in problems:
                log.warning("while freeing instances: %s", pr)

    # -- the observers -------------------------------------------------------------------
    def _observers(self) -> List[Observer]:
        s = self.sched
        rank_unit: Dict[str, int] = {}
        for k, phase in enumerate(s.phases):
            for item in phase:
                for v in (item.visits if isinstance(item, Loop) else (item,)):
                    rank_unit.setdefault(v.unit, len(rank_unit))
        rank = {c: rank_unit.get(name.split(".")[0], len(rank_unit))
                for c, name in enumerate(s.columns)}
        self.limits = watched(self.net, s, self.opts)
        self.memory = MemoryRecorder() if self.opts.keep_rows else None
        obs: List[Observer] = [FiniteCheck(rank), self.limits]
        obs += [o for o in (self.memory,) if o is not None] + list(self.opts.observers)
        if self.opts.progress is not None:
            obs.append(Progress(self.opts.progress))
        return obs

    def _flush(self, buf: np.ndarray, count: int) -> None:
        """Hand ``buf[:count]`` (rows ``self.recorded ...``) to the observers; a check's
        stop cuts it and raises ``_Stopped``."""
        if count == 0:
            return
        rows, first = buf[:count], self.recorded
        stops = [st for st in (o.check(rows, first) for o in self.observers) if st]
        stop = min(stops, key=lambda st: (st.row, not st.non_finite)) if stops else None
        if stop is not None:
            rows = rows[:stop.row - first + 1]
        for o in self.observers:
            o.record(rows, first)
        self.recorded = first + len(rows)
        if stop is not None:
            raise _Stopped(stop)

    # -- the life cycle and the loop -------------------------------------------------------
    def steps(self) -> Iterator[float]:
        """The run, one step at a time: a generator that instantiates and initializes
        the units, then yields each ``t_k`` once its outputs are read and recorded
        (``self.values.y``), before its inputs are set and the units step to
        ``t_k+1``; when it ends, ``self.result`` is the run's result. ``run`` exhausts
        it; a host that steps the network itself (``running.export_fmu``) resumes it
        once per step, may set unwired inputs between, and calls ``reread(t_k)`` to
        read the outputs of ``t_k`` again after setting them."""
        net, opts, s, units = self.net, self.opts, self.sched, self.units
        exp = net.experiment
        t0, h, n = exp.start, exp.step, self.n_steps
        self.values = values = Values(s)
        y, strings = values.y, values.strings
        self.observers = self._observers()
        self.recorded = 0
        info = RunInfo(list(s.columns), n, t0, h)
        for o in self.observers:
            o.start(info)
        self.result = result = RunResult(np.empty((0, len(s.columns) + 1)), s.columns,
                                         backend=opts.backend, plan=s,
                                         stepping=opts.stepping)
        buf = np.empty((min(CHUNK_ROWS, n + 1), len(s.columns) + 1))
        chunk = len(buf)
        j = 0                        # rows in buf
        k, t = -1, t0
        last_strings = None
        signals = stop_signals()
        self.stop = stop = signals.__enter__()
        started = time.perf_counter()
        try:
            order = [units[name] for name in s.names]
            for u in order:
                u.instantiate(t0, exp.stop)
            for u in order:
                u.set_parameters(s.parameters[u.name])
            for u in order:
                u.enter_initialization()
            calls = strategy(opts.stepping).bind(s, values, units)
            result.calls_per_step = calls.per_step
            values.now[0] = t0
            self._do(calls.init, t0)         # consistent initial outputs
            for u in order:
                u.exit_initialization()
            steps = [(u.stepper(), u) for u in order]
            at = calls.grid(t0, h) if calls.grid is not None else None
            timeout = opts.step_timeout
            now = values.now
            read, advance = calls.read_first, calls.advance_first
            self._loop_started = loop_started = time.perf_counter()
            # the hot loop: a status above 1 (Status.WARNING) is a failure, which the
            # unit turns into its error naming the call, the instance and the time
            for k in range(n + 1):
                t = t0 + k * h if at is None else at(k)
                now[0] = t
                for fn, u, what in read:
                    status = fn()
                    if status > 1:
                        u.fail(what, status, t)
                row = buf[j]
                row[0] = t
                row[1:] = y
                j += 1
                if strings and strings != last_strings:
                    self._strings(t, strings, last_strings)
                    last_strings = list(strings)
                if j == chunk:
                    self._flush(buf, j)
                    j = 0
                self._reading = read
                yield t
                if k == n:
                    break
                for fn, u, what in advance:
                    status = fn()
                    if status > 1:
                        u.fail(what, status, t)
                dt = (t0 + (k + 1) * h if at is None else at(k + 1)) - t
                stop.stepping = True
                if timeout is None:
                    for step, u in steps:
                        status = step(t, dt, 1)
                        if status > 1:
                            u.fail(Call.DO_STEP, status, t)
                else:
                    for step, u in steps:
                        t_call = time.perf_counter()
                        status = step(t, dt, 1)
                        if status > 1:
                            u.fail(Call.DO_STEP, status, t)
                        if time.perf_counter() - t_call > timeout:
                            raise SimulationError(
                                f"instance {u.name!r}: {u.call_name(Call.DO_STEP)} at "
                                f"t = {fmt_time(t)} s took longer than the per-step limit "
                                f"of {timeout} s")
                stop.stepping = False
                if stop:
                    raise KeyboardInterrupt
                if k == 0:
                    read, advance = calls.read, calls.advance
            self._flush(buf, j)
            j = 0
            result.loop_s = time.perf_counter() - loop_started
        except UnitTerminated as end:
            # a unit asked to end the simulation: the run ends there, as at its stop
            # time, with a last row at the time the unit reached
            try:
                self._last_row(end, calls.read, buf, j, t)
            except BaseException as exc:  # noqa: BLE001 - every failure ends in one place
                if not isinstance(exc, (Exception, KeyboardInterrupt)):
                    raise
                raise self._failed(exc, buf, j, end.last) from None
        except BaseException as exc:  # noqa: BLE001 - every failure ends in one place
            if not isinstance(exc, (Exception, KeyboardInterrupt)):
                raise
            raise self._failed(exc, buf, j, t) from None
        finally:
            stop.stepping = False
            signals.__exit__(None, None, None)
            result.wall_s = time.perf_counter() - started
            result.sets_skipped = values.skipped[0]
        self._finish()
        if opts.progress is not None:
            opts.progress(n, n)

    def reread(self, t: float) -> None:
        """Read the outputs of ``t`` (the ``t_k`` ``steps`` last yielded) again."""
        self._do(self._reading, t)

    def _last_row(self, end: UnitTerminated, read, buf, j: int, t: float) -> None:
        """The row at ``end.last`` (every unit's outputs read after the step from
        ``t``, as fmpy's ``simulate_fmu`` samples the FMU that ended), then the rows to
        the observers; the reason is the run's."""
        log.info("%s", end)
        if end.last > t:
            # (a unit that ended where it started adds no row: fmpy's simulate_fmu
            # samples that time twice)
            self.values.now[0] = end.last
            self._do(read, end.last)
            buf[j, 0] = end.last
            buf[j, 1:] = self.values.y
            j += 1
        self.result.reason = str(end)
        self._flush(buf, j)
        self.result.loop_s = time.perf_counter() - self._loop_started

    def _do(self, calls, t) -> None:
        for fn, u, what in calls:
            status = fn()
            if status > 1:
                u.fail(what, status, t)

    def _strings(self, t, strings, last) -> None:
        for c, text in enumerate(strings):
            if last is None or last[c] != text:
                self.result.strings.append(
                    (t, self.sched.string_columns[c], text.decode("utf-8", "replace")))

    def _finish(self) -> None:
        r = self.result
        for o in self.observers:
            o.finish(self.recorded)
        if self.memory is not None:
            r.rows = self.memory.rows
        r.steps = max(self.recorded - 1, 0)
        r.recorded = self.recorded
        r.warnings = list(self.limits.flags)

    def _failed(self, exc: BaseException, buf, j: int, t: float) -> SimulationError:
        """The one failure path: keep and check the rows computed (a NaN fed to a unit
        may be what made it fail: then the NaN is reported first), and return the
        error to raise, carrying the result."""
        r = self.result
        stop_message = None
        if isinstance(exc, _Stopped):
            stop_message = exc.stop.message
        else:
            try:
                self._flush(buf, j)
            except _Stopped as st:
                stop_message = st.stop.message
            except KeyboardInterrupt:     # a second stop while the rows are kept
                pass
            except Exception as obs_exc:  # noqa: BLE001 - an observer's own failure
                log.warning("while keeping the rows: %s", obs_exc)
        self._finish()
        r.status = "failed"
        if isinstance(exc, _Stopped):
            r.reason = stop_message
            return SimulationError(r.reason, r)
        if isinstance(exc, KeyboardInterrupt) or self.stop:
            # a signal raised inside a unit's step makes that unit fail: the signal
            # is the reason
            r.reason = (f"{self.stop.describe()} at t = {fmt_time(t)} s; the "
                        f"{self.recorded} rows computed until then are kept")
            interrupted = RunInterrupted(r.reason, r)
            interrupted.exit_code = self.stop.exit_code
            return interrupted
        if isinstance(exc, OrchestratorError):
            message = str(exc)
        else:
            message = f"at t = {fmt_time(t)} s: {type(exc).__name__}: {exc}"
        r.reason = f"{stop_message}; then {message}" if stop_message else message
        if isinstance(exc, SimulationError):
            exc.args = (r.reason,)
            exc.result = r
            return exc
        if isinstance(exc, OrchestratorError):
            return exc
        return SimulationError(r.reason, r)


def simulate(net: Network, options: Optional[RunOptions] = None, **by_name) -> RunResult:
    """Run ``net``; raise ``SimulationError`` (with ``.result``) on a failure mid-run.

    Give the ``RunOptions`` as one object or by name (``simulate(net,
    backend="inprocess")``), not both. ``stepping="jacobi"`` steps every unit first
    and transfers values afterwards, as libcosim and fmpy's ``simulate_ssp`` do (one
    step of delay per feed-through hop); the product is ``"zero-delay"``. ``limits``
    maps a column (``"j_ctrl.e_L"``) to a bound on its absolute value, besides the
    bounds and counters of the network's annotations (a formation bounds each
    follower's ``e_L`` and watches each controller's singularity guard,
    ``guard_hits``). A value past its bound, and a counter that rises, either stop
    the run at that row (``on_limit="stop"``) or are recorded in
    ``RunResult.warnings`` (``"flag"``). A NaN or infinite value always stops it."""
    if options is not None and not isinstance(options, RunOptions):
        raise TypeError(f"simulate: options = {options!r} is not a RunOptions; give the "
                        "options by name")
    if options is not None and by_name:
        raise TypeError(f"simulate: give RunOptions or keyword arguments, not both "
                        f"({', '.join(by_name)})")
    return Master(net, options or RunOptions(**by_name)).run()
