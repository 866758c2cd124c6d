"""`formation-cosim compare`: the metrics of one run, and every controller in every
scenario through FMUs in parallel processes, a user block beside the built-ins."""
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from orchestrator.analysis.compare import compare_metrics

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "p_follower.py"


def test_compare_metrics_of_known_signals():
    t = np.arange(0.0, 10.001, 0.5)
    cols = {"time": t}
    for f, scale in (("j", 1.0), ("k", 2.0)):
        cols[f"{f}_ctrl.e_L"] = scale * 0.2 * np.exp(-t)          # inside 0.1 from t = 1.5
        cols[f"{f}_ctrl.e_Psi"] = np.full_like(t, 0.05 * scale)
        cols[f"{f}_ctrl.v"] = np.where(np.arange(len(t)) % 2, 1.0, -1.0) * scale
        cols[f"{f}_ctrl.omega"] = np.full_like(t, 0.5)
    m = compare_metrics(cols.__getitem__, ["j", "k"], t_settle=5.0)
    assert m["rms"]["k"]["Psi"] == pytest.approx(0.1)
    assert m["rms"]["j"]["L"] == pytest.approx(np.sqrt(np.mean((0.2 * np.exp(-t)) ** 2)))
    assert m["tv_per_s"]["j"]["v"] == pytest.approx(2.0 * 10 / 5.0)   # 10 jumps of 2 in 5 s
    assert m["tv_per_s"]["k"]["omega"] == 0.0
    assert m["mean_tv_per_s"]["v"] == pytest.approx((4.0 + 8.0) / 2)
    assert m["mean_effort_rms"] == {"v": pytest.approx(1.5), "omega": pytest.approx(0.5)}
    assert m["peak"] == {"v": 2.0, "omega": 0.5}
    # k: 0.4 e^-t <= 0.1 from t = ln 4 = 1.39 -> 1.5; e_Psi of k is 0.1 <= 0.1
    assert m["settling_time"] == 1.5
    cols["k_ctrl.e_L"][-1] = 0.5                                   # leaves at the end
    assert compare_metrics(cols.__getitem__, ["j", "k"], 5.0)["settling_time"] is None


def test_compare_runs_a_user_block_beside_the_builtins_in_both_scenarios(capsys, tmp_path):
    out = tmp_path / "cmp"
    code, stdout, err = run_cli(
        capsys, "compare", "--controllers", f"{EXAMPLE}:PFollower,sbsmc,supertwisting",
        "--stop", "2", "--t-settle", "1", "--jobs", "2", "--out", out, "--quiet")
    assert code == 0, err
    data = json.loads((out / "compare.json").read_text())
    assert list(data["controllers"]) == ["PFollower", "Sbsmc", "SuperTwisting"]
    assert data["jobs"] == 2
    runs = {(r["controller"], r["scenario"]): r for r in data["runs"]}
    assert set(runs) == {(c, s) for c in data["controllers"] for s in ("kinematic", "disturbed")}
    for r in runs.values():
        assert r["status"] == "ok" and r["rows"] == 401
        m = r["metrics"]
        assert set(m["rms"]) == {"j", "k", "l"} and m["mean_rms"] > 0
        assert m["mean_tv_per_s"]["v"] > 0 and m["peak"]["v"] > 0
    # SBSMC chatters, the continuous laws do not
    for s in ("kinematic", "disturbed"):
        sb = runs[("Sbsmc", s)]["metrics"]["mean_tv_per_s"]["v"]
        assert runs[("SuperTwisting", s)]["metrics"]["mean_tv_per_s"]["v"] < sb
        assert runs[("PFollower", s)]["metrics"]["mean_tv_per_s"]["v"] < sb
    # each run is a run folder, written as `run` writes one: plot reads it
    from orchestrator.analysis.plots import load_run
    for r in runs.values():
        run = load_run(out / r["folder"])
        # as run records: every 10th row, every row of the zoom window [1, 1.5] s, the last
        assert len(run.t) == 41 + 90 and run.t[-1] == 2.0
        assert np.allclose(np.diff(run.t[(run.t >= 1.0) & (run.t <= 1.5)]), 0.005)
        assert json.loads((out / r["folder"] / "summary.json").read_text())["rows"] == 401
    md = (out / "compare.md").read_text()
    assert "| PFollower |" in md and "## disturbed" in md
    assert (out / data["figure"]).stat().st_size > 10_000


@pytest.mark.parametrize("args, says", [
    (["--controllers", "WmrPlant"], "its ports are those of a plant, not of a formation controller"),
    (["--controllers", "pid"], "unknown controller 'pid'"),
    (["--scenarios", "windy"], "unknown scenario 'windy'"),
    (["--stop", "10"], "--t-settle 20 s must be in [0, --stop 10 s)"),
])
def test_compare_refuses_bad_choices_in_one_line(capsys, tmp_path, args, says):
    code, _, err = run_cli(capsys, "compare", *args, "--out", tmp_path / "c", "--quiet")
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err
