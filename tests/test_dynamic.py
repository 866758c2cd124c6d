"""Robot dynamics: energy balance, saturation, and the fast-tracker limit."""
import math

import numpy as np
import pytest

from blocks import ParameterError
from controllers.tracker import VelocityTracker, turning_first
from orchestrator.formation.files import load_preset
from orchestrator.running.master import simulate
from plant.dynamic import TURTLEBOT3_BURGER, WmrDynamicPlant, wheel_speeds
from plant.linear import step_operators

ROBOTS = ("i", "j", "k", "l")


def run(name, stop, **changes):
    net = load_preset(name)
    net.experiment.stop = stop
    for inst, params in changes.items():
        net.blocks[inst].parameters.update(params)
    return net, simulate(net, backend="inprocess", on_limit="flag")


def test_step_operators_match_a_fine_integration():
    # a stiff armature channel: w = (v, i, u), R/L = 8571 1/s
    A = [[0.0, 40.0, 0.0], [-500.0, -8571.0, 1000.0], [0.0, 0.0, 0.0]]
    Q = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]
    h, w0 = 0.005, np.array([0.1, -0.2, 3.0])
    phi, psi, (g,) = step_operators(A, [Q], h)
    # reference: RK4 at 1e-7 s (stable: 8571 * 1e-7 << 2.8)
    An, n = np.array(A), 50_000
    dt, w, integral, quad = h / n, w0.copy(), np.zeros(3), 0.0
    f = lambda x: An @ x
    for _ in range(n):
        k1 = f(w); k2 = f(w + dt / 2 * k1); k3 = f(w + dt / 2 * k2); k4 = f(w + dt * k3)
        w_next = w + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        integral += dt / 2 * (w + w_next)
        quad += dt / 2 * (w[1] ** 2 + w_next[1] ** 2)
        w = w_next
    assert np.allclose(np.array(phi) @ w0, w, rtol=1e-9, atol=1e-12)
    assert np.allclose(np.array(psi) @ w0, integral, rtol=1e-7, atol=1e-12)
    assert float(w0 @ np.array(g) @ w0) == pytest.approx(quad, rel=1e-7)


@pytest.mark.parametrize("name", ["dynamic", "dynamic-saturated"])
def test_energy_balance_of_the_plant_holds_over_a_run(name):
    net, r = run(name, 10.0)
    for q in ROBOTS:
        energy, work, loss = (r.column(f"{q}.{c}") for c in ("energy", "work", "loss"))
        scale = max(np.max(np.abs(work)), np.max(loss), 1e-12)
        assert np.max(np.abs((energy - energy[0]) - (work - loss))) < 1e-9 * scale
        assert np.all(np.diff(loss) >= -1e-15)        # dissipation only dissipates
        if name == "dynamic":                          # torque sources, no friction
            assert np.all(loss == 0.0)
        else:
            assert loss[-1] > 0.1 * work[-1] > 0      # armatures and gears heat up


def test_torque_work_recomputed_from_the_rows_alone():
    # torque mode without friction: tau is held over a step and v, omega are linear in
    # it, so the trapezoid of tau * omega_wheel over the rows is the exact work
    net, r = run("dynamic", 10.0)
    p = net.blocks["j"].parameters
    h = net.experiment.step
    w_R, w_L = wheel_speeds(r.column("j.v"), r.column("j.omega"), p["r"], p["b"])
    tau_R, tau_L = r.column("j.torque_R")[1:], r.column("j.torque_L")[1:]
    work = np.cumsum(h * (tau_R * (w_R[1:] + w_R[:-1]) / 2 + tau_L * (w_L[1:] + w_L[:-1]) / 2))
    assert p["c_f"] == 0.0
    assert np.allclose(work, r.column("j.work")[1:], rtol=1e-9, atol=1e-12)
    kinetic = 0.5 * p["m"] * r.column("j.v") ** 2 + 0.5 * p["I"] * r.column("j.omega") ** 2
    assert np.allclose(kinetic, r.column("j.energy"), rtol=1e-12, atol=1e-15)


def test_voltage_saturation_is_never_exceeded():
    # trackers without their own bound: the plant's clip does all the limiting
    changes = {f"{q}_track": {"u_max": 0.0} for q in ROBOTS}
    net, r = run("dynamic-saturated", 10.0, **changes)
    for q in ROBOTS:
        u_max = net.blocks[q].parameters["u_max"]
        applied = np.maximum(np.abs(r.column(f"{q}.voltage_R")), np.abs(r.column(f"{q}.voltage_L")))
        asked = np.maximum(np.abs(r.column(f"{q}_track.u_R")), np.abs(r.column(f"{q}_track.u_L")))
        assert np.max(applied) <= u_max
        assert np.max(asked) > u_max           # the limit was active
        assert np.max(applied) == u_max


