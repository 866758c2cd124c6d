"""The formation metrics (orchestrator/formation/metrics.py) on small hand-made columns
whose RMS, total variation, sign changes and windows are known in closed form; the
columns of a formation, the leader's error, the clearance of body lines, and metrics
read in pieces equal to those of whole columns."""
import math

import numpy as np
import pytest

from conftest import grid, largest_prime_factor, one_follower
from orchestrator.formation.metrics import HF_CUTOFF_HZ, chattering, formation_metrics, rms
from orchestrator.formation.roles import Formation


def test_rms_over_every_row():
    assert rms(np.array([3.0, 4.0])) == math.sqrt(12.5)
    # the first row counts: over rows[1:] this would be 0
    assert rms(np.array([4.0, 0.0, 0.0, 0.0])) == 2.0
    assert rms(np.array([-2.0])) == 2.0
    assert math.isnan(rms(np.array([])))
    assert rms(np.array([1e200, 1e200])) == math.inf        # a diverged run, no warning


def test_total_variation_and_sign_changes_of_a_zigzag():
    # u = 0, 1, 0, 1, 0 on t = 0 .. 0.4 s: |du| sums to 4 over 0.4 s = 10 per second;
    # the increments +1 -1 +1 -1 change sign 3 times.
    t = grid(5, 0.1)
    m = chattering(t, np.array([0.0, 1.0, 0.0, 1.0, 0.0]), t_settle=0.0)
    assert m["tv_per_s"] == pytest.approx(4.0 / 0.4, rel=1e-12)
    assert m["sign_changes"] == 3


def test_flat_increments_are_not_sign_changes():
    # increments +1, 0, 0, -2, 0, +1: zero increments are skipped, so the signs are
    # + - + and change twice; TV = 4 over 0.6 s
    t = grid(7, 0.1)
    u = np.array([0.0, 1.0, 1.0, 1.0, -1.0, -1.0, 0.0])
    m = chattering(t, u, t_settle=0.0)
    assert m["sign_changes"] == 2
    assert m["tv_per_s"] == pytest.approx(4.0 / 0.6, rel=1e-12)
    ramp = chattering(t, 0.5 * t, t_settle=0.0)
    assert ramp["sign_changes"] == 0
    assert ramp["tv_per_s"] == pytest.approx(0.5, rel=1e-12)


def test_only_the_window_from_t_settle_counts():
    # a big jump before t_settle is ignored; the sample at t_settle (to 1e-9) is in
    t = grid(8, 0.5)                                     # 0 .. 3.5 s
    u = np.array([100.0, -100.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0])
    m = chattering(t, u, t_settle=1.5 + 5e-10)
    # window t >= 1.5: u = 0, 1, 0, 1, 1 -> |du| = 1 + 1 + 1 + 0 = 3 over 2 s
    assert m["tv_per_s"] == pytest.approx(3.0 / 2.0, rel=1e-12)
    assert m["sign_changes"] == 2
    later = chattering(t, u, t_settle=1.5 + 2e-9)        # now t = 1.5 s is out
    assert later["tv_per_s"] == pytest.approx(2.0 / 1.5, rel=1e-12)


def test_too_short_or_non_finite_windows_give_nan():
    t = grid(4, 0.1)
    for u, t_settle in ((np.array([0.0, 1.0, 0.0, 1.0]), 0.25),   # two samples left
                        (np.array([0.0, np.nan, 0.0, 1.0]), 0.0),
                        (np.array([0.0, np.inf, 0.0, 1.0]), 0.0)):
        m = chattering(t, u, t_settle)
        assert math.isnan(m["tv_per_s"]) and math.isnan(m["hf_power_ratio"])
        assert m["sign_changes"] == 0
    three = chattering(t, np.array([5.0, 0.0, 1.0, 0.0]), 0.1)    # three samples: enough
    assert three["tv_per_s"] == pytest.approx(2.0 / 0.2) and three["sign_changes"] == 1


def columns(table):
    return lambda name: np.asarray(table[name], dtype=float)


