"""FMI statuses of ``fmi2DoStep`` as FMI 2.0 means them: ``fmi2Discard`` with
``fmi2Terminated`` ends the run where the FMU says (the Reference FMU ``Stair``, as
fmpy's ``simulate_fmu`` ends it), ``fmi2Discard`` without it is a step this master
cannot retry, ``fmi2Pending`` an asynchronous step it never asks for: each one line;
FMI 3.0's ``terminateSimulation`` ends the run as fmpy ends it."""
import json

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import failing, run_cli, wrap_units
from orchestrator.files.csv import read_csv
from orchestrator.networks.network import Network, save_toml
from reference_fmus import reference_fmu

STOP, STEP = 10.0, 0.2


@pytest.fixture(scope="module")
def stair(tmp_path_factory):
    return reference_fmu("Stair", tmp_path_factory.mktemp("stair"))


@pytest.mark.parametrize("isolate", [(), ("--isolate",)], ids=["in-process", "isolated"])
def test_stair_ends_where_fmpy_ends_it_with_every_row_equal_and_exit_0(stair, tmp_path,
                                                                       capsys, isolate):
    from fmpy import simulate_fmu
    out = tmp_path / "out"
    code, stdout, err = run_cli(capsys, "run", stair, "--stop", STOP, "--step", STEP,
                                "--out", out, "--quiet", *isolate)
    assert code == 0, err
    line = ("instance 'Stair' (Stair.fmu) asked to end the simulation at t = 9.0 s "
            "(fmi2DoStep from t = 8.8 s returned discard with fmi2Terminated); the run "
            "ends there")
    assert stdout.count(line) == 1 and err == ""
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["reason"] == line and s["rows"] == 46
    cols, rows = read_csv(out / "results.csv")
    theirs = simulate_fmu(str(stair), stop_time=STOP, step_size=STEP, output_interval=STEP)
    assert np.array_equal(rows[:, 0], theirs["time"])            # 0 .. 8.8, then 9.0
    assert np.array_equal(rows[:, cols.index("Stair.counter")], theirs["counter"])


def test_a_pythonfmu_step_that_returns_false_ends_the_run_as_fmpy_ends_it(
        capsys, tmp_path, faulty_fmu, fmu_paths):
    """pythonfmu answers a discarded step (``do_step`` returned False) with
    fmi2Terminated: the simulation ends there, rows kept, as in fmpy (which samples
    that time twice; the second, equal row is not added)."""
    from fmpy import simulate_fmu
    from test_faults import faulty_network
    net = faulty_network(tmp_path, faulty_fmu, 2)        # mode 2: the step discards
    code, stdout, err = run_cli(capsys, "run", net, "--out", tmp_path / "out")
    assert code == 0, err
    assert ("  ended: instance 'bad' (Faulty.fmu) asked to end the simulation at t = "
            "0.5 s (fmi2DoStep from t = 0.5 s returned discard with fmi2Terminated)") in stdout
    cols, rows = read_csv(tmp_path / "out" / "results.csv")
    theirs = simulate_fmu(str(faulty_fmu), stop_time=1.0, step_size=0.1,
                          output_interval=0.1, start_values={"mode": 2.0, "t_fault": 0.5})
    assert np.array_equal(rows[:, 0], theirs["time"][:-1])


def with_step_status(monkeypatch, status, from_t):
    """Every unit's real step, then ``status`` from ``from_t`` on."""
    wrap_units(monkeypatch, lambda unit: failing(unit, "step", status, from_t))


@pytest.mark.parametrize("status, line", [
    (2, "discard at t = 1.0 s without fmi2Terminated: the FMU could not complete the step, "
        "and this master does not retry steps (try a smaller --step)\n"),
    (5, "pending at t = 1.0 s: an asynchronous step, which this master never asks for"),
], ids=["discard without terminated", "pending"])
def test_a_discard_without_terminated_and_a_pending_step_are_one_line_naming_instance_and_time(
        stair, tmp_path, capsys, monkeypatch, status, line):
    with_step_status(monkeypatch, status, 1.0)           # Stair is not terminated at 1 s
    code, _, err = run_cli(capsys, "run", stair, "--stop", STOP, "--step", STEP,
                           "--out", tmp_path / "out", "--quiet")
    assert code == 1
    assert ("formation-cosim: error: instance 'Stair' (Stair.fmu): fmi2DoStep returned "
            + line) in err, err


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
