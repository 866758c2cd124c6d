"""The three controllers from the literature, each tested for what its theory promises
(docs/math.md): Desai-Ostrowski-Kumar's first-order decay of e_L and e_Psi, the
boundary layer's trade of chattering for steady error, and super-twisting's finite-time
convergence of sigma* and its rejection of the disturbance without chattering."""
import math

import numpy as np
import pytest

from controllers import (DesaiFl, EightTrajectory, FOLLOWER_GAINS,
                         SbsmcSat, SuperTwisting)
from controllers.smc import super_twisting_gains
from orchestrator.formation.metrics import chattering, rms
from conftest import closed_loop, outputs
from plant import WmrPlant
from controllers import Sbsmc

FOLLOWER = {k: v for k, v in FOLLOWER_GAINS.items() if not k.startswith("g")}


# -- Desai, Ostrowski and Kumar ---------------------------------------------------------

def test_desai_errors_follow_the_closed_form_first_order_decay():
    # e_L(t) = e_L(0) exp(-a_L t), e_Psi(t) = e_Psi(0) exp(-a_Psi t) in continuous time;
    # sampled with the command held over h, the gap to the closed form is O(h).
    a_L, a_Psi = 1.0, 0.6
    gaps = []
    for h in (0.005, 0.0025):
        r = closed_loop(DesaiFl, 8.0, h, a_L=a_L, a_Psi=a_Psi)
        t = r["t"]
        e_L0, e_P0 = r["e_L"][0], r["e_Psi"][0]
        assert abs(e_L0) > 0.2 and abs(e_P0) > 0.2       # a real transient
        gaps.append((np.max(np.abs(r["e_L"] - e_L0 * np.exp(-a_L * t))) / abs(e_L0),
                     np.max(np.abs(r["e_Psi"] - e_P0 * np.exp(-a_Psi * t))) / abs(e_P0)))
        assert r["guard_hits"][-1] == 0
    (gL1, gP1), (gL2, gP2) = gaps
    assert gL1 < 0.05 and gP1 < 0.05                    # within 5 % of the start value
    assert 1.7 < gL1 / gL2 < 2.3 and 1.7 < gP1 / gP2 < 2.3   # first order in h: the
    # closed form is the limit h -> 0


def test_desai_leader_mode_tracks_the_reference_point():
    # L_d = 0: the look-ahead point's position error decays as exp(-a_L t)
    ref = EightTrajectory()
    robot = WmrPlant(x0=0.3, y0=-0.4, theta0=0.5)
    ctrl = DesaiFl(L_d=0.0, Psi_d=0.0, d_l=0.0, a_L=1.0)
    for b in (ref, robot, ctrl):
        b.initialize(0.0)
    h, errs = 0.005, []
    for k in range(int(6.0 / h) + 1):
        ctrl.set_inputs(ref.outputs() + robot.outputs())
        v, omega = ctrl.outputs()[:2]
        errs.append(-ctrl.outputs()[4])                 # e_L = 0 - L: the distance
        robot.set_inputs((v, omega, 0.0, 0.0, 0.0, 0.0))
        for b in (ref, robot, ctrl):
            b.step(k * h, h)
    t = np.arange(len(errs)) * h
    assert np.max(np.abs(np.array(errs) - errs[0] * np.exp(-t))) < 0.02 * errs[0]


# -- boundary layer ---------------------------------------------------------------------

G = dict(FOLLOWER, g1=0.2, g2=0.2)   # a switching gain above the disturbance
RHO = 0.03


def boundary_layer_run(phi):
    r = closed_loop(SbsmcSat, 40.0, rho=RHO, phi1=phi, phi2=phi, **G)
    t = r["t"]
    late = t >= 20.0
    return (chattering(t, r["v"], 20.0)["tv_per_s"],
            rms(np.hypot(r["sigma_star1"][late], r["sigma_star2"][late])))


