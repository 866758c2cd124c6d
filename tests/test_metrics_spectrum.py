"""The high-frequency share of the metrics (orchestrator/formation/metrics.py) on
hand-made signals: the spectrum's tail with small prime factors, band powers equal
to the full spectrum's, the first bin above the cutoff as numpy's, a large offset
removed whatever the pieces, the Nyquist bin, no bin above the cutoff."""
import numpy as np
import pytest

from orchestrator.formation.metrics import HF_CUTOFF_HZ, chattering, formation_metrics
from conftest import one_follower, grid


def test_high_frequency_share():
    # dt = 0.01 s: the rfft bins are k / (N dt). A 1 Hz sine has no power above 5 Hz,
    # a 20 Hz one all of it, their sum (equal amplitudes) half of it, a constant none.
    n, dt = 200, 0.01
    t = grid(n, dt)
    slow, fast = np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 20.0 * t)
    assert chattering(t, slow, 0.0)["hf_power_ratio"] == pytest.approx(0.0, abs=1e-20)
    assert chattering(t, fast, 0.0)["hf_power_ratio"] == pytest.approx(1.0, rel=1e-12)
    assert chattering(t, slow + fast, 0.0)["hf_power_ratio"] == pytest.approx(0.5, rel=1e-12)
    assert chattering(t, np.full(n, 3.0), 0.0)["hf_power_ratio"] == 0.0
    # exactly at the cutoff is not above it: a 5 Hz sine counts as low
    at_cutoff = np.sin(2 * np.pi * HF_CUTOFF_HZ * t)
    assert chattering(t, at_cutoff, 0.0)["hf_power_ratio"] == pytest.approx(0.0, abs=1e-20)


def test_the_spectrum_takes_the_longest_tail_of_the_window_with_small_prime_factors():
    from orchestrator.formation.metrics import fft_length
    assert fft_length(200) == 200 and fft_length(97) == 97 and fft_length(1) == 1
    assert fft_length(101) == 100                       # 101 is prime
    assert fft_length(4001) == 4000                     # 4001 is prime
    assert fft_length(316001) == 316000                 # 7^2 x 6449
    assert fft_length(2 * 101) == 201 and fft_length(103 * 107) == 11020
    # the high-frequency share uses exactly that tail: a window of 101 rows whose first
    # row is a huge spike has the share of the 100 rows after it
    n, dt = 101, 0.01
    t = grid(n, dt)
    u = np.sin(2 * np.pi * 20.0 * t)
    spiked = u.copy()
    spiked[0] = 1e6
    assert chattering(t, spiked, 0.0)["hf_power_ratio"] == \
        chattering(t[1:], u[1:], 0.0)["hf_power_ratio"]


