"""Formations as files: the shipped presets, the expansion, the errors, both backends."""
import math

import numpy as np
import pytest
import tomli_w

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.formation.files import (PRESET_FILES, formation_from_dict,
                                                  load_formation, load_preset)
from orchestrator.networks.network import load_toml
from orchestrator.running.master import simulate
from conftest import run_cli
from orchestrator.formation.roles import formation_of


PAPER = ("kinematic", "disturbed", "disturbed-as-printed")


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("controller", ["afsbsmc", "sbsmc"])
def test_paper_preset_from_its_file_is_the_python_preset_bit_for_bit(name, controller):
    want, got = preset(name, controller), load_preset(name, controller)
    assert got.to_dict() == want.to_dict()
    assert tomli_w.dumps(got.to_dict()) == tomli_w.dumps(want.to_dict())


def test_wedge_from_its_file_runs_the_same_rows():
    want, got = preset("disturbed"), load_preset("disturbed")
    for net in (want, got):
        net.experiment.stop = 1.0
    a, b = simulate(want, backend="inprocess"), simulate(got, backend="inprocess")
    assert a.columns == b.columns
    assert np.array_equal(a.rows, b.rows)


def test_presets_are_package_data():
    text = open(PRESET_FILES["kinematic"].parents[3] / "pyproject.toml").read()
    assert '"orchestrator.formation" = ["formations/*.toml"]' in text
    assert {"kinematic", "v6", "dynamic", "dynamic-saturated", "delayed-link",
            "lossy-link", "obstacles"} <= set(PRESET_FILES)


NEW = ("v6", "dynamic", "dynamic-saturated", "delayed-link", "lossy-link", "obstacles")


@pytest.mark.parametrize("name", NEW)
def test_new_presets_give_equal_rows_through_fmus_and_in_process(fmu_paths, name):
    net = load_preset(name)
    net.experiment.stop = 0.5
    fmu_dir = fmu_paths["WmrPlant"].parent
    a = simulate(net, backend="fmu", fmu_dir=fmu_dir)
    b = simulate(net, backend="inprocess")
    assert a.columns == b.columns and len(a.rows) == 101
    assert np.array_equal(a.rows, b.rows)


def test_run_takes_a_formation_file_of_six_robots_in_a_v(capsys, tmp_path):
    code, out, err = run_cli(capsys, "run", PRESET_FILES["v6"], "--stop", "2",
                             "--backend", "inprocess", "--quiet", "--out", tmp_path / "r")
    assert code == 0, err
    for f in ("l1", "l2", "l3", "r1", "r2"):
        assert f"rms {f}:" in out
    net = load_formation(PRESET_FILES["v6"])
    assert sum(b.fmu == "WmrPlant" for b in net.blocks.values()) == 6
    assert formation_of(net).followers == {"l1": "a", "l2": "l1", "l3": "l2", "r1": "a", "r2": "r1"}


def test_expand_writes_a_network_toml_that_runs_like_the_file(capsys, tmp_path):
    out = tmp_path / "net.toml"
    code, _, err = run_cli(capsys, "expand", PRESET_FILES["lossy-link"], "--out", out)
    assert code == 0, err
    net = load_toml(out)
    assert net.to_dict() == load_formation(PRESET_FILES["lossy-link"]).to_dict()
    code, _, err = run_cli(capsys, "expand", PRESET_FILES["lossy-link"], "--out", out)
    assert code == 2 and "--force" in err


def test_expand_writes_an_ssp(capsys, tmp_path, fmu_paths):
    from orchestrator.networks.ssp import load_ssp
    out = tmp_path / "net.ssp"
    code, _, err = run_cli(capsys, "expand", "dynamic", "--out", out, "--fmu-dir",
                           fmu_paths["WmrPlant"].parent)
    assert code == 0, err
    net = load_ssp(out)
    assert {b for b in net.blocks} == set(load_preset("dynamic").blocks)


ROBOTS = """
[[robots]]
name = "a"
pose = [0.0, 0.0, 0.0]
"""


def follower(name, leader, psi="1.0 pi", extra=""):
    return (f'\n[[robots]]\nname = "{name}"\nleader = "{leader}"\nL_d = 1.0\n'
            f'Psi_d = "{psi}"\npose = [-1.0, 0.0, 0.0]\n{extra}')


