"""Studies on a real Dask engine: a LocalCluster of 2 workers against 1 (the same
table), a ``dask scheduler`` and two ``dask worker`` processes started here and the
study sent by address, a worker killed mid-study, a client killed with SIGKILL and the
study resumed. Every process is started by the test in its own session, bounded in
time and killed by its id at the end; runs are a few seconds of simulated time."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TIMEOUT = 240          # [s] per study command; the machine is shared
BOUND = 60             # [s] for a cluster to come up


def cli(*argv):
    return [sys.executable, "-m", "orchestrator", "study", *map(str, argv)]


def run(argv, timeout=TIMEOUT):
    p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in p.stderr, p.stderr[-3000:]
    return p


def table(out: Path, drop=("wall_s",)):
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [k for k, c in enumerate(rows[0]) if c not in drop]
    return [[r[k] for k in keep] for r in rows]


def rows_of(out: Path):
    with open(out / "runs.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def assert_complete(out: Path, n: int):
    runs = [int(r["run"]) for r in rows_of(out)]
    assert sorted(runs) == list(range(n)), "a run is missing or doubled"
    import pyarrow.parquet as pq
    t = pq.read_table(out / "runs.parquet")
    assert t.column("run").to_pylist() == list(range(n))


def start(argv, **kw):
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True, **kw)


def kill_group(p):
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=30)


def wait_for(cond, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


def data_rows(out: Path) -> int:
    try:
        with open(out / "runs.csv") as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except FileNotFoundError:
        return 0


# A study of 2 controllers x 2 gains x 3 draws, one gain refused (failed rows): short runs.
SMALL = ["kinematic", "--controller", "sbsmc,afsbsmc", "--grid", "j_ctrl.k1=0.01,-1",
         "--random", "j.dx0=normal(0,0.2)", "--samples", "3", "--seed", "5", "--stop", "2",
         "--quiet"]


def test_two_local_workers_give_the_table_of_one(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    p1 = run(cli(*SMALL, "--workers", "1", "--out", one))
    p2 = run(cli(*SMALL, "--workers", "2", "--out", two))
    assert p1.returncode == 0 and p2.returncode == 0, p2.stderr[-2000:]
    assert table(one) == table(two)
    assert_complete(two, 12)
    rows = rows_of(two)
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 6 and all(r["j_ctrl.k1"] == "-1.0" for r in failed)
    assert all("k1" in r["reason"] for r in failed)
    ok = [r for r in rows if r["status"] == "ok"]
    assert all(float(r["t_end"]) == 2.0 and float(r["rms.j.L"]) > 0 for r in ok)
    # the draws are the same for both controllers (common random numbers)
    draws = {c: [r["j.dx0"] for r in rows if r["controller"] == c] for c in ("sbsmc", "afsbsmc")}
    assert draws["sbsmc"] == draws["afsbsmc"] and len(set(draws["sbsmc"])) == 3
    assert "12 runs" in p2.stdout and "6 failed" in p2.stdout
    assert (two / "figures" / "distributions.png").is_file()


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1."""
    sched_file = tmp_path / "scheduler.json"
    procs = {}
    try:
        procs["scheduler"] = start([sys.executable, "-m", "dask", "scheduler",
                                    "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                    "--scheduler-file", str(sched_file)])
        wait_for(sched_file.is_file, BOUND, "the scheduler file")
        import json
        address = json.loads(sched_file.read_text())["address"]
        for k in (1, 2):
            scratch = tmp_path / f"w{k}"
            procs[f"w{k}"] = start([sys.executable, "-m", "dask", "worker", address,
                                    "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                    "--host", "127.0.0.1", "--local-directory", str(scratch),
                                    "--name", f"w{k}"])
        from distributed import Client
        with Client(address, timeout=BOUND) as c:
            c.wait_for_workers(2, timeout=BOUND)
        yield address, procs
    finally:
        for p in procs.values():
            kill_group(p)


def test_a_study_sent_to_a_dask_scheduler_by_address(tmp_path, dask_cluster):
    address, _ = dask_cluster
    out = tmp_path / "out"
    p = run(cli("kinematic", "--controller", "sbsmc,afsbsmc", "--linspace",
                "disturbance.a_1=0:0.02:3", "--stop", "2", "--backend", "fmu",
                "--scheduler", address, "--out", out, "--keep-rows"))
    assert p.returncode == 0, p.stderr[-3000:]
    assert "on the cluster at " + address in p.stderr
    assert_complete(out, 6)
    rows = rows_of(out)
    assert all(r["status"] == "ok" for r in rows), [r["reason"] for r in rows]
    # the FMUs were shipped into each worker's own scratch folder
    assert list((tmp_path / "w1").rglob("fcosim-fmus-*/Sbsmc.fmu"))
    assert list((tmp_path / "w2").rglob("fcosim-fmus-*/Sbsmc.fmu"))
    # the time series were written by the client, and the rows agree with the table
    from orchestrator.files.csv import read_csv
    header, series = read_csv(out / "rows" / "run-00004.csv")
    assert series[-1, 0] == 2.0
    rho = series[:, header.index("disturbance.rho")]
    assert set(rho.tolist()) == {float(rows[4]["disturbance.a_1"])}
    # the same numbers as in-process runs on a local cluster
    local = tmp_path / "local"
    p = run(cli("kinematic", "--controller", "sbsmc,afsbsmc", "--linspace",
                "disturbance.a_1=0:0.02:3", "--stop", "2", "--backend", "inprocess",
                "--workers", "1", "--out", local, "--quiet", "--no-plots"))
    for a, b in zip(rows, rows_of(local)):
        assert float(a["rms.k.Psi"]) == pytest.approx(float(b["rms.k.Psi"]), rel=1e-9)


def test_a_worker_killed_mid_study(tmp_path, dask_cluster):
    address, procs = dask_cluster
    out = tmp_path / "out"
    n = 16
    study = start(cli("kinematic", "--grid", "j_ctrl.k1=" + ",".join(
        f"{0.01 * (k + 1):g}" for k in range(n)), "--stop", "8", "--backend", "inprocess",
        "--scheduler", address, "--out", out, "--no-plots"))
    try:
        wait_for(lambda: data_rows(out) >= 2, TIMEOUT, "two finished runs")
        kill_group(procs["w2"])           # the worker and its nanny: gone for good
        stdout, _ = study.communicate(timeout=TIMEOUT)
    finally:
        kill_group(study)
    assert study.returncode == 0, stdout.decode()[-3000:]
    assert_complete(out, n)
    assert all(r["status"] == "ok" for r in rows_of(out))


def test_a_client_killed_with_sigkill_then_resumed(tmp_path):
    out = tmp_path / "out"
    n = 24
    argv = ["kinematic", "--grid", "j_ctrl.k1=" + ",".join(f"{0.01 * (k + 1):g}"
                                                          for k in range(n)),
            "--stop", "8", "--backend", "inprocess", "--workers", "2", "--out", out,
            "--no-plots"]
    client = start(cli(*argv))
    try:
        wait_for(lambda: data_rows(out) >= 2, TIMEOUT, "two finished runs")
        os.kill(client.pid, signal.SIGKILL)           # the client alone, as `kill -9`
        client.wait(timeout=30)
    finally:
        kill_group(client)                             # then its orphaned workers
    before = {r["hash"]: r for r in rows_of(out)}
    assert 2 <= len(before) < n
    p = run(cli(*argv, "--resume"))
    assert p.returncode == 0, p.stderr[-3000:]
    assert f"resume: {len(before)} of {n} runs are in the table" in p.stderr
    assert f"{len(before)} from the table, {n - len(before)} run now" in p.stdout
    assert_complete(out, n)
    after = {r["hash"]: r for r in rows_of(out)}
    for h, r in before.items():                        # kept, not run again
        assert after[h] == r
    # resuming a finished study runs nothing
    p = run(cli(*argv, "--resume"))
    assert f"{n} from the table, 0 run now" in p.stdout
    # another study in the same folder is refused
    p = run(cli(*argv[:-3], "--stop", "9", "--out", out, "--resume"))
    assert p.returncode == 2 and "holds another study" in p.stderr


def _affinity():
    return sorted({c for t in os.listdir("/proc/self/task")
                   for c in os.sched_getaffinity(int(t))})


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="CPU affinity: Linux")
def test_each_local_worker_runs_on_a_core_of_its_own():
    from distributed import Client, LocalCluster
    from orchestrator.studies.engine import pin_workers
    cores = sorted(os.sched_getaffinity(0))
    n = min(2, len(cores))
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        pinned = pin_workers(client)
        assert sorted(pinned.values()) == cores[:n]
        assert {addr: cs for addr, cs in client.run(_affinity).items()} == {
            addr: [core] for addr, core in pinned.items()}
        # a new thread of a worker keeps its core
        def new_thread():
            import threading
            box = []
            th = threading.Thread(target=lambda: box.append(sorted(os.sched_getaffinity(0))))
            th.start()
            th.join()
            return box[0]
        assert client.run(new_thread) == {addr: [core] for addr, core in pinned.items()}
