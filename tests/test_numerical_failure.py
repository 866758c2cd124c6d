"""Numerical failure detected at the step it happens, reported with the block and the
time, the run stopped or flagged as the user chose: divergence past a bound, the b = 0
singularity guard, a NaN appearing in a block."""
import json
import math

import pytest

from conftest import run_cli
from orchestrator.errors import SimulationError
from orchestrator.formation.builder import preset
from orchestrator.formation.roles import DIVERGENCE_BOUND
from orchestrator.running.master import simulate


def crippled(stop=40.0):
    """j cannot move faster than 1 cm/s while its leader drives the eight: j falls
    behind and its separation error grows without bound."""
    net = preset("kinematic")
    net.experiment.stop = stop
    net.blocks["j"].parameters["v_max"] = 0.01
    return net


def test_a_diverging_follower_stops_the_run_at_the_step_it_passes_its_bound():
    net = crippled()
    with pytest.raises(SimulationError) as info:
        simulate(net, backend="inprocess", limits={"j_ctrl.e_L": 1.5})
    message, result = str(info.value), info.value.result
    assert message.startswith("j_ctrl.e_L = ") and "past its bound 1.5 at t = " in message
    assert "the follower has diverged; the run was stopped there" in message
    e_L = result.column("j_ctrl.e_L")
    assert abs(e_L[-1]) > 1.5 and (abs(e_L[:-1]) <= 1.5).all()   # the row it happened
    t = result.rows[-1, 0]
    assert f"t = {round(float(t), 12)!r} s" in message
    assert result.status == "failed"


def test_flag_instead_of_stop_runs_to_the_end_and_records_it(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "run", "kinematic", "--stop", "40", "--set", "j.v_max=0.01",
                           "--limit", "j_ctrl.e_L=1.5", "--on-limit", "flag", "--quiet",
                           "--backend", "inprocess", "--out", tmp_path / "o")
    assert code == 0 and "flagged: j_ctrl.e_L = " in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "ok" and s["rows"] == 8001
    assert len(s["flags"]) == 1 and "past its bound 1.5" in s["flags"][0]


def test_the_default_divergence_bound_does_not_fire_on_the_paper_runs():
    net = preset("disturbed", "sbsmc")
    net.experiment.stop = 40.0
    r = simulate(net, backend="inprocess")
    assert r.status == "ok" and not r.warnings
    assert max(abs(r.column(f"{f}_ctrl.e_L")).max() for f in "jkl") < DIVERGENCE_BOUND / 5


def test_the_b_zero_guard_is_reported_with_the_block_and_time(capsys, tmp_path):
    # b_min above |b| everywhere: the guard lifts b at the first sample
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--quiet",
                           "--set", "k_ctrl.b_min=100", "--backend", "inprocess",
                           "--out", tmp_path / "o")
    assert code == 1
    assert ("k_ctrl: |b| < b_min at t = 0.0 s (step k = 0): the b = 0 singularity guard "
            "lifted b") in err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "failed" and s["rows"] == 1
    code, out, _ = run_cli(capsys, "run", "kinematic", "--stop", "1", "--quiet",
                           "--set", "k_ctrl.b_min=100", "--backend", "inprocess",
                           "--on-limit", "flag", "--out", tmp_path / "f")
    assert code == 0 and "flagged: k_ctrl: |b| < b_min at t = 0.0 s" in out


def test_a_nan_is_traced_to_the_block_it_appears_in(faulty_fmu, fmu_paths):
    # "down" is declared first, so its column comes first; the NaN appears in "src" and
    # reaches "down" in the same row (zero delay): the report names src, not down
    from orchestrator.networks.network import Network
    net = Network(name="nan")
    net.experiment.stop, net.experiment.step = 1.0, 0.1
    net.add("down", str(faulty_fmu))
    net.add("src", str(faulty_fmu), mode=3.0, t_fault=0.5)
    net.add("reference", "EightTrajectory")
    net.connect("reference.x", "src.u")
    net.connect("src.y", "down.u")
    with pytest.raises(SimulationError) as info:
        simulate(net)
    assert str(info.value).startswith("src.y is nan at t = 0.5 s (step k = 5)")
    r = info.value.result
    assert len(r.rows) == 6 and math.isnan(r.column("down.y")[-1])