def test_torque_saturation_is_never_exceeded():
    changes = {q: {"tau_max": 0.005} for q in ROBOTS}
    net, r = run("dynamic", 10.0, **changes)
    for q in ROBOTS:
        applied = np.maximum(np.abs(r.column(f"{q}.torque_R")), np.abs(r.column(f"{q}.torque_L")))
        asked = np.maximum(np.abs(r.column(f"{q}_track.tau_R")), np.abs(r.column(f"{q}_track.tau_L")))
        assert np.max(applied) <= 0.005 < np.max(asked)


def test_tracker_bound_keeps_the_turn_first():
    assert turning_first(14.0, 6.0, 12.0) == (12.0, 4.0)      # same difference, less speed
    assert turning_first(30.0, -30.0, 12.0) == (12.0, -12.0)
    assert turning_first(3.0, 1.0, 12.0) == (3.0, 1.0)
    assert turning_first(3.0, 1.0, 0.0) == (3.0, 1.0)


def test_a_very_fast_tracker_approaches_the_kinematic_run_within_the_stated_bound():
    # The velocity loops are first-order lags of rate K: the displacement they lose is
    # int (v_c - v) dt = (v(t) - v(0)) / K, so the look-ahead point (which moves with
    # v and d omega) lags by at most (max |v_c| + d max |omega_c|) / K. The bound
    # stated in docs/beyond.md: max_t |p_dyn - p_kin| <= (max|v_c| + d max|omega_c|) / K.
    stop = 10.0                                     # the lag is largest at the start
    _, kin = run("kinematic", stop)
    v_max = max(np.max(np.abs(kin.column(f"{q}_ctrl.v"))) for q in ROBOTS)
    w_max = max(np.max(np.abs(kin.column(f"{q}_ctrl.omega"))) for q in ROBOTS)
    errors = {}
    for K in (20.0, 80.0):
        _, dyn = run("dynamic", stop, **{f"{q}_track": {"k_v": K, "k_omega": K} for q in ROBOTS})
        errors[K] = max(np.max(np.hypot(dyn.column(f"{q}.x") - kin.column(f"{q}.x"),
                                        dyn.column(f"{q}.y") - kin.column(f"{q}.y")))
                        for q in ROBOTS)
        assert errors[K] <= (v_max + 0.25 * w_max) / K
    assert errors[80.0] < errors[20.0] / 3          # O(1/K)
    assert errors[80.0] < 0.05


def test_dynamic_plant_refuses_bad_parameters_naming_them():
    with pytest.raises(ParameterError, match="motor = 2.0"):
        WmrDynamicPlant(name="j", motor=2.0).initialize(0.0)
    with pytest.raises(ParameterError, match="c_f = -0.1"):
        WmrDynamicPlant(name="j", c_f=-0.1).initialize(0.0)
    with pytest.raises(ParameterError, match="m = 0.0"):
        WmrDynamicPlant(name="j", m=0.0).initialize(0.0)


def test_coasting_robot_keeps_its_velocity_and_the_burger_no_load_speed():
    # with friction, a free robot's velocities decay at 2 c_f g^2 / (J r^2)
    p = WmrDynamicPlant(v0=0.2, omega0=0.5)
    p.initialize(0.0)
    for k in range(4):
        p.step(k * 0.005, 0.005)
    b = TURTLEBOT3_BURGER
    assert p.output("v") == pytest.approx(0.2 * math.exp(-2 * b["c_f"] * 0.02 / (b["m"] * b["r"] ** 2)), rel=1e-12)
    assert p.output("omega") == pytest.approx(
        0.5 * math.exp(-2 * b["c_f"] * b["b"] ** 2 * 0.02 / (b["I"] * b["r"] ** 2)), rel=1e-12)
    p = WmrDynamicPlant(v0=0.2, omega0=0.5, c_f=0.0)
    p.initialize(0.0)
    for k in range(200):
        p.step(k * 0.005, 0.005)
    out = dict(zip([o.name for o in p.OUTPUTS], p.outputs()))
    assert out["v"] == 0.2 and out["omega"] == 0.5
    assert out["theta"] == pytest.approx(0.5, rel=1e-12)
    assert out["energy"] == pytest.approx(0.5 * 0.04 + 0.5 * 0.25 * p.I, rel=1e-12)
    # full voltage on both motors: the wheels settle at the XL430's 61 rpm no-load
    # speed, u / (k N + R c_f / (k N)), and the stalled motor gives its 1.5 N m
    p = WmrDynamicPlant(motor=1.0)
    p.initialize(0.0)
    p.set_inputs([0.0, 0.0, 12.0, 12.0])
    for k in range(4000):
        p.step(k * 0.005, 0.005)
    b = TURTLEBOT3_BURGER
    kN = b["k"] * b["N"]
    assert p.output("v") / b["r"] == pytest.approx(12.0 / (kN + b["R"] * b["c_f"] / kN), rel=1e-9)
    assert p.output("v") / b["r"] == pytest.approx(61 * 2 * math.pi / 60, rel=1e-4)
    assert p.output("v") == pytest.approx(0.211, abs=1e-3)
    assert kN * 12.0 / b["R"] == pytest.approx(1.5, rel=1e-4)


