"""The master's own promises, pinned on plain blocks run in process (no FMU build):
the grid of time points and steps, the rows in chunks, each way a run ends and the
line it ends with, the options and their refusals."""
from __future__ import annotations

import math
import signal

import numpy as np
import pytest

from orchestrator.errors import NetworkError, RunInterrupted, SimulationError
from orchestrator.networks.network import Network
from orchestrator.running import master as master_mod
from orchestrator.formation.roles import DIVERGENCE_BOUND, Formation, set_formation
from orchestrator.running.job import OutputOptions
from orchestrator.running.master import RunOptions, simulate
from orchestrator.running.observers import CHUNK_ROWS, Observer

from conftest import warn_on_every_call, wrap_units

BLOCKS = '''
import math
import signal
import time

from blocks import Block, Input, Output, Param


class Clock(Block):
    """Outputs the time point it was stepped to and the step it was given."""
    PARAMETERS = (Param("bad_at", 1e9, "s", "from this time on: a fault"),
                  Param("mode", 0.0, "1", "0 raise in step, 1 nan, 2 sleep, 3 SIGINT, "
                                           "4 raise in evaluate, 5 counter, "
                                           "6 KeyboardInterrupt in step, 7 SIGINT while "
                                           "its outputs are read"),)
    OUTPUTS = (Output("t", "s", "the time point"), Output("h", "s", "the last step"),
               Output("y", "1", "t, or a fault"), Output("guard_hits", "1", "a counter"))

    def _reset(self, start_time):
        self.now, self.last_h, self.hits, self.signalled = start_time, 0.0, 0.0, False

    def _bad(self):
        return self.now >= self.bad_at - 1e-12

    def _evaluate(self):
        y = self.now
        if self._bad() and self.mode == 1:
            y = math.nan
        if self._bad() and self.mode == 4:
            raise ValueError("no output here")
        if self._bad() and self.mode == 7 and not self.signalled:
            self.signalled = True
            signal.raise_signal(signal.SIGINT)
        return (self.now, self.last_h, y, self.hits)

    def _advance(self, t, h):
        if self._bad():
            if self.mode == 0:
                raise RuntimeError("boom")
            if self.mode == 2:
                time.sleep(0.25)
            if self.mode == 3:
                signal.raise_signal(signal.SIGINT)
                time.sleep(3.0)          # not reached: the signal ends the step at once
            if self.mode == 5:
                self.hits += 1.0
            if self.mode == 6:
                raise KeyboardInterrupt
        self.now, self.last_h = t + h, h


class Echo(Block):
    """y = g u + 1, g = 0.5 before bad_at and 2 from then on: two of them wired into a
    loop have a fixed point until bad_at and none after."""
    PARAMETERS = (Param("bad_at", 1e9, "s", "from this time on: g = gain"),
                  Param("gain", 2.0, "1", "g from bad_at on"))
    INPUTS = (Input("u", 0.0, "1", "input"),)
    OUTPUTS = (Output("y", "1", "g u + 1", ("u",)),)

    def _reset(self, start_time):
        self.now = start_time

    def _evaluate(self):
        g = self.gain if self.now >= self.bad_at - 1e-12 else 0.5
        return (g * self.u + 1.0,)

    def _advance(self, t, h):
        self.now = t + h


class Sink(Block):
    """s = the integral of u, by one forward step a communication step: u is reflected
    by no output at once."""
    INPUTS = (Input("u", 0.0, "1", "input"),)
    OUTPUTS = (Output("s", "1", "the integral of u"),)

    def _reset(self, start_time):
        self.s = 0.0

    def _evaluate(self):
        return (self.s,)

    def _advance(self, t, h):
        self.s += self.u * h


class Follow(Block):
    """e_L = u (a follower's error, for the bounds), y = 2 u."""
    INPUTS = (Input("u", 0.0, "1", "input"),)
    OUTPUTS = (Output("e_L", "m", "the input", ("u",)), Output("y", "1", "twice it", ("u",)))

    def _reset(self, start_time):
        pass

    def _evaluate(self):
        return (self.u, 2.0 * self.u)

    def _advance(self, t, h):
        pass
'''


@pytest.fixture
def blocks(tmp_path):
    path = tmp_path / "pinned_blocks.py"
    path.write_text(BLOCKS)
    return path


def clock_net(blocks, stop=1.0, step=0.1, start=0.0, follower_first=False, **params):
    net = Network(name="clock")
    net.experiment.start, net.experiment.stop, net.experiment.step = start, stop, step
    if follower_first:
        net.add("f", f"{blocks}:Follow")
    net.add("c", f"{blocks}:Clock", **params)
    if not follower_first:
        net.add("f", f"{blocks}:Follow")
    net.connect("c.y", "f.u")
    return net


