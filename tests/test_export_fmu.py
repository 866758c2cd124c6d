"""export-fmu: a whole network as one FMI 2.0 (or 3.0) co-simulation FMU, run by fmpy,
by libcosim (libcosimpy, one FMU) and by a native C host, equal to `formation-cosim run
... --backend inprocess` (docs/interop.md, "The network as one FMU").

fmpy and libcosim run in child processes with no PYTHONPATH, from a folder of their
own: the FMU imports the orchestrator and the blocks from its resources only."""
import csv
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from test_native_host import BARE, Unpacked, host  # noqa: F401 - the C host fixture

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 300                  # [s] for any process a test starts
STOP = 2.0                     # [s] of the wedge each run simulates
H = 0.005
POSES = [f"{r}.{v}" for r in "ijkl" for v in ("x", "y", "theta")]
ERRORS = [f"{c}_ctrl.{e}" for c in "jkl" for e in ("e_L", "e_Psi")]


def _cli(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=TIMEOUT)


def _clean(script: str, *args, cwd):
    """``script`` run by this Python with no PYTHONPATH, in ``cwd``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    (Path(cwd) / "child.py").write_text(textwrap.dedent(script))
    return subprocess.run([sys.executable, "child.py", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)


def _run(tmp, *options):
    """``(columns, rows)`` of ``formation-cosim run kinematic --backend inprocess``."""
    out = tmp / "run"
    done = _cli("run", "kinematic", "--backend", "inprocess", "--stop", STOP,
                "--record", "all", "--out", out, "--quiet", *options, cwd=tmp)
    assert done.returncode == 0, done.stderr
    with open(out / "results.csv") as f:
        reader = csv.reader(f)
        head = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader])
    return head, rows


def _export(tmp, *options, name="wedge.fmu"):
    done = _cli("export-fmu", "kinematic", tmp / name, *options, cwd=tmp)
    assert done.returncode == 0, done.stderr
    return tmp / name


def _pick(head, rows, names):
    return rows[:, [head.index(n) for n in ["time", *names]]]


FMPY = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
fmu, stop, step, start = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
r = simulate_fmu(fmu, stop_time=stop, step_size=step, output_interval=step,
                 start_values=json.loads(start))
np.save("rows.npy", np.column_stack([r[n] for n in r.dtype.names]))
print(json.dumps(r.dtype.names))
"""


def _fmpy(tmp, fmu, stop=STOP, step=H, start=None):
    child = tmp / "fmpy"
    child.mkdir(exist_ok=True)
    done = _clean(FMPY, fmu, stop, step, json.dumps(start or {}), cwd=child)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1]), np.load(child / "rows.npy")


