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
