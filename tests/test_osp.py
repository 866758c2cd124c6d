"""OSP system structures (issue 25, case 3): ``OspSystemStructure.xml`` read as
libcosim reads it, and run equal to libcosim's ``from_osp_config_file``; what is not
run here is refused in one line."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from orchestrator.errors import NetworkError
from orchestrator.networks.osp import load_osp
from orchestrator.running.master import simulate
from reference_fmus import reference_fmu

DATA = Path(__file__).parent / "data" / "libcosim" / "quarter_truck"

# libcosim in a child process (it aborts the process when an FMU fails): every Real
# output, rows k = 1..N, through the peers' recorder
LIBCOSIM = """
import json, sys
import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from orchestrator.running.peers import _libcosim_record, _quiet_libcosim
path, stop, n, order, out = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4]), sys.argv[5]
_quiet_libcosim()
ex = CosimExecution.from_osp_config_file(path)
columns, rows = _libcosim_record(ex, order, n, stop)
np.savez(out, columns=np.array(columns), rows=rows)
"""


def assert_close_to_libcosim(rows, ours):
    """Equal to 1e-12 relative to each column's largest value: pointwise relative
    errors are meaningless where a column crosses zero (the quarter truck's velocities
    differ there by 1e-15 m/s, from the last bits of t_k + h, which libcosim counts in
    nanoseconds)."""
    scale = np.abs(rows).max(axis=0)
    assert np.all(np.abs(ours - rows) <= 1e-12 * scale), \
        np.max(np.abs(ours - rows) / np.where(scale > 0, scale, 1.0))


def libcosim_rows(path, net, out):
    n = net.experiment.steps()
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM, str(path),
                           repr(net.experiment.stop), str(n), json.dumps(list(net.blocks)),
                           str(out)], timeout=300, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = np.load(out)
    return list(data["columns"]), data["rows"]


def quarter_truck(tmp_path, end="0.5"):
    """libcosim's quarter truck, its Algorithm made fixedStep and an EndTime added."""
    folder = tmp_path / "quarter_truck"
    shutil.copytree(DATA, folder)
    xml = folder / "OspSystemStructure.xml"
    text = xml.read_text().replace("<Algorithm>ecco</Algorithm>",
                                   "<Algorithm>fixedStep</Algorithm>")
    text = text.replace("<BaseStepSize>", f"<EndTime>{end}</EndTime><BaseStepSize>")
    xml.write_text(text)
    return xml


def test_osp_quarter_truck_runs_equal_to_libcosim(tmp_path):
    xml = quarter_truck(tmp_path)
    net = load_osp(xml)
    assert net.blocks["chassis"].parameters == {"mass": 400.0, "solverType": "Euler",
                                                "timeStep": 1e-5}
    assert [(c.src, c.dst) for c in net.connections] == [
        ("chassis.velocity", "wheel.in_vel"), ("wheel.out_spring_damper_f", "chassis.force")]
    assert (net.experiment.step, net.experiment.stop, net.stepping) == (1e-4, 0.5, "jacobi")
    ours = simulate(net, stepping=net.stepping, algebraic_loops=net.algebraic_loops)
    columns, rows = libcosim_rows(xml, net, tmp_path / "lc.npz")
    idx = [0] + [ours.columns.index(c) + 1 for c in columns[1:]]
    assert len(columns) == len(ours.columns) + 1
    assert np.abs(rows[:, 1:]).max() > 1.0                 # the truck moves
    assert_close_to_libcosim(rows, ours.rows[1:, idx])


def test_run_takes_an_osp_structure_and_its_folder_with_jacobi_stepping(tmp_path, capsys):
    xml = quarter_truck(tmp_path, end="0.01")
    for k, form in enumerate((xml, xml.parent)):
        code, text, err = run_cli(capsys, "run", form, "--out", tmp_path / f"o{k}", "--quiet")
        assert code == 0 and "100 steps" in text, err
        assert json.loads((tmp_path / f"o{k}" / "summary.json").read_text())["stepping"] \
            == "jacobi"
    assert (tmp_path / "o0" / "results.csv").read_text() == \
        (tmp_path / "o1" / "results.csv").read_text()