def test_formation_metrics_on_a_hand_made_table():
    t = grid(5, 0.5)                      # 0 .. 2 s
    zig = [0.0, 1.0, 0.0, 1.0, 0.0]
    table = {
        "time": t,
        # follower j: e_L RMS over all five rows sqrt(16 / 5); e_Psi sqrt((9 + 16) / 5)
        "j_ctrl.e_L": [4.0, 0.0, 0.0, 0.0, 0.0],
        "j_ctrl.e_Psi": [3.0, 0.0, 4.0, 0.0, 0.0],
        "k_ctrl.e_L": [1.0] * 5, "k_ctrl.e_Psi": [-2.0] * 5,
        # leader 3-4-5 off the reference at the end, on it before
        "ref.x": [0.0] * 5, "ref.y": [0.0] * 5,
        "i.x": [0.0, 0.0, 0.0, 0.0, 3.0], "i.y": [0.0, 0.0, 0.0, 0.0, -4.0],
    }
    for r in ("i", "j", "k"):
        table[f"{r}_ctrl.v"] = zig
        table[f"{r}_ctrl.omega"] = [0.0, 0.5, 1.0, 1.5, 2.0]
        table[f"{r}_ctrl.guard_hits"] = [0.0, 0.0, 1.0, 1.0, 2.0 if r == "k" else 1.0]
    formation = Formation("ref", "i", {"j": "i", "k": "j"})
    m = formation_metrics(columns(table), formation, t_settle=0.0)
    assert m["rms"]["j"] == {"L": pytest.approx(math.sqrt(16 / 5), rel=1e-15),
                             "Psi": pytest.approx(math.sqrt(25 / 5), rel=1e-15)}
    assert m["rms"]["k"] == {"L": 1.0, "Psi": 2.0}
    assert m["leader_rms"] == pytest.approx(math.sqrt(25 / 5), rel=1e-15)
    assert m["leader_final"] == 5.0
    assert m["guard_hits"] == {"i": 1, "j": 1, "k": 2}
    assert set(m["chattering"]) == {"i", "j", "k"}
    for r in ("i", "j", "k"):
        v, w = m["chattering"][r]["v"], m["chattering"][r]["omega"]
        assert v["tv_per_s"] == pytest.approx(4 / 2.0) and v["sign_changes"] == 3
        assert w["tv_per_s"] == pytest.approx(1.0) and w["sign_changes"] == 0
    late = formation_metrics(columns(table), formation, t_settle=1.0)
    # from t = 1 s: v = 0, 1, 0 -> TV 2 over 1 s, one sign change; RMS still all rows
    assert late["chattering"]["j"]["v"]["tv_per_s"] == pytest.approx(2.0)
    assert late["chattering"]["j"]["v"]["sign_changes"] == 1
    assert late["rms"]["j"]["L"] == m["rms"]["j"]["L"]


def test_formation_metrics_of_an_empty_run():
    table = {name: [] for name in ("time", "j_ctrl.e_L", "j_ctrl.e_Psi", "ref.x", "ref.y",
                                   "i.x", "i.y", "i_ctrl.v", "i_ctrl.omega",
                                   "i_ctrl.guard_hits", "j_ctrl.v", "j_ctrl.omega",
                                   "j_ctrl.guard_hits")}
    m = formation_metrics(columns(table), Formation("ref", "i", {"j": "i"}))
    assert math.isnan(m["rms"]["j"]["L"]) and math.isnan(m["leader_final"])
    assert m["guard_hits"] == {"i": 0, "j": 0}


# -- quiet arithmetic, windows not starting at 0, small signals -----------------------------
def test_rms_of_a_diverged_or_empty_column_warns_nothing():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert rms(np.array([1e200, -1e200, 3.0])) == math.inf
        assert math.isnan(rms(np.array([])))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")   # the frequencies of a zero step
def test_a_window_of_no_length_has_no_rate():
    t = np.array([5.0, 5.0, 5.0, 5.0])
    c = chattering(t, np.array([0.0, 1.0, 0.0, 1.0]), 0.0)
    assert math.isnan(c["tv_per_s"]) and c["sign_changes"] == 2
    # no step, no frequencies: every bin but 0 counts as high; a cosine at bin 1 is all
    # high-frequency power (were bin 1 left out, none would be)
    c = chattering(t, np.array([1.0, 0.0, -1.0, 0.0]), 0.0)
    assert c["hf_power_ratio"] == 1.0 and c["sign_changes"] == 1