# -- the grid ------------------------------------------------------------------------
def test_rows_are_on_the_grid_and_each_step_is_the_difference_of_two_grid_points(blocks):
    # start 0.25, h = 0.001, 1300 steps: over two chunks of rows, and times that are
    # not sums of h (t_k = t_0 + k h, the step t_k+1 - t_k, as fmpy takes them)
    t0, h, n = 0.25, 0.001, 1300
    assert n + 1 > 2 * CHUNK_ROWS
    net = clock_net(blocks, stop=t0 + n * h, step=h, start=t0)
    r = simulate(net, backend="inprocess")
    grid = np.array([t0 + k * h for k in range(n + 1)])
    assert r.status == "ok" and r.steps == n and r.recorded == n + 1 == len(r.rows)
    assert np.array_equal(r.column("time"), grid)
    assert np.array_equal(r.column("c.t"), grid)              # stepped to t_k+1 exactly
    assert np.array_equal(r.column("c.h")[1:], np.diff(grid))
    assert r.column("c.h")[0] == 0.0
    # the follower sees the clock of the same time point (zero delay)
    assert np.array_equal(r.column("f.e_L"), grid) and np.array_equal(r.column("f.y"), 2 * grid)
    assert r.columns == ["c.t", "c.h", "c.y", "c.guard_hits", "f.e_L", "f.y"]
    assert r.backend == "inprocess" and r.stepping == "zero-delay"
    assert 60 > r.wall_s >= r.loop_s > 0.0 and r.warnings == [] and r.reason in ("", None)


def test_jacobi_gives_the_follower_the_clock_of_the_step_before(blocks):
    r = simulate(clock_net(blocks), backend="inprocess", stepping="jacobi")
    t = r.column("time")
    assert r.stepping == "jacobi"
    assert r.column("f.e_L")[0] == 0.0                   # the initialization's values
    np.testing.assert_array_equal(r.column("f.e_L")[1:], t[:-1])
    z = simulate(clock_net(blocks), backend="inprocess", stepping="jacobi-zero-start")
    # to rounding: jacobi's time points are libcosim's (whole nanoseconds over 1e9)
    np.testing.assert_allclose(z.column("f.e_L"), r.column("f.e_L"), rtol=1e-15, atol=0)
    # per step: zero delay reads c, sets f, reads f, steps both; Jacobi reads both,
    # sets f, steps both
    d = simulate(clock_net(blocks), backend="inprocess")
    assert (d.calls_per_step, r.calls_per_step) == (5, 5)


def test_progress_is_told_after_each_chunk_and_at_the_end(blocks):
    seen = []
    n = 1300
    simulate(clock_net(blocks, stop=n * 0.001, step=0.001), backend="inprocess",
             progress=lambda k, total: seen.append((k, total)))
    chunks = [min((j + 1) * CHUNK_ROWS, n + 1) - 1 for j in range(math.ceil((n + 1) / CHUNK_ROWS))]
    assert seen == [(k, n) for k in chunks] + [(n, n)]


def test_without_rows_in_memory_an_observer_still_gets_every_row_once(blocks):
    class Count(Observer):
        def __init__(self):
            self.firsts, self.rows = [], []

        def record(self, rows, first):
            self.firsts.append(first)
            self.rows.append(rows.copy())

    obs = Count()
    n = 1100
    net = clock_net(blocks, stop=n * 0.001, step=0.001)
    r = master_mod.Master(net, RunOptions(backend="inprocess", keep_rows=False,
                                          observers=[obs])).run()
    assert r.rows.shape == (0, 7) and r.recorded == n + 1 and r.steps == n
    assert obs.firsts == [0, CHUNK_ROWS, 2 * CHUNK_ROWS]
    rows = np.concatenate(obs.rows)
    assert np.array_equal(rows[:, 0], [k * 0.001 for k in range(n + 1)])


# -- how a run ends ---------------------------------------------------------------------
def test_a_block_that_raises_in_its_step_ends_the_run_with_the_rows_until_then(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, bad_at=0.5, mode=0), backend="inprocess")
    r = e.value.result
    assert str(e.value) == "instance 'c': step at t = 0.5 s failed: RuntimeError('boom')"
    assert r.status == "failed" and r.reason == str(e.value)
    assert len(r.rows) == 6 and r.recorded == 6 and r.steps == 5
    assert r.rows[-1, 0] == 0.5


def test_a_block_that_raises_reading_its_outputs_names_the_time_and_the_error(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, bad_at=0.3, mode=4), backend="inprocess")
    assert str(e.value) == "at t = 0.3 s: ValueError: no output here"
    assert e.value.result.reason == str(e.value) and len(e.value.result.rows) == 3


def test_a_nan_stops_the_run_at_its_row_naming_the_first_column_it_is_in(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, bad_at=0.3, mode=1), backend="inprocess")
    r = e.value.result
    # c.y is computed before f.e_L and f.y, which only follow from it
    assert str(e.value) == ("c.y is nan at t = 0.3 s (step k = 3): the run was stopped "
                            "there")
    assert len(r.rows) == 4 and math.isnan(r.column("c.y")[-1])
    assert r.status == "failed" and r.reason == str(e.value)


