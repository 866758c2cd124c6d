"""The O(1) fuzzy system against eq. (36) evaluated over all seven sets."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.fuzzy import TABLE1_OMEGA, TABLE1_V, FuzzySystem, evaluate_direct

TABLES = {"v": TABLE1_V, "omega": TABLE1_OMEGA}


def dense(lo=-1.0, hi=1.0, n=20001):
    return [lo + (hi - lo) * k / (n - 1) for k in range(n)]


@pytest.mark.parametrize("channel", TABLES)
def test_fast_equals_direct_everywhere_with_adapted_consequents(channel):
    f = FuzzySystem(TABLES[channel])
    f.theta = [t + 0.01 * k * (-1) ** k for k, t in enumerate(f.theta)]  # not the peaks
    points = dense() + [abc[1] for abc in f.sets] + [0.5, 0.5 + 1e-12, 0.33 - 1e-12]
    for s in points:
        fast, m, wa, wb = f.evaluate(s)
        direct, psi = evaluate_direct(s, f.sets, f.theta)
        assert fast == pytest.approx(direct, abs=1e-14)
        expected = [0.0] * 7
        expected[m] += wa
        if wb:
            expected[m + 1] += wb
        assert expected == pytest.approx(psi, abs=1e-14)


@settings(max_examples=300)
@given(st.floats(-5, 5, allow_nan=False), st.sampled_from(sorted(TABLES)))
def test_fast_equals_direct_random_points(s, channel):
    f = FuzzySystem(TABLES[channel])
    assert f.evaluate(s)[0] == pytest.approx(evaluate_direct(s, f.sets, f.theta)[0], abs=1e-14)


def test_pb_segment_of_v_is_not_complementary():
    f = FuzzySystem(TABLE1_V)
    # On [0.33, 0.5] the weights are a ratio, not linear interpolation of the peaks ...
    s = 0.4
    linear = 0.33 + (s - 0.33) / (0.55 - 0.33) * (0.55 - 0.33)
    mu_pm, mu_pb = (0.5 - s) / 0.17, (s - 0.33) / 0.22
    ratio = (0.33 * mu_pm + 0.55 * mu_pb) / (mu_pm + mu_pb)
    assert f.evaluate(s)[0] == pytest.approx(ratio, abs=1e-15)
    assert abs(ratio - linear) > 1e-3
    # ... and on [0.5, 0.55] only PB is active.
    for s in (0.5, 0.52, 0.549):
        _, m, wa, wb = f.evaluate(s)
        assert (m, wa, wb) == (5, 0.0, 1.0)
        assert f.evaluate(s)[0] == 0.55


@pytest.mark.parametrize("channel", TABLES)
def test_shoulders_are_constant(channel):
    f = FuzzySystem(TABLES[channel])
    lo, hi = f.peaks[0], f.peaks[-1]
    for s in (lo, lo - 0.1, lo - 10.0, -math.inf):
        assert f.evaluate(s)[0] == f.theta[0]
    for s in (hi, hi + 0.1, hi + 10.0, math.inf):
        assert f.evaluate(s)[0] == f.theta[-1]


def test_complementary_pairs_interpolate_linearly():
    f = FuzzySystem(TABLE1_OMEGA)
    for s in dense(-0.7, 0.7, 1401):
        assert f.evaluate(s)[0] == pytest.approx(s, abs=1e-12)   # theta = peaks


@pytest.mark.parametrize("s", [-2.0, -0.4, -0.1, 0.0, 0.05, 0.2, 0.45, 0.52, 3.0])
def test_adaptation_moves_only_active_sets(s):
    f = FuzzySystem(TABLE1_V)
    before = list(f.theta)
    _, psi = evaluate_direct(s, f.sets, f.theta)
    f.adapt(s, 0.005 * 2.0)
    for k, (b, a) in enumerate(zip(before, f.theta)):
        assert a == pytest.approx(b + 0.01 * s * psi[k], abs=1e-16)
        if psi[k] == 0.0:
            assert a == b


def test_overlapping_more_than_two_sets_is_refused():
    with pytest.raises(ValueError, match="right base"):
        FuzzySystem([(-math.inf, -1, 0.5), (-1, 0, 1), (0, 1, math.inf)])


# -- the fuzzy sets -----------------------------------------------------------------------
def test_shoulders_are_one_on_their_infinite_side():
    from controllers.fuzzy import membership
    assert membership(-10.0, -math.inf, -0.5, -0.33) == 1.0
    assert membership(10.0, 0.33, 0.55, math.inf) == 1.0
    assert membership(0.44, 0.33, 0.55, math.inf) == pytest.approx(0.5)
    assert membership(-0.415, -math.inf, -0.5, -0.33) == pytest.approx(0.5)


@pytest.mark.parametrize("sets,message", [
    ([(-math.inf, 0.0, 1.0), (-1.0, 0.0, math.inf)], "fuzzy set peaks must be strictly increasing"),
    ([(-math.inf, 1.0, 2.0), (-1.0, 0.0, math.inf)], "fuzzy set peaks must be strictly increasing"),
    ([(-math.inf, 0.0, 1.0), (1.0, 1.0, 2.0), (1.0, 2.0, math.inf)],
     "set 1: need left base < peak < right base"),
    ([(-math.inf, 0.0, 1.0), (0.0, 1.0, 1.0), (1.0, 2.0, math.inf)],
     "set 1: need left base < peak < right base"),
    ([(-math.inf, 0.0, 1.0), (-0.5, 1.0, 2.0), (1.0, 2.0, math.inf)],
     "set 1: left base below the previous set's peak"),
    ([(-math.inf, 0.0, 1.0), (0.0, 1.0, 2.5), (1.0, 2.0, math.inf)],
     "set 1: right base beyond the next set's peak"),
    ([(-1.0, 0.0, 1.0), (0.0, 1.0, math.inf)], "the outer sets must be shoulders (infinite bases)"),
    ([(-math.inf, 0.0, 1.0), (0.0, 1.0, 2.0)], "the outer sets must be shoulders (infinite bases)"),
])
def test_bad_fuzzy_sets_are_refused_with_their_message(sets, message):
    with pytest.raises(ValueError) as e:
        FuzzySystem(sets)
    assert str(e.value) == message


def test_theta_starts_at_the_peaks_and_reset_restores_them():
    f = FuzzySystem(TABLE1_V)
    assert f.theta == [-0.5, -0.33, -0.16, 0.0, 0.16, 0.33, 0.55]
    f.adapt(0.1, 1.0)
    assert f.theta != f.peaks
    f.reset()
    assert f.theta == [-0.5, -0.33, -0.16, 0.0, 0.16, 0.33, 0.55]
    f.adapt(0.1, 1.0)                    # reset gave a copy: the peaks stay
    assert f.peaks == [-0.5, -0.33, -0.16, 0.0, 0.16, 0.33, 0.55]


def test_a_gap_between_two_sets_leaves_only_the_left_one_active():
    # the second set starts at 0.5, after the first one's peak: on [0, 0.5] only the
    # first set is active
    f = FuzzySystem([(-math.inf, 0.0, 1.0), (0.5, 1.0, math.inf)])
    assert f.active(0.25) == (0, 1.0, 0.0)
    assert f.evaluate(0.25)[0] == 0.0
    assert f.active(0.75) == (0, pytest.approx(1 / 3), pytest.approx(2 / 3))
