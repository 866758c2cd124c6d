"""The engine of many runs (``orchestrator.batch``) and what ``paper``, ``compare`` and
``study`` gain from sharing it with ``run``: a study's name stays under ``results/``,
a job's folder is locked while it runs, a study has a size bound checked before its
runs are listed. Every process is started here, bounded in time, and ended by its id."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.batch.engine import run_many, safe_name
from orchestrator.batch.pools import InlinePool, LocalPool, stopping
from orchestrator.studies import spec as S
from test_study_cluster import wait_for

TIMEOUT = 240          # [s] for a command on the shared machine
ROOT = Path(__file__).resolve().parents[1]


def cli(*argv):
    return [sys.executable, "-m", "orchestrator", *map(str, argv)]


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")])
    return e


def start(argv, cwd=None):
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd, env=env(), start_new_session=True)


def end(p):
    """Stop ``p`` (its own session) if it still runs; its output."""
    try:
        return p.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        return p.communicate(timeout=30)


def one_line_error(p, timeout=60):
    out, err = p.communicate(timeout=timeout)
    lines = err.strip().splitlines()
    assert p.returncode == 2, err[-2000:]
    assert "Traceback" not in err and len(lines) == 1, err[-2000:]
    return lines[0]


# -- the engine ----------------------------------------------------------------------------
def _square(x):
    return None if stopping() else x * x


@pytest.mark.parametrize("pool", [lambda: InlinePool(), lambda: LocalPool(2)],
                         ids=["inline", "processes"])
def test_every_task_ends_once_on_each_pool(pool):
    seen = []
    with pool() as p:
        done = run_many(_square, list(range(7)), p, on_done=lambda i, v: seen.append(i))
    assert done.signum is None and done.results == {i: i * i for i in range(7)}
    assert sorted(seen) == list(range(7))


def test_names_are_made_safe_as_run_makes_them():
    assert safe_name("../../../evil") == "evil"
    assert safe_name("a b/c") == "a_b_c"
    assert safe_name("...", "study") == "study"


# -- probe: a study name writes outside results/ -------------------------------------------
@pytest.mark.parametrize("how", ["file", "option"])
def test_a_study_name_stays_under_results(tmp_path, how):
    work = tmp_path / "work"
    work.mkdir()
    args = ["--backend", "inprocess", "--stop", "0.2", "--workers", "1", "--no-plots",
            "--quiet"]
    if how == "file":
        f = work / "s.toml"
        f.write_text('[study]\nname = "../escaped"\nbase = "kinematic"\n'
                     '[factors]\n"j_ctrl.k1" = [0.3]\n')
        argv = cli("study", f, *args)
    else:
        argv = cli("study", "kinematic", "--grid", "j_ctrl.k1=0.3", "--name", "../escaped",
                   *args)
    p = subprocess.run(argv, cwd=work, env=env(), capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr[-2000:]
    assert not (work / "escaped").exists() and not (tmp_path / "escaped").exists()
    assert (work / "results" / "study-escaped" / "runs.csv").is_file()


# -- probe: two jobs into one folder -------------------------------------------------------
def test_a_second_study_into_a_busy_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    grid = ",".join(f"{0.01 * (k + 1):g}" for k in range(40))
    first = start(cli("study", "kinematic", "--grid", f"j_ctrl.k1={grid}", "--stop", "6",
                      "--backend", "inprocess", "--workers", "1", "--no-plots", "--quiet",
                      "--out", out))
    try:
        wait_for(lambda: (out / "runs.csv").is_file()
                 and len((out / "runs.csv").read_text().splitlines()) >= 2, TIMEOUT,
                 "the first study's first row")
        second = start(cli("study", "kinematic", "--grid", "j_ctrl.k1=0.5", "--stop", "1",
                           "--backend", "inprocess", "--workers", "1", "--no-plots",
                           "--force", "--out", out))
        line = one_line_error(second, TIMEOUT)
        assert "is writing into this folder" in line and str(out) in line
        assert first.poll() is None                      # the first goes on
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=TIMEOUT)
    finally:
        end(first)
    assert first.returncode == 143 and "continue with --resume" in err, err[-2000:]
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) >= 2 and all("0.5" != r.split(",")[2] for r in rows[1:])
    assert not (out / ".formation-cosim.lock").exists()


@pytest.mark.parametrize("command", ["paper", "compare"])
def test_a_second_paper_or_compare_into_a_busy_out_is_refused(tmp_path, fmu_paths, command):
    out = tmp_path / "out"
    more = (["--backend", "inprocess", "--animation", "none"] if command == "paper"
            else ["--controllers", "sbsmc", "--scenarios", "kinematic"])
    first = start(cli(command, "--out", out, "--stop", "4000", "--jobs", "1", *more))
    try:
        wait_for(lambda: list(out.glob("runs/*/*.partial.csv")), TIMEOUT,
                 "the first job's first run")
        second = start(cli(command, "--out", out, "--stop", "1", "--t-settle", "0.5",
                           "--force", "--jobs", "1", *more))
        line = one_line_error(second, TIMEOUT)
        assert "is writing into this folder" in line
        assert first.poll() is None
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=TIMEOUT)
    finally:
        end(first)
    assert first.returncode == 143
    assert not (out / ".formation-cosim.lock").exists()


# -- probe: a study's size ------------------------------------------------------------------
@pytest.mark.parametrize("factor", [["--linspace", "j_ctrl.k1=0:1:1e12"],
                                    ["--linspace", "j_ctrl.k1=0:1:200000"],
                                    ["--random", "j.dx0=normal(0,0.1)", "--samples", "1000000"],
                                    ["--linspace", "j_ctrl.k1=0:1:1000",
                                     "--linspace", "j_ctrl.k2=0:1:1000"]],
                         ids=["linspace-1e12", "linspace-2e5", "samples-1e6", "product-1e6"])
def test_an_oversize_study_is_refused_before_anything_grows(tmp_path, factor):
    out = tmp_path / "out"
    started = time.monotonic()
    p = start(cli("study", "kinematic", *factor, "--backend", "inprocess", "--out", out))
    try:
        line = one_line_error(p, 30)
    finally:
        end(p)
    assert time.monotonic() - started < 30
    assert "over the limit of" in line and f"{S.MAX_RUNS}" in line, line
    assert not out.exists()


def test_a_long_linspace_expands_in_linear_time():
    started = time.monotonic()
    f = S.parse_linspace("j_ctrl.k1=0:1:50000")
    study = S.Study("kinematic", [f])
    runs = S.expand(study, version="v")
    assert len(runs) == 50000 and runs[-1].values["j_ctrl.k1"] == 1.0
    assert time.monotonic() - started < 10.0


# -- one signal handling -------------------------------------------------------------------
def test_ctrl_c_stops_a_compare_in_one_line_and_keeps_its_rows(tmp_path, fmu_paths):
    out = tmp_path / "out"
    p = start(cli("compare", "--out", out, "--stop", "4000", "--jobs", "2",
                  "--controllers", "sbsmc,afsbsmc", "--scenarios", "kinematic"))
    try:
        wait_for(lambda: len(list(out.glob("runs/*/*.partial.csv"))) == 2, TIMEOUT,
                 "both runs started")
        time.sleep(1.0)
        os.killpg(p.pid, signal.SIGINT)          # as Ctrl-C: the parent and its workers
        _, err = p.communicate(timeout=TIMEOUT)
    finally:
        end(p)
    assert p.returncode == 130 and "Traceback" not in err, err[-3000:]
    assert err.strip().splitlines()[-1].startswith(
        "formation-cosim: error: compare: interrupted by the user")
    import json
    runs = json.loads((out / "compare.json").read_text())["runs"]
    assert len(runs) == 2 and all(r["status"] == "failed" and r["rows"] > 1 for r in runs)
    for r in runs:                       # every run's rows are kept, readable
        from orchestrator.files.csv import read_csv
        _, rows = read_csv(out / r["folder"] / "results.csv")
        assert len(rows) >= 2
