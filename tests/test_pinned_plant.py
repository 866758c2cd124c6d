"""The dynamic plant pinned on short runs with closed-form answers, fast enough for the
mutation loop (the energy and saturation runs of test_dynamic.py take a minute there):
each channel's first-order solution, the motors' steady state, the energy balance in
every mode, the saturation, the outputs and the pose step (plant/dynamic.py)."""
import math

import pytest

from plant.dynamic import TURTLEBOT3_BURGER as BURGER
from plant.dynamic import WmrDynamicPlant, wheel_speeds
from plant.wmr import zoh_step

NAMES = [o.name for o in WmrDynamicPlant.OUTPUTS]


def outputs(p):
    return dict(zip(NAMES, p.outputs()))


def run(p, inputs, h, n):
    p.initialize(0.0)
    p.set_inputs(inputs)
    for k in range(n):
        p.step(k * h, h)
    return outputs(p)


def test_wheel_speeds_by_hand():
    assert wheel_speeds(0.3, 2.0, 0.05, 0.1) == pytest.approx((10.0, 2.0), rel=1e-15)


def test_the_start_is_the_initial_state_at_rest_of_the_motors():
    p = WmrDynamicPlant(x0=1.0, y0=-2.0, theta0=0.5, v0=0.2, omega0=-0.4, motor=1.0)
    p.initialize(0.0)
    o = outputs(p)
    assert (o["x"], o["y"], o["theta"], o["v"], o["omega"]) == (1.0, -2.0, 0.5, 0.2, -0.4)
    assert [o[k] for k in NAMES[5:11]] == [0.0] * 6
    assert o["energy"] == pytest.approx(0.5 * BURGER["m"] * 0.04 + 0.5 * BURGER["I"] * 0.16,
                                        rel=1e-15)
    assert (o["work"], o["loss"]) == (0.0, 0.0)


@pytest.mark.parametrize("c_f", [0.0, 0.05])
def test_torque_channels_follow_their_first_order_solution(c_f):
    m, I, r, b = 1.2, 5e-3, 0.04, 0.09
    tR, tL, h, n = 0.3, -0.1, 0.02, 7
    v0, w0 = 0.1, -0.5
    p = WmrDynamicPlant(m=m, I=I, r=r, b=b, c_f=c_f, v0=v0, omega0=w0)
    o = run(p, [tR, tL, 9.0, 9.0, 0.0, 0.0, 0.0, 0.0], h, n)
    t = n * h
    for g, J, x0, tau, got in ((1.0, m, v0, tR + tL, o["v"]), (b, I, w0, tR - tL, o["omega"])):
        fr = -2.0 * c_f * g * g / (J * r * r)
        drive = g * tau / (J * r)
        want = x0 + drive * t if fr == 0.0 else (
            -drive / fr + (x0 + drive / fr) * math.exp(fr * t))
        assert got == pytest.approx(want, rel=1e-12)
    assert (o["torque_R"], o["torque_L"]) == (tR, tL)
    assert [o[k] for k in ("current_R", "current_L", "voltage_R", "voltage_L")] == [0.0] * 4


def test_the_pose_moves_at_the_steps_mean_velocities_with_the_disturbances():
    m, I, r, b, d, h = 1.0, 4e-3, 0.033, 0.08, 0.2, 0.05
    p = WmrDynamicPlant(m=m, I=I, r=r, b=b, c_f=0.0, d=d, x0=0.5, y0=0.25, theta0=0.3,
                        v0=0.2, omega0=0.1)
    p.initialize(0.0)
    inputs = [0.02, -0.01, 0.0, 0.0, 0.03, -0.02, 0.01, 0.05]
    p.set_inputs(inputs)
    p.step(0.0, h)
    a_v, a_w = 0.01 / (m * r), b * 0.03 / (I * r)
    want = zoh_step((0.5, 0.25, 0.3), 0.2 + 0.5 * a_v * h, 0.1 + 0.5 * a_w * h, d, h,
                    0.03, -0.02, 0.01, 0.05)
    o = outputs(p)
    assert (o["x"], o["y"], o["theta"]) == pytest.approx(want, rel=1e-12)


