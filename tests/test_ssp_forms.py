"""An SSP system in every form the ecosystem exchanges it (issue 25, case 2): the
``.ssp`` archive, the unpacked folder ``export-ssp --unpacked`` writes, a bare ``.ssd``
whose FMUs lie beside it (``../``, as libcosim's test data has them); and the SSPs we
write, run by libcosim and fmpy's ``simulate_ssp`` with their parameters applied
(cases 5, 6, 7)."""
import shutil
from pathlib import Path
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import run_cli
from orchestrator.networks.network import Network, save_toml
from orchestrator.networks.ssp import NS, PARAMETER_SET, export_ssp, load_ssp, load_system
from orchestrator.running.master import simulate
from orchestrator.running.peers import run_fmpy_ssp, run_in_child
from reference_fmus import reference_fmu

STOP, STEP = 1.0, 0.1


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference_fmus")
    return {name: reference_fmu(name, folder) for name in ("Dahlquist", "Feedthrough")}


def reference_pair(ref) -> Network:
    """Dahlquist (k = 2) into Feedthrough, whose outputs are of every type, its
    Enumeration and String among them."""
    net = Network(name="pair")
    net.experiment.stop, net.experiment.step = STOP, STEP
    net.add("D", str(ref["Dahlquist"]), k=2.0)
    net.add("F", str(ref["Feedthrough"]), Float64_tunable_parameter=0.5)
    net.connect("D.x", "F.Float64_continuous_input")
    return net


def results(folder):
    return (folder / "results.csv").read_text()


def test_run_and_validate_take_an_ssp_its_unpacked_folder_and_its_bare_ssd(ref, tmp_path,
                                                                          capsys):
    save_toml(reference_pair(ref), tmp_path / "pair.toml")
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "pair.toml", tmp_path / "pair.ssp")
    assert code == 0, err
    code, text, err = run_cli(capsys, "export-ssp", tmp_path / "pair.toml", tmp_path / "un",
                              "--unpacked")
    assert code == 0 and "-> " in text, err
    assert sorted(p.relative_to(tmp_path / "un").as_posix()
                  for p in (tmp_path / "un").rglob("*") if p.is_file()) == [
        "SystemStructure.ssd", "resources/Dahlquist.fmu", "resources/Feedthrough.fmu"]
    with zipfile.ZipFile(tmp_path / "pair.ssp") as z:
        assert z.read("SystemStructure.ssd") == (tmp_path / "un" / "SystemStructure.ssd").read_bytes()
    forms = [tmp_path / "pair.ssp", tmp_path / "un", tmp_path / "un" / "SystemStructure.ssd"]
    for k, form in enumerate(forms):
        code, _, err = run_cli(capsys, "validate", form)
        assert code == 0, err
        code, _, err = run_cli(capsys, "run", form, "--out", tmp_path / f"r{k}", "--quiet")
        assert code == 0, err
    assert results(tmp_path / "r0") == results(tmp_path / "r1") == results(tmp_path / "r2")


def test_a_bare_ssd_finds_its_fmus_relative_to_itself_from_anywhere(ref, tmp_path, capsys,
                                                                    monkeypatch):
    export_ssp(reference_pair(ref), tmp_path / "un", unpacked=True)
    shutil.move(tmp_path / "un" / "resources", tmp_path / "fmus")
    system = tmp_path / "system"
    system.mkdir()
    text = (tmp_path / "un" / "SystemStructure.ssd").read_text()
    (system / "pair.ssd").write_text(text.replace('source="resources/', 'source="../fmus/'))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    net = load_system(system / "pair.ssd")
    assert net.blocks["D"].fmu == str(tmp_path / "system" / ".." / "fmus" / "Dahlquist.fmu")
    same = simulate(reference_pair(ref))
    assert np.array_equal(simulate(net).rows, same.rows)
    (tmp_path / "fmus" / "Feedthrough.fmu").unlink()
    code, _, err = run_cli(capsys, "run", system / "pair.ssd", "--quiet", "--out", "o")
    assert code == 2 and "component 'F'" in err and "'../fmus/Feedthrough.fmu'" in err
    assert "no such file" in err and len(err.strip().splitlines()) == 1


def test_export_unpacked_refuses_a_folder_with_files_unless_forced(ref, tmp_path, capsys):
    save_toml(reference_pair(ref), tmp_path / "pair.toml")
    (tmp_path / "un").mkdir()
    (tmp_path / "un" / "notes.txt").write_text("mine")
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "pair.toml", tmp_path / "un",
                           "--unpacked")
    assert code == 2 and "--force" in err
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "pair.toml", tmp_path / "un",
                           "--unpacked", "--force")
    assert code == 0 and (tmp_path / "un" / "notes.txt").read_text() == "mine"
    code, _, err = run_cli(capsys, "run", tmp_path, "--quiet", "--out", tmp_path / "o")
    assert code == 2 and "holding neither SystemStructure.ssd" in err