def test_a_step_over_its_time_limit_ends_the_run(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, bad_at=0.2, mode=2), backend="inprocess",
                 step_timeout=0.1)
    assert str(e.value) == ("instance 'c': step at t = 0.2 s took longer than the "
                            "per-step limit of 0.1 s")
    assert len(e.value.result.rows) == 3
    # the same steps within a longer limit run to the end
    r = simulate(clock_net(blocks, bad_at=0.9, mode=2), backend="inprocess", step_timeout=5)
    assert r.status == "ok" and r.steps == 10


def test_a_signal_during_a_step_ends_the_run_at_that_step_with_its_rows(blocks):
    import time
    started = time.perf_counter()
    with pytest.raises(RunInterrupted) as e:
        simulate(clock_net(blocks, bad_at=0.4, mode=3), backend="inprocess")
    assert time.perf_counter() - started < 2.0     # the step's 3 s sleep never ran
    r = e.value.result
    assert e.value.exit_code == 128 + signal.SIGINT
    assert str(e.value) == ("interrupted by the user at t = 0.4 s; the 5 rows computed "
                            "until then are kept")
    assert r.status == "failed" and r.reason == str(e.value) and len(r.rows) == 5


def test_a_bound_stops_the_run_at_the_row_past_it_or_is_flagged(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks), backend="inprocess", limits={"f.y": 0.9})
    assert str(e.value) == ("f.y = 1 is past its bound 0.9 at t = 0.5 s (step k = 5); "
                            "the run was stopped there (pass --on-limit flag to continue)")
    assert len(e.value.result.rows) == 6
    r = simulate(clock_net(blocks), backend="inprocess", limits={"f.y": 0.9},
                 on_limit="flag")
    assert r.status == "ok" and r.steps == 10
    assert r.warnings == ["f.y = 1 is past its bound 0.9 at t = 0.5 s (step k = 5)"]


def formation_clock(blocks, **params):
    """The clock network as a formation: ``f`` follows ``c``."""
    net = clock_net(blocks, **params)
    set_formation(net, Formation("c", "c", {"f": "c"}))
    return net


def test_a_bound_on_an_e_L_says_the_follower_diverged(blocks):
    with pytest.raises(SimulationError, match=r"^f\.e_L = 0\.7 is past its bound 0\.65 at "
                                              r"t = 0\.7 s \(step k = 7\): the follower has "
                                              r"diverged; the run was stopped there"):
        simulate(formation_clock(blocks), backend="inprocess", limits={"f.e_L": 0.65})


def test_a_nan_and_a_bound_on_one_row_report_the_nan(blocks):
    with pytest.raises(SimulationError, match=r"^c\.y is nan at t = 0\.3 s"):
        simulate(clock_net(blocks, bad_at=0.3, mode=1), backend="inprocess",
                 limits={"c.t": 0.25})
    # a bound passed before the nan: the bound
    with pytest.raises(SimulationError, match=r"^c\.t = 0\.3 is past its bound 0\.25"):
        simulate(clock_net(blocks, bad_at=0.4, mode=1), backend="inprocess",
                 limits={"c.t": 0.25})


def test_a_bound_passed_then_a_failure_in_the_same_chunk_says_both(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, bad_at=0.6, mode=0), backend="inprocess",
                 limits={"f.y": 0.5})
    assert str(e.value) == (
        "f.y = 0.6 is past its bound 0.5 at t = 0.3 s (step k = 3); the run was stopped "
        "there (pass --on-limit flag to continue); then instance 'c': step at t = 0.6 s "
        "failed: RuntimeError('boom')")
    assert len(e.value.result.rows) == 4


def test_a_rising_guard_counter_stops_the_run_naming_the_block_and_time(blocks):
    with pytest.raises(SimulationError) as e:
        simulate(formation_clock(blocks, bad_at=0.4, mode=5), backend="inprocess")
    assert str(e.value) == (
        "c: |b| < b_min at t = 0.5 s (step k = 5): the b = 0 singularity guard lifted b; "
        "the run was stopped there (pass --on-limit flag to continue)")
    r = simulate(formation_clock(blocks, bad_at=0.4, mode=5), backend="inprocess",
                 on_limit="flag")
    assert r.warnings == ["c: |b| < b_min at t = 0.5 s (step k = 5): the b = 0 "
                          "singularity guard lifted b"]


def test_a_limit_on_a_column_the_network_has_not_is_refused(blocks):
    with pytest.raises(NetworkError) as e:
        simulate(clock_net(blocks), backend="inprocess", limits={"g.y": 1.0})
    assert str(e.value) == ("--limit g.y=1.0: no numeric output 'g.y' in the network; use "
                            "INSTANCE.OUTPUT, for example j_ctrl.e_L")