def motor_plant(**kw):
    return WmrDynamicPlant(motor=1.0, **kw)


@pytest.mark.parametrize("L", [0.0, 1e-3])
def test_motors_settle_where_the_drive_torque_meets_the_friction(L):
    R, k, N, c_f, r, b = 8.0, 4e-3, 250.0, 0.1, 0.033, 0.08
    kN = k * N
    uR, uL = 6.0, 2.0
    p = motor_plant(R=R, L=L, k=k, N=N, c_f=c_f, r=r, b=b)
    o = run(p, [9.0, 9.0, uR, uL, 0.0, 0.0, 0.0, 0.0], 0.5, 40)
    # per channel: kN i = c_f (2 g x / r) and u = R i + kN 2 g x / r
    for g, u, got in ((1.0, uR + uL, o["v"]), (b, uR - uL, o["omega"])):
        assert got == pytest.approx(u * r / (2 * g * (R * c_f / kN + kN)), rel=1e-9)
    oR, oL = wheel_speeds(o["v"], o["omega"], r, b)
    for u, w, cur, tq in ((uR, oR, o["current_R"], o["torque_R"]),
                          (uL, oL, o["current_L"], o["torque_L"])):
        assert cur == pytest.approx((u - kN * w) / R, rel=1e-9)
        assert tq == pytest.approx(kN * cur, rel=1e-12)
        assert tq == pytest.approx(c_f * w, rel=1e-9)
    assert (o["voltage_R"], o["voltage_L"]) == (uR, uL)


def test_without_inductance_the_current_follows_the_voltage_at_once():
    R, k, N, r, b, m, I = 8.0, 4e-3, 250.0, 0.033, 0.08, 1.0, 4e-3
    kN = k * N
    p = motor_plant(R=R, L=0.0, k=k, N=N, c_f=0.0, r=r, b=b, m=m, I=I)
    h, n = 0.01, 3
    o = run(p, [0.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0], h, n)
    for g, J, u, got in ((1.0, m, 4.0, o["v"]), (b, I, 2.0, o["omega"])):
        a = -2.0 * g * g * kN * kN / (J * r * r * R)
        beta = g * kN / (J * r * R)
        assert got == pytest.approx(-beta * u / a * (1.0 - math.exp(a * n * h)), rel=1e-12)
    oR, oL = wheel_speeds(o["v"], o["omega"], r, b)
    assert o["current_R"] == pytest.approx((3.0 - kN * oR) / R, rel=1e-12)
    assert o["current_L"] == pytest.approx((1.0 - kN * oL) / R, rel=1e-12)


@pytest.mark.parametrize("params", [
    dict(motor=0.0, c_f=0.07),
    dict(motor=1.0, L=2e-3, c_f=0.07),
    dict(motor=1.0, L=0.0, c_f=0.07),
    dict(motor=1.0, L=2e-3, c_f=0.0),
], ids=["torques", "motors", "motors-no-L", "motors-no-friction"])
def test_energy_balance_over_a_short_run_in_every_mode(params):
    m, I, L = 1.3, 6e-3, params.get("L", 0.0)
    p = WmrDynamicPlant(m=m, I=I, v0=0.05, omega0=0.2, **params)
    p.initialize(0.0)
    e0 = outputs(p)["energy"]
    h = 0.004
    for k in range(60):
        u = (0.4 - 0.01 * k, -0.2 + 0.02 * k)
        p.set_inputs([*u, 3.0 * u[0] * 10, -5.0 * u[1] * 10, 0.0, 0.0, 0.0, 0.0])
        p.step(k * h, h)
        o = outputs(p)
        energy = (0.5 * m * o["v"] ** 2 + 0.5 * I * o["omega"] ** 2
                  + 0.5 * L * (o["current_R"] ** 2 + o["current_L"] ** 2))
        assert o["energy"] == pytest.approx(energy, rel=1e-12)
        assert o["energy"] - e0 == pytest.approx(o["work"] - o["loss"], rel=1e-9, abs=1e-12)
    assert o["work"] != 0.0
    assert (o["loss"] > 0.0) == (params["c_f"] > 0.0 or params["motor"] == 1.0)


