"""SBSMC and AFSBSMC: the law's algebra, the Lyapunov property, the singularity guard."""
import math

import numpy as np
import pytest

from blocks import ParameterError
from controllers import Afsbsmc, Sbsmc
from controllers.smc import sliding_terms
from conftest import closed_loop as loop_by_hand, outputs
from controllers.fuzzy import TABLE1_OMEGA, TABLE1_V, FuzzySystem, evaluate_direct

H = 0.005


def closed_loop(follower_cls, T, **follower_params):
    """Reference -> leader (AFSBSMC) -> one follower (conftest's loop by hand).

    Returns per sample: V = |sigma|^2/2, sigma*, the follower's switching term and
    ||B_s||_F^2, plus the guard count.
    """
    def each(fc, o):
        s1, s2 = o[11], o[12]
        if isinstance(fc, Afsbsmc):
            w = (fc.fuzzy_v.evaluate(s1)[0], fc.fuzzy_omega.evaluate(s2)[0])
        else:
            w = (fc.g1 * np.sign(s1), fc.g2 * np.sign(s2))
        b = fc.Lambda2 * (o[6] + fc.d) + fc.Lambda3
        normB2 = fc.Lambda1 ** 2 * (1 + o[7] ** 2) + b * b
        return (0.5 * (o[9] ** 2 + o[10] ** 2), s1, s2, w[0], w[1], normB2, o[13])
    return loop_by_hand(follower_cls, T, H, each=each, **follower_params)


def test_law_makes_sigma_dot_equal_minus_B_times_switching():
    # sigma_dot = A_s + B_s u must equal -B_s (S + K sigma*) for any state.
    rng = np.random.default_rng(1)
    for _ in range(200):
        e1, e2, e3, a1, a2, a3 = rng.normal(size=6)
        L1, L2, L3, d = 5.0, 5.0, 0.2, 0.25
        sg1, sg2, s1, s2, n1, n2, guarded = sliding_terms(e1, e2, e3, a1, a2, a3, L1, L2, L3, d, 1e-3)
        assert not guarded
        w1, w2, k = 0.3, -0.2, 0.7
        u = (n1 - w1 - k * s1, n2 - w2 - k * s2)
        b = L2 * (e1 + d) + L3
        B = np.array([[-L1, L1 * e2], [0.0, -b]])
        A = np.array([L1 * a1, L2 * a2 + L3 * a3])
        sigma_dot = A + B @ np.array(u)
        assert sigma_dot == pytest.approx(-B @ np.array([w1 + k * s1, w2 + k * s2]), abs=1e-10)
        assert np.array([s1, s2]) == pytest.approx(B.T @ np.array([sg1, sg2]), abs=1e-12)


def test_afsbsmc_without_adaptation_never_lets_V_grow():
    # gamma = 0: F is odd and has the sign of sigma*, so Vdot <= 0 exactly; the
    # discrete loop may only show growth at the O(h^3) floor near V = 0.
    r = closed_loop(Afsbsmc, 40.0, gamma=0.0)
    V = r[:, 0]
    dV = np.diff(V)
    assert V[-1] < 1e-6 * V[0]
    assert dV.max() < 1e-10
    assert np.all(V[:-1][dV > 0] < 1e-6)


def test_afsbsmc_V_grows_only_where_the_adapted_fuzzy_term_opposes_sigma_star():
    # With adaptation, theta_ZE drifts, so near sigma* = 0 the fuzzy term can oppose
    # sigma*: Vdot = -sigma*^T (F + K sigma*) is then positive. Elsewhere Vdot <= 0,
    # and the sampled loop (u held while the leader turns) may add only the O(h^2)
    # residual h^2/2 sigma^T sigma_ddot, bounded here by h^2 |sigma| (0.5 m/s^2 margin
    # over the measured 0.06). A wrong sign or a one-step delay would be O(h |sigma|).
    r = closed_loop(Afsbsmc, 40.0)
    V, s1, s2, w1, w2 = r[:-1, 0], r[:-1, 1], r[:-1, 2], r[:-1, 3], r[:-1, 4]
    dV = np.diff(r[:, 0])
    residual = 0.5 * H ** 2 * np.sqrt(2 * V)
    opposing = (s1 * (w1 + 0.01 * s1) < 0) | (s2 * (w2 + 0.01 * s2) < 0)
    assert np.all(dV[~opposing] <= residual[~opposing])
    assert np.any(dV > residual)                  # it does happen, as derived ...
    assert np.all(opposing[dV > residual])        # ... and only where F opposes
    assert r[-1, 0] < 1e-6 * r[0, 0]