def test_metric_columns_of_a_formation():
    from orchestrator.formation.metrics import metric_columns
    assert metric_columns(Formation("ref", "i", {"j": "i", "k": "j"})) == [
        "time", "ref.x", "ref.y", "i.x", "i.y",
        "j_ctrl.e_L", "j_ctrl.e_Psi", "k_ctrl.e_L", "k_ctrl.e_Psi",
        "i_ctrl.v", "i_ctrl.omega", "i_ctrl.guard_hits",
        "j_ctrl.v", "j_ctrl.omega", "j_ctrl.guard_hits",
        "k_ctrl.v", "k_ctrl.omega", "k_ctrl.guard_hits"]


def test_leader_error_off_the_origin_and_a_robot_without_guard():
    t = grid(3, 1.0)
    table = {"time": t, "ref.x": [1.0, 2.0, 4.0], "ref.y": [1.0, -1.0, 2.0],
             "i.x": [1.0, 2.0, 1.0], "i.y": [1.0, -1.0, 6.0],
             "j_ctrl.e_L": [0.0] * 3, "j_ctrl.e_Psi": [0.0] * 3}
    for r in ("i", "j"):
        table[f"{r}_ctrl.v"] = [0.0] * 3
        table[f"{r}_ctrl.omega"] = [0.0] * 3
    table["j_ctrl.guard_hits"] = [0.0, 2.0, 3.0]

    def column(name):
        if name not in table:
            raise KeyError(name)
        return np.asarray(table[name], dtype=float)
    m = formation_metrics(column, Formation("ref", "i", {"j": "i"}), t_settle=0.0)
    assert m["leader_final"] == 5.0
    assert m["leader_rms"] == pytest.approx(math.sqrt(25 / 3), rel=1e-15)
    assert m["guard_hits"] == {"j": 3}          # i has none, j still counts


def test_min_clearance_of_body_lines_by_hand():
    from orchestrator.formation.metrics import min_clearance
    c30, s30 = math.sqrt(3) / 2, 0.5
    table = {
        # a: look-ahead (2, 1.3) heading 30 deg, d = 2.5: the axle at (2 - 2.5c, 1.3 - 2.5s)
        "a.x": [5.0, 2.0], "a.y": [5.0, 1.3], "a.theta": [0.0, math.pi / 6],
        # b: a point robot (no d given)
        "b.x": [-1.0, -3.0], "b.y": [1.0, 1.0], "b.theta": [math.pi, math.pi],
        "c.x": [0.0, 0.0], "c.y": [-4.0, -4.0], "c.theta": [1.0, 1.0],
    }
    column = lambda name: np.asarray(table[name], dtype=float)
    obstacles = [(1.0, 1.5, 0.25),      # beside the middle of a's body line
                 (2.5, 1.5, 0.1),       # nearest to a's look-ahead end
                 (-1.0, -1.0, 0.5)]     # nearest to a's axle end, or b
    m = min_clearance(column, ["a", "b", "c"], obstacles, d={"a": 2.5})
    ax, ay = 2.0 - 2.5 * c30, 1.3 - 2.5 * s30

    def seg(px, py, x0, y0, x1, y1):
        dx, dy = x1 - x0, y1 - y0
        s = min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / (dx * dx + dy * dy)))
        return math.hypot(x0 + s * dx - px, y0 + s * dy - py)
    want_a = [seg(ox, oy, ax, ay, 2.0, 1.3) - o_r for ox, oy, o_r in obstacles]
    assert m["obstacles"]["a"] == pytest.approx(want_a, rel=1e-12)
    # the three obstacles are nearest to the middle, the look-ahead end, the axle end
    assert want_a[0] < min(math.hypot(1.0 - 2.0, 0.2), math.hypot(1.0 - ax, 1.5 - ay)) - 0.25
    assert want_a[1] == pytest.approx(math.hypot(0.5, 0.2) - 0.1, rel=1e-12)
    assert want_a[2] == pytest.approx(math.hypot(-1.0 - ax, -1.0 - ay) - 0.5, rel=1e-12)
    assert m["obstacles"]["b"] == pytest.approx(
        [math.hypot(2.0, 0.5) - 0.25, math.hypot(3.5, 0.5) - 0.1, 2.0 - 0.5], rel=1e-12)
    assert m["obstacles"]["c"][2] == pytest.approx(math.hypot(1.0, 3.0) - 0.5, rel=1e-12)
    assert m["robots"] == {"a-b": pytest.approx(math.hypot(5.0, 0.3)),
                           "a-c": pytest.approx(math.hypot(2.0, 5.3)),
                           "b-c": pytest.approx(math.hypot(1.0, 5.0))}
    empty = min_clearance(lambda name: np.array([]), ["a", "b"], [(0.0, 0.0, 1.0)])
    assert math.isnan(empty["obstacles"]["a"][0]) and math.isnan(empty["robots"]["a-b"])