def test_ecco_is_refused_naming_the_fixed_step_alternative(capsys, tmp_path):
    code, _, err = run_cli(capsys, "run", DATA / "OspSystemStructure.xml", "--quiet",
                           "--out", tmp_path / "o")
    assert code == 2 and "<Algorithm>ecco</Algorithm>" in err
    assert "<Algorithm>fixedStep</Algorithm>" in err and len(err.strip().splitlines()) == 1


STRUCTURE = """<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.5</StartTime>
  <EndTime>2.5</EndTime>
  <BaseStepSize>0.1</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="d" source="fmus/Dahlquist.fmu"{step}>
      <InitialValues>
        <InitialValue variable="k"><Real value="1.5"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="f" source="{f_source}">
      <InitialValues>
        <InitialValue variable="Float64_tunable_parameter"><Real value="2"/></InitialValue>
        <InitialValue variable="Int32_input"><Integer value="7"/></InitialValue>
        <InitialValue variable="Boolean_input"><Boolean value="true"/></InitialValue>
        <InitialValue variable="String_input"><String value="osp"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableGroupConnection>
      <VariableGroup simulator="f" name="inputs"/>
      <VariableGroup simulator="d" name="state"/>
    </VariableGroupConnection>
  </Connections>
</OspSystemStructure>
"""
DAHLQUIST_GROUPS = """<OspModelDescription xmlns="https://open-simulation-platform.com/OspModelDescription/1.0.0" version="1.0">
  <VariableGroups>
    <Port name="state"><Inner name="x twice"><Variable ref="x"/></Inner><Variable ref="x"/></Port>
  </VariableGroups>
</OspModelDescription>
"""
FEEDTHROUGH_GROUPS = """<OspModelDescription xmlns="https://open-simulation-platform.com/OspModelDescription/1.0.0" version="1.0">
  <VariableGroups>
    <Port name="inputs"><Inner name="continuous"><Variable ref="Float64_continuous_input"/></Inner>
      <Variable ref="Float64_discrete_input"/></Port>
  </VariableGroups>
</OspModelDescription>
"""


def built_structure(tmp_path, step="", f_source="fmus/Feedthrough.fmu"):
    fmus = tmp_path / "fmus"
    fmus.mkdir(exist_ok=True)
    for name in ("Dahlquist", "Feedthrough"):
        if not (fmus / f"{name}.fmu").exists():
            reference_fmu(name, fmus)
    (fmus / "Dahlquist_OspModelDescription.xml").write_text(DAHLQUIST_GROUPS)
    (tmp_path / "Feedthrough_OspModelDescription.xml").write_text(FEEDTHROUGH_GROUPS)
    xml = tmp_path / "OspSystemStructure.xml"
    xml.write_text(STRUCTURE.format(step=step, f_source=f_source))
    return xml


def test_osp_groups_flatten_and_initial_values_of_every_type_equal_libcosim(tmp_path):
    xml = built_structure(tmp_path)
    net = load_osp(xml)
    # nested groups pair first, then the groups' own variables; the output's end first
    assert [(c.src, c.dst) for c in net.connections] == [
        ("d.x", "f.Float64_continuous_input"), ("d.x", "f.Float64_discrete_input")]
    assert net.blocks["f"].parameters == {"Float64_tunable_parameter": 2.0,
                                          "Int32_input": 7, "Boolean_input": True,
                                          "String_input": "osp"}
    assert (net.experiment.start, net.experiment.stop) == (0.5, 2.5)
    # the start values of inputs are libcosim's initial values; ours are parameters only
    del net.blocks["f"].parameters["Int32_input"], net.blocks["f"].parameters["Boolean_input"]
    del net.blocks["f"].parameters["String_input"]
    text = xml.read_text()
    for drop in ("Int32_input", "Boolean_input", "String_input"):
        text = "\n".join(line for line in text.splitlines() if drop not in line)
    xml.write_text(text)
    ours = simulate(net, stepping="jacobi")
    columns, rows = libcosim_rows(xml, net, tmp_path / "lc.npz")
    idx = [0] + [ours.columns.index(c) + 1 for c in columns[1:]]
    assert_close_to_libcosim(rows, ours.rows[1:, idx])


