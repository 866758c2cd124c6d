"""Each call of the master to a unit (get, set, step, in initialization, a late input,
inside a loop, close) with a failing or warning status, through a wrapper of the
units: the run ends naming the call and its time; fmi2Warning is no failure."""
from __future__ import annotations

import numpy as np
import pytest

from orchestrator.errors import SimulationError
from orchestrator.running.master import simulate

from conftest import clock_net, failing, loop_net, warn_on_every_call, wrap_units


def test_a_warning_status_is_no_failure(blocks, monkeypatch):
    # FMI 2.0: fmi2Warning (1) means the call did its work; above it, it failed
    wrap_units(monkeypatch, warn_on_every_call)
    r = simulate(clock_net(blocks), backend="inprocess")
    assert r.status == "ok" and r.steps == 10
    np.testing.assert_array_equal(r.column("f.y"), 2 * r.column("time"))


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
