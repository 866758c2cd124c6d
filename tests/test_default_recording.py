"""What ``run`` records: by default what a reader uses (under 10 MB for the paper's
160 s, and ``plot`` and ``animate`` of it work, its figures saying the rows were
thinned and its zoom drawn from the rows kept whole), ``--record all`` every output
at every row; the metrics are the same either way."""
import json

import numpy as np
import pytest

from orchestrator.formation.reader import reader_columns
from orchestrator.files.folder import RunFolder

from conftest import run_cli

RUN = ["run", "kinematic", "--backend", "inprocess", "--quiet"]


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The 160 s wedge as ``run`` records it by default (about 5 s in-process)."""
    from orchestrator.cli import main
    out = tmp_path_factory.mktemp("default") / "kin"
    assert main(RUN + ["--out", str(out)]) == 0
    return out


def test_the_default_160_s_run_writes_under_10_MB_of_what_a_reader_uses(default_run):
    assert (default_run / "results.csv").stat().st_size < 10e6
    names, rows = RunFolder(default_run).read()
    info = json.loads((default_run / "formation.json").read_text())
    for c in ["reference.x", "i.x", "l.theta", "j_ctrl.v", "k_ctrl.omega", "l_ctrl.e_L",
              "l_ctrl.e_Psi", "j_ctrl.sigma1", "j_ctrl.sigma_star2", "i_ctrl.guard_hits"]:
        assert c in names
    assert names[1:] == reader_columns(info, names[1:])
    assert "disturbance.rho" not in names and "j_ctrl.e1" not in names
    t = rows[:, 0]
    inside = (t >= 20.0 - 1e-9) & (t <= 20.5 + 1e-9)
    assert np.count_nonzero(inside) == 101                   # every row, h = 0.005 s
    assert np.allclose(np.diff(t[t < 19.99]), 0.05) and t[-1] == pytest.approx(160.0)


def test_record_all_writes_every_output_at_every_row_with_the_same_metrics(
        tmp_path, default_run):
    from orchestrator.cli import main
    out = tmp_path / "all"
    assert main(RUN + ["--out", str(out), "--record", "all"]) == 0
    names, rows = RunFolder(out).read()
    default, _ = RunFolder(default_run).read()
    assert set(default) < set(names) and len(rows) == 32001
    assert {"disturbance.rho", "j_ctrl.e1", "j_ctrl.L", "reference.v"} <= set(names)
    full = json.loads((out / "summary.json").read_text())
    thin = json.loads((default_run / "summary.json").read_text())
    for key in ("rms", "leader_rms", "chattering", "guard_hits"):
        assert full[key] == thin[key]
    assert (full["rows_written"], thin["rows_written"]) == (32001, 3291)


def test_plot_and_animate_of_a_default_run_work_and_say_the_rows_were_thinned(
        capsys, default_run, tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    titles = {}
    original = Figure.savefig

    def savefig(self, path, *a, **k):
        titles[str(path).rsplit("/", 1)[-1]] = (
            self._suptitle.get_text() if self._suptitle else "",
            [ax.get_title() for ax in self.axes])
        return original(self, path, *a, **k)
    monkeypatch.setattr(Figure, "savefig", savefig)
    code, out, _ = run_cli(capsys, "plot", default_run, "--out", tmp_path / "fig")
    assert code == 0 and len(out.split()) == 3
    note = "every 10th row (0.05 s); every row in 20-20.5 s"
    for name in ("formation.png", "errors.png", "velocities.png"):
        assert note in titles[name][0]
    zooms = [t for t in titles["velocities.png"][1] if t.startswith("zoom")]
    assert zooms == ["zoom: robot l, 20.00-20.50 s"] * 2
    code, out, _ = run_cli(capsys, "animate", default_run, "--out", tmp_path / "a.gif",
                           "--speed", "40")
    assert code == 0 and (tmp_path / "a.gif").stat().st_size > 10_000
