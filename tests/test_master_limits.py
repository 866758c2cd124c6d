"""Each way a run ends, and its whole line: a block raising in its step or its outputs,
a NaN named where it is computed, a step over its time limit, SIGINT during and
between steps, a KeyboardInterrupt, the bounds, the divergence bound and the guard
counter of a formation, a network without a formation watched by the user's bounds."""
from __future__ import annotations

import math
import signal

import pytest

from orchestrator.errors import NetworkError, RunInterrupted, SimulationError
from orchestrator.running import master as master_mod
from orchestrator.formation.roles import DIVERGENCE_BOUND, Formation, set_formation
from orchestrator.running.master import RunOptions, simulate
from conftest import clock_net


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
