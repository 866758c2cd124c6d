"""The FMI 3.0 FMUs built from the blocks (fmus/, pythonfmu3): fmpy's validation, fmpy's
simulate_fmu equal to the plain block, the build skipped when unchanged, a user block,
a failure mid-run, the paper's tables on FMI 3.0."""
import json
import random

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from blocks import registry
from conftest import run_cli
from orchestrator.networks.network import Network, save_toml
from test_fmus import BLOCKS, PARAMS, declared_experiment


# inputs held constant for fmpy's simulate_fmu (start values), away from singular points
CONSTANT_INPUTS = {
    "x_l": 0.4, "y_l": -0.3, "theta_l": 0.2, "v_l": 0.15, "omega_l": 0.05,
    "x": -0.6, "y": -0.9, "theta": 0.35,
}


def _inputs(cls):
    rng = random.Random(3)
    return {i.name: CONSTANT_INPUTS.get(i.name, rng.uniform(-1.0, 1.0)) for i in cls.INPUTS}


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_fmi3_fmu_passes_fmpy_validation(fmu3_paths, name):
    assert validate_fmu(str(fmu3_paths[name])) == []
    md = read_model_description(str(fmu3_paths[name]))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None
    block = BLOCKS[name]
    assert declared_experiment(md) == block.DEFAULT_EXPERIMENT
    # the same true ModelStructure as the FMI 2.0 FMU
    deps = {u.variable.name: sorted(v.name for v in u.dependencies) for u in md.outputs}
    assert deps == {o.name: sorted(o.depends) for o in block.OUTPUTS}


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_fmi3_fmu_in_simulate_fmu_equals_the_plain_block(fmu3_paths, name):
    cls = BLOCKS[name]
    inputs = _inputs(cls)
    h, stop = 0.01, 2.0
    res = simulate_fmu(str(fmu3_paths[name]), start_time=0.0, stop_time=stop,
                       output_interval=h, start_values={**PARAMS[name], **inputs},
                       fmi_call_logger=None)
    ref = cls(name="ref", **PARAMS[name])
    for k, v in inputs.items():
        setattr(ref, k, v)
    ref.initialize(0.0)
    want = [list(ref.outputs())]
    for k in range(len(res) - 1):
        t, t_next = k * h, (k + 1) * h
        ref.step(t, t_next - t)
        want.append(list(ref.outputs()))
    want = np.array(want)
    got = np.array([[row[o.name] for o in cls.OUTPUTS] for row in res])
    assert len(res) == round(stop / h) + 1
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["Sbsmc", "WmrPlant", "Link"])
def test_fmi3_fmu_gives_the_numbers_of_the_plain_block_for_changing_inputs(fmu3_paths, name):
    rng = random.Random(7)
    cls = BLOCKS[name]
    ref = cls(name="inst", **PARAMS[name])
    ref.initialize(0.0)
    path = fmu3_paths[name]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="inst")
    fmu.instantiate()
    for k, v in PARAMS[name].items():
        fmu.setFloat64([vr[k]], [v])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    in_vr = [vr[i.name] for i in cls.INPUTS]
    out_vr = [vr[o.name] for o in cls.OUTPUTS]
    h = 0.005
    for k in range(200):
        u = [rng.uniform(-2, 2) for _ in cls.INPUTS]
        if in_vr:
            fmu.setFloat64(in_vr, u)
            ref.set_inputs(u)
        assert fmu.getFloat64(out_vr) == pytest.approx(list(ref.outputs()), abs=1e-12, rel=1e-12)
        fmu.doStep(k * h, h)
        ref.step(k * h, h)
    fmu.terminate()
    fmu.freeInstance()


def test_fmi3_build_is_skipped_when_unchanged_and_kept_apart_from_fmi2(tmp_path):
    from fmus.build import build_block
    first = build_block("WmrPlant", tmp_path, fmi=3)
    stamp = first.with_name("WmrPlant.fmu.sha256").read_text()
    mtime = first.stat().st_mtime_ns
    again = build_block("WmrPlant", tmp_path, fmi=3)
    assert again == first and first.stat().st_mtime_ns == mtime
    assert read_model_description(str(first)).fmiVersion == "3.0"
    # the FMI 2.0 build of the same block has another digest: it rebuilds
    two = build_block("WmrPlant", tmp_path, fmi=2)
    assert read_model_description(str(two)).fmiVersion == "2.0"
    assert two.with_name("WmrPlant.fmu.sha256").read_text() != stamp


def test_fmi3_build_of_a_user_block_from_the_cli(tmp_path, capsys):
    src = tmp_path / "myblocks.py"
    code, out, err = run_cli(capsys, "new", "controller", "MyCtrl", "--out", src)
    assert code == 0, err
    code, out, err = run_cli(capsys, "build", "--fmi", "3", f"{src}:MyCtrl",
                             "--out", tmp_path / "out")
    assert code == 0, err
    fmu = tmp_path / "out" / "MyCtrl.fmu"
    assert out.strip() == str(fmu)
    assert validate_fmu(str(fmu)) == []
    cls = registry.resolve(f"{src}:MyCtrl")
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0"
    assert [v.name for v in md.modelVariables if v.causality == "output"] == \
        [o.name for o in cls.OUTPUTS]


