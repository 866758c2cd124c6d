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
    "discard": (2, "fmi2DoStep returned discard at t = 0.5 s", 6, None),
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