def error_of(capsys, tmp_path, text):
    path = tmp_path / "f.toml"
    path.write_text(text)
    code, out, err = run_cli(capsys, "run", path, "--stop", "0.1", "--backend",
                             "inprocess", "--quiet", "--out", tmp_path / "o")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_a_following_cycle_is_one_line_naming_the_robots(capsys, tmp_path):
    msg = error_of(capsys, tmp_path, ROBOTS + follower("b", "c") + follower("c", "d")
                   + follower("d", "b"))
    assert "f.toml" in msg and "cycle" in msg and "b, c, d" in msg


def test_an_unknown_leader_is_one_line_naming_the_robots(capsys, tmp_path):
    msg = error_of(capsys, tmp_path, ROBOTS + follower("b", "zz"))
    assert "robot 'b' follows unknown robot 'zz'" in msg and "a, b" in msg


@pytest.mark.parametrize("text,words", [
    (ROBOTS + follower("b", "a", psi="three quarters"), "Psi_d"),
    (ROBOTS + '\n[[robots]]\nname = "b"\npose = [1, 2, 3]\n', "exactly one robot follows"),
    (ROBOTS.replace('pose', 'link = { delay = 2 }\npose'), "a link needs a leader"),
    (ROBOTS + follower("b", "a", extra='link = { delay = 1.5 }'), "delay"),
    (ROBOTS + follower("b", "a", extra='plant = { model = "hover" }'), "kinematic or dynamic"),
    (ROBOTS + follower("b", "a", extra='wheels = 3'), "unknown key 'wheels'"),
    (ROBOTS + '\n[[obstacles]]\nx = 1\ny = 1\n', "x, y and radius"),
])
def test_bad_formation_file_is_one_line(capsys, tmp_path, text, words):
    assert words in error_of(capsys, tmp_path, text)


def test_any_tree_of_robots_expands_and_runs():
    # a chain of four with a branch of two on its second robot, mixed blocks per robot
    data = {"experiment": {"stop": 1.0},
            "robots": [{"name": "a", "pose": [0.0, -0.2, 0.3]},
                       {"name": "b", "leader": "a", "L_d": 1.0, "Psi_d": "1 pi",
                        "pose": [-1.0, -0.5, 0.3], "controller": "sbsmc"},
                       {"name": "c", "leader": "b", "L_d": 0.8, "Psi_d": 2.5,
                        "pose": [-2.0, -0.5, 0.3], "plant": {"model": "dynamic"}},
                       {"name": "d", "leader": "c", "L_d": 0.8, "Psi_d": 3.5,
                        "pose": [-3.0, -0.5, 0.3], "link": {"delay": 2}},
                       {"name": "e", "leader": "b", "L_d": 1.2, "Psi_d": "1.25 pi",
                        "pose": [-2.0, -1.5, 0.3], "link": {"p_drop": 0.2, "seed": 3}},
                       {"name": "f", "leader": "e", "L_d": 1.2, "Psi_d": "0.75pi",
                        "pose": [-3.0, -1.0, 0.3], "gains": {"k1": 0.05}}]}
    net = formation_from_dict(data, "tree.toml")
    assert net.blocks["b_ctrl"].fmu == "Sbsmc"
    assert net.blocks["c"].fmu == "WmrDynamicPlant" and "c_track" in net.blocks
    assert net.blocks["d_link"].fmu == "Link" and net.blocks["e_link"].fmu == "InstantLink"
    assert net.blocks["f_ctrl"].parameters["k1"] == 0.05
    assert net.blocks["f_ctrl"].parameters["Psi_d"] == 0.75 * math.pi
    r = simulate(net, backend="inprocess")
    assert r.status == "ok" and len(r.rows) == 201
    # the links start from the leader's initial pose, the wires go through them
    assert net.blocks["d_link"].parameters["x0"] == -2.0
    srcs = {c.dst: c.src for c in net.connections}
    assert srcs["d_ctrl.x_l"] == "d_link.x" and srcs["d_link.x_s"] == "c.x"
    assert srcs["c_track.v_c"] == "c_ctrl.v" and srcs["c.tau_R"] == "c_track.tau_R"


def test_unknown_robot_class_is_refused():
    data = {"robots": [{"name": "a", "pose": [0, 0, 0],
                        "plant": {"model": "dynamic", "robot": "roomba"}}]}
    with pytest.raises(NetworkError, match="turtlebot3-burger"):
        formation_from_dict(data, "x.toml")
