"""Studies without a cluster: the spec and its expansion, factors on a network, the
table's journal, settling times, and one run as a task computes it (the cluster tests
are in test_study_cluster.py)."""
import argparse
import math

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.formation.builder import preset
from orchestrator.studies import spec as S
from orchestrator.studies.cli import BUILTIN_STUDIES, add_arguments, study_from_args
from orchestrator.studies.engine import base_networks, execute
from orchestrator.studies.table import (TableWriter, columns_for, read_journal,
                                        settling_times)
from orchestrator.formation.roles import formation_of


def args_of(*argv):
    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args([str(a) for a in argv])


def test_shorthand_and_toml_say_the_same(tmp_path):
    a = study_from_args(args_of("kinematic", "--controller", "sbsmc,afsbsmc",
                                "--linspace", "disturbance.a_1=0:0.1:11",
                                "--random", "j.dx0=normal(0,0.2)", "--samples", "4",
                                "--seed", "7", "--stop", "40"))
    f = tmp_path / "s.toml"
    f.write_text('[study]\nname = "kinematic"\nbase = "kinematic"\nstop = 40.0\nseed = 7\n'
                 'samples = 4\n[factors]\ncontroller = ["sbsmc", "afsbsmc"]\n'
                 'disturbance.a_1 = { linspace = [0.0, 0.1, 11] }\n'
                 '"j.dx0" = { normal = [0.0, 0.2] }\n')
    b = S.load_study(f)
    assert a.to_dict() == b.to_dict()
    assert a.factors[1].values == tuple(round(0.01 * k, 12) for k in range(11))
    # the stored form loads back to the same study
    a.save(tmp_path / "back.toml")
    assert S.load_study(tmp_path / "back.toml").to_dict() == a.to_dict()


def test_expansion_full_factorial_and_common_draws():
    study = S.Study("kinematic", [S.Factor("controller", ("sbsmc", "afsbsmc")),
                                  S.Factor("j_ctrl.k1", (0.01, 0.02, 0.03)),
                                  S.Factor("j.dx0", dist="normal", params=(0.0, 0.2))],
                    samples=5, seed=3)
    runs = S.expand(study, version="v")
    assert len(runs) == 2 * 3 * 5
    assert [r.run for r in runs] == list(range(30))
    assert len({r.hash for r in runs}) == 30
    # the last grid factor varies fastest, then the draws
    assert [r.values["j_ctrl.k1"] for r in runs[:10:5]] == [0.01, 0.02]
    # every grid point gets the same draws (common random numbers)
    draws = [[r.values["j.dx0"] for r in runs if r.values["j_ctrl.k1"] == k
              and r.values["controller"] == c] for k in (0.01, 0.03) for c in ("sbsmc", "afsbsmc")]
    assert all(d == draws[0] for d in draws)
    assert np.std(draws[0]) > 0
    # the same seed gives the same runs, another seed others
    assert [r.hash for r in S.expand(study, version="v")] == [r.hash for r in runs]
    study.seed = 4
    assert S.expand(study, version="v")[0].values["j.dx0"] != runs[0].values["j.dx0"]
    # the hash covers the code version and the experiment
    study.seed = 3
    assert S.expand(study, version="w")[0].hash != runs[0].hash
    study.stop = 10.0
    assert S.expand(study, version="v")[0].hash != runs[0].hash


