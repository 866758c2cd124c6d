"""The figures a reader looks at say what they show (issue 26, item 6): compare's
trade-off with one unit per axis and no label over another, a study's failed runs
drawn apart from the finished ones and its factor axes with their units, and the
controllers' colours apart from the robots'."""
import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from orchestrator.analysis import plots

BASE = Path(__file__).resolve().parent


def _run(ctrl, scen, tv_v, tv_w, e_l, e_psi):
    rms = {f: {"L": e_l, "Psi": e_psi} for f in "jkl"}
    return {"controller": ctrl, "scenario": scen, "status": "ok",
            "metrics": {"rms": rms, "mean_tv_per_s": {"v": tv_v, "omega": tv_w},
                        "mean_rms": (e_l + e_psi) / 2}}


# the two AFSBSMC points of the 30 s comparison lie on top of one another
RUNS = [_run("Afsbsmc", "kinematic", 0.040, 0.041, 0.030, 0.051),
        _run("Afsbsmc", "disturbed", 0.041, 0.040, 0.031, 0.050),
        _run("Sbsmc", "kinematic", 3.47, 3.26, 0.12, 0.10),
        _run("DesaiFl", "disturbed", 0.05, 0.05, 0.02, 0.04)]


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_the_tradeoff_has_one_unit_per_axis():
    import matplotlib.pyplot as plt
    from orchestrator.analysis.compare import tradeoff_figure
    fig = tradeoff_figure(RUNS)
    try:
        (a, b) = fig.axes
        assert "[m]" in a.get_ylabel() and "rad" not in a.get_ylabel()
        assert "[m/s^2]" in a.get_xlabel() and "rad" not in a.get_xlabel()
        assert "[rad]" in b.get_ylabel() and "[m" not in b.get_ylabel()
        assert "[rad/s^2]" in b.get_xlabel() and "m/s" not in b.get_xlabel()
        # the point of a controller is its mean e_L against its TV/s of v, not a sum
        xs = a.collections[0].get_offsets()[0]
        assert tuple(xs) == pytest.approx((0.040, 0.030))
    finally:
        plt.close(fig)


def test_the_tradeoff_labels_do_not_overlap_and_name_every_controller_and_scenario():
    import matplotlib.pyplot as plt
    from orchestrator.analysis.compare import tradeoff_figure
    fig = tradeoff_figure(RUNS)
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        texts = [t for ax in fig.axes for t in ax.texts] + fig.legends[0].get_texts()
        names = [t.get_text() for t in texts]
        assert sorted(names) == ["Afsbsmc", "DesaiFl", "Sbsmc", "disturbed", "kinematic"]
        boxes = [t.get_window_extent(r) for t in texts]
        assert not [(names[i], names[j]) for i in range(len(boxes))
                    for j in range(i + 1, len(boxes)) if _overlap(boxes[i], boxes[j])]
    finally:
        plt.close(fig)


def test_controller_colours_are_apart_from_every_robots_and_the_references():
    many = [f"u{k}.py:C" for k in range(6)]
    controllers = set(plots.controller_colors().values()) | set(
        plots.controller_colors(many).values())
    robots = set(plots.robot_colors([f"r{k}" for k in range(8)], leader="r0").values())
    robots.add(plots.REFERENCE_COLOR)
    assert not controllers & robots
    near = min(np.linalg.norm(np.subtract(to_rgb(c), to_rgb(q)))
               for c in controllers for q in robots)
    assert near >= 0.3
    # robot l of the wedge is not AFSBSMC's red
    wedge = plots.robot_colors(["i", "j", "k", "l"], leader="i")
    assert plots.controller_colors(["Afsbsmc"])["Afsbsmc"] not in wedge.values()


# -- a study's figures -------------------------------------------------------------------
def _study_rows():
    rows = []
    for c in ("sbsmc", "afsbsmc"):
        for k, a in enumerate((0.0, 0.1, 0.2, 0.3)):
            failed = c == "sbsmc" and a == 0.3
            never_settles = c == "afsbsmc" and a == 0.2     # finished, its metric NaN
            rows.append({"controller": c, "disturbance.a_1": a,
                         "status": "failed" if failed else "ok",
                         "rms.mean.L": None if failed or never_settles else 0.02 + a / 10,
                         "rms.mean.Psi": None if failed else 0.03,
                         "chattering.followers.v.tv_per_s": None if failed else 0.1 + k,
                         "chattering.followers.omega.tv_per_s": None if failed else 0.2})
    return rows


def _study():
    from orchestrator.studies.spec import Factor, Study
    return Study(base="disturbed", name="pulse", stop=1.0,
                 factors=[Factor("controller", ("sbsmc", "afsbsmc")),
                          Factor("disturbance.a_1", (0.0, 0.1, 0.2, 0.3))])


def test_a_study_factor_axis_carries_the_unit_its_parameter_declares():
    from orchestrator.formation.builder import preset
    from orchestrator.studies.plots import factor_label
    net = preset("disturbed")
    assert factor_label(net, "disturbance.a_1") == "disturbance.a_1 [m/s]"
    assert factor_label(net, "j.dx0") == "j.dx0 [m]"
    assert factor_label(net, "followers.k1") == "followers.k1 [1/s]"
    assert factor_label(net, "j.dtheta0") == "j.dtheta0 [rad]"
    assert factor_label(net, "controller") == "controller"


def test_a_study_draws_failed_runs_apart_counted_in_the_legend_not_at_zero_error(
        tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    from orchestrator.studies import plots as study_plots
    figures = []
    monkeypatch.setattr(study_plots, "_save", lambda fig, path: figures.append(fig) or path)
    study_plots.study_figures(_study(), _study_rows(), tmp_path)
    fig = figures[0]                                    # against-disturbance.a_1
    try:
        top, strip = fig.axes[0], fig.axes[len(fig.axes) // 2]
        # no point of the error axes at y = 0: the failed run is in the strip below
        for ax in fig.axes[:len(fig.axes) // 2]:
            for line in ax.get_lines():
                assert not np.any(np.asarray(line.get_ydata(), float) == 0.0)
        crosses = [ln for ln in strip.get_lines() if ln.get_marker() == "x"]
        assert [list(ln.get_xdata()) for ln in crosses] == [[0.3], []]
        legend = [t.get_text() for t in top.get_legend().get_texts()]
        assert legend == ["SBSMC (1 failed)", "AFSBSMC"]  # the NaN metric is no failure
        assert top.get_xlabel() == "" and strip.get_xlabel() == "disturbance.a_1 [m/s]"
    finally:
        for f in figures:
            plt.close(f)


def test_a_study_figure_is_written_and_readable(tmp_path):
    from orchestrator.studies.plots import study_figures
    paths = study_figures(_study(), _study_rows(), tmp_path)
    assert [p.name for p in paths] == ["against-disturbance.a_1.png", "tradeoff.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