def test_libcosim_runs_our_unpacked_folder_equal_to_our_jacobi_stepping(ref, tmp_path):
    net = reference_pair(ref)
    export_ssp(net, tmp_path / "un", unpacked=True)
    run_in_child("libcosim", tmp_path / "un", STOP, STEP, tmp_path / "lc.npz", timeout=120)
    data = np.load(tmp_path / "lc.npz")
    jacobi = simulate(net, stepping="jacobi")
    cols = [c for c in data["columns"][1:]]
    idx = [0] + [jacobi.columns.index(c) + 1 for c in cols]
    np.testing.assert_allclose(data["rows"], jacobi.rows[1:, idx], rtol=1e-12, atol=0)


# -- what we write, run by the others (cases 5, 6, 7) ----------------------------------
def typed_pair_for_the_peers(tmp_path):
    """The third-party pair of every type (conftest.pair), less what the peers
    cannot run at all: its String wire (fmpy 0.3.32 gets and sets no String) and its
    Enumeration wire and parameter (libcosim has no Enumeration variables: "No such
    variable: B:mode")."""
    from conftest import pair
    from thirdparty import typed_fmu
    net = pair(typed_fmu(tmp_path / "fmus"))
    net.connections = [c for c in net.connections if c.src not in ("A.s_out", "A.mode_out")]
    del net.blocks["A"].parameters["level"]
    return net


NETWORKS = {"reference": lambda ref, tmp: reference_pair(ref),
            "typed": lambda ref, tmp: typed_pair_for_the_peers(tmp)}


@pytest.mark.parametrize("which", sorted(NETWORKS))
def test_exported_ssp_runs_in_libcosim_and_fmpy_with_its_parameters(ref, tmp_path, which):
    net = NETWORKS[which](ref, tmp_path)
    ssp = export_ssp(net, tmp_path / f"{which}.ssp")
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    types = {el.tag.split("}")[1] for el in root.iterfind(
        ".//ssd:Connector/*", NS)}
    assert types <= {"Real", "Integer", "Boolean", "String"}, types
    assert {p.get("name") for p in root.iterfind(".//ssv:ParameterSet", NS)} == {PARAMETER_SET}
    step, stop = net.experiment.step, net.experiment.stop
    run_in_child("libcosim", ssp, stop, step, tmp_path / "lc.npz", timeout=120)
    lc = np.load(tmp_path / "lc.npz")
    jacobi = simulate(net, stepping="jacobi")
    idx = [0] + [jacobi.columns.index(c) + 1 for c in lc["columns"][1:]]
    np.testing.assert_allclose(lc["rows"], jacobi.rows[1:, idx], rtol=1e-12, atol=0)
    columns, rows, _ = run_fmpy_ssp(ssp, stop, step)
    zero_start = simulate(net, stepping="jacobi-zero-start")
    idx = [0] + [zero_start.columns.index(c) + 1 for c in columns[1:]]
    np.testing.assert_allclose(rows, zero_start.rows[1:len(rows) + 1, idx], rtol=1e-12,
                               atol=0)
    # the parameters were applied: without them the run differs
    bare = net.copy()
    for b in bare.blocks.values():
        b.parameters = {}
    assert not np.array_equal(simulate(bare, stepping="jacobi-zero-start").rows[1:, idx],
                              zero_start.rows[1:len(rows) + 1, idx])


def test_stepping_and_algebraic_loops_are_recorded_in_the_ssd_and_read_back(ref, tmp_path,
                                                                            capsys):
    net = reference_pair(ref)
    net.add("G", str(ref["Feedthrough"]))
    net.connect("F.Float64_discrete_output", "G.Float64_discrete_input")   # a loop of
    net.connect("G.Float64_discrete_output", "F.Float64_discrete_input")   # feed-throughs
    save_toml(net, tmp_path / "loop.toml")
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "loop.toml", tmp_path / "l.ssp")
    assert code == 2 and "--algebraic-loops iterate" in err
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "loop.toml", tmp_path / "l.ssp",
                           "--algebraic-loops", "iterate", "--stepping", "jacobi")
    assert code == 0, err
    back = load_ssp(tmp_path / "l.ssp")
    assert (back.stepping, back.algebraic_loops) == ("jacobi", "iterate")
    code, text, err = run_cli(capsys, "run", tmp_path / "l.ssp", "--quiet", "--out",
                              tmp_path / "o")
    assert code == 0, err
    import json
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["stepping"] == "jacobi"


# -- SSP features others write (case 4) -------------------------------------------------
FIXTURES = Path(__file__).parent / "fixtures"


def nested_system(ref, tmp_path):
    """tests/fixtures/nested_pair.ssd: Dahlquist (k = 2 from an .ssv file) into a
    nested system "plant" holding Feedthrough F (a parameter bound by the system) through
    the system's own connectors u and y, and on to Feedthrough G; as a bare SSD and as an
    archive."""
    folder = tmp_path / "nested"
    (folder / "resources").mkdir(parents=True)
    for name in ("Dahlquist", "Feedthrough"):
        shutil.copy(ref[name], folder / "resources" / f"{name}.fmu")
    shutil.copy(FIXTURES / "nested_pair.ssd", folder / "SystemStructure.ssd")
    shutil.copy(FIXTURES / "nested_pair_values.ssv", folder / "nested_pair_values.ssv")
    ssp = tmp_path / "nested.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(folder).as_posix())
    return folder, ssp