@pytest.mark.parametrize("change,message", [
    ({"step": ' stepSize="0.2"'}, "stepSize=0.2 differs from <BaseStepSize> 0.1 s; "
                                  "multi-rate stepping is not supported yet"),
    ({"f_source": "proxyfmu://localhost?file=fmus/Feedthrough.fmu"},
     "proxyfmu (libcosim's FMU in a separate process) is not supported"),
])
def test_what_is_not_run_here_is_refused_in_one_line(tmp_path, capsys, change, message):
    xml = built_structure(tmp_path, **change)
    with pytest.raises(NetworkError, match=".*"):
        load_osp(xml)
    code, _, err = run_cli(capsys, "validate", xml)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def osp_structure_of(net, fmu_paths, folder):
    """``net`` written as an OspSystemStructure.xml by hand (our blocks' FMUs as
    simulators, parameters as initial values, wires as variable connections)."""
    import xml.sax.saxutils as su
    q = su.quoteattr
    typed = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}
    sims = []
    for name, b in net.blocks.items():
        values = "".join(
            f'<InitialValue variable={q(p)}><{typed[type(v)]} value='
            f'{q(str(v).lower() if isinstance(v, bool) else repr(v) if isinstance(v, float) else str(v))}/>'
            f'</InitialValue>' for p, v in b.parameters.items())
        sims.append(f'<Simulator name={q(name)} source={q(str(fmu_paths[b.fmu]))}>'
                    f'<InitialValues>{values}</InitialValues></Simulator>')
    # the input end first: the reader takes the direction from the FMUs
    conns = "".join(
        f'<VariableConnection><Variable simulator={q(c.dst.split(".")[0])} '
        f'name={q(c.dst.split(".", 1)[1])}/><Variable simulator={q(c.src.split(".")[0])} '
        f'name={q(c.src.split(".", 1)[1])}/></VariableConnection>' for c in net.connections)
    e = net.experiment
    xml = folder / "OspSystemStructure.xml"
    xml.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<OspSystemStructure xmlns="http://'
        'opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
        f'<StartTime>{e.start!r}</StartTime><EndTime>{e.stop!r}</EndTime>'
        f'<BaseStepSize>{e.step!r}</BaseStepSize><Algorithm>fixedStep</Algorithm>'
        f'<Simulators>{"".join(sims)}</Simulators><Connections>{conns}</Connections>'
        '</OspSystemStructure>\n')
    return xml


def test_an_osp_structure_of_our_blocks_is_the_network_and_equals_libcosim(tmp_path,
                                                                          fmu_paths):
    from orchestrator.formation.builder import preset
    net = preset("kinematic")
    net.experiment.stop = 1.0
    xml = osp_structure_of(net, fmu_paths, tmp_path)
    back = load_osp(xml)
    assert [(c.src, c.dst) for c in back.connections] == \
        [(c.src, c.dst) for c in net.connections]
    for name, b in net.blocks.items():
        assert back.blocks[name].parameters == b.parameters, name
    ours = simulate(back, stepping=back.stepping, algebraic_loops=back.algebraic_loops)
    assert np.array_equal(ours.rows, simulate(net, stepping="jacobi").rows)
    columns, rows = libcosim_rows(xml, back, tmp_path / "lc.npz")
    idx = [0] + [ours.columns.index(c) + 1 for c in columns[1:]]
    assert_close_to_libcosim(rows, ours.rows[1:, idx])
