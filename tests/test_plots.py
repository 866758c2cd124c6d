"""Figures of any run folder: every panel has something drawn, the snapshot labels do not
overlap, robots and controllers get colours of their own (also a controller the
registry has never heard of), zoom windows sit where the signals move, and a network
without a formation is plotted column by column."""
import json

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from orchestrator.analysis import plots
from orchestrator.errors import OrchestratorError
from conftest import run_cli


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 40 s kinematic run of the wedge, in-process (the figures do not care), every
    output at every row (the tests below cut it by rows)."""
    from orchestrator.cli import main
    out = tmp_path_factory.mktemp("plots") / "kin"
    assert main(["run", "kinematic", "--stop", "40", "--backend", "inprocess", "--out",
                 str(out), "--quiet", "--record", "all"]) == 0
    return out


@pytest.fixture
def drawn_axes(monkeypatch):
    """Every axes of every figure saved during the test, checked before saving."""
    seen = []
    original = Figure.savefig

    def savefig(self, *args, **kwargs):
        for ax in self.axes:
            if ax.axison:
                seen.append(ax)
                has = [ln for ln in ax.lines if len(ln.get_xdata()) > 1] or ax.patches
                assert has, f"empty axes: {ax.get_title()!r}"
        return original(self, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", savefig)
    return seen


def test_plot_draws_formation_errors_and_velocities(capsys, run_dir, drawn_axes):
    code, out, _ = run_cli(capsys, "plot", run_dir)
    assert code == 0
    names = sorted(p.split("/")[-1] for p in out.split())
    assert names == ["errors.png", "formation.png", "velocities.png"]
    for name in names:
        with Image.open(run_dir / name) as im:
            assert im.size[0] > 500 and im.size[1] > 400
            # a drawn figure has many colours; a blank or one-colour one does not
            assert len(im.convert("RGB").getcolors(maxcolors=1 << 20)) > 200
    # formation: 1 panel; errors: 2 rows; velocities: 2 rows + 2 zooms
    assert len(drawn_axes) == 1 + 2 + 4


def test_formation_figure_draws_a_glyph_per_robot_and_instant(run_dir):
    run = plots.load_run(run_dir)
    fig = Figure()
    ax = fig.add_subplot()
    instants = plots.snapshot_instants(run.t_end)
    plots.draw_formation(ax, run, instants)
    assert len(ax.patches) == len(run.robots) * len(instants) == 4 * 5
    texts = [t.get_text() for t in ax.texts]
    assert texts == [f"{t:g} s" for t in instants]
    # three links per instant, dashed
    assert sum(1 for ln in ax.lines if ln.get_linestyle() == "--") == 3 * 5


def test_snapshot_labels_do_not_overlap(tmp_path, run_dir):
    run = plots.load_run(run_dir)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(6.2, 5.2), dpi=110)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plots.draw_formation(ax, run)
    canvas.draw()
    boxes = [t.get_window_extent(canvas.get_renderer()) for t in ax.texts]
    assert len(boxes) == 5 and all(b.width > 5 for b in boxes)
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            assert not boxes[a].overlaps(boxes[b]), (ax.texts[a].get_text(), ax.texts[b].get_text())


def test_glyph_points_along_the_heading_from_the_axle():
    g = plots.glyph(1.0, 2.0, np.pi / 2, d=0.25, size=0.2)
    nose = g[0]
    assert nose == pytest.approx([1.0, 2.0 - 0.25 + 0.13])
    assert g[:, 1].argmax() == 0          # the nose is the vertex farthest along +y


def test_colours_are_distinct_and_new_controllers_get_their_own():
    robots = plots.robot_colors(["i", "j", "k", "l", "m"], leader="i")
    assert robots["i"] == plots.LEADER_COLOR and len(set(robots.values())) == 5
    assert plots.REFERENCE_COLOR not in robots.values()
    known = plots.controller_colors(["Sbsmc", "Afsbsmc"])
    assert known == {"Sbsmc": "black", "Afsbsmc": "tab:red"}   # the paper's colours
    both = plots.controller_colors(["Afsbsmc", "MyPid"])
    assert both["Afsbsmc"] == "tab:red" and both["MyPid"] not in known.values()


def test_zoom_window_finds_the_chattering_burst():
    t = np.arange(0, 40, 0.005)
    smooth = 0.2 * np.sin(t / 5)
    chatter = smooth + np.where((t >= 30) & (t < 30.5), 0.01 * (-1) ** np.arange(len(t)), 0)
    a, b = plots.zoom_window(t, [chatter, smooth], 0.5, t_from=20, mode="difference")
    assert 29.5 <= a <= 30.0 and b - a == pytest.approx(0.5)
    a, b = plots.zoom_window(t, [chatter], 0.5, t_from=20, mode="total")
    assert 29.5 <= a <= 30.0
    # before t_from the burst is not looked at
    a, _ = plots.zoom_window(t, [chatter], 0.5, t_from=35, mode="total")
    assert a >= 35 - 1e-9


def test_variables_by_glob(capsys, run_dir, drawn_axes):
    code, out, _ = run_cli(capsys, "plot", run_dir, "*_ctrl.e_L", "i.x", "--format", "svg")
    assert code == 0 and out.strip().endswith("variables.svg")
    assert len(drawn_axes) == 2
    assert sorted(ln.get_label() for ln in drawn_axes[0].lines) == [
        "i_ctrl.e_L", "j_ctrl.e_L", "k_ctrl.e_L", "l_ctrl.e_L"]
    assert (run_dir / "variables.svg").read_text().lstrip().startswith("<?xml")


def test_unknown_variable_is_one_clear_line(capsys, run_dir):
    code, _, err = run_cli(capsys, "plot", run_dir, "j_ctrl.nothing*")
    assert code == 2 and "no column matches 'j_ctrl.nothing*'" in err
    assert err.count("\n") == 1


def test_a_folder_without_results_is_refused(capsys, tmp_path):
    code, _, err = run_cli(capsys, "plot", tmp_path)
    assert code == 2 and ("no results.csv, results.parquet or results.npz in this "
                          "folder") in err


@pytest.fixture(scope="module", params=["parquet", "npz"])
def other_format(request, tmp_path_factory):
    """``(format, folder, exit code, stdout)`` of a 6 s kinematic run in-process written
    as Parquet or NPZ with ``--plot``, and beside it (``csv``) the same run as CSV."""
    from orchestrator.cli import main
    root = tmp_path_factory.mktemp(f"fmt-{request.param}")
    assert main(["run", "kinematic", "--stop", "6", "--backend", "inprocess", "--out",
                 str(root / "csv"), "--quiet"]) == 0
    out = root / request.param
    code = main(["run", "kinematic", "--stop", "6", "--backend", "inprocess", "--format",
                 request.param, "--plot", "--out", str(out), "--quiet"])
    return request.param, out, code


def test_run_with_parquet_or_npz_and_plot_draws_the_figures(other_format):
    fmt, out, code = other_format
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {f"results.{fmt}", "formation.png", "errors.png", "velocities.png"} <= names
    assert "results.csv" not in names
    # read back: the same columns as the CSV of the same run, bit for bit
    run, csv = plots.load_run(out), plots.load_run(out.parent / "csv")
    assert list(run.columns) == list(csv.columns) and run.source.name == f"results.{fmt}"
    for name, values in csv.columns.items():
        assert run.columns[name].tobytes() == values.tobytes(), name


def test_plot_reads_a_parquet_or_npz_run_folder(capsys, other_format, drawn_axes):
    fmt, out, _ = other_format
    code, printed, err = run_cli(capsys, "plot", out, "*_ctrl.e_L", "--out",
                                 out.parent / "fig")
    assert code == 0, err
    assert printed.strip() == str(out.parent / "fig" / "variables.png")
    assert len(drawn_axes) == 1 and len(drawn_axes[0].lines) == 4


@pytest.fixture
def third_party(tmp_path):
    """A run folder of a network without robots: two columns, no formation.json."""
    folder = tmp_path / "other"
    folder.mkdir()
    t = np.linspace(0, 1, 11)
    rows = np.column_stack([t, np.sin(t), np.cos(t)])
    with open(folder / "results.csv", "w") as fh:
        fh.write('"time","tank.level","valve.opening"\n')
        np.savetxt(fh, rows, delimiter=",")
    (folder / "summary.json").write_text(json.dumps({"network": "tanks", "status": "ok"}))
    return folder


def test_a_network_without_formation_is_plotted_column_by_column(capsys, third_party,
                                                                   drawn_axes):
    code, out, _ = run_cli(capsys, "plot", third_party)
    assert code == 0 and out.strip().endswith("variables.png")
    assert [ax.get_ylabel() for ax in drawn_axes] == ["tank.level", "valve.opening"]


def test_a_run_that_stopped_early_says_so_in_its_title(tmp_path, run_dir):
    run = plots.load_run(run_dir)
    cut = plots.RunData({k: v[:1001] for k, v in run.columns.items()}, run.formation,
                        label="AFSBSMC", stop=40.0)
    other = plots.RunData(run.columns, run.formation, label="SBSMC", stop=40.0)
    fig_path = plots.formation_figure([cut, other], tmp_path / "f.png", "Fig. 4")
    assert fig_path.is_file()
    assert plots.run_title(cut) == "AFSBSMC (stopped at t = 5 s)"
    # a label that names another controller than the run's followers is corrected
    assert plots.run_title(other) == "SBSMC, followers: Afsbsmc"


def _titles(monkeypatch):
    seen = {}
    original = Figure.savefig

    def savefig(self, path, *a, **k):
        seen["suptitle"] = self._suptitle.get_text() if self._suptitle else ""
        seen["axes"] = [ax.get_title() for ax in self.axes]
        return original(self, path, *a, **k)
    monkeypatch.setattr(Figure, "savefig", savefig)
    return seen


def test_a_figure_of_every_10th_row_says_so_and_its_zoom_says_what_it_cannot_show(
        tmp_path, run_dir, monkeypatch):
    """paper's CSVs: every 10th row, no window kept whole."""
    run = plots.load_run(run_dir)
    thin = plots.RunData({k: v[::10] for k, v in run.columns.items()}, run.formation,
                         label="thin", stop=40.0, meta=run.meta)
    assert thin.thinning == (10, [])
    seen = _titles(monkeypatch)
    plots.velocities_figure([thin], tmp_path / "v.png", "v")
    assert "rows: every 10th row (0.05 s)" in seen["suptitle"]
    zooms = [t for t in seen["axes"] if t.startswith("zoom")]
    assert len(zooms) == 2 and all("faster switching not shown" in z for z in zooms)
    # every row: no note, and the zoom where the signals move most, as before
    plots.velocities_figure([run], tmp_path / "w.png", "v")
    assert "rows:" not in seen["suptitle"]
    assert not any("not shown" in t for t in seen["axes"])