def test_each_follower_of_a_formation_is_bound_by_the_divergence_bound():
    from orchestrator.formation.builder import preset
    net = preset("kinematic", "sbsmc")
    net.experiment.stop = 0.1
    m = master_mod.Master(net, RunOptions(backend="inprocess"))
    m.run()
    bounds = {b.column: (b.bound, b.meaning) for b in m.limits.bounds}
    assert bounds == {f"{f}_ctrl.e_L": (DIVERGENCE_BOUND, "the follower has diverged")
                      for f in ("j", "k", "l")}
    assert DIVERGENCE_BOUND == 10.0
    assert [c.column for c in m.limits.counters] == [f"{r}_ctrl.guard_hits" for r in "ijkl"]
    assert m.limits.stop is True


# -- the options -----------------------------------------------------------------------
@pytest.mark.parametrize("field, value, message", [
    ("backend", "gpu", "unknown backend 'gpu': use fmu or inprocess"),
    ("stepping", "gauss", "unknown stepping 'gauss': use zero-delay or jacobi or "
                          "jacobi-zero-start"),
    ("on_limit", "warn", "on_limit = 'warn': use stop or flag"),
    ("algebraic_loops", "solve", "algebraic_loops = 'solve': use refuse or iterate"),
    ("step_timeout", 0, "--step-timeout 0: give a positive number of seconds"),
    ("step_timeout", -1.0, "--step-timeout -1.0: give a positive number of seconds"),
    ("step_timeout", math.inf, "--step-timeout inf: give a positive number of seconds"),
    ("step_timeout", math.nan, "--step-timeout nan: give a positive number of seconds"),
    ("step_timeout", "1", "--step-timeout '1': give a positive number of seconds"),
    ("limits", {"f.y": 0}, "--limit f.y=0: the bound must be a positive number"),
    ("limits", {"f.y": -2.0}, "--limit f.y=-2.0: the bound must be a positive number"),
    ("limits", {"f.y": math.inf}, "--limit f.y=inf: the bound must be a positive number"),
    ("limits", {"f.y": math.nan}, "--limit f.y=nan: the bound must be a positive number"),
    ("limits", {"f.y": True}, "--limit f.y=True: the bound must be a positive number"),
    ("limits", {"f.y": "1"}, "--limit f.y=1: the bound must be a positive number"),
])
def test_each_bad_option_is_refused_in_one_line(field, value, message):
    with pytest.raises(NetworkError) as e:
        RunOptions(**{field: value}).check()
    assert str(e.value) == message


@pytest.mark.parametrize("field, value", [
    ("backend", "fmu"), ("backend", "inprocess"), ("stepping", "zero-delay"),
    ("stepping", "jacobi"), ("stepping", "jacobi-zero-start"), ("on_limit", "stop"),
    ("on_limit", "flag"), ("algebraic_loops", "refuse"), ("algebraic_loops", "iterate"),
    ("step_timeout", None), ("step_timeout", 1e-6), ("step_timeout", 3),
    ("limits", {"f.y": 1e-9}), ("limits", {"f.y": 2}),
])
def test_each_good_option_is_taken(field, value):
    RunOptions(**{field: value}).check()


def test_simulate_takes_each_option_by_name_and_nothing_positionally(monkeypatch):
    got = []

    class Capture:
        def __init__(self, net, opts):
            got.append(opts)

        def run(self):
            return "ran"

    monkeypatch.setattr(master_mod, "Master", Capture)
    progress = print
    assert simulate("net", backend="inprocess", fmu_dir="dir", algebraic_loops="iterate",
                    progress=progress, step_timeout=2.5, stepping="jacobi",
                    limits={"a.b": 1.0}, on_limit="flag") == "ran"
    o = got[0]
    assert (o.backend, o.fmu_dir, o.algebraic_loops, o.progress, o.step_timeout,
            o.stepping, o.limits, o.on_limit) == ("inprocess", "dir", "iterate", progress,
                                                  2.5, "jacobi", {"a.b": 1.0}, "flag")
    assert o.keep_rows is True and o.isolate is False and o.observers == []
    with pytest.raises(TypeError):
        simulate("net", "inprocess")                  # an option by position: refused
    with pytest.raises(TypeError):
        RunOptions("fmu")
    assert RunOptions() == RunOptions(backend="fmu", fmu_dir=None, algebraic_loops="refuse",
                                      stepping="zero-delay", step_timeout=None, limits={},
                                      on_limit="stop", progress=None, observers=[],
                                      keep_rows=True, isolate=False)
    mine = RunOptions(backend="inprocess")
    assert simulate("net", mine) == "ran" and got[1] is mine
    assert simulate("net", options=mine) == "ran" and got[2] is mine
    with pytest.raises(TypeError, match="not both"):
        simulate("net", mine, backend="fmu")
    simulate("net")
    assert got[3].limits == {} and got[3].backend == "fmu"