def test_nested_systems_and_ssv_files_are_read_flattened_and_run_as_fmpy_runs_them(
        ref, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet
    folder, ssp = nested_system(ref, tmp_path)
    net = load_system(ssp)
    assert list(net.blocks) == ["D", "plant_F", "G"]
    assert net.blocks["D"].parameters == {"k": 2.0}                    # from the .ssv
    assert net.blocks["plant_F"].parameters == {"Float64_fixed_parameter": 0.25}
    assert [(c.src, c.dst) for c in net.connections] == [
        ("D.x", "plant_F.Float64_continuous_input"),
        ("plant_F.Float64_continuous_output", "G.Float64_continuous_input")]
    assert np.array_equal(simulate(load_system(folder)).rows, simulate(net).rows)
    # fmpy names the nested component by its path, plant.F, and applies only the set
    # it is given
    pset = ParameterSet(name="p")
    for name, value in (("D.k", 2.0), ("plant.F.Float64_fixed_parameter", 0.25)):
        p = Parameter(name=name)
        p.type, p.value = "Real", value
        pset.parameters.append(p)
    res = simulate_ssp(str(ssp), stop_time=STOP, step_size=STEP, parameter_set=pset)
    ours = simulate(net, stepping="jacobi-zero-start")
    n = int(round(STOP / STEP))
    for theirs, mine in (("D.x", "D.x"),
                         ("plant.F.Float64_continuous_output",
                          "plant_F.Float64_continuous_output"),
                         ("G.Float64_continuous_output", "G.Float64_continuous_output")):
        got = ours.rows[1:n + 1, ours.columns.index(mine) + 1]
        assert np.array_equal(res[theirs][:n], got), theirs
    assert ours.rows[-1, ours.columns.index("G.Float64_continuous_output") + 1] > 0.1


def test_an_ssd_without_a_step_says_so_in_one_line_naming_step(ref, tmp_path, capsys,
                                                               caplog):
    folder, _ = nested_system(ref, tmp_path)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    a = text.index("<ssd:Annotations><ssc:Annotation type=\"com.opensimulationplatform\">")
    b = text.index("</ssd:Annotations>", a) + len("</ssd:Annotations>")
    ssd.write_text(text[:a] + text[b:])
    code, _, err = run_cli(capsys, "run", folder, "--quiet", "--out", tmp_path / "o")
    lines = [r.getMessage() for r in caplog.records if "FixedStepAlgorithm step" in r.getMessage()]
    assert code == 0 and len(lines) == 1 and "(change it with --step)" in lines[0], err
    assert "\n" not in lines[0]
    caplog.clear()
    code, text, _ = run_cli(capsys, "run", folder, "--quiet", "--step", "0.1", "--out",
                            tmp_path / "o2")
    assert code == 0 and "10 steps" in text
    assert not [r for r in caplog.records if "FixedStepAlgorithm step" in r.getMessage()]


def test_a_linear_transformation_on_a_wire_is_read_written_and_equals_libcosim(ref, tmp_path,
                                                                              capsys):
    net = reference_pair(ref)
    net.connections = []
    net.connect("D.x", "F.Float64_continuous_input", factor=1.3, offset=50.0)
    folder = export_ssp(net, tmp_path / "lt", unpacked=True)
    text = (folder / "SystemStructure.ssd").read_text()
    assert '<ssc:LinearTransformation factor="1.3" offset="50.0"' in text
    back = load_system(folder)
    assert back.connections == net.connections
    ours = simulate(back, stepping="jacobi")
    f_out = ours.rows[:, ours.columns.index("F.Float64_continuous_output") + 1]
    d_x = ours.rows[:, ours.columns.index("D.x") + 1]
    assert np.array_equal(f_out[1:], 50.0 + 1.3 * d_x[:-1])       # one step late: Jacobi
    run_in_child("libcosim", folder, STOP, STEP, tmp_path / "lc.npz", timeout=120)
    lc = np.load(tmp_path / "lc.npz")
    idx = [0] + [ours.columns.index(c) + 1 for c in lc["columns"][1:]]
    np.testing.assert_allclose(lc["rows"], ours.rows[1:, idx], rtol=1e-12, atol=0)
    # in a network file too, and refused on a wire that is not Real
    save_toml(net, tmp_path / "lt.toml")
    assert "factor = 1.3" in (tmp_path / "lt.toml").read_text()
    bad = reference_pair(ref)
    bad.add("G", str(ref["Feedthrough"]))
    bad.connect("F.Int32_output", "G.Int32_input", factor=2.0)
    save_toml(bad, tmp_path / "bad.toml")
    code, _, err = run_cli(capsys, "validate", tmp_path / "bad.toml")
    assert code == 2 and "a linear transformation (factor 2.0, offset 0.0) needs two Real " \
                         "variables" in err