def test_boundary_layer_trades_chattering_for_steady_error():
    # sign (phi = 0) chatters; in sampled data the layer stops it once phi passes the
    # band h g Lambda1^2 / 2 (= 0.0125 here): TV/s falls by orders of magnitude.
    # Beyond, inside the layer the switching term is the linear gain g / phi, so a
    # constant disturbance leaves |sigma*| proportional to phi.
    phis = (0.0, 0.02, 0.04, 0.08, 0.16)
    tv, err = zip(*(boundary_layer_run(p) for p in phis))
    assert tv[0] > 1000 * tv[1]                            # the chattering is gone
    assert all(a >= b * 0.98 for a, b in zip(tv, tv[1:]))  # and never comes back
    assert all(b > a for a, b in zip(err[1:], err[2:]))    # the error grows with phi
    for k in range(2, len(phis)):                          # ... in proportion to it
        assert err[k] / err[k - 1] == pytest.approx(phis[k] / phis[k - 1], rel=0.1)


def scan_across_the_surface(cls, **params):
    """The command ``v`` as the follower's x crosses its slot (sigma*_1 changes sign),
    sampled every 1e-6 m: ``(max |dv| between neighbours, sigma*_1 at the ends)``."""
    from controllers.geometry import reference_point
    x_r, y_r, _ = reference_point(0.0, 0.0, 0.0, 0.25, 1.0, 0.75 * math.pi)
    block = cls(L_d=1.0, Psi_d=0.75 * math.pi, **params)
    block.initialize(0.0)
    vs, s1 = [], []
    for x in x_r + np.linspace(-1e-3, 1e-3, 2000):
        block.set_inputs((0.0, 0.0, 0.0, 0.2, 0.05, x, y_r, 0.0))
        out = block.outputs()
        vs.append(out[0])
        s1.append(out[11])
    return np.max(np.abs(np.diff(vs))), (s1[0], s1[-1])


def test_boundary_layer_is_continuous_where_sign_jumps():
    from controllers import Sbsmc
    jump, (a, b) = scan_across_the_surface(Sbsmc, **G)
    assert a * b < 0 and jump > 1.9 * G["g1"]              # sign: a jump of 2 g
    smooth, _ = scan_across_the_surface(SbsmcSat, phi1=0.05, phi2=0.05, **G)
    assert smooth < 1e-3 * G["g1"]                         # sat: Lipschitz
    # and phi = 0 is SBSMC's sign exactly
    x = closed_loop(SbsmcSat, 2.0, phi1=0.0, phi2=0.0, **G)
    y = closed_loop(Sbsmc, 2.0, **G)
    np.testing.assert_array_equal(x["v"], y["v"])


def test_super_twisting_command_is_continuous_across_the_surface():
    jump, (a, b) = scan_across_the_surface(SuperTwisting, **FOLLOWER)
    assert a * b < 0 and jump < 1e-3


# -- super-twisting ---------------------------------------------------------------------

def test_super_twisting_gains_satisfy_moreno_osorio():
    for C in (0.01, 0.02, 0.5, 3.0):
        alpha, beta = super_twisting_gains(C)
        assert alpha == pytest.approx(1.5 * math.sqrt(C))
        assert beta > 3 * C + 2 * C * C / alpha ** 2


def test_super_twisting_reaches_sigma_star_zero_in_finite_time():
    # Finite time: after the reaching phase sigma* sits in the sampled STA's band,
    # which shrinks like h^2 (an asymptotic law would leave a residual independent of
    # h at a fixed time); before it, sigma* is far from 0.
    res = {}
    for h in (0.005, 0.0025):
        r = closed_loop(SuperTwisting, 40.0, h, **FOLLOWER)
        t, s = r["t"], np.hypot(r["sigma_star1"], r["sigma_star2"])
        res[h] = (np.max(s[t <= 5.0]), np.max(s[t >= 25.0]), r)
    (early1, late1, r1), (early2, late2, _) = res[0.005], res[0.0025]
    assert early1 > 0.1 and late1 < 1e-4
    assert 3.0 < late1 / late2 < 5.0                       # O(h^2)
    # continuous control: no jump larger than a few h^2 / h-scale steps
    assert np.max(np.abs(np.diff(r1["v"][r1["t"] >= 25.0]))) < 1e-3