def test_sbsmc_V_grows_only_inside_its_chattering_band():
    # Near the surface one step moves sigma by about h ||B_s|| g, so sign switching
    # can raise V only while |sigma*| <= h g ||B_s||^2 (times 2 for margin).
    r = closed_loop(Sbsmc, 160.0)
    V, s = r[:, 0], np.maximum(abs(r[:-1, 1]), abs(r[:-1, 2]))
    band = 2 * H * 0.01 * r[:, 5].max()
    grows = np.diff(V) > 0
    assert grows.sum() > 100                      # it chatters ...
    assert np.all(s[grows] <= band)               # ... only inside the band
    assert np.all(r[:, 6] == 0)                   # nominal: no guard


@pytest.mark.parametrize("cls", [Sbsmc, Afsbsmc])
def test_b_zero_gives_finite_outputs_and_a_counted_guard_hit(cls):
    # Lambda2 = 4, Lambda3 = 0.5, d = 0.25 are binary-exact, so b = L2 (e1 + d) + L3 is
    # exactly 0 at e1 = -d - L3/L2 = -0.375 (with 5 and 0.2 it would be -1.7e-16).
    c = cls(L_d=1.0, Psi_d=math.pi, d=0.25, Lambda2=4.0, Lambda3=0.5, b_min=1e-3)
    c.initialize(0.0)
    # Follower heading 0 at the origin; choose the leader so that e1 = -0.375 (b = 0)
    # and e2 = 0: the reference point is at x = e1.
    e1 = -0.25 - 0.5 / 4.0
    x_l = e1 + 1.0           # leader axle (d_l = 0.25, theta_l = 0) is L_d ahead of q_r
    c.set_inputs([x_l + 0.25, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0])
    out = c.outputs()
    assert all(math.isfinite(v) for v in out)
    assert out[6] == e1 and 4.0 * (out[6] + 0.25) + 0.5 == 0.0
    # the guarded value: b = 0 is lifted to +b_min, so omega = A2 / b_min (+- g2 or
    # F2 of a sigma*_2 of 1e-15), A2 = L2 a2 + L3 a3 = 4 (-0.1) + 0.5 (0.1) = -0.35
    assert out[1] == pytest.approx(-0.35 / 1e-3, rel=1e-4)
    assert out[-1] == 1.0
    c.step(0.0, H)
    c.set_inputs([x_l + 0.25, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0])
    assert c.outputs()[-1] == 2.0        # counted per sample
    c.set_inputs([5.0, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0])
    assert c.outputs()[-1] == 1.0        # this sample is clean: only the past one counts


@pytest.mark.parametrize("cls,name,value", [
    (Sbsmc, "g1", -0.01), (Sbsmc, "k2", -1.0), (Afsbsmc, "gamma", -1.0),
    (Sbsmc, "b_min", 0.0), (Afsbsmc, "b_min", -1e-3), (Sbsmc, "Lambda1", 0.0),
    (Afsbsmc, "L_d", -1.0), (Sbsmc, "Psi_d", math.nan)])
def test_bad_gains_are_refused_at_initialization(cls, name, value):
    c = cls(name="k_ctrl", **{name: value})
    with pytest.raises(ParameterError, match=rf"k_ctrl: parameter {name} = {value!r}"):
        c.initialize(0.0)