def test_the_zoom_of_a_thinned_run_comes_from_the_window_kept_whole(
        tmp_path, run_dir, monkeypatch):
    run = plots.load_run(run_dir)
    t = run.t
    keep = (np.arange(len(t)) % 10 == 0) | ((t >= 30.0 - 1e-9) & (t <= 30.5 + 1e-9))
    keep[-1] = True
    thin = plots.RunData({k: v[keep] for k, v in run.columns.items()}, run.formation,
                         label="thin", stop=40.0, meta=run.meta)
    assert thin.thinning == (10, [(30.0, 30.5)])
    seen = _titles(monkeypatch)
    plots.velocities_figure([thin], tmp_path / "v.png", "v", t_settle=20.0)
    assert "every 10th row (0.05 s); every row in 30-30.5 s" in seen["suptitle"]
    zooms = [t for t in seen["axes"] if t.startswith("zoom")]
    assert len(zooms) == 2 and all(z.endswith("30.00-30.50 s") for z in zooms)


def test_thinning_is_read_from_the_times_alone():
    from orchestrator.formation.reader import thinning, thinning_note
    t = np.arange(0, 32001) * 0.005
    assert thinning(t, 0.005) == (1, [])
    assert thinning(t[::10], 0.005) == (10, [])
    # the last row, kept after a short interval, is no window
    assert thinning(np.append(t[:-1:10], t[-1]), 0.005)[1] == []
    assert thinning_note(2, 0.005) == "every 2nd row (0.01 s)"
    assert thinning_note(1, 0.005) == ""