# -- the edges of the loop ---------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, CHUNK_ROWS - 1, CHUNK_ROWS, CHUNK_ROWS + 1])
def test_runs_of_any_length_keep_every_row_across_the_chunks(blocks, n):
    # one step; a last chunk of one row (n = 512: 513 rows); a chunk exactly full
    class Info(Observer):
        def start(self, info):
            self.info = info

        def finish(self, rows_recorded):
            self.finished = rows_recorded

    obs = Info()
    net = clock_net(blocks, stop=0.5 + n * 0.01, step=0.01, start=0.5)
    r = master_mod.Master(net, RunOptions(backend="inprocess", observers=[obs])).run()
    assert r.steps == n and r.recorded == n + 1 == len(r.rows) == obs.finished
    assert np.array_equal(r.column("time"), [0.5 + k * 0.01 for k in range(n + 1)])
    i = obs.info
    assert (i.columns, i.n_steps, i.start, i.step) == (r.columns, n, 0.5, 0.01)


def test_a_stop_in_a_later_chunk_keeps_the_rows_until_its_row(blocks):
    n = 1300
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, stop=n * 0.001, step=0.001, bad_at=0.7, mode=1),
                 backend="inprocess")
    assert str(e.value).startswith("c.y is nan at t = 0.7 s (step k = 700)")
    r = e.value.result
    assert len(r.rows) == 701 == r.recorded and r.steps == 700
    assert not np.isnan(r.rows[:-1, 1:]).any()


def test_a_stop_at_the_first_row_has_no_step(blocks):
    with pytest.raises(SimulationError, match=r"^c\.y is nan at t = 0\.0 s \(step k = 0\)"):
        simulate(clock_net(blocks, bad_at=0.0, mode=1), backend="inprocess")
    try:
        simulate(clock_net(blocks, bad_at=0.0, mode=1), backend="inprocess")
    except SimulationError as exc:
        assert exc.result.steps == 0 and exc.result.recorded == 1


def test_the_nan_is_named_where_it_is_computed_not_where_it_is_declared(blocks):
    # f is declared first, so its columns come first; c computes the NaN and f only
    # follows from it in the same row (zero delay)
    net = clock_net(blocks, bad_at=0.3, mode=1, follower_first=True)
    with pytest.raises(SimulationError, match=r"^c\.y is nan at t = 0\.3 s \(step k = 3\)"):
        simulate(net, backend="inprocess")


def test_a_keyboard_interrupt_raised_by_a_block_is_an_interruption(blocks):
    with pytest.raises(RunInterrupted) as e:
        simulate(clock_net(blocks, bad_at=0.2, mode=6), backend="inprocess")
    assert str(e.value) == ("interrupted by the user at t = 0.2 s; the 3 rows computed "
                            "until then are kept")
    assert e.value.exit_code == 130


def test_an_observer_that_fails_is_the_reason_and_the_rows_are_kept(blocks, caplog):
    class Broken(Observer):
        def record(self, rows, first):
            raise OSError("disk full")

    caplog.set_level("WARNING", logger="orchestrator.running.master")
    net = clock_net(blocks)
    with pytest.raises(SimulationError) as e:
        master_mod.Master(net, RunOptions(backend="inprocess", observers=[Broken()])).run()
    assert str(e.value) == "at t = 1.0 s: OSError: disk full"
    assert [r.getMessage() for r in caplog.records] == ["while keeping the rows: disk full"]


def loop_net(blocks, bad_at=1e9, gain=2.0):
    net = Network(name="loop")
    net.experiment.stop, net.experiment.step = 0.5, 0.1
    net.add("a", f"{blocks}:Echo", bad_at=bad_at, gain=gain)
    net.add("b", f"{blocks}:Echo", bad_at=bad_at, gain=gain)
    net.connect("a.y", "b.u")
    net.connect("b.y", "a.u")
    return net


def test_a_loop_is_iterated_at_every_time_point_and_its_failure_has_its_time(blocks):
    # y_a = y_b / 2 + 1 and y_b = y_a / 2 + 1: the fixed point 2, to 1e-12
    r = simulate(loop_net(blocks), backend="inprocess", algebraic_loops="iterate")
    np.testing.assert_allclose(r.column("a.y"), 2.0, rtol=0, atol=1e-11)
    np.testing.assert_allclose(r.column("b.y"), 2.0, rtol=0, atol=1e-11)
    # g = 2 from t = 0.3 s: no fixed point any more, said at that time point
    with pytest.raises(SimulationError) as e:
        simulate(loop_net(blocks, bad_at=0.3), backend="inprocess", algebraic_loops="iterate")
    assert str(e.value) == ("algebraic loop a, b: fixed-point iteration did not converge in "
                            "100 sweeps at t = 0.3 s")
    assert len(e.value.result.rows) == 3


def test_a_warning_status_is_no_failure(blocks, monkeypatch):
    # FMI 2.0: fmi2Warning (1) means the call did its work; above it, it failed
    wrap_units(monkeypatch, warn_on_every_call)
    r = simulate(clock_net(blocks), backend="inprocess")
    assert r.status == "ok" and r.steps == 10
    np.testing.assert_array_equal(r.column("f.y"), 2 * r.column("time"))