@pytest.fixture(scope="module")
def wedge(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wedge")
    return _export(tmp), _run(tmp)


@pytest.fixture(scope="module")
def wedge3(tmp_path_factory):
    return _export(tmp_path_factory.mktemp("wedge3"), "--fmi", "3")


def test_fmpy_simulate_fmu_of_the_fmi3_wedge_equals_run(wedge, wedge3, tmp_path):
    from fmpy import read_model_description
    assert read_model_description(str(wedge3)).fmiVersion == "3.0"
    head, rows = wedge[1]
    names, got = _fmpy(tmp_path, wedge3)
    assert list(names) == ["time", *POSES, *ERRORS]
    want = _pick(head, rows, POSES + ERRORS)
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-12


def test_the_fmi3_wedge_in_a_bare_native_host_equals_fmpy_bit_for_bit(
        wedge3, host, tmp_path):  # noqa: F811 - the fixture imported above
    fmu = Unpacked(wedge3, tmp_path / "fmu")
    rows, run = fmu.native(host, BARE, steps=100)
    assert rows is not None, run.stdout + run.stderr
    assert rows == fmu.fmpy(steps=100)


def test_the_default_outputs_are_every_pose_and_every_followers_errors(wedge):
    from fmpy import read_model_description
    md = read_model_description(str(wedge[0]))
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outs == POSES + ERRORS
    params = {v.name: float(v.start) for v in md.modelVariables
              if v.causality == "parameter"}
    assert params["j.x0"] == -1.2 and params["j.d"] == 0.25      # the network's values
    assert {p.split(".")[0] for p in params} == {
        "reference", "disturbance", *"ijkl", *(f"{r}_ctrl" for r in "ijkl")}


def test_a_parameter_set_in_the_fmu_acts_as_set_does_in_run(wedge, tmp_path):
    head, rows = _run(tmp_path, "--set", "j.x0=-1.0", "--set", "k_ctrl.L_d=0.9")
    _, got = _fmpy(tmp_path, wedge[0], start={"j.x0": -1.0, "k_ctrl.L_d": 0.9})
    want = _pick(head, rows, POSES + ERRORS)
    assert np.max(np.abs(got - want)) <= 1e-12
    assert got[0, 4] == -1.0


def test_the_fmu_holds_the_orchestrator_it_runs_on_and_not_the_cli(wedge):
    names = zipfile.ZipFile(wedge[0]).namelist()
    assert "resources/orchestrator/running/master.py" in names
    assert "resources/fmus/network_slave.py" in names
    assert not [n for n in names if n.startswith(("resources/orchestrator/cli",
                                                  "resources/orchestrator/analysis",
                                                  "resources/orchestrator/studies"))]


def test_fmpy_simulate_fmu_of_the_exported_wedge_equals_run(wedge, tmp_path):
    fmu, (head, rows) = wedge
    names, got = _fmpy(tmp_path, fmu)
    assert list(names) == ["time", *POSES, *ERRORS]
    want = _pick(head, rows, POSES + ERRORS)
    assert got.shape == want.shape == (int(STOP / H) + 1, 19)
    assert np.array_equal(got[:, 0], want[:, 0])
    assert np.max(np.abs(got - want)) <= 1e-12


def test_a_communication_step_of_four_network_steps_gives_every_fourth_row(wedge, tmp_path):
    fmu, (head, rows) = wedge
    _, got = _fmpy(tmp_path, fmu, step=4 * H)
    want = _pick(head, rows, POSES + ERRORS)[::4]
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-12


def test_a_step_that_is_no_multiple_of_the_networks_is_refused_in_one_line(wedge, tmp_path):
    done = _clean("""
        import sys
        from fmpy import simulate_fmu
        said = []
        try:
            simulate_fmu(sys.argv[1], stop_time=0.1, step_size=0.007,
                         output_interval=0.007, debug_logging=True,
                         logger=lambda *a: said.append(a[-1].decode()))
        except Exception:
            pass
        print([s for s in said if "communication step" in s][0])
        """, wedge[0], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip()
    assert "0.007" in line and "whole multiple of the network's step 0.005" in line


LIBCOSIM = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
fmu, n, step = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_step_size(int(round(step * 1e9)))
index = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="wedge"))
outs = [(v.name.decode(), v.reference) for v in ex.slave_variables(index)
        if v.causality == 2]
observer = CosimObserver.create_last_value()
ex.add_observer(observer)
rows = []
for k in range(n):
    ex.step()
    rows.append(observer.last_real_values(index, [r for _, r in outs]))
with open("rows.json", "w") as f:
    json.dump({"names": [name for name, _ in outs], "rows": rows}, f)
