"""The step-schedule disturbance and its two readings of eq. (45)."""
import pytest

from blocks import ParameterError
from controllers import DISTURBANCE_PRESETS, StepDisturbance, schedule_parameters


def run(preset, h=0.005, T=160.0):
    d = StepDisturbance(**schedule_parameters(DISTURBANCE_PRESETS[preset]))
    d.initialize(0.0)
    out = []
    for k in range(int(round(T / h)) + 1):
        out.append(d.outputs()[0])
        d.step(k * h, h)
    return out


def test_three_pulse_reading():
    rho = run("three-pulses")
    at = lambda t: rho[int(round(t / 0.005))]
    assert at(11.995) == 0.0 and at(12.0) == 0.03 and at(36.995) == 0.03
    assert abs(at(37.0)) < 1e-15 and at(75.0) == -0.05 and abs(at(85.0)) < 1e-15
    assert at(95.0) == pytest.approx(0.05) and abs(at(150.0)) < 1e-15


def test_as_printed_reading_settles_at_minus_065():
    assert run("as-printed")[-1] == pytest.approx(-0.65)


def test_step_is_on_at_its_time_despite_rounding():
    d = StepDisturbance(t_1=0.3, a_1=1.0)
    d.initialize(0.0)
    d.step(0.1 + 0.1, 0.1)       # 0.30000000000000004 vs 0.3 - both sides of rounding
    assert d.outputs()[0] == 1.0
    d = StepDisturbance(t_1=0.30000000000000004, a_1=1.0)
    d.initialize(0.0)
    d.step(0.2, 0.09999999999999998)
    assert d.outputs()[0] == 1.0


def test_malformed_schedule_is_refused():
    d = StepDisturbance(name="disturbance", t_1=50.0, a_1=0.1, t_2=20.0, a_2=0.1)
    with pytest.raises(ParameterError, match="disturbance: malformed schedule: step 2 at t_2 = 20.0"):
        d.initialize(0.0)
    with pytest.raises(ParameterError, match="at most 8 steps"):
        schedule_parameters([(float(k), 0.1) for k in range(9)])


# -- the disturbance's schedule ---------------------------------------------------------
def test_schedule_parameters_fill_all_eight_slots_and_zero_the_rest():
    from controllers.disturbance import SLOTS, schedule_parameters
    eight_steps = [(float(k), 0.01 * (k + 1)) for k in range(SLOTS)]
    p = schedule_parameters(eight_steps, rho0=0.5)
    assert p["rho0"] == 0.5 and p["t_8"] == 7.0 and p["a_8"] == 0.08
    p = schedule_parameters([(3.0, 0.2)])
    assert p == {"rho0": 0.0, "t_1": 3.0, "a_1": 0.2,
                 **{f"{k}_{n}": 0.0 for n in range(2, SLOTS + 1) for k in ("t", "a")}}
    with pytest.raises(Exception, match=r"^disturbance: a schedule holds at most 8 steps, got 9; "
                                        r"merge steps at the same time$"):
        schedule_parameters([(float(k), 0.1) for k in range(9)])
    with pytest.raises(Exception, match=r"^d2: a schedule holds at most 8 steps, got 9;"):
        schedule_parameters([(float(k), 0.1) for k in range(9)], block="d2")


def test_every_slot_of_the_schedule_counts_and_is_checked():
    from blocks import ParameterError
    from controllers.disturbance import StepDisturbance, schedule_parameters
    steps = [(float(k), 0.5 ** k) for k in range(8)]
    d = StepDisturbance(**schedule_parameters(steps))
    assert d.steps() == steps
    d.initialize(0.0)
    d.step(7.0, 1.0)
    assert d.outputs()[0] == sum(a for _, a in steps)
    # the 8th step out of order, after an unused slot in the middle
    bad = dict(t_1=1.0, a_1=0.1, t_2=0.0, a_2=0.0, t_3=2.0, a_3=0.1, t_8=1.5, a_8=0.1)
    with pytest.raises(ParameterError, match=r"step 8 at t_8 = 1.5 s comes before the "
                                             r"previous step at 2.0 s; list the steps in "
                                             r"time order$"):
        StepDisturbance(name="dist", **bad).initialize(0.0)
    bad = dict(t_1=5.0, a_1=0.1, t_2=9.0, a_2=0.0, t_3=1.0, a_3=0.1)
    with pytest.raises(ParameterError, match="step 3 at t_3 = 1.0 s"):
        StepDisturbance(name="dist", **bad).initialize(0.0)
    # two steps at the same time are in order
    same = StepDisturbance(t_1=2.0, a_1=0.1, t_2=2.0, a_2=0.2)
    same.initialize(0.0)
    same.step(2.0, 1.0)
    assert same.outputs()[0] == pytest.approx(0.3)