def test_formation_level_factors_on_the_wedge():
    net = preset("disturbed", "sbsmc")
    before = dict(net.blocks["disturbance"].parameters)
    x0 = net.blocks["j"].parameters["x0"]
    S.apply(net, {"disturbance.pulse": 0.07, "j.dx0": 0.1, "l.dtheta0": -0.2,
                  "followers.g": 0.05, "followers.k1": 0.3, "k_ctrl.Lambda1": 4.0})
    p = net.blocks["disturbance"].parameters
    for n in range(1, 9):
        a = before[f"a_{n}"]
        assert p[f"a_{n}"] == (0.0 if a == 0 else math.copysign(0.07, a))
        assert p[f"t_{n}"] == before[f"t_{n}"]
    assert net.blocks["j"].parameters["x0"] == pytest.approx(x0 + 0.1)
    assert net.blocks["l"].parameters["theta0"] == pytest.approx(-0.2)
    for f in "jkl":
        c = net.blocks[f"{f}_ctrl"].parameters
        assert (c["g1"], c["g2"], c["k1"]) == (0.05, 0.05, 0.3)
    assert net.blocks["i_ctrl"].parameters["k1"] == 0.1        # the leader is no follower
    assert net.blocks["k_ctrl"].parameters["Lambda1"] == 4.0


@pytest.mark.parametrize("name, words", [
    ("q.x0", ["unknown instance 'q'"]),
    ("j.x9", ["no parameter 'x9'", "dx0"]),
    ("followers.zz", ["no parameter 'zz'"]),
    ("disturbance.pulse", ["no pulse", "disturbance.a_1"]),     # on the kinematic base
    ("jx0", ["INSTANCE.PARAMETER", "ROBOT.dx0"]),
])
def test_bad_factor_names_are_refused_before_any_run(name, words):
    study = S.Study("kinematic", [S.Factor(name, (0.1,))])
    with pytest.raises(S.StudyError) as e:
        S.check_factors(study, preset("kinematic"))
    for w in words:
        assert w in str(e.value)


@pytest.mark.parametrize("argv, words", [
    (["--grid", "j.x0=1,x"], ["--grid", "'x' is not a number"]),
    (["--grid", "j.x0=1,1"], ["given twice"]),
    (["--linspace", "j.x0=0:1"], ["LO:HI:N"]),
    (["--linspace", "j.x0=0:1:2.5"], ["whole number"]),
    (["--random", "j.x0=gauss(0,1)"], ["normal(MU,SIGMA)"]),
    (["--random", "j.x0=normal(0,-1)"], ["sigma must be > 0"]),
    (["--controller", "pid"], ["unknown controller 'pid'", "sbsmc"]),
    (["--grid", "j.x0=1,2", "--samples", "3"], ["no factor is random"]),
])
def test_bad_command_lines_get_one_line(capsys, tmp_path, argv, words):
    code = main(["study", "kinematic", "--out", str(tmp_path / "o"), *argv])
    out, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    for w in words:
        assert w in err
    assert not (tmp_path / "o").exists()


def test_builtin_studies_load_and_expand():
    assert set(BUILTIN_STUDIES) == {"disturbance-height", "initial-poses", "sbsmc-gains"}
    sizes = {}
    for name, path in BUILTIN_STUDIES.items():
        study = S.load_study(path)
        assert base_networks(study)               # checks every factor on its base
        sizes[name] = (len(S.expand(study, version="v")), study)
    n_ctrl = len(S.controller_names())
    assert sizes["disturbance-height"][0] == 11 * n_ctrl
    assert sizes["initial-poses"][0] == 200 * n_ctrl
    poses = sizes["initial-poses"][1]
    assert {f.name for f in poses.randoms} == {f"{r}.{q}" for r in "jkl"
                                              for q in ("dx0", "dy0", "dtheta0")}
    assert all(f.params == (0.0, 0.2) for f in poses.randoms)
    assert sizes["sbsmc-gains"][0] == 25


