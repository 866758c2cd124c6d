"""The eight-shaped reference: analytic derivatives against finite differences."""
import math

import pytest

from blocks import ParameterError
from controllers import EightTrajectory, eight
from controllers.geometry import wrap


@pytest.mark.parametrize("t", [0.0, 3.3, 17.0, 20.0, 41.7, 60.0, 79.9])
def test_heading_speed_and_turn_rate_match_finite_differences(t):
    A, T, dt = 2.0, 80.0, 1e-5
    x, y, th, v, w = eight(t, A, T)
    xp, yp, thp, _, _ = eight(t + dt, A, T)
    xm, ym, thm, _, _ = eight(t - dt, A, T)
    xd, yd = (xp - xm) / (2 * dt), (yp - ym) / (2 * dt)
    assert math.hypot(xd, yd) == pytest.approx(v, rel=1e-8)
    assert math.atan2(yd, xd) == pytest.approx(th, abs=1e-8)
    assert wrap(thp - thm) / (2 * dt) == pytest.approx(w, abs=1e-6)


def test_block_outputs_follow_the_grid():
    r = EightTrajectory(amplitude=2.0, period=80.0, x_center=1.0)
    r.initialize(0.0)
    assert r.outputs() == eight(0.0, 2.0, 80.0, 1.0)
    r.step(0.0, 20.0)
    assert r.outputs()[0] == pytest.approx(3.0)


@pytest.mark.parametrize("value", [0.0, -80.0, math.inf])
def test_period_must_be_positive(value):
    with pytest.raises(ParameterError, match=rf"reference: parameter period = {value!r}"):
        EightTrajectory(name="reference", period=value).initialize(0.0)


def test_eight_by_hand():
    A, T = 2.0, 80.0
    w = 2 * math.pi / T
    assert eight(0.0, A, T) == (0.0, 0.0, pytest.approx(math.atan2(A * w, A * w)),
                                pytest.approx(math.hypot(A * w, A * w)), 0.0)
    x, y, th, v, om = eight(T / 4, A, T, 1.0, -2.0)
    assert (x, y) == (pytest.approx(1.0 + A), pytest.approx(-2.0, abs=1e-15))
    # at the tip xdot = 0, ydot = A w cos(pi) = -A w: heading -pi/2, speed A w
    assert th == pytest.approx(-math.pi / 2) and v == pytest.approx(A * w)
    # turn rate (xdot yddot - ydot xddot) / v^2 with xdot = 0, xddot = -A w^2
    assert om == pytest.approx(-(-A * w) * (-A * w * w) / (A * w) ** 2)


def test_reference_block_uses_every_parameter():
    r = EightTrajectory(amplitude=1.0, period=40.0, x_center=3.0, y_center=-1.0)
    r.initialize(10.0)
    assert r.outputs() == eight(10.0, 1.0, 40.0, 3.0, -1.0)
    r.step(10.0, 0.5)
    assert r.outputs() == eight(10.5, 1.0, 40.0, 3.0, -1.0)
