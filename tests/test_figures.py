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
