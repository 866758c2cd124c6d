"""The stepping strategies: Jacobi's one step of delay, no state kept before the
current point, and algebraic loops iterated at every time point (a block's failure
there, and a loop that does not converge)."""
from __future__ import annotations

import numpy as np
import pytest

from orchestrator.errors import SimulationError
from orchestrator.running.master import simulate

from conftest import clock_net, loop_net, wrap_units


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