@pytest.mark.parametrize("n", [5, 8, 101, 4001, 20002])
def test_metrics_read_in_pieces_equal_those_of_whole_columns(n):
    # a run on disk is read back in pieces: every metric equal, whatever the piece size
    # (pieces that split the window's start, the spectrum's tail and its parity)
    from orchestrator.formation.metrics import metric_columns
    formation = Formation("reference", "i", {"j": "i", "k": "j"})
    rng = np.random.default_rng(n)
    cols = {c: rng.standard_normal(n) for c in metric_columns(formation)}
    cols["time"] = np.arange(n) * 0.005
    cols["i_ctrl.guard_hits"] = np.cumsum(rng.integers(0, 2, n)).astype(float)
    t_settle = 0.3 * n * 0.005
    whole = formation_metrics(lambda c: cols[c], formation, t_settle)
    for size in (1, 2, 3, 7, 64, n - 1, n):
        pieces = formation_metrics(
            lambda c: cols[c], formation, t_settle,
            chunks=lambda c, s=size: [cols[c][a:a + s] for a in range(0, n, s)])
        assert pieces.keys() == whole.keys()
        for key in ("rms", "chattering"):
            for name, inner in whole[key].items():
                for k, v in inner.items():
                    got = pieces[key][name][k]
                    if isinstance(v, dict):
                        for m, x in v.items():
                            assert got[m] == pytest.approx(x, rel=1e-11, abs=1e-14,
                                                           nan_ok=True), (size, name, k, m)
                    else:
                        assert got == pytest.approx(v, rel=1e-11), (size, name, k)
        assert pieces["leader_rms"] == pytest.approx(whole["leader_rms"], rel=1e-12)
        assert pieces["leader_final"] == whole["leader_final"]
        assert pieces["guard_hits"] == whole["guard_hits"]
    # and the whole-column numbers are the definitions written out
    u, t = cols["j_ctrl.v"], cols["time"]
    start = int(np.searchsorted(t, t_settle - 1e-9))
    w = u[start:]
    if len(w) >= 3:
        m = len(w)
        while largest_prime_factor(m) > 97:     # the spectrum's rows: the last m
            m -= 1
        x = w[len(w) - m:] - w[len(w) - m:].mean()
        p = np.abs(np.fft.rfft(x)) ** 2
        f = np.fft.rfftfreq(m, t[start + 1] - t[start])     # dt as the time column has it
        got = whole["chattering"]["j"]["v"]
        assert got["hf_power_ratio"] == pytest.approx(p[f > HF_CUTOFF_HZ].sum() / p[1:].sum(),
                                                      rel=1e-12)
        assert got["tv_per_s"] == pytest.approx(np.abs(np.diff(w)).sum() / (t[-1] - t[start]),
                                                rel=1e-12)
        s = np.sign(np.diff(w))
        s = s[s != 0]
        assert got["sign_changes"] == int(np.count_nonzero(s[1:] != s[:-1]))
    assert whole["leader_final"] == pytest.approx(
        math.hypot(cols["reference.x"][-1] - cols["i.x"][-1],
                   cols["reference.y"][-1] - cols["i.y"][-1]), rel=1e-15)


def test_a_diverged_leader_gives_an_infinite_error_and_no_warning():
    import warnings
    formation, cols = one_follower(4, np.zeros(4))
    cols["i.x"] = np.array([0.0, 1e200, 1e200, 1e200])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = formation_metrics(lambda c: cols[c], formation, 0.0)
    assert m["leader_rms"] == math.inf and m["leader_final"] == 1e200