"""


def test_libcosim_one_fmu_of_the_exported_wedge_equals_run(wedge, tmp_path):
    pytest.importorskip("libcosimpy")
    fmu, (head, rows) = wedge
    n = int(STOP / H)
    done = _clean(LIBCOSIM, fmu, n, H, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    got = json.loads((tmp_path / "rows.json").read_text())
    assert got["names"] == POSES + ERRORS
    want = _pick(head, rows, POSES + ERRORS)[1:, 1:]       # rows k = 1..N
    assert np.array(got["rows"]).shape == want.shape
    assert np.max(np.abs(np.array(got["rows"]) - want)) <= 1e-12


def test_the_exported_wedge_in_a_bare_native_host_equals_fmpy_bit_for_bit(
        wedge, host, tmp_path):  # noqa: F811 - the fixture imported above
    fmu = Unpacked(wedge[0], tmp_path / "fmu")
    rows, run = fmu.native(host, BARE, steps=100)
    assert rows is not None, run.stdout + run.stderr
    assert "formation-cosim loader: Python" in run.stderr
    assert rows == fmu.fmpy(steps=100)


def test_an_input_set_from_outside_acts_as_the_wire_it_replaces(tmp_path):
    # the disturbance block drives every robot's rho: four wires cut, four inputs
    cut = [f"{r}.rho" for r in "ijkl"]
    fmu = _export(tmp_path, *(x for ref in cut for x in ("--input", ref)), name="rho.fmu")
    head, rows = _run(tmp_path, "--set", "disturbance.rho0=0.3")
    _, got = _fmpy(tmp_path, fmu, start={ref: 0.3 for ref in cut})
    want = _pick(head, rows, POSES + ERRORS)
    assert np.max(np.abs(got - want)) <= 1e-12
    _, calm = _fmpy(tmp_path, fmu)
    assert np.max(np.abs(calm[:, 1] - got[:, 1])) > 1e-3      # i.x moved


def test_model_structure_says_which_outputs_feed_through(tmp_path):
    fmu = _export(tmp_path, "--input", "i_ctrl.v_l", "--output", "i_ctrl.v",
                  "--output", "k_ctrl.v", "--output", "i.x", name="ft.fmu")
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    deps = {names[int(u.get("index")) - 1]: [names[int(d) - 1] for d in
                                            u.get("dependencies").split()]
            for u in root.find("ModelStructure/Outputs")}
    assert deps["i_ctrl.v"] == ["i_ctrl.v_l"] and deps["k_ctrl.v"] == ["i_ctrl.v_l"]
    assert deps["i.x"] == []
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / "x")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ft")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    before = slave.getReal([vr["i_ctrl.v"], vr["k_ctrl.v"], vr["i.x"]])
    slave.setReal([vr["i_ctrl.v_l"]], [before[0] + 0.5])
    after = slave.getReal([vr["i_ctrl.v"], vr["k_ctrl.v"], vr["i.x"]])
    slave.terminate()
    slave.freeInstance()
    assert after[0] != before[0] and after[1] != before[1]     # at the same time point
    assert after[2] == before[2]


def test_an_unknown_output_is_refused_in_one_line(tmp_path):
    done = _cli("export-fmu", "kinematic", tmp_path / "x.fmu", "--output", "nope.x",
                cwd=tmp_path)
    assert done.returncode != 0
    assert done.stderr.strip().splitlines()[-1].endswith(
        "--output nope.x: no numeric output 'nope.x' in the network; use INSTANCE.VAR, "
        "for example reference.x")
    assert "Traceback" not in done.stderr and not (tmp_path / "x.fmu").exists()


def test_an_unknown_input_is_refused_in_one_line(tmp_path):
    done = _cli("export-fmu", "kinematic", tmp_path / "x.fmu", "--input", "j.nope",
                cwd=tmp_path)
    assert done.returncode != 0 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].endswith(
        "--input j.nope: no input 'j.nope' in the network; use INSTANCE.VAR, for example "
        "i.v")


def test_a_network_with_a_user_block_is_refused_in_one_line(tmp_path):
    src = tmp_path / "mine.py"
    src.write_text("from controllers import Sbsmc as _S\n\n\nclass Mine(_S):\n"
                   '    """A copy of the built-in."""\n')
    done = _cli("export-fmu", "kinematic", tmp_path / "x.fmu", "--swap",
                f"j_ctrl={src}:Mine", cwd=tmp_path)
    assert done.returncode != 0 and "Traceback" not in done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert "block 'j_ctrl': export-fmu bundles the built-in blocks" in line
    assert f"not '{src}:Mine'" in line and not (tmp_path / "x.fmu").exists()
