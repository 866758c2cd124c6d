"""FMI 3.0 beside FMI 2.0: the FMI 3.0 FMUs built from the same block classes, the
master running them (alone and mixed with FMI 2.0 units), and what it refuses."""
import json
import random
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from blocks import registry
from conftest import run_cli
from orchestrator.errors import NetworkError
from orchestrator.fmi.model import interface_from_model_description
from orchestrator.fmi.units import Fmi2Unit, Fmi3Unit, FmuCache, fmu_unit
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Network, save_toml
from orchestrator.running.master import simulate

from test_fmus import BLOCKS, PARAMS, declared_experiment

# inputs held constant for fmpy's simulate_fmu (start values), away from singular points
CONSTANT_INPUTS = {
    "x_l": 0.4, "y_l": -0.3, "theta_l": 0.2, "v_l": 0.15, "omega_l": 0.05,
    "x": -0.6, "y": -0.9, "theta": 0.35,
}


@pytest.fixture(scope="module")
def fmu3_paths(tmp_path_factory):
    from fmus.build import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmi3"), fmi=3)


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


# -- the master on FMI 3.0 units ------------------------------------------------------


def test_interface_of_an_fmi3_fmu_is_that_of_its_fmi2_twin(fmu3_paths, fmu_paths):
    for name in ("Sbsmc", "WmrPlant", "EightTrajectory"):
        i3 = interface_from_model_description(read_model_description(str(fmu3_paths[name])))
        i2 = interface_from_model_description(read_model_description(str(fmu_paths[name])))
        for table in ("inputs", "outputs", "parameters"):
            a, b = getattr(i3, table), getattr(i2, table)
            assert list(a) == list(b)
            assert [(v.type, v.unit, v.start) for v in a.values()] == \
                [(v.type, v.unit, v.start) for v in b.values()]
            assert {v.fmi_type for v in a.values()} <= {"Float64"}
        assert i3.depends == i2.depends


def test_the_unit_of_an_fmi3_fmu_is_an_fmi3_unit(fmu3_paths, fmu_paths):
    cache = FmuCache()
    try:
        u3 = fmu_unit("a", fmu3_paths["WmrPlant"], cache)
        u2 = fmu_unit("b", fmu_paths["WmrPlant"], cache)
        assert type(u3) is Fmi3Unit and type(u2) is Fmi2Unit
        for u in (u3, u2):
            u.instantiate(0.0, 1.0)
            u.set_parameters({"x0": 0.75})
            u.enter_initialization()
            u.exit_initialization()
            get, buf = u.reader("Real", ["x", "y"])
            assert get() == 0 and list(buf) == [0.75, 0.0]
            u.close()
    finally:
        cache.close()


def _kinematic(stop):
    net = preset("kinematic", "sbsmc")
    net.experiment.stop = stop
    return net


def test_a_network_mixing_fmi2_and_fmi3_units_equals_the_fmi2_run(fmu3_paths):
    ref = simulate(_kinematic(4.0))
    mixed = _kinematic(4.0)
    mixed.blocks["j_ctrl"].fmu = str(fmu3_paths["Sbsmc"])
    mixed.blocks["reference"].fmu = str(fmu3_paths["EightTrajectory"])
    got = simulate(mixed)
    assert got.columns == ref.columns and got.rows.shape == ref.rows.shape
    np.testing.assert_allclose(got.rows, ref.rows, rtol=0, atol=1e-12)
    every3 = _kinematic(4.0)
    for b in every3.blocks.values():
        b.fmu = str(fmu3_paths[b.fmu])
    np.testing.assert_allclose(simulate(every3).rows, ref.rows, rtol=0, atol=1e-12)


def test_a_mixed_network_runs_from_the_cli_with_isolation(fmu3_paths, tmp_path, capsys):
    net = _kinematic(1.0)
    net.blocks["k_ctrl"].fmu = str(fmu3_paths["Sbsmc"])
    path = tmp_path / "mixed.toml"
    save_toml(net, path)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet", "--isolate")
    assert code == 0, err
    code, _, err = run_cli(capsys, "run", path, "--out", tmp_path / "plain", "--quiet")
    assert code == 0, err
    assert (out / "results.csv").read_text() == (tmp_path / "plain" / "results.csv").read_text()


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


