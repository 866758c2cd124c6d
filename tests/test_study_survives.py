"""Studies that survive their runs (issue 23): a run that kills its worker is a
``crashed`` row and the study goes on; the journal is the one source of the table,
one row per run hash; a signal stops the study with one line and both tables equal;
``--resume`` never drops an option silently; two factors on one parameter are refused.
The cluster tests start a small local cluster each, bounded in time; the others need
none."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.studies import spec as S
from orchestrator.studies.table import TABLE_CSV, TableWriter, read_journal, read_parquet

TIMEOUT = 240          # [s] per study command; the machine is shared
WT = str(Path(__file__).resolve().parents[1])

CRASHER = '''
import os
from blocks import Block, Output, Param


class Crasher(Block):
    """The time; ``os._exit(9)`` in its step from t = 0.5 s on when ``kp`` is 9."""
    PARAMETERS = (Param("kp", 1.0, "1", "9 ends the process"),)
    INPUTS = ()
    OUTPUTS = (Output("y", "s", "the time"),)

    def _reset(self, start_time):
        self.t = start_time

    def _evaluate(self):
        return (self.t,)

    def _advance(self, t, h):
        if self.kp == 9 and t >= 0.5:
            os._exit(9)
        self.t = t + h
'''


def study(*argv, cwd=None, env=None, preexec=None, popen=False):
    cmd = [sys.executable, "-m", "orchestrator", "study", *map(str, argv)]
    env = dict(os.environ, PYTHONPATH=WT, **(env or {}))
    if popen:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, cwd=cwd, env=env, start_new_session=True,
                                preexec_fn=preexec)
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=TIMEOUT)


def rows_of(out: Path):
    with open(out / TABLE_CSV, newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_run_that_kills_its_worker_is_a_crashed_row_and_the_study_goes_on(tmp_path):
    (tmp_path / "crash.py").write_text(CRASHER)
    (tmp_path / "kin_crash.toml").write_text(
        '[experiment]\nstart = 0.0\nstop = 1.0\nstep = 0.1\n\n'
        '[blocks.j_ctrl]\nfmu = "crash.py:Crasher"\n')
    argv = ["kin_crash.toml", "--stop", "1", "--grid", "j_ctrl.kp=1,2,9,3,4", "--workers",
            "2", "--backend", "inprocess", "--out", "out", "--no-plots"]
    # one retry instead of Dask's three: the same path, fewer worker restarts; and no
    # second task queued on a worker (Dask's saturation 1.1 sends a one-thread worker
    # two), so that no other run is on the worker when it dies and is counted with it
    env = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
           "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    p = study(*argv, cwd=tmp_path, env=env)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr[-3000:]
    assert "5 runs (0 from the table, 5 run now, 1 failed)" in p.stdout
    rows = rows_of(tmp_path / "out")
    assert sorted(int(r["run"]) for r in rows) == list(range(5))
    status = {r["j_ctrl.kp"]: r["status"] for r in rows}
    assert status == {"1.0": "ok", "2.0": "ok", "9.0": "crashed", "3.0": "ok", "4.0": "ok"}
    crashed = next(r for r in rows if r["status"] == "crashed")
    assert "worker process died" in crashed["reason"] and "\n" not in crashed["reason"]
    assert read_parquet(tmp_path / "out" / "runs.parquet")[1][2]["status"] == "crashed"
    p = study(*argv, "--resume", cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "5 from the table, 0 run now" in p.stdout


def _columns():
    return ["run", "hash", "j_ctrl.k1", "sample", "status", "reason", "flags", "t_end",
            "wall_s"]


def test_a_row_twice_in_the_journal_is_one_row_in_both_tables(tmp_path):
    cols = _columns()
    row = lambda k: {"run": k, "hash": f"h{k}", "j_ctrl.k1": 0.1 * k, "sample": -1,  # noqa: E731
                     "status": "ok", "reason": "", "flags": 0.0, "t_end": 1.0, "wall_s": 0.1}
    with open(tmp_path / TABLE_CSV, "w", newline="") as fh:
        w = csv.DictWriter(fh, cols, lineterminator="\n")
        w.writeheader()
        for k in (0, 1, 1, 2):
            w.writerow(row(k))
    _, kept = read_journal(tmp_path / TABLE_CSV)
    writer = TableWriter(tmp_path, cols, kept)
    assert not writer.add(row(2))
    writer.finish()
    _, journal = read_journal(tmp_path / TABLE_CSV)
    _, table = read_parquet(tmp_path / "runs.parquet")
    assert [r["hash"] for r in journal] == ["h0", "h1", "h2"]
    assert [r["hash"] for r in table] == ["h0", "h1", "h2"]


def test_two_factors_on_one_parameter_are_refused_naming_both(capsys, tmp_path):
    code = main(["study", "kinematic", "--grid", "followers.k=0.1", "--grid",
                 "j_ctrl.k1=0.5", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "'followers.k'" in err and "'j_ctrl.k1'" in err and "j_ctrl.k1" in err
    assert not (tmp_path / "o").exists()


def test_resume_with_a_changed_option_names_each_difference(capsys, tmp_path):
    out = tmp_path / "r5"
    out.mkdir()
    S.Study("kinematic", [S.Factor("j_ctrl.k1", (0.1, 0.2))], stop=8.0).save(
        out / "study.toml")
    code = main(["study", "--resume", "--out", str(out), "--stop", "9", "--seed", "4"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "stop 8.0 kept, 9.0 given" in err and "seed 0 kept, 4 given" in err
    assert "--force" in err
    # the same options as kept: nothing to say, nothing refused
    code = main(["study", "kinematic", "--grid", "j_ctrl.k1=0.1,0.3", "--stop", "8",
                 "--resume", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "factor j_ctrl.k1 [0.1, 0.2] kept, [0.1, 0.3] given" in err


def test_resume_force_with_a_changed_option_starts_the_new_study(tmp_path):
    out = tmp_path / "r5"
    argv = ["kinematic", "--grid", "j_ctrl.k1=0.1", "--backend", "inprocess",
            "--workers", "1", "--out", out, "--no-plots", "--quiet"]
    assert study(*argv, "--stop", "0.5").returncode == 0
    p = study("--resume", "--out", out, "--stop", "1", "--force", "--workers", "1",
              "--no-plots", "--quiet")
    assert p.returncode == 0, p.stderr[-3000:]
    assert "1 runs (0 from the table, 1 run now" in p.stdout
    assert float(rows_of(out)[0]["t_end"]) == 1.0
    assert "stop = 1.0" in (out / "study.toml").read_text()


def _stop_mid_study(tmp_path, signum, ignore_sigint, rows):
    """The exit code, stderr and folder of a study of 24 runs sent ``signum`` once
    ``rows`` rows are in its journal (0: once its folder holds study.toml, while the
    local cluster starts)."""
    out = tmp_path / "out"
    pre = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
    p = study("kinematic", "--grid", "j_ctrl.k1=" + ",".join(
        f"{0.01 * (k + 1):g}" for k in range(24)), "--stop", "8", "--backend", "inprocess",
        "--workers", "2", "--out", out, "--no-plots", popen=True, preexec=pre)
    try:
        end = time.monotonic() + TIMEOUT
        while time.monotonic() < end:
            if rows == 0 and (out / "study.toml").is_file():
                break
            if rows and (out / TABLE_CSV).is_file() and len(rows_of(out)) >= rows:
                break
            time.sleep(0.1)
        else:
            pytest.fail("no rows within the time bound")
        if signum == signal.SIGINT:
            os.killpg(p.pid, signum)         # Ctrl-C: the whole group, workers too
        else:
            os.kill(p.pid, signum)
        _, err = p.communicate(timeout=120)
    finally:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=30)
    return p.returncode, err, out


@pytest.mark.parametrize("signum, ignore_sigint, rows, code", [
    (signal.SIGINT, False, 2, 130),       # Ctrl-C: to the workers too
    (signal.SIGTERM, True, 2, 143),       # started from a script with `&`
    (signal.SIGTERM, True, 0, 143),       # while the cluster starts
], ids=["SIGINT to the group", "SIGTERM, SIGINT ignored", "SIGTERM at the start"])
def test_a_signal_stops_the_study_in_one_line_with_both_tables_equal(
        tmp_path, signum, ignore_sigint, rows, code):
    rc, err, out = _stop_mid_study(tmp_path, signum, ignore_sigint, rows)
    assert rc == code, err[-3000:]
    assert "Traceback" not in err and "CommClosedError" not in err, err[-3000:]
    last = [line for line in err.splitlines() if line.startswith("formation-cosim: error")]
    assert len(last) == 1 and f"--resume --out {out}" in last[0], err[-3000:]
    journal = [r["hash"] for r in read_journal(out / TABLE_CSV)[1]]
    assert journal == [r["hash"] for r in read_parquet(out / "runs.parquet")[1]]
    assert len(journal) >= rows
