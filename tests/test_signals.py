"""Nothing lost: SIGINT (Ctrl-C), SIGTERM and SIGHUP at any moment stop a run at a step
boundary with a readable results.csv and a summary.json that agree, the exit code a
shell expects, every instance freed and no temporary folder left, on both backends; SIGKILL leaves the rows
written so far readable and a later run cleans up after it; a second run into a busy
folder is refused; a step that would take long does not keep the process alive."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import leaked

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
REASON = {signal.SIGINT: "interrupted by the user at t = ",
          signal.SIGTERM: "stopped by SIGTERM at t = ",
          signal.SIGHUP: "stopped by SIGHUP at t = "}


def start_run(tmp_path, *extra, out=None):
    own = tmp_path / "tmp"
    own.mkdir(exist_ok=True)
    out = out or tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "run", *map(str, extra), "--out", str(out),
         "--quiet", "--record", "all"], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env=dict(os.environ, TMPDIR=str(own)))
    return proc, out, own


def wait_for_rows(out, proc, size=200_000, timeout=120):
    """Until the streamed CSV holds ``size`` bytes: the run is well under way."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        parts = [p for p in out.glob("results.*.partial*")] if out.exists() else []
        if parts and parts[0].stat().st_size > size:
            return parts[0]
        time.sleep(0.1)
    raise AssertionError("the run wrote nothing in time")


def read_csv(path):
    from fmpy.util import read_csv as fmpy_read
    return fmpy_read(str(path))


@pytest.mark.parametrize("sig, backend", [(signal.SIGINT, "inprocess"), (signal.SIGINT, "fmu"),
                                          (signal.SIGTERM, "fmu"), (signal.SIGHUP, "fmu")],
                         ids=["SIGINT-inprocess", "SIGINT-fmu", "SIGTERM", "SIGHUP"])
def test_a_signal_mid_run_keeps_agreeing_results(tmp_path, fmu_paths, sig, backend):
    proc, out, own = start_run(tmp_path, "kinematic", "--stop", "1600", "--backend", backend)
    wait_for_rows(out, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == EXIT[sig], err
    assert "Traceback" not in err
    assert REASON[sig] in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["reason"].startswith(REASON[sig])
    data = read_csv(out / "results.csv")
    assert 100 < len(data) < 320001
    assert len(data) == s["rows"] == s["steps"] + 1
    assert data["time"][-1] == pytest.approx((len(data) - 1) * 0.005)
    assert f"the {len(data)} rows computed until then are kept" in err
    assert "rms" in s                     # the metrics of the rows kept
    # fmu.log holds what an FMU said, if one did (a signal inside its step, say)
    names = sorted(p.name for p in out.iterdir())
    assert [n for n in names if n != "fmu.log"] == ["formation.json", "results.csv",
                                                     "summary.json"]
    assert leaked(own) == []


def test_sigkill_leaves_readable_rows_and_a_later_run_cleans_up(tmp_path, fmu_paths):
    proc, out, own = start_run(tmp_path, "kinematic", "--stop", "1600")
    partial = wait_for_rows(out, proc)
    proc.kill()
    proc.communicate(timeout=60)
    data = read_csv(partial)
    assert len(data) > 100
    np.testing.assert_allclose(data["time"], np.arange(len(data)) * 0.005, atol=1e-9)
    assert leaked(own), "a killed run cannot remove its own temporary folders"
    # the stale lock is taken over, the dead process's temporary folders removed
    again, _, _ = start_run(tmp_path, "kinematic", "--stop", "0.5", "--force")
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert leaked(own) == []
    assert len(read_csv(out / "results.csv")) == 101


def test_a_second_run_into_a_busy_folder_is_refused(tmp_path, fmu_paths):
    first, out, own = start_run(tmp_path, "kinematic", "--stop", "1600")
    wait_for_rows(out, first, size=1)
    second, _, _ = start_run(tmp_path, "kinematic", "--stop", "1", "--force", out=out)
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2
    assert err.strip().splitlines() == [
        f"formation-cosim: error: {out}: another run (process {first.pid} on "
        f"{os.uname().nodename}, started {json.loads((out / '.formation-cosim.lock').read_text())['started']}) "
        "is writing into this folder; wait for it to finish or choose another --out"]
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=120)
    assert first.returncode == 130


def test_ctrl_c_during_a_long_step_ends_the_run_at_once(tmp_path, faulty_fmu, fmu_paths):
    from orchestrator.networks.network import Network, save_toml
    net = Network(name="slow")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("reference", "EightTrajectory")
    net.add("slow", str(faulty_fmu), mode=5.0, t_fault=0.2, delay=60.0)
    net.connect("reference.x", "slow.u")
    save_toml(net, tmp_path / "slow.toml")
    proc, out, own = start_run(tmp_path, tmp_path / "slow.toml")
    time.sleep(6.0)                        # well inside the 60 s step at t = 0.2 s
    assert proc.poll() is None
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=50)
    assert time.monotonic() - sent < 20, "the step kept the process alive"
    assert proc.returncode == 130, err
    assert "interrupted by the user at t = 0.2 s" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["rows"] == 3 and len(read_csv(out / "results.csv")) == 3


def test_a_signal_while_the_results_are_written_waits_for_them(tmp_path, fmu_paths,
                                                              monkeypatch, caplog):
    from orchestrator.formation.builder import preset
    from orchestrator.running import store
    from orchestrator.running.job import OutputOptions, run_into
    real = store.OutputFolder.write_json

    def slow_write(self, final, data):
        os.kill(os.getpid(), signal.SIGTERM)      # arrives while writing summary.json
        return real(self, final, data)
    monkeypatch.setattr(store.OutputFolder, "write_json", slow_write)
    net = preset("kinematic")
    net.experiment.stop = 1.0
    result, s, error = run_into(net, tmp_path / "o", output=OutputOptions(record="all"))
    assert error is None and result.status == "ok"
    assert "stopped by SIGTERM while the results were written; they are complete" in (
        caplog.text)
    written = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert written["rows"] == 201 == len(read_csv(tmp_path / "o" / "results.csv"))