def on_axis(cls, e1, **params):
    """A controller straight behind a leader driving at 0.3 m/s, the follower e1 off."""
    c = cls(L_d=1.0, Psi_d=math.pi, **params)
    c.initialize(0.0)
    x_l = 1.0 + e1
    c.set_inputs([x_l + 0.25, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
    return c


@pytest.mark.parametrize("e1", [1e-3, 0.01, 0.1])
def test_sbsmc_switching_is_g_times_the_sign_for_small_sigma_star(e1):
    # sigma*_1 = -L1^2 e1: -0.025, -0.25 (below 1 in size) and -2.5; +... for e1 < 0
    for sign in (1.0, -1.0):
        c = on_axis(Sbsmc, sign * e1, g1=0.02, g2=0.0, k1=0.0, k2=0.0)
        o = outputs(c)
        assert o["sigma_star1"] == pytest.approx(-25.0 * sign * e1)
        assert o["v"] == pytest.approx(0.3 + sign * 0.02, rel=1e-12)


def test_afsbsmc_switching_is_the_fuzzy_term_of_each_channel():
    c = on_axis(Afsbsmc, 0.004, k1=0.0, k2=0.0)
    o = outputs(c)
    f = FuzzySystem(TABLE1_V).evaluate(o["sigma_star1"])[0]
    assert f == evaluate_direct(o["sigma_star1"], TABLE1_V, FuzzySystem(TABLE1_V).theta)[0]
    assert f != 0.0
    assert o["v"] == pytest.approx(0.3 - f, rel=1e-12)
    c = Afsbsmc(L_d=1.0, Psi_d=math.pi, k1=0.0, k2=0.0)
    c.initialize(0.0)
    c.set_inputs([1.25, 0.03, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0])    # 0.03 to the side
    o = outputs(c)
    b = c.Lambda2 * (o["e1"] + c.d) + c.Lambda3
    f2 = FuzzySystem(TABLE1_OMEGA).evaluate(o["sigma_star2"])[0]
    assert f2 != 0.0
    A2 = c.Lambda2 * (0.3 * math.sin(o["e3"])) + 0.0
    assert o["omega"] == pytest.approx(A2 / b - f2, rel=1e-9)


def test_afsbsmc_adapts_by_gamma_h_sigma_star_psi():
    gamma, h = 2.0, 0.01
    c = on_axis(Afsbsmc, 0.004, gamma=gamma)
    s1 = outputs(c)["sigma_star1"]
    expect = FuzzySystem(TABLE1_V)
    expect.adapt(s1, gamma * h)
    c.step(0.0, h)
    assert c.fuzzy_v.theta == expect.theta
    assert c.fuzzy_v.theta != FuzzySystem(TABLE1_V).theta
    frozen = on_axis(Afsbsmc, 0.004, gamma=0.0)
    frozen.step(0.0, h)
    assert frozen.fuzzy_v.theta == FuzzySystem(TABLE1_V).theta
    c.initialize(0.0)                     # a new run starts from Table 1 again
    assert c.fuzzy_v.theta == FuzzySystem(TABLE1_V).theta


def test_guard_hits_count_every_guarded_sample():
    # b = 0 at e1 = -d - L3/L2 = -0.375 with these gains: every sample is guarded
    c = on_axis(Sbsmc, -0.375, Lambda2=4.0, Lambda3=0.5)
    for k in range(1, 5):
        assert outputs(c)["guard_hits"] == float(k)
        c.step(0.0, 0.005)
    c.set_inputs([5.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
    assert outputs(c)["guard_hits"] == 4.0
    c.step(0.0, 0.005)
    assert outputs(c)["guard_hits"] == 4.0
    c.initialize(0.0)
    assert outputs(c)["guard_hits"] == 0.0


# -- boundary layer, super-twisting, the guard --------------------------------------------
@pytest.mark.parametrize("z,want", [(-3.0, -1.0), (-1.5, -1.0), (-1.0, -1.0), (-0.5, -0.5),
                                    (0.0, 0.0), (0.5, 0.5), (1.0, 1.0), (1.5, 1.0), (3.0, 1.0)])
def test_sat_is_the_unit_saturation(z, want):
    from controllers.smc import sat
    assert sat(z) == want


def test_guard_lifts_only_below_b_min():
    from controllers.smc import guarded_b
    assert guarded_b(0.0, 1.0, 0.5, 0.0, 0.5) == (0.5, False)      # |b| = b_min: kept
    assert guarded_b(0.0, 1.0, 0.5, 0.0, 0.5000001) == (0.5000001, True)
    assert guarded_b(-1.0, 1.0, 0.5, 0.0, 0.6) == (-0.6, True)
