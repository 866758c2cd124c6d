"""FMI 3.0 units in the master (orchestrator/fmi): the interface and the unit of an FMI
3.0 FMU, networks mixing FMI 2.0 and 3.0, what the check refuses in one line, info and
validate, every type wired from an FMI 2.0 C FMU, an SSP of a mixed network."""
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from conftest import run_cli
from orchestrator.errors import NetworkError
from orchestrator.fmi.model import interface_from_model_description
from orchestrator.fmi.units import Fmi2Unit, Fmi3Unit, FmuCache, fmu_unit
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Network, save_toml
from orchestrator.running.master import simulate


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