def test_a_signal_between_steps_is_kept_for_the_step_boundary(blocks):
    # SIGINT while c's outputs of t = 0.3 s are read: that row is computed and kept, the
    # run stops after the step from it
    with pytest.raises(RunInterrupted) as e:
        simulate(clock_net(blocks, bad_at=0.3, mode=7), backend="inprocess")
    assert str(e.value) == ("interrupted by the user at t = 0.3 s; the 4 rows computed "
                            "until then are kept")


def test_the_signal_record_is_left_as_found_for_the_caller(blocks):
    # the CLI runs the master inside its own stop_signals(): after the run a signal
    # must be recorded, not raised inside the writing of the results
    from orchestrator.running.signals import stop_signals
    with stop_signals() as request:
        simulate(clock_net(blocks), backend="inprocess")
        assert request.stepping is False and not request


# -- each call's status, through a wrapper of the units ----------------------------------
def failing(unit, call, status, when):
    """``unit``'s ``call`` (get, set, step) returns ``status`` from ``when`` s on."""
    block = unit.block
    if call == "get":
        reader = unit.reader

        def read(*x):
            get, buf = reader(*x)

            def get_():
                done = get()
                return status if block.now >= when - 1e-12 else done
            return get_, buf
        unit.reader = read
    elif call == "set":
        pusher = unit.pusher

        def push(*x):
            set_ = pusher(*x)

            def set__():
                done = set_()
                return status if block.u >= when - 1e-12 else done
            return set__
        unit.pusher = push
    else:
        stepper = unit.stepper

        def steps():
            step = stepper()

            def step_(t, h, flag):
                done = step(t, h, flag)
                return status if t >= when - 1e-12 else done
            return step_
        unit.stepper = steps


@pytest.mark.parametrize("unit, call, what", [("c", "get", "outputs"),
                                              ("f", "set", "set_inputs"),
                                              ("c", "step", "step")])
@pytest.mark.parametrize("status, label", [(2, "discard"), (3, "error")])
@pytest.mark.parametrize("timeout", [None, 5.0])
def test_a_call_that_fails_ends_the_run_naming_it_and_its_time(blocks, monkeypatch, unit,
                                                               call, what, status, label,
                                                               timeout):
    wrap_units(monkeypatch, lambda u: failing(u, call, status, 0.3) if u.name == unit
               else None)
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks), backend="inprocess", step_timeout=timeout)
    assert str(e.value) == f"instance {unit!r}: {what} returned {label} at t = 0.3 s"
    # the row of 0.3 s is kept when it was complete: a failed step comes after it
    assert len(e.value.result.rows) == (4 if call == "step" else 3)


def test_a_read_that_fails_in_initialization_names_the_start_time(blocks, monkeypatch):
    wrap_units(monkeypatch, lambda u: failing(u, "get", 3, 0.0) if u.name == "c" else None)
    with pytest.raises(SimulationError, match=r"^instance 'c': outputs returned error "
                                              r"at t = 0\.5 s$"):
        simulate(clock_net(blocks, start=0.5, stop=1.0), backend="inprocess")


@pytest.mark.parametrize("timeout", [None, 5.0])
def test_every_step_asks_for_no_state_kept_before_the_current_point(blocks, monkeypatch,
                                                                    timeout):
    # fmi2DoStep's third argument, noSetFMUStatePriorCurrentPoint, is fmi2True (1)
    flags = []

    def spy(unit):
        stepper = unit.stepper

        def steps():
            step = stepper()

            def step_(*args):
                flags.append(args[2:])
                return step(*args)
            return step_
        unit.stepper = steps
    wrap_units(monkeypatch, spy)
    simulate(clock_net(blocks), backend="inprocess", step_timeout=timeout)
    assert flags == [(1,)] * 20


def test_a_unit_that_fails_to_close_is_said_and_the_others_are_closed(blocks, monkeypatch,
                                                                       caplog):
    closed = []

    def change(unit):
        def close():
            closed.append(unit.name)
            if unit.name == "c":
                raise OSError("cannot free")
        unit.close = close
    wrap_units(monkeypatch, change)
    caplog.set_level("WARNING", logger="orchestrator.running.master")
    r = simulate(clock_net(blocks), backend="inprocess")
    assert r.status == "ok" and closed == ["c", "f"]
    assert [x.getMessage() for x in caplog.records] == ["while freeing instances: c: cannot free"]


def test_the_options_reach_the_units_and_their_interfaces(blocks, monkeypatch, tmp_path):
    seen = {}
    real_make, real_itfs = master_mod.make_unit, master_mod.interfaces_of

    def make(name, ref, **options):
        seen.setdefault("make", []).append(
            {k: v for k, v in options.items() if k != "cache"})
        return real_make(name, ref, **options)

    def itfs(net, *, fmu_dir, cache, backend):
        seen["itfs"] = (fmu_dir, backend)
        return real_itfs(net, fmu_dir=fmu_dir, cache=cache, backend=backend)
    monkeypatch.setattr(master_mod, "make_unit", make)
    monkeypatch.setattr(master_mod, "interfaces_of", itfs)
    net = clock_net(blocks)
    net.base = tmp_path
    master_mod.Master(net, RunOptions(backend="inprocess", fmu_dir=tmp_path / "fmus",
                                      isolate=True)).run()
    assert seen["itfs"] == (tmp_path / "fmus", "inprocess")
    assert seen["make"] == [dict(backend="inprocess", fmu_dir=tmp_path / "fmus",
                                 base=tmp_path, isolate=True)] * 2


