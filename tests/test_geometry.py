"""The formation's geometry by hand (controllers/geometry.py): the angle wrap, separation
and bearing, the reference point, the tracking error in the follower's frame, the
feedforward terms."""
import math

import numpy as np
import pytest

from controllers.geometry import feedforward, reference_point, separation_bearing, tracking_error, wrap


PI = math.pi


@pytest.mark.parametrize("angle,wrapped", [
    (0.0, 0.0), (PI, -PI), (-PI, -PI), (1.5 * PI, -0.5 * PI), (-1.5 * PI, 0.5 * PI),
    (2 * PI, 0.0), (-2 * PI, 0.0), (0.5, 0.5), (-0.5, -0.5), (7.0, 7.0 - 2 * PI),
    (-7.0, -7.0 + 2 * PI), (5 * PI + 0.25, -PI + 0.25),
])
def test_wrap_to_minus_pi_pi(angle, wrapped):
    assert wrap(angle) == pytest.approx(wrapped, abs=1e-12)
    assert -PI <= wrap(angle) < PI


def test_separation_and_bearing_by_hand():
    # leader look-ahead point (2, 1), heading pi/2, d_l = 0.5: its axle is at (2, 0.5).
    # A follower at (5, -3.5) is L = 5 away along (-3, 4) from it; in the leader's
    # frame that vector points at atan2(4, -3) - pi/2, and Psi = that + pi.
    L, Psi = separation_bearing(2.0, 1.0, PI / 2, 0.5, 5.0, -3.5)
    assert L == pytest.approx(5.0, rel=1e-14)
    assert Psi == pytest.approx(wrap(math.atan2(4.0, -3.0) - PI / 2 + PI), abs=1e-14)
    # straight behind the axle: Psi = pi, wrapped to -pi
    L, Psi = separation_bearing(0.0, 0.0, 0.0, 0.25, -1.25, 0.0)
    assert (L, Psi) == (1.0, -PI)
    # beside it, on the leader's left (+y at heading 0): Psi = atan2(-2, 0) + pi = pi/2
    L, Psi = separation_bearing(0.0, 0.0, 0.0, 0.0, 0.0, 2.0)
    assert L == 2.0 and Psi == pytest.approx(PI / 2, abs=1e-15)


def test_the_reference_point_is_where_separation_and_bearing_are_the_desired_ones():
    rng = np.random.default_rng(7)
    for _ in range(200):
        x_l, y_l = rng.uniform(-5, 5, 2)
        th_l = rng.uniform(-4, 4)
        d_l, L_d = rng.uniform(0.0, 0.5), rng.uniform(0.2, 2.0)
        Psi_d = rng.uniform(-PI, PI)
        x_r, y_r, th_r = reference_point(x_l, y_l, th_l, d_l, L_d, Psi_d)
        assert th_r == th_l
        L, Psi = separation_bearing(x_l, y_l, th_l, d_l, x_r, y_r)
        assert L == pytest.approx(L_d, rel=1e-12)
        assert wrap(Psi - Psi_d) == pytest.approx(0.0, abs=1e-12)
        # and it lies L_d from the leader's axle
        ax, ay = x_l - d_l * math.cos(th_l), y_l - d_l * math.sin(th_l)
        assert math.hypot(x_r - ax, y_r - ay) == pytest.approx(L_d, rel=1e-12)


def test_tracking_error_is_in_the_followers_frame():
    # follower at (1, 1) heading pi/2; the reference is 2 ahead (+y) and 1 to the
    # right (+x, which is -y of the follower's frame): e1 = 2, e2 = -1
    e1, e2, e3 = tracking_error(2.0, 3.0, 0.25, 1.0, 1.0, PI / 2)
    assert (e1, e2) == (pytest.approx(2.0), pytest.approx(-1.0))
    assert e3 == pytest.approx(wrap(0.25 - PI / 2))
    e1, e2, e3 = tracking_error(0.0, 0.0, PI - 0.1, 0.0, 0.0, -PI + 0.1)
    assert (e1, e2) == (0.0, 0.0) and e3 == pytest.approx(-0.2)


def test_feedforward_terms():
    v_l, w_l, e3, L_d, Psi_d = 0.4, -0.3, 0.2, 1.5, 0.75 * PI
    a1, a2, a3 = feedforward(v_l, w_l, e3, L_d, Psi_d)
    assert a1 == pytest.approx(v_l * math.cos(e3) - w_l * L_d * math.sin(Psi_d + e3), rel=1e-15)
    assert a2 == pytest.approx(v_l * math.sin(e3) + w_l * L_d * math.cos(Psi_d + e3), rel=1e-15)
    assert a3 == w_l
    # straight behind a leader driving straight: the follower copies v_l
    assert feedforward(0.3, 0.0, 0.0, 1.0, PI) == (0.3, 0.0, 0.0)