def test_journal_cut_short_loses_only_the_cut_row(tmp_path):
    cols = columns_for(["controller", "j.x0"], formation_of(preset("kinematic")))
    w = TableWriter(tmp_path, cols)
    for k in range(3):
        assert w.add({"run": k, "hash": f"h{k}", "controller": "sbsmc", "j.x0": 0.1 * k,
                      "sample": -1, "status": "ok", "reason": "a, \"quoted\"\nreason",
                      "rms.j.L": 1.0 / 3 + k, "wall_s": 0.5})
    assert not w.add({"run": 0, "hash": "h0", "status": "ok"})      # never twice
    w.close()
    text = (tmp_path / "runs.csv").read_text()
    (tmp_path / "runs.csv").write_text(text[:-40])                  # a killed write
    header, rows = read_journal(tmp_path / "runs.csv")
    assert header == cols
    assert [r["hash"] for r in rows] == ["h0", "h1"]
    assert rows[1]["rms.j.L"] == 1.0 / 3 + 1                        # exact round trip
    assert rows[1]["reason"] == "a, \"quoted\"\nreason"
    assert rows[0]["settle.j"] is None


def test_settling_time_is_the_last_exit_from_the_band():
    t = np.arange(0.0, 10.01, 1.0)
    e_L = np.array([0.5, 0.2, 0.01, 0.09, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    e_P = np.zeros_like(t)
    e_P[6] = 0.06                                         # the bearing leaves once more
    cols = {"time": t, "j_ctrl.e_L": e_L, "j_ctrl.e_Psi": e_P,
            "k_ctrl.e_L": np.zeros_like(t), "k_ctrl.e_Psi": np.zeros_like(t),
            "l_ctrl.e_L": e_L[::-1].copy(), "l_ctrl.e_Psi": np.zeros_like(t)}
    s = settling_times(cols.get, ["j", "k", "l"], (0.05, 0.05))
    assert s["j"] == 7.0 and s["k"] == 0.0
    assert math.isnan(s["l"]) and math.isnan(s["max"])    # l ends outside the band
    s = settling_times(cols.get, ["j", "k"], (0.05, 0.05))
    assert s["max"] == 7.0


def _task(net, run=0, values=None):
    return {"run": run, "hash": "h", "sample": -1, "values": values or {},
            "net": net.to_dict(), "backend": "inprocess", "t_settle": 1.0,
            "settle_band": [0.05, 0.05], "on_limit": "stop", "fmus": None, "shipped": {},
            "keep_rows": False}


def test_a_task_row_holds_the_summary_of_the_same_run():
    from orchestrator.running.master import simulate
    from orchestrator.running.results import summary
    net = preset("disturbed", "sbsmc")
    net.experiment.stop = 2.0
    row = execute(_task(net))["row"]
    s = summary(simulate(net, backend="inprocess"), net, 1.0)
    assert row["status"] == "ok" and row["t_end"] == 2.0
    for f in "jkl":
        assert row[f"rms.{f}.L"] == s["rms"][f]["L"]
        assert row[f"chattering.{f}.omega.tv_per_s"] == s["chattering"][f]["omega"]["tv_per_s"]
    assert row["rms.mean.L"] == pytest.approx(np.mean([s["rms"][f]["L"] for f in "jkl"]))
    assert set(row) >= set(columns_for([], formation_of(net))) - {"flags"} | {"flags"}


def test_a_failed_run_is_a_row_not_an_exception():
    net = preset("kinematic", "sbsmc")
    net.experiment.stop = 1.0
    net.blocks["j_ctrl"].parameters["k1"] = -1.0          # refused at initialization
    row = execute(_task(net, 4, {"j_ctrl.k1": -1.0}))["row"]
    assert row["status"] == "failed" and row["run"] == 4
    assert "k1" in row["reason"] and "-1.0" in row["reason"]
    assert row["j_ctrl.k1"] == -1.0


def test_a_study_file_takes_no_factors_on_the_command_line(capsys, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[study]\nbase = "kinematic"\n[factors]\n"j.dx0" = [0.0, 0.1]\n')
    code = main(["study", str(f), "--grid", "j.x0=1,2", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "the factors are in the study file" in err
    code = main(["study", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "give a study file" in err
    code = main(["study", "--resume", "--out", str(tmp_path / "none")])
    err = capsys.readouterr().err
    assert code == 2 and "holds no study.toml" in err