def test_tracker_voltage_gives_the_torque_it_asks_for_in_steady_state():
    t = VelocityTracker(k_v=10.0)
    t.initialize(0.0)
    t.set_inputs([0.2, 0.1, 0.15, 0.05])
    tau_R, tau_L, u_R, u_L = t.outputs()
    b = TURTLEBOT3_BURGER
    w_R, w_L = wheel_speeds(0.15, 0.05, b["r"], b["b"])
    kN = b["k"] * b["N"]
    assert kN * (u_R - kN * w_R) / b["R"] == pytest.approx(tau_R, rel=1e-12)
    assert kN * (u_L - kN * w_L) / b["R"] == pytest.approx(tau_L, rel=1e-12)
    # and the torque minus the friction gives the body its accelerations
    F = (tau_R + tau_L - b["c_f"] * (w_R + w_L)) / b["r"]
    T = b["b"] * (tau_R - tau_L - b["c_f"] * (w_R - w_L)) / b["r"]
    assert F == pytest.approx(b["m"] * 10.0 * (0.2 - 0.15), rel=1e-12)
    assert T == pytest.approx(b["I"] * 20.0 * (0.1 - 0.05), rel=1e-12)


def test_steps_that_differ_by_round_off_share_the_step_operators(monkeypatch):
    # the master steps by t_k+1 - t_k, which jitters by round-off around h; each
    # recomputation is a matrix exponential per channel, so it must happen once per h
    import plant.dynamic as dyn
    calls = []

    def counting(A, qs, h):
        calls.append(h)
        return step_operators(A, qs, h)

    monkeypatch.setattr(dyn, "step_operators", counting)
    p = WmrDynamicPlant(motor=1.0)
    p.initialize(0.0)
    p.set_inputs([0.0, 0.0, 6.0, 5.0])
    h = 0.005
    steps = [(k + 1) * h - k * h for k in range(2000, 2400)]
    assert len(set(steps)) > 1                       # the jitter is there
    for k, hk in enumerate(steps):
        p.step((2000 + k) * h, hk)
    assert len(calls) == 2                           # two channels, once
    # a really different step recomputes them, and exactly
    p.step(0.0, 0.01)
    assert calls[2:] == [0.01, 0.01]
    # and the shared operators give the exact step's numbers to round-off
    q = WmrDynamicPlant(motor=1.0)
    q.initialize(0.0)
    q.set_inputs([0.0, 0.0, 6.0, 5.0])
    monkeypatch.setattr(dyn, "step_operators", step_operators)
    r = WmrDynamicPlant(motor=1.0)
    r.initialize(0.0)
    r.set_inputs([0.0, 0.0, 6.0, 5.0])
    for k, hk in enumerate(steps):
        q.step((2000 + k) * h, hk)
        r.step((2000 + k) * h, h)
    for name in ("x", "y", "theta", "v", "omega", "current_R", "energy", "work", "loss"):
        assert q.output(name) == pytest.approx(r.output(name), rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("right,left,limit,want", [
    (0.8, -0.3, 0.5, (0.5, -0.5)),      # half 0.55 clipped to 0.5, no room for the mean
    (0.9, 0.5, 0.75, (0.75, 0.35)),     # half 0.2 kept, mean 0.7 clipped to 0.55
    (-0.9, -0.5, 0.75, (-0.75, -0.35)),
    (-0.2, -0.9, 0.5, (0.2, -0.5)),     # half 0.35, mean -0.55 clipped to -0.15
    (3.0, 1.0, 2.0, (2.0, 0.0)),
    (0.4, -0.2, 0.5, (0.4, -0.2)),      # within the limit: unchanged
    (7.0, -9.0, 0.0, (7.0, -9.0)),      # no limit
])
def test_turning_first_clips_the_half_difference_then_the_mean(right, left, limit, want):
    from controllers.tracker import turning_first
    assert turning_first(right, left, limit) == pytest.approx(want, abs=1e-15)


def test_a_wheel_pair_at_the_limit_is_returned_bit_for_bit():
    from controllers.tracker import turning_first
    rng = np.random.default_rng(3)
    for _ in range(200):
        limit = float(rng.uniform(0.1, 3.0))
        other = float(rng.uniform(-limit, limit))
        for pair in ((limit, other), (other, -limit)):
            assert turning_first(*pair, limit) == pair