def test_an_input_left_unconnected_is_said_at_debug_level(blocks, caplog):
    net = clock_net(blocks)
    net.add("g", f"{blocks}:Follow")
    caplog.set_level("DEBUG", logger="orchestrator.running.master")
    simulate(net, backend="inprocess")
    assert [x.getMessage() for x in caplog.records
            if x.name == "orchestrator.running.master"] == [
        "input g.u is not connected: it keeps its start value"]


def test_a_loop_that_overflows_says_it_did_not_converge_and_warns_nothing(blocks):
    import warnings
    # g = 1e10 from 0.2 s: y overflows to inf within the sweeps, and inf - inf is NaN
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SimulationError, match=r"^algebraic loop a, b: fixed-point "
                                                  r"iteration did not converge in 100 "
                                                  r"sweeps at t = 0\.2 s"):
            simulate(loop_net(blocks, bad_at=0.2, gain=1e10), backend="inprocess",
                     algebraic_loops="iterate")


@pytest.mark.parametrize("status, label", [(2, "discard"), (3, "error")])
def test_a_call_that_fails_inside_a_loop_names_it_and_its_time(blocks, monkeypatch, status,
                                                               label):
    wrap_units(monkeypatch, lambda u: failing(u, "get", status, 0.3) if u.name == "b"
               else None)
    with pytest.raises(SimulationError) as e:
        simulate(loop_net(blocks), backend="inprocess", algebraic_loops="iterate")
    assert str(e.value) == f"instance 'b': outputs returned {label} at t = 0.3 s"
    assert len(e.value.result.rows) == 3


def test_a_warning_inside_a_loop_is_no_failure(blocks, monkeypatch):
    wrap_units(monkeypatch, lambda u: failing(u, "get", 1, 0.0))
    r = simulate(loop_net(blocks), backend="inprocess", algebraic_loops="iterate")
    np.testing.assert_allclose(r.column("a.y"), 2.0, rtol=0, atol=1e-11)


def sink_net(blocks):
    """c -> f as in clock_net, and c.y -> s.u, an input no output of s reflects at once
    (set after the row is recorded, before the step)."""
    net = clock_net(blocks)
    net.add("s", f"{blocks}:Sink")
    net.connect("c.y", "s.u")
    return net


def test_an_input_set_after_the_row_is_a_late_input_and_its_failure_ends_the_run(
        blocks, monkeypatch):
    r = simulate(sink_net(blocks), backend="inprocess")
    assert r.plan.late["s"] == ("u",)
    t = r.column("time")
    # s integrates u = c.y = t with the value set before each step
    np.testing.assert_allclose(r.column("s.s"), np.concatenate([[0.0], np.cumsum(t[:-1] * 0.1)]),
                               rtol=0, atol=1e-15)
    for status, label in ((2, "discard"), (3, "error")):
        for timeout in (None, 5.0):
            wrap_units(monkeypatch, lambda u, st=status: failing(u, "set", st, 0.3)
                       if u.name == "s" else None)
            with pytest.raises(SimulationError) as e:
                simulate(sink_net(blocks), backend="inprocess", step_timeout=timeout)
            assert str(e.value) == f"instance 's': set_inputs returned {label} at t = 0.3 s"
            assert len(e.value.result.rows) == 4          # the row of 0.3 s came first


@pytest.mark.parametrize("timeout", [None, 5.0])
def test_a_warning_from_a_late_input_or_a_step_under_a_time_limit_is_no_failure(
        blocks, monkeypatch, timeout):
    wrap_units(monkeypatch, lambda u: (failing(u, "set", 1, 0.0), failing(u, "step", 1, 0.0))
               if u.name == "s" else failing(u, "step", 1, 0.0))
    r = simulate(sink_net(blocks), backend="inprocess", step_timeout=timeout)
    assert r.status == "ok" and r.steps == 10


@pytest.mark.parametrize("status, label", [(2, "discard"), (3, "error")])
def test_a_read_that_fails_in_initialization_names_the_start_time_for_each_status(
        blocks, monkeypatch, status, label):
    # only the first read (in initialization mode) fails: a run that let it pass would
    # go on and end well
    def first_read_fails(unit):
        reader, calls = unit.reader, []

        def read(*x):
            get, buf = reader(*x)

            def get_():
                calls.append(1)
                done = get()
                return status if len(calls) == 1 else done
            return get_, buf
        unit.reader = read
    wrap_units(monkeypatch, lambda u: first_read_fails(u) if u.name == "c" else None)
    with pytest.raises(SimulationError, match=rf"^instance 'c': outputs returned {label} "
                                              r"at t = 0\.5 s$"):
        simulate(clock_net(blocks, start=0.5, stop=1.0), backend="inprocess")