def test_super_twisting_rejects_the_disturbed_preset_without_sbsmc_chattering():
    from orchestrator.formation.builder import preset
    from orchestrator.running.master import simulate
    out = {}
    for c in ("sbsmc", "supertwisting"):
        res = simulate(preset("disturbed", c), backend="inprocess")
        t = res.column("time")
        out[c] = (np.mean([rms(res.column(f"{f}_ctrl.{e}")) for f in "jkl"
                           for e in ("e_L", "e_Psi")]),
                  {ch: np.mean([chattering(t, res.column(f"{f}_ctrl.{ch}"))["tv_per_s"]
                                for f in "jkl"]) for ch in ("v", "omega")})
    (e_s, tv_s), (e_t, tv_t) = out["sbsmc"], out["supertwisting"]
    assert e_t < 0.5 * e_s
    assert tv_t["v"] < 0.1 * tv_s["v"] and tv_t["omega"] < tv_s["omega"]


def switching_term(cls, inputs, **params):
    """``S(sigma*)`` of a controller, as what it takes off SBSMC's law with G = 0."""
    c = cls(L_d=1.0, Psi_d=math.pi, **params)
    base = Sbsmc(L_d=1.0, Psi_d=math.pi, g1=0.0, g2=0.0,
                 **{k: v for k, v in params.items()
                    if k in {p.name for p in Sbsmc.PARAMETERS} - {"g1", "g2"}})
    for b in (c, base):
        b.initialize(0.0)
        b.set_inputs(inputs)
    o, ob = outputs(c), outputs(base)
    return ob["v"] - o["v"], ob["omega"] - o["omega"], o, c


POSE = [1.25, 0.0, 0.0, 0.3, 0.05, 0.01, 0.03, 0.2]      # off in e1, e2 and e3


def test_boundary_layer_is_g_sat_sigma_star_over_phi_per_channel():
    from controllers.smc import SbsmcSat, sat
    w1, w2, o, _ = switching_term(SbsmcSat, POSE, g1=0.02, g2=0.03, phi1=0.4, phi2=0.3)
    s1, s2 = o["sigma_star1"], o["sigma_star2"]
    assert abs(s1 / 0.4) < 1 and abs(s2 / 0.3) < 1 and s1 and s2
    assert w1 == pytest.approx(0.02 * sat(s1 / 0.4), rel=1e-9)
    assert w2 == pytest.approx(0.03 * sat(s2 / 0.3), rel=1e-9)
    w1, w2, o, _ = switching_term(SbsmcSat, POSE, g1=0.02, g2=0.03, phi1=0.0, phi2=0.0)
    assert (w1, w2) == (pytest.approx(0.02 * np.sign(o["sigma_star1"]), rel=1e-9),
                        pytest.approx(0.03 * np.sign(o["sigma_star2"]), rel=1e-9))


def test_super_twisting_gains_by_hand():
    from controllers.smc import super_twisting_gains
    a, b = super_twisting_gains(0.02)
    assert a == 1.5 * math.sqrt(0.02)
    assert b == pytest.approx(1.1 * (0.06 + 2 * 0.02 ** 2 / (2.25 * 0.02)), rel=1e-14)
    assert super_twisting_gains(0.0) == (0.0, 0.0)