FAULTY3 = '''
from blocks import Block, Input, Output, Param


class Faulty3(Block):
    DESCRIPTION = "y = u until t_fault, then its step fails"
    PARAMETERS = (Param("t_fault", 1.0, "s", "time of the fault"),)
    INPUTS = (Input("u", 0.0, "1", "signal"),)
    OUTPUTS = (Output("y", "1", "u", ("u",)),)

    def _reset(self, start_time):
        self.t = start_time

    def _evaluate(self):
        return (self.u,)

    def _advance(self, t, h):
        if t + 1e-12 >= self.t_fault:
            raise RuntimeError(f"injected failure at t = {t!r} s")
        self.t = t + h
'''


def test_an_fmi3_fmu_that_fails_mid_run_gives_one_line(tmp_path, capsys):
    from fmus.build import build_block
    src = tmp_path / "faulty3.py"
    src.write_text(FAULTY3)
    fmu = build_block(f"{src}:Faulty3", tmp_path / "fmu", fmi=3)
    net = Network(name="faults3")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("reference", "EightTrajectory")
    net.add("bad", str(fmu), t_fault=0.5)
    net.connect("reference.x", "bad.u")
    path = tmp_path / "faults3.toml"
    save_toml(net, path)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet")
    assert code == 1
    line = ("instance 'bad' (Faulty3.fmu): fmi3DoStep returned discard at t = 0.5 s: "
            "bad: step from t = 0.5 s failed: RuntimeError('injected failure at t = 0.5 s')")
    assert line in err, err
    assert "kept 6 rows" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and line in s["reason"]


# -- the paper on FMI 3.0 FMUs -----------------------------------------------------------
def test_paper_on_fmi3_fmus_reproduces_the_fmi2_tables(tmp_path, monkeypatch, fmu_paths):
    import fmus.build
    from orchestrator.analysis.paper import run_paper
    from orchestrator.files.csv import read_csv
    monkeypatch.setattr(fmus.build, "DEFAULT_OUT", tmp_path / "build")
    kw = dict(stop=4.0, t_settle=2.0, quiet=True, record="all", animation="none", jobs=2)
    s2 = run_paper(tmp_path / "p2", **kw)
    s3 = run_paper(tmp_path / "p3", fmi="3", **kw)
    assert (tmp_path / "build" / "fmi3" / "Sbsmc.fmu").is_file()
    md = read_model_description(str(tmp_path / "build" / "fmi3" / "Sbsmc.fmu"))
    assert md.fmiVersion == "3.0"
    assert len(s2["runs"]) == len(s3["runs"]) == 4
    for a, b in zip(s2["runs"], s3["runs"]):
        assert a["status"] == b["status"] == "ok", (a["reason"], b["reason"])
        for key in ("rms", "leader_rms", "leader_final", "chattering", "guard_hits"):
            np.testing.assert_allclose(np.array(_numbers(b[key])), np.array(_numbers(a[key])),
                                       rtol=0, atol=1e-12, err_msg=key)
        h2, d2 = read_csv(tmp_path / "p2" / a["csv"])
        h3, d3 = read_csv(tmp_path / "p3" / b["csv"])
        assert h2 == h3
        np.testing.assert_allclose(d3, d2, rtol=0, atol=1e-12)
    # the tables' text differs only in the runs' wall times (the last column)
    t2 = (tmp_path / "p2" / "tables.md").read_text().splitlines()
    t3 = (tmp_path / "p3" / "tables.md").read_text().splitlines()
    assert len(t2) == len(t3) > 20
    wall = lambda line: line.rsplit("|", 2)[0] if " | ok | " in line else line  # noqa: E731
    assert [wall(x) for x in t2] == [wall(x) for x in t3]


def _numbers(value):
    """The numbers of a summary entry (a number, or a dict/list of them), in order."""
    if isinstance(value, dict):
        return [x for k in sorted(value) for x in _numbers(value[k])]
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _numbers(v)]
    return [float("nan") if value is None else float(value)]


def test_a_run_on_a_folder_built_with_fmi3_stays_fmi3(tmp_path, capsys):
    d = tmp_path / "f3"
    code, _, err = run_cli(capsys, "build", "--fmi", "3", "--out", d)
    assert code == 0, err
    stamps = {p.name: p.read_text() for p in d.glob("*.sha256")}
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--fmu-dir", d,
                           "--out", tmp_path / "r3", "--quiet")
    assert code == 0, err
    # nothing rebuilt as FMI 2.0 into the FMI 3.0 folder
    assert {p.name: p.read_text() for p in d.glob("*.sha256")} == stamps
    assert read_model_description(str(d / "Sbsmc.fmu")).fmiVersion == "3.0"
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1",
                           "--out", tmp_path / "r2", "--quiet")
    assert code == 0, err
    assert (tmp_path / "r3" / "results.csv").read_text() == \
        (tmp_path / "r2" / "results.csv").read_text()