def test_work_is_the_input_power_integrated():
    # torques held, no friction: work = tau_s v_mean h / r ... summed as sum tau omega_wheel
    m, I, r, b = 1.0, 4e-3, 0.033, 0.08
    p = WmrDynamicPlant(m=m, I=I, r=r, b=b, c_f=0.0)
    tR, tL, h = 0.2, 0.1, 0.1
    o = run(p, [tR, tL, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], h, 1)
    oR, oL = wheel_speeds(o["v"], o["omega"], r, b)
    # the wheel speeds grow linearly from 0: the mean is half the final one
    assert o["work"] == pytest.approx(h * (tR * oR + tL * oL) / 2, rel=1e-12)
    assert o["loss"] == 0.0


@pytest.mark.parametrize("motor,names,limit", [(0.0, ("tau_R", "tau_L"), "tau_max"),
                                               (1.0, ("u_R", "u_L"), "u_max")])
def test_saturation_below_one_clips_too(motor, names, limit):
    p = WmrDynamicPlant(motor=motor, **{limit: 0.25})
    p.initialize(0.0)
    p.set_input(names[0], 0.5)
    p.set_input(names[1], -0.75)
    p.step(0.0, 0.01)
    o = outputs(p)
    applied = (o["torque_R"], o["torque_L"]) if motor == 0.0 else (o["voltage_R"], o["voltage_L"])
    assert applied == (0.25, -0.25)


@pytest.mark.parametrize("motor,names,limit", [(0.0, ("tau_R", "tau_L"), "tau_max"),
                                               (1.0, ("u_R", "u_L"), "u_max")])
def test_saturation_clips_each_input_to_its_limit_keeping_the_sign(motor, names, limit):
    p = WmrDynamicPlant(motor=motor, **{limit: 1.5})
    p.initialize(0.0)
    p.set_input(names[0], 5.0)
    p.set_input(names[1], -4.0)
    p.step(0.0, 0.01)
    o = outputs(p)
    applied = (o["torque_R"], o["torque_L"]) if motor == 0.0 else (o["voltage_R"], o["voltage_L"])
    assert applied == (1.5, -1.5)
    p.set_input(names[0], 1.5)
    p.set_input(names[1], -0.5)
    p.step(0.01, 0.01)
    o = outputs(p)
    applied = (o["torque_R"], o["torque_L"]) if motor == 0.0 else (o["voltage_R"], o["voltage_L"])
    assert applied == (1.5, -0.5)
    free = WmrDynamicPlant(motor=motor)            # 0 = no limit
    free.initialize(0.0)
    free.set_input(names[0], 50.0)
    free.step(0.0, 0.01)
    o = outputs(free)
    assert (o["torque_R"] if motor == 0.0 else o["voltage_R"]) == 50.0


def test_a_new_step_size_gets_new_operators():
    a = WmrDynamicPlant(c_f=0.05)
    a.initialize(0.0)
    a.set_inputs([0.2, 0.1, 0, 0, 0, 0, 0, 0])
    a.step(0.0, 0.01)
    a.step(0.01, 0.03)
    b = WmrDynamicPlant(c_f=0.05)
    b.initialize(0.0)
    b.set_inputs([0.2, 0.1, 0, 0, 0, 0, 0, 0])
    b.step(0.0, 0.01)
    for k in range(3):
        b.step(0.01 + 0.01 * k, 0.01)
    assert outputs(a)["v"] == pytest.approx(outputs(b)["v"], rel=1e-12)