def test_calls_per_step_count_the_reads_the_late_sets_and_the_steps(blocks):
    # zero delay: get c; set and get f; get s (4), then set s's late input (1), 3 steps
    assert simulate(sink_net(blocks), backend="inprocess").calls_per_step == 8
    # Jacobi: get c, f, s (3), set f and s (2), 3 steps
    assert simulate(sink_net(blocks), backend="inprocess",
                    stepping="jacobi").calls_per_step == 8


def test_a_network_of_one_output_column_runs(blocks):
    net = Network(name="one")
    net.experiment.stop, net.experiment.step = 0.3, 0.1
    net.add("s", f"{blocks}:Sink")
    r = simulate(net, backend="inprocess")
    assert r.columns == ["s.s"] and list(r.column("s.s")) == [0.0] * 4


def test_a_run_names_the_block_of_a_missing_fmu_and_builds_blocks_into_its_folder(
        tmp_path, monkeypatch):
    import fmus.build
    from blocks import BlockError
    net = Network(name="n")
    net.add("x", "missing.fmu")
    net.experiment.stop = 0.1
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="inprocess")
    assert str(e.value).startswith("block 'x': unknown FMU 'missing.fmu': no such file. ")
    # through FMUs a block is built into the folder given (a stand-in for the build
    # that says where it was asked to build)
    asked = []

    def build(name, fmu_dir, fmi=None):
        asked.append((name, fmu_dir))
        raise BlockError(f"not built here ({name})")
    monkeypatch.setattr(fmus.build, "build_block", build)
    net.blocks["x"].fmu = "WmrPlant"
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="fmu", fmu_dir=tmp_path / "built")
    assert str(e.value) == "block 'x': not built here (WmrPlant)"
    assert asked == [("WmrPlant", tmp_path / "built")]


# -- the core knows no formation: a layer plugs in through an annotation ----------------
def test_a_network_without_a_formation_has_only_the_users_bounds(blocks):
    # the same e_L and guard_hits columns as formation_clock, but no [formation]: no
    # divergence bound, no guard counter, and a --limit on e_L says only its numbers
    m = master_mod.Master(clock_net(blocks), RunOptions(backend="inprocess"))
    assert m.run().status == "ok"
    assert m.limits.bounds == [] and m.limits.counters == []
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks), backend="inprocess", limits={"f.e_L": 0.65})
    assert str(e.value) == ("f.e_L = 0.7 is past its bound 0.65 at t = 0.7 s (step k = 7); "
                            "the run was stopped there (pass --on-limit flag to continue)")


def test_a_layer_of_its_own_plugs_in_through_an_annotation(blocks, tmp_path):
    from orchestrator.networks import network as N
    from orchestrator.networks.network import load_toml, save_toml
    from orchestrator.running.job import run_into
    from orchestrator.running.observers import Bound

    class Ceiling(N.Annotation):
        """``[ceiling] column = "c.y", at = 0.5``: a bound, and the column's last value."""
        name = "ceiling"

        def from_table(self, table, where):
            return dict(table)

        def to_table(self, value):
            return dict(value)

        def watch(self, net, value, columns):
            return [Bound(value["column"], value["at"], "through the ceiling")], []

        def kept_columns(self, value):
            return [value["column"]]

        def summary(self, value, result, t_settle, rows):
            return {"ceiling_last": float(result.column(value["column"])[-1])}

    N.register_annotation(Ceiling())
    try:
        net = clock_net(blocks)
        net.annotations["ceiling"] = {"column": "c.y", "at": 0.5}
        save_toml(net, tmp_path / "n.toml")
        back = load_toml(tmp_path / "n.toml")
        assert back.annotations == {"ceiling": {"column": "c.y", "at": 0.5}}
        assert 'ceiling' in (tmp_path / "n.toml").read_text()
        with pytest.raises(SimulationError, match=r"^c\.y = 0\.6 is past its bound 0\.5 .*"
                                                  r": through the ceiling; the run was"):
            simulate(back, backend="inprocess")
        opts = RunOptions(backend="inprocess", on_limit="flag")
        _, s, error = run_into(back, tmp_path / "o", options=opts,
                               output=OutputOptions(variables=["f.y"]))
        assert error is None and s["ceiling_last"] == 1.0       # kept though not written
        assert opts.observers == [] and opts.keep_rows is True   # the caller's: unchanged
    finally:
        N._ANNOTATIONS.pop("ceiling")


def test_an_annotation_no_layer_reads_is_refused_in_one_line(blocks, tmp_path):
    from orchestrator.networks.network import save_toml
    net = clock_net(blocks)
    net.annotations["colour"] = {"c": "red"}
    message = ("network annotation 'colour': no layer reads it; the annotations are "
               "formation (a layer of its own calls register_annotation)")
    with pytest.raises(NetworkError) as e:
        save_toml(net, tmp_path / "n.toml")
    assert str(e.value) == message
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="inprocess")
    assert str(e.value) == message