def _rewrite(src, dst, edit=None, drop=()):
    """A copy of the FMU ``src`` with its modelDescription edited and members dropped."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and edit:
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return dst


def _variable(xml):
    return lambda text: text.replace("</ModelVariables>", xml + "\n</ModelVariables>")


REFUSED = {
    "clock": (_variable('<Clock name="tick" valueReference="90" causality="input" '
                        'variability="discrete" intervalVariability="triggered"/>'),
              "FMI 3.0 clocks: variable 'tick' is a Clock"),
    "clocked": (_variable('<Float64 name="z" valueReference="91" causality="local" '
                          'variability="discrete" clocks="90"/>'
                          '<Clock name="tick" valueReference="90" causality="local" '
                          'variability="discrete" intervalVariability="triggered"/>'),
                "FMI 3.0 clocks: variable 'z' is clocked by another variable"),
    "array": (_variable('<Float64 name="arr" valueReference="92" causality="local" '
                        'variability="continuous"><Dimension start="3"/></Float64>'),
              "FMI 3.0 arrays: variable 'arr' has <Dimension> elements"),
    "float32": (_variable('<Float32 name="f" valueReference="93" causality="parameter" '
                          'variability="fixed" start="1"/>'),
                "FMI 3.0 type Float32: parameter 'f'"),
    "model-exchange": (lambda t: t.replace("<CoSimulation ", "<ModelExchange "),
                       "a model-exchange FMU without co-simulation; this master runs FMI "
                       "3.0 co-simulation FMUs"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_check_refuses_what_this_master_does_not_run_in_one_line(fmu3_paths, tmp_path,
                                                                 capsys, case):
    edit, message = REFUSED[case]
    bad = _rewrite(fmu3_paths["WmrPlant"], tmp_path / "Bad.fmu", edit)
    cache = FmuCache()
    try:
        with pytest.raises(NetworkError) as exc:
            cache.model_description(bad)
    finally:
        cache.close()
    text = str(exc.value)
    assert message in text and "\n" not in text, text
    # info shows it, marked with what run says (issue 25, case 8); run refuses it
    code, out, err = run_cli(capsys, "info", bad)
    assert code == 0 and f"run refuses it: {text}" in out, err
    code, _, err = run_cli(capsys, "run", bad, "--quiet", "--out", tmp_path / "o")
    assert code != 0 and message in err


def test_check_refuses_an_fmi3_fmu_without_a_binary_for_this_platform(fmu3_paths, tmp_path):
    bad = _rewrite(fmu3_paths["WmrPlant"], tmp_path / "NoLinux.fmu",
                   drop=("binaries/x86_64-linux/WmrPlant.so",
                         "binaries/x86_64-linux/libpythonfmu-export.so"))
    cache = FmuCache()
    try:
        with pytest.raises(NetworkError, match=r"no binaries/x86_64-linux/WmrPlant\.so for "
                                               r"this platform; it has binaries for "
                                               r"x86_64-windows only"):
            cache.model_description(bad)
    finally:
        cache.close()


def test_info_and_validate_know_fmi3(fmu3_paths, tmp_path, capsys):
    code, out, err = run_cli(capsys, "info", fmu3_paths["Sbsmc"])
    assert code == 0, err
    assert "3.0" in out and "x_l" in out
    net = _kinematic(1.0)
    net.blocks["j_ctrl"].fmu = str(fmu3_paths["Sbsmc"])
    path = tmp_path / "mixed.toml"
    save_toml(net, path)
    code, out, err = run_cli(capsys, "validate", path)
    assert code == 0, err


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


@pytest.mark.parametrize("version,message", [
    ("3.0", "not a readable FMI 3.0 FMU: KeyError 'ScalarVariable'"),
    ("1.0", "FMI 1.0; this master runs FMI 2.0 and 3.0 co-simulation FMUs"),
    ("4.0", "FMI 4.0; this master runs FMI 2.0 and 3.0 co-simulation FMUs")])
def test_other_fmi_versions_and_an_fmi2_layout_claiming_3_are_refused_in_one_line(
        fmu_paths, tmp_path, capsys, version, message):
    bad = _rewrite(fmu_paths["WmrPlant"], tmp_path / "Claims.fmu",
                   lambda t: t.replace('fmiVersion="2.0"', f'fmiVersion="{version}"'))
    code, _, err = run_cli(capsys, "validate", bad)
    assert code == 2 and message in err and err.count("\n") == 1, err


# -- every type the master connects, FMI 2.0 (C) into FMI 3.0 (pythonfmu3) ------------------
TYPED3 = '''"""A test FMU of FMI 3.0 with a variable of every type the master connects."""
from pythonfmu3 import (Boolean, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32,
                        Int64, String)

_IN, _OUT, _PAR = Fmi3Causality.input, Fmi3Causality.output, Fmi3Causality.parameter
_D, _F = Fmi3Variability.discrete, Fmi3Variability.fixed


class Typed3(Fmi3Slave):

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "typed FMI 3.0 test FMU"
        self.n_i, self.big_i, self.b_in, self.s_in, self.u = 0, 0, False, "", 0.0
        self.offset, self.gain, self.label = 0, 1.0, "L"
        self.count, self.t = 0, 0.0
        for var in (
                Int32("n_i", causality=_IN, variability=_D, start=0),
                Int64("big_i", causality=_IN, variability=_D, start=0),
                Boolean("b_in", causality=_IN, variability=_D, start=False),
                String("s_in", causality=_IN, variability=_D, start=""),
                Float64("u", causality=_IN, variability=Fmi3Variability.continuous, start=0.0),
                Int32("offset", causality=_PAR, variability=_F, start=0),
                Float64("gain", causality=_PAR, variability=_F, start=1.0),
                String("label", causality=_PAR, variability=_F, start="L"),
                Int32("n_out", causality=_OUT, variability=_D,
                      getter=lambda: self.n_i + self.offset),
                Int64("big_out", causality=_OUT, variability=_D,
                      getter=lambda: 2 * self.big_i),
                Boolean("b_out", causality=_OUT, variability=_D, getter=lambda: not self.b_in),
                String("s_echo", causality=_OUT, variability=_D,
                       getter=lambda: self.label + self.s_in),
                Float64("y", causality=_OUT, variability=Fmi3Variability.continuous,
                        getter=lambda: self.gain * self.u),
                Int32("count", causality=_OUT, variability=_D, getter=lambda: self.count),
                Float64("time", causality=Fmi3Causality.independent,
                        variability=Fmi3Variability.continuous, getter=lambda: self.t)):
            self.register_variable(var)

    def do_step(self, current_time, step_size):
        self.count += 1
        self.t = current_time + step_size
        return True
'''


def test_fmi3_int32_int64_boolean_string_float64_wired_from_an_fmi2_c_fmu(tmp_path):
    from fmus.build import build_script
    from thirdparty import typed_fmu
    a = typed_fmu(tmp_path / "c")
    (tmp_path / "typed3.py").write_text(TYPED3)
    b = build_script(tmp_path / "typed3.py", tmp_path / "Typed3.fmu", fmi=3)
    assert validate_fmu(str(b)) == []
    net = Network(name="typed3")
    net.experiment.stop, net.experiment.step = 1.0, 0.1
    net.add("A", str(a))
    net.add("B", str(b), offset=5, gain=2.5, label="B:")
    for src, dst in [("A.count", "B.n_i"), ("A.n_out", "B.big_i"), ("A.tick", "B.b_in"),
                     ("A.s_out", "B.s_in"), ("A.x", "B.u"), ("B.y", "A.u_r")]:
        net.connect(src, dst)
    r = simulate(net)
    col = r.column
    assert len(r.rows) == 11
    np.testing.assert_array_equal(col("B.n_out"), col("A.count") + 5)
    np.testing.assert_array_equal(col("B.big_out"), 2 * col("A.n_out"))
    np.testing.assert_array_equal(col("B.b_out"), 1.0 - col("A.tick"))
    np.testing.assert_array_equal(col("B.y"), 2.5 * col("A.x"))
    np.testing.assert_array_equal(col("B.count"), np.arange(11))
    assert len(set(col("A.tick"))) == 2 and len(set(col("A.count"))) > 1
    texts = {}
    for t, name, text in r.strings:
        texts.setdefault(name, []).append((t, text))
    last_a = dict(texts["A.s_out"])
    assert texts["B.s_echo"] and all(text == "B:" + [v for s, v in sorted(last_a.items())
                                                     if s <= t][-1]
                                     for t, text in texts["B.s_echo"])
    # an Int64 parameter takes a value past 32 bits; an Int32 one refuses it
    from orchestrator.fmi.model import coerce_value
    itf = interface_from_model_description(read_model_description(str(b)))
    assert coerce_value(itf.inputs["big_i"], 2 ** 40, "B.big_i") == 2 ** 40
    with pytest.raises(NetworkError, match="outside the 32-bit range"):
        coerce_value(itf.parameters["offset"], 2 ** 40, "B.offset")


def test_an_ssp_of_a_mixed_network_holds_the_fmi3_fmu_and_runs_alike(fmu3_paths, tmp_path):
    from orchestrator.networks.ssp import export_ssp, load_ssp
    net = _kinematic(1.0)
    net.blocks["j_ctrl"].fmu = str(fmu3_paths["Sbsmc"])
    ssp = export_ssp(net, tmp_path / "mixed.ssp")
    with zipfile.ZipFile(ssp) as z:
        versions = {n: ('fmiVersion="3.0"' in zipfile.ZipFile(z.open(n)).read(
            "modelDescription.xml").decode()) for n in z.namelist() if n.endswith(".fmu")}
    assert sum(versions.values()) == 1 and len(versions) >= 2
    np.testing.assert_array_equal(simulate(load_ssp(ssp)).rows, simulate(net).rows)


STOPPER3 = '''"""An FMI 3.0 test FMU that asks to terminate the simulation from t_stop on."""
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3StepResult, Fmi3Variability, Float64


class Stopper3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_stop, self.y, self.time = 0.5, 0.0, 0.0
        self.register_variable(Float64("t_stop", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.fixed, start=0.5))
        self.register_variable(Float64("y", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))

    def do_step(self, current_time, step_size):
        self.y = self.time = current_time + step_size
        return Fmi3StepResult(terminateSimulation=current_time + 1e-12 >= self.t_stop)
'''


def test_an_fmi3_step_that_asks_to_terminate_ends_the_run_there_as_fmpy_ends_it(
        tmp_path, capsys):
    from fmus.build import build_script
    from orchestrator.files.csv import read_csv
    (tmp_path / "stopper3.py").write_text(STOPPER3)
    fmu = build_script(tmp_path / "stopper3.py", tmp_path / "Stopper3.fmu", fmi=3)
    net = Network(name="stop3")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("s", str(fmu), t_stop=0.3)
    path = tmp_path / "stop3.toml"
    save_toml(net, path)
    code, out, err = run_cli(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 0, err
    line = ("instance 's' (Stopper3.fmu) asked to end the simulation at t = 0.4 s "
            "(fmi3DoStep from t = 0.3 s set terminateSimulation); the run ends there")
    assert f"  ended: {line}\n" in out
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["status"] == "ok" and s["reason"] == line and s["rows"] == 5
    cols, rows = read_csv(tmp_path / "out" / "results.csv")
    theirs = simulate_fmu(str(fmu), start_time=0.0, stop_time=1.0, step_size=0.1,
                          output_interval=0.1, start_values={"t_stop": 0.3}, output=["y"])
    assert np.array_equal(rows[:, 0], theirs["time"])
    assert np.array_equal(rows[1:, cols.index("s.y")], theirs["y"][1:])