def test_super_twisting_term_is_the_metric_times_nu_with_its_integrator():
    from controllers.smc import SuperTwisting, guarded_b, super_twisting_gains
    C1, C2, h = 0.05, 0.08, 0.01
    (a1, b1), (a2, b2) = super_twisting_gains(C1), super_twisting_gains(C2)

    def expected(o, c, z1, z2):
        s1, s2 = o["sigma_star1"], o["sigma_star2"]
        nu1 = -a1 * math.sqrt(abs(s1)) * np.sign(s1) + z1
        nu2 = -a2 * math.sqrt(abs(s2)) * np.sign(s2) + z2
        b, _ = guarded_b(o["e1"], c.Lambda2, c.Lambda3, c.d, c.b_min)
        m11 = 1 / c.Lambda1 ** 2 + o["e2"] ** 2 / b ** 2
        m12 = o["e2"] / b ** 2
        return -(m11 * nu1 + m12 * nu2), -(m12 * nu1 + nu2 / b ** 2)

    w1, w2, o, c = switching_term(SuperTwisting, POSE, C1=C1, C2=C2)
    assert o["sigma_star1"] and o["sigma_star2"]
    assert (w1, w2) == pytest.approx(expected(o, c, 0.0, 0.0), rel=1e-9)
    z1 = -h * b1 * np.sign(o["sigma_star1"])
    z2 = -h * b2 * np.sign(o["sigma_star2"])
    c.step(0.0, h)
    c.set_inputs(POSE)
    base = Sbsmc(L_d=1.0, Psi_d=math.pi, g1=0.0, g2=0.0)
    base.initialize(0.0)
    base.set_inputs(POSE)
    o, ob = outputs(c), outputs(base)
    assert (ob["v"] - o["v"], ob["omega"] - o["omega"]) == pytest.approx(
        expected(o, c, z1, z2), rel=1e-9)


# -- Desai's guard, the tracker's wheel bound ----------------------------------------------
def desai_at(L, **params):
    """DesaiFl with the follower straight behind the leader's axle at distance L."""
    from controllers.desai import DesaiFl
    c = DesaiFl(L_d=1.0, Psi_d=math.pi, d_l=0.0, **params)
    c.initialize(0.0)
    c.set_inputs([L, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0])
    return c


def test_desai_guard_lifts_L_below_L_min_only_and_counts_the_samples():
    c = desai_at(0.05, L_min=0.05)                   # L = L_min to the last bit: kept
    assert outputs(c)["L"] == 0.05 and outputs(c)["guard_hits"] == 0.0
    c = desai_at(0.02, L_min=0.05)
    o = outputs(c)
    assert o["guard_hits"] == 1.0
    # r2 = a_Psi Lg e_Psi + Lg omega_l - v_l sin(Psi) with Lg = L_min, Psi = pi, gamma = pi
    r1 = 1.0 * o["e_L"] + 0.3 * math.cos(o["Psi"])
    r2 = 1.0 * 0.05 * o["e_Psi"] + 0.05 * 0.1 - 0.3 * math.sin(o["Psi"])
    g = o["Psi"]
    assert o["v"] == pytest.approx(math.cos(g) * r1 - math.sin(g) * r2, rel=1e-12)
    assert o["omega"] == pytest.approx((math.sin(g) * r1 + math.cos(g) * r2) / 0.25, rel=1e-12)
    for k in range(1, 4):
        assert outputs(c)["guard_hits"] == float(k)
        c.step(0.0, 0.01)
    c.set_inputs([2.0, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0])
    assert outputs(c)["guard_hits"] == 3.0
    c.step(0.0, 0.01)
    assert outputs(c)["guard_hits"] == 3.0


def test_super_twisting_on_the_surface_of_one_channel():
    # sigma*_1 = 0 exactly (e1 = 0, off to the side) and sigma*_2 = 0 exactly (straight
    # behind, e1 off): sign(0) = 0 drops the channel's square-root term and integrator
    from controllers.smc import SuperTwisting
    # (the second case in leader mode, L_d = 0: sin(pi) is not 0 in floating point)
    for L_d, inputs, zero in ((1.0, [1.25, 0.03, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0], "sigma_star1"),
                              (0.0, [1.35, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0], "sigma_star2")):
        c = SuperTwisting(L_d=L_d, Psi_d=math.pi)
        c.initialize(0.0)
        c.set_inputs(inputs)
        o = outputs(c)
        assert o[zero] == 0.0
        c.step(0.0, 0.01)
        assert (c.z1 if zero == "sigma_star1" else c.z2) == 0.0