# -- the kinematic plant and the exact step --------------------------------------------
def test_axle_point_is_d_behind_the_look_ahead_point():
    from plant.wmr import axle_point
    assert axle_point((1.0, 2.0, math.pi / 6), 0.5) == pytest.approx(
        (1.0 - 0.5 * math.sqrt(3) / 2, 2.0 - 0.25), rel=1e-15)


@pytest.mark.parametrize("z", [1e-7, 5e-7, 9.99e-7, -3e-7])
def test_sinc_near_zero_is_sin_z_over_z_to_the_last_bit(z):
    from plant.wmr import sinc
    assert abs(sinc(z) - math.sin(z) / z) <= 2.3e-16
    assert sinc(z) < 1.0


def test_the_kinematic_plant_adds_every_disturbance_in_its_place():
    from plant import WmrPlant
    p = WmrPlant(d=0.3, x0=0.5, y0=-0.5, theta0=0.2, v_max=1.0, omega_max=1.0)
    p.initialize(0.0)
    p.set_inputs([0.4, 0.3, 0.05, -0.02, 0.03, 0.07])
    p.step(0.0, 0.1)
    want = zoh_step((0.5, -0.5, 0.2), 0.4, 0.3, 0.3, 0.1, 0.05, -0.02, 0.03, 0.07)
    assert p.outputs() == pytest.approx(want, rel=1e-15)


def test_step_operators_of_a_zero_matrix_are_the_identity_and_h():
    from plant.linear import step_operators
    phi, psi, (g,) = step_operators([[0.0, 0.0], [0.0, 0.0]], [[[1.0, 0.0], [0.0, 2.0]]], 0.3)
    assert phi == [[1.0, 0.0], [0.0, 1.0]]
    assert sum(psi, []) == pytest.approx([0.3, 0.0, 0.0, 0.3], rel=1e-15)
    assert sum(g, []) == pytest.approx([0.3, 0.0, 0.0, 0.6], rel=1e-14)


@pytest.mark.parametrize("a,h", [(-2.0, 1e-6), (-2.0, 1e-3), (3.0, 0.01), (-4000.0, 0.005),
                                 (-1.2, 1.0)])
def test_step_operators_of_a_scalar_are_its_exponential_and_integrals(a, h):
    from plant.linear import step_operators
    phi, psi, (g,) = step_operators([[a]], [[[1.0]]], h)
    e = math.exp(a * h)
    assert phi[0][0] == pytest.approx(e, rel=1e-14)
    assert psi[0][0] == pytest.approx(math.expm1(a * h) / a, rel=1e-13)
    assert g[0][0] == pytest.approx(math.expm1(2 * a * h) / (2 * a), rel=1e-12)


@pytest.mark.parametrize("a,tol", [(-1.5, 2e-15), (-3.0, 2e-15), (-4.0, 2e-15), (1.5, 2e-15),
                                   (2.9, 2e-15), (-24.0, 2e-14)])
def test_step_operators_are_exact_to_a_few_ulps_where_a_bare_series_is_not(a, tol):
    # |A| h from 1.5 to 24: a Taylor series taken over the whole step (or a step halved
    # too few times) loses 5 to 100 ulps here; the scaled series keeps to a few
    from plant.linear import step_operators
    phi, _, _ = step_operators([[a]], [], 1.0)
    assert abs(phi[0][0] / math.exp(a) - 1.0) <= tol


def test_steps_share_their_operators_only_within_round_off():
    # the same step size to 1e-12 (the master's round-off) reuses the operators: the
    # second step equals one of exactly h; one longer by 1e-6 gets its own
    def two_steps(h2):
        p = WmrDynamicPlant(c_f=0.05)
        p.initialize(0.0)
        p.set_inputs([0.2, 0.1, 0, 0, 0, 0, 0, 0])
        p.step(0.0, 0.01)
        p.step(0.01, h2)
        return outputs(p)
    same = two_steps(0.01)
    assert two_steps(0.01 * (1 + 1e-12)) == same
    longer = two_steps(0.01 * (1 + 1e-6))
    assert longer["v"] != same["v"] and longer["v"] == pytest.approx(same["v"], rel=1e-5)