@pytest.mark.parametrize("n", [4, 6, 10, 101, 200, 4000, 28000])
def test_band_powers_equal_those_of_the_full_spectrum(n):
    # the band sums come from the even and odd samples' half-length transforms: equal
    # to numpy's rfft of the whole window, bin for bin summed, to 1e-12
    from orchestrator.formation.metrics import band_powers
    rng = np.random.default_rng(n)
    x = rng.standard_normal(n) + np.sin(0.3 * np.arange(n))
    p = np.abs(np.fft.rfft(x - x.mean())) ** 2
    for k0 in (1, 2, n // 4, n // 2, n // 2 + 1):
        total, hf = band_powers(x, x.mean(), k0)
        assert total == pytest.approx(p[1:].sum(), rel=1e-12)
        assert hf == pytest.approx(p[k0:].sum(), rel=1e-12, abs=1e-12 * p[1:].sum())


def test_high_frequency_share_of_two_tones_in_a_late_window():
    # from t = 3 s: one second of 100 samples, so bin k is k Hz; 1 Hz (bin 1, amplitude
    # 1) and 8 Hz (amplitude 0.5): the share is 0.25 / 1.25 of the power
    dt = 0.01
    t = 2.0 + dt * np.arange(200)
    u = np.sin(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 8.0 * t)
    c = chattering(t, u, 3.0)
    assert c["hf_power_ratio"] == pytest.approx(0.2, rel=1e-9)
    # 3 Hz and 8 Hz, tiny amplitudes (total power far below 1)
    u = 1e-3 * np.sin(2 * np.pi * 3.0 * t) + 1e-3 * np.sin(2 * np.pi * 8.0 * t)
    assert chattering(t, u, 3.0)["hf_power_ratio"] == pytest.approx(0.5, rel=1e-9)


def test_the_first_bin_above_the_cutoff_is_numpys():
    from orchestrator.formation.metrics import _first_above
    for n in (3, 4, 5, 100, 101, 1000, 4001, 28000, 316000):
        for dt in (0.005, 0.01, 0.001, 0.05, 0.2):
            f = np.fft.rfftfreq(n, dt)
            above = np.flatnonzero(f > HF_CUTOFF_HZ)
            want = int(above[0]) if len(above) else n // 2 + 1
            assert _first_above(n, dt, HF_CUTOFF_HZ) == want, (n, dt)
    # exactly on a bin: that bin is not above (100 bins of 1 Hz)
    assert _first_above(100, 0.01, 5.0) == 6


def _share(x, dt):
    p = np.abs(np.fft.rfft(x)) ** 2
    return p[np.fft.rfftfreq(len(x), dt) > HF_CUTOFF_HZ].sum() / p[1:].sum()


@pytest.mark.parametrize("n", [1000, 1001])
def test_a_large_offset_is_removed_before_the_spectrum_whatever_the_pieces(n):
    # v = 1e12 + 0.001 ((-1)^k + sin(2 pi t)), rounded to the ulps of 1e12 (1.2e-4;
    # 1001 rows: the odd length, whose spectrum is taken whole): the mean must come off
    # exactly, or the FFT's rounding of 1e12 (1e-4 a sample) swamps the signal. The
    # share is that of the signal alone, for any piece size (the mean is summed over
    # the pieces)
    k = np.arange(n)
    signal = 0.001 * (-1.0) ** k + 0.001 * np.sin(2 * np.pi * k / 200)
    v = 1e12 + signal
    formation, cols = one_follower(n, v)
    want = _share(v - 1e12, 0.005)
    assert 0.05 < want < 0.95
    for size in (n, 7, 300):
        got = formation_metrics(lambda c: cols[c], formation, 0.0,
                                chunks=lambda c: [cols[c][a:a + size] for a in range(0, n, size)])
        assert got["chattering"]["j"]["v"]["hf_power_ratio"] == pytest.approx(want, rel=1e-6), size


def test_the_nyquist_bin_of_a_long_window_is_counted():
    # 4096 rows: the half spectra have m = 2048, and the bins are summed in blocks of
    # 2048, so the Nyquist bin (k = m) is a block of its own. A tone at bin 8 (0.39 Hz,
    # |X|^2 = (2 n / 2)^2) and the alternation at Nyquist (100 Hz, |X|^2 = n^2): 1/2
    n = 4096
    k = np.arange(n)
    u = 2.0 * np.cos(2 * np.pi * 8 * k / n) + (-1.0) ** k
    c = chattering(np.arange(n) * 0.005, u, 0.0)
    assert c["hf_power_ratio"] == pytest.approx(0.5, rel=1e-9)


def test_when_no_bin_is_above_the_cutoff_the_share_is_zero():
    # h = 0.1 s: the Nyquist frequency is 5 Hz, not above the 5 Hz cutoff
    n = 100
    k = np.arange(n)
    u = np.cos(2 * np.pi * 3 * k / n) + (-1.0) ** k
    assert chattering(np.arange(n) * 0.1, u, 0.0)["hf_power_ratio"] == 0.0
    # h = 0.099 s: it is (5.05 Hz), and holds n^2 of n^2 + (n / 2)^2: 4/5
    assert chattering(np.arange(n) * 0.099, u, 0.0)["hf_power_ratio"] == pytest.approx(
        0.8, rel=1e-9)
