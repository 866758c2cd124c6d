"""Faults inside FMUs, through the CLI as a user meets them: one message naming the
instance, the call and the simulation time; a non-zero exit; every instance that FMI
allows to be freed terminated and freed; no temporary folder left; the rows up to the
fault in the CSV and ``status: failed`` with the reason in ``summary.json``."""
import gc
import json

import pytest

from conftest import run_cli
from orchestrator.networks.network import Network, save_toml
from orchestrator.files.csv import read_csv


def events(log):
    """What the faulty instances logged. pythonfmu's slaves hold reference cycles, so
    a slave is finalized at the next collection after fmi2FreeInstance dropped the
    host's reference, and never if it was not freed."""
    gc.collect()
    return log.read_text().split("\n")


def faulty_network(tmp_path, fmu, mode, bad_name="bad", t_fault=0.5, **extra):
    net = Network(name="faults")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("reference", "EightTrajectory")
    net.add("good", str(fmu), mode=0.0)
    net.add(bad_name, str(fmu), mode=float(mode), t_fault=t_fault, **extra)
    net.connect("reference.x", "good.u")
    net.connect("good.y", f"{bad_name}.u")
    path = tmp_path / "faults.toml"
    save_toml(net, path)
    return path


CASES = {
    # mode: (call named in the message, rows kept, instance that may not be freed)
    "exception": (1, "fmi2DoStep returned fatal at t = 0.5 s: RuntimeError: injected "
                     "exception at t = 0.5 s", 6, "bad"),
    # mode 2 (a discarded step) is no fault: pythonfmu answers it with fmi2Terminated,
    # which ends the run there (tests/test_fmi_statuses.py)
    "nan": (3, "bad.y is nan at t = 0.5 s", 6, None),
    "inf": (4, "bad.y is inf at t = 0.5 s", 6, None),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fault_in_an_fmu_is_reported_and_the_rows_kept(case, capsys, tmp_path, monkeypatch,
                                                        faulty_fmu, fmu_paths):
    mode, message, rows, unfreeable = CASES[case]
    log = tmp_path / "faulty.log"
    monkeypatch.setenv("FAULTY_LOG", str(log))
    net = faulty_network(tmp_path, faulty_fmu, mode)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", net, "--out", out, "--quiet")
    assert code == 1
    assert message in err and ("'bad'" in err or "bad.y" in err), err
    assert "kept %d rows" % rows in err
    header, data = read_csv(out / "results.csv")
    assert len(data) == rows and data[-1, 0] == pytest.approx(0.5)
    assert header[:3] == ["time", "reference.x", "reference.y"]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and message in s["reason"] and s["rows"] == rows
    seen = events(log)
    assert "terminate good" in seen and "free good" in seen
    if unfreeable:
        # after fmi2Fatal FMI 2.0 allows no call (pythonfmu has freed its side itself)
        assert "terminate bad" not in seen
    else:
        assert "terminate bad" in seen and "free bad" in seen
    assert not list(out.glob(".*partial"))


def test_a_step_over_the_wall_clock_limit_stops_the_run(capsys, tmp_path, monkeypatch,
                                                        faulty_fmu, fmu_paths):
    log = tmp_path / "faulty.log"
    monkeypatch.setenv("FAULTY_LOG", str(log))
    net = faulty_network(tmp_path, faulty_fmu, 5, t_fault=0.3, delay=0.3)
    code, _, err = run_cli(capsys, "run", net, "--out", tmp_path / "o", "--quiet",
                           "--step-timeout", "0.1")
    assert code == 1
    assert ("instance 'bad': fmi2DoStep at t = 0.3 s took longer than the per-step limit "
            "of 0.1 s") in err, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "failed" and s["rows"] == 4
    assert {"terminate bad", "free bad", "terminate good", "free good"} <= set(events(log))
    # off by default: the same network runs to the end, slowly
    code, _, _ = run_cli(capsys, "run", net, "--out", tmp_path / "o2", "--quiet",
                         "--stop", "0.5")
    assert code == 0


def test_an_fmu_that_fails_to_instantiate(capsys, tmp_path, monkeypatch, faulty_fmu,
                                          fmu_paths):
    log = tmp_path / "faulty.log"
    monkeypatch.setenv("FAULTY_LOG", str(log))
    net = faulty_network(tmp_path, faulty_fmu, 0, bad_name="noinit")
    code, _, err = run_cli(capsys, "run", net, "--out", tmp_path / "o", "--quiet")
    assert code == 1
    assert "instance 'noinit' (Faulty.fmu): fmi2Instantiate failed" in err, err
    assert "injected failure in fmi2Instantiate" in err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "failed" and s["rows"] == 0
    seen = events(log)
    assert "free good" in seen and "terminate good" not in seen  # never initialized


QUITTER = '''
import sys
from blocks import Block, Output, Param


class Quitter(Block):
    """The time; ``sys.exit(3)`` from ``t_exit`` on, in its step (where = 0), its
    outputs (1) or its initialization (2)."""
    PARAMETERS = (Param("t_exit", 0.3, "s", "when the block calls sys.exit"),
                  Param("where", 0.0, "1", "0 step, 1 outputs, 2 initialization"))
    INPUTS = ()
    OUTPUTS = (Output("y", "s", "the time"),)

    def _reset(self, start_time):
        if self.where == 2:
            sys.exit(3)
        self.t = start_time

    def _evaluate(self):
        if self.where == 1 and self.t >= self.t_exit - 1e-12:
            sys.exit(3)
        return (self.t,)

    def _advance(self, t, h):
        if self.where == 0 and t >= self.t_exit - 1e-12:
            sys.exit(3)
        self.t = t + h
'''

EXITS = {
    # (backend, where): (the message, rows kept)
    ("inprocess", 0): ("instance 'q': step at t = 0.3 s failed: SystemExit(3)", 4),
    ("inprocess", 1): ("instance 'q': outputs at t = 0.3 s failed: SystemExit(3)", 3),
    ("inprocess", 2): ("instance 'q': initialization failed: SystemExit(3)", 0),
    # the same block through an FMU: pythonfmu makes the SystemExit a fatal status
    ("fmu", 0): ("instance 'q' (quitter.py:Quitter): fmi2DoStep returned fatal at "
                 "t = 0.3 s: SystemExit: 3", 4),
}


@pytest.mark.parametrize("backend, where", sorted(EXITS))
def test_a_block_that_calls_sys_exit_ends_the_run_in_one_line_with_its_rows(
        capsys, tmp_path, monkeypatch, backend, where):
    # a SystemExit raised by a block ends the run as its exception would, instead of
    # ending the process silently with only a .partial.csv left
    message, rows = EXITS[(backend, where)]
    (tmp_path / "quitter.py").write_text(QUITTER)
    net = Network(name="quit")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("q", "quitter.py:Quitter", where=float(where))
    save_toml(net, tmp_path / "quit.toml")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", "quit.toml", "--backend", backend, "--out", out,
                           "--fmu-dir", tmp_path / "fmus", "--quiet")
    assert code == 1
    assert err.splitlines()[-1] == f"formation-cosim: error: {message}", err
    lines = (out / "results.csv").read_text().splitlines()
    assert lines[0] == '"time","q.y"' and len(lines) == 1 + rows
    if rows:
        assert read_csv(out / "results.csv")[1][-1, 0] == pytest.approx(0.1 * (rows - 1))
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["reason"] == message and s["rows"] == rows
    assert not list(out.glob("*partial*"))
