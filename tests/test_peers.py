"""The peers from the command line: one clear line when their package is missing, and a
run folder like ``formation-cosim run`` writes (N+1 rows from libcosim, the same
metrics, plottable), equal to our master's Jacobi stepping."""
import json
import subprocess
import sys

import numpy as np
import pytest

from orchestrator.running import peers
from orchestrator.files.csv import read_csv

STOP, STEP = 2.0, 0.005


def test_missing_libcosimpy_is_one_clear_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "libcosimpy", None)      # import fails
    code = peers.main(["libcosim", str(tmp_path / "w.ssp"), "--stop", "1", "--step", "0.005"])
    _, err = capsys.readouterr()
    assert code == 2
    assert err == ("python -m orchestrator.running.peers: error: libcosim needs the Python "
                   "package libcosimpy, which is not installed: pip install libcosimpy (it "
                   "comes with pip install -e \".[test]\")\n")


def test_a_missing_ssp_is_one_clear_line(capsys, tmp_path):
    code = peers.main(["fmpy-ssp", str(tmp_path / "none.ssp"), "--stop", "1", "--step", "0.005"])
    _, err = capsys.readouterr()
    assert code == 2 and "none.ssp: no such file" in err and err.count("\n") == 1


@pytest.fixture(scope="module")
def wedge_ssp(tmp_path_factory, fmu_paths):
    from orchestrator.formation.builder import preset
    from orchestrator.networks.ssp import export_ssp
    net = preset("kinematic", "sbsmc")
    net.experiment.stop = STOP
    return export_ssp(net, tmp_path_factory.mktemp("peers") / "wedge.ssp")


def test_libcosim_writes_a_run_folder_like_run(wedge_ssp, tmp_path):
    pytest.importorskip("libcosimpy")
    out = tmp_path / "lc"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.running.peers", "libcosim",
                           str(wedge_ssp), "--stop", str(STOP), "--step", str(STEP),
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    n = int(round(STOP / STEP))
    assert report["rows"] == n + 1
    s = json.loads((out / "summary.json").read_text())
    assert s["rows"] == n + 1 and s["status"] == "ok" and s["backend"] == "libcosim"
    assert set(s["rms"]) == {"j", "k", "l"} and "chattering" in s
    cols, rows = read_csv(out / "results.csv")
    assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(STOP)
    assert (out / "formation.json").is_file()

    # the same numbers as our master stepping the way libcosim does, every row
    from orchestrator.cli import main
    ours = tmp_path / "ours"
    assert main(["run", str(wedge_ssp), "--stepping", "jacobi", "--out", str(ours),
                 "--quiet", "--record", "all"]) == 0
    ocols, orows = read_csv(ours / "results.csv")
    for c in ("j.x", "j_ctrl.v", "l_ctrl.e_L"):
        a, b = rows[:, cols.index(c)], orows[:, ocols.index(c)]
        assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(np.abs(a), np.abs(b))), c

    from orchestrator.analysis.plots import plot_run
    assert [p.name for p in plot_run(out)] == ["formation.png", "errors.png", "velocities.png"]


def test_fmpy_ssp_writes_a_run_folder_and_says_it_has_no_initial_row(wedge_ssp, tmp_path):
    out = tmp_path / "fm"
    assert peers.main(["fmpy-ssp", str(wedge_ssp), "--stop", "0.5", "--step", str(STEP),
                       "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["rows"] == 100 and "rms" in s
    assert any("no initial state" in f for f in s["flags"])
