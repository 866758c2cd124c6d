"""An isolated FMU that hangs can always be stopped (issue 23, case 2): ``--step-timeout``
fires as one line naming the instance, the call and the time; SIGTERM ends the run
(exit 143) with the rows kept; and the hung child dies with its master, SIGKILL
included. Each run is a ``formation-cosim`` process of its own under a hard time bound.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fmus.build import build_block

FAULTS = Path(__file__).parent / "fmus" / "faults.py"
BOUND_S = 120          # the hard bound of any one run here [s]


@pytest.fixture(scope="module")
def hang_fmu(tmp_path_factory, fmu_paths):
    """``tests/fmus/faults.py:Hang`` built once, beside a copy of its source."""
    folder = tmp_path_factory.mktemp("hang")
    shutil.copy(FAULTS, folder / "faults.py")
    return build_block(f"{folder / 'faults.py'}:Hang", folder / "fmus")


def start(hang_fmu, tmp_path, *extra):
    """``run kinematic`` with ``j_ctrl`` the hanging FMU, isolated; the process and the
    file into which the hung child writes its pid once it hangs."""
    marker = tmp_path / "hung.pid"
    env = dict(os.environ, HANG_MARKER=str(marker),
               PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1]),
                                           os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "run", "kinematic", "--stop", "1", "--swap",
         f"j_ctrl={hang_fmu}", "--isolate", "--out", str(tmp_path / "out"), "--quiet",
         *extra], env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    return proc, marker


def hung_child(proc, marker) -> int:
    """The pid of the hung child, once it hangs (within the bound)."""
    deadline = time.monotonic() + BOUND_S
    while not (marker.exists() and marker.read_text()):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the run never reached the hang: {proc.communicate()[1]}")
        time.sleep(0.1)
    return int(marker.read_text())


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie left for init to reap does not)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in state


def test_a_hung_isolated_step_past_step_timeout_is_one_line_within_the_limit(
        hang_fmu, tmp_path):
    proc, marker = start(hang_fmu, tmp_path, "--step-timeout", "2")
    child = hung_child(proc, marker)
    began = time.monotonic()
    try:
        _, err = proc.communicate(timeout=BOUND_S)
    finally:
        proc.kill()
    assert time.monotonic() - began < 2 + 10         # the limit plus the closing
    assert proc.returncode == 1
    line = ("instance 'j_ctrl' (Hang.fmu): fmi2DoStep at t = 0.5 s took longer than the "
            "per-step limit (--step-timeout) of 2 s; its process was killed (run with "
            "--isolate, so only that process ended)")
    assert err.splitlines()[-1] == f"formation-cosim: error: {line}", err
    assert "Traceback" not in err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["status"] == "failed" and s["reason"] == line and s["rows"] == 101
    assert not alive(child)


def test_sigterm_stops_a_run_whose_isolated_child_hangs_with_the_rows_kept(
        hang_fmu, tmp_path):
    proc, marker = start(hang_fmu, tmp_path)
    child = hung_child(proc, marker)
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    reason = "stopped by SIGTERM at t = 0.5 s; the 101 rows computed until then are kept"
    assert err.splitlines()[-1] == f"formation-cosim: error: {reason}", err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["reason"] == reason and s["rows"] == 101
    assert len((tmp_path / "out" / "results.csv").read_text().splitlines()) == 102
    assert not alive(child)


def test_the_hung_child_dies_when_its_master_is_killed(hang_fmu, tmp_path):
    proc, marker = start(hang_fmu, tmp_path)
    child = hung_child(proc, marker)
    proc.kill()                                       # SIGKILL: no cleanup in the master
    proc.communicate(timeout=30)
    time.sleep(1.0)
    assert not alive(child)
