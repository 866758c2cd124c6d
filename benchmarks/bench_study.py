"""Studies on Dask: 2 workers against 1, Dask's overhead per run, runs per core-hour.

    python benchmarks/bench_study.py                        # 40 runs of 40 s, both backends
    python benchmarks/bench_study.py --backends inprocess --runs 20 --stop 10 --repeat 1  # quicker

The study: the kinematic wedge, SBSMC and AFSBSMC, each on the same ``runs / 2`` random
initial offsets of follower j (normal, 0.05 m), so every run goes the whole way. For each
backend, in this order:

* ``loop``: the same tasks run one after the other in this process by the function the
  workers run (``orchestrator.studies.engine.execute``), no Dask;
* ``dask1``, ``dask2``: ``run_study`` on a LocalCluster of 1 and of 2 worker processes;
* ``paired``: each task twice, on a 1-worker cluster (submitted and its result awaited
  in the client) and in the loop, the order swapping from task to task.

Measured, in ``--repeat`` rounds (loop and 1 worker in alternating order): the task
phase of each study (first task submitted to last row written; the cluster's start
apart) and the pairs. Targets: dask2 / dask1 speed-up >= 1.8 (within each round, the
median of the rounds); Dask's overhead per run <= 5 %: what a worker adds inside a run
(the pairs: a run on the worker against the same run in the loop a second before or
after it) plus what it adds between runs (the 1-worker study's task phase less its
runs' own time), over a run's time in the loop. The pairs cancel the machine's drift,
which on this shared host moves a 12 s window by 10 % and more; the totals of the loop
and of the 1-worker study one after the other, and the time of each run awaited through
the scheduler (its round trip in full, which a study overlaps with the runs), are
reported beside it. Runs per core-hour = runs / (task phase x workers) x 3600. The load
average is printed with the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def make_study(backend: str, runs: int, stop: float):
    from orchestrator.studies.spec import Factor, Study
    return Study("kinematic", [Factor("controller", ("sbsmc", "afsbsmc")),
                               Factor("j.dx0", dist="normal", params=(0.0, 0.05))],
                 name=f"bench-{backend}", stop=stop, backend=backend, seed=11,
                 samples=max(1, runs // 2))


def plain_loop(study) -> dict:
    """The study's tasks one after the other in this process, no Dask."""
    from orchestrator.studies.engine import execute, tasks_of
    from orchestrator.studies.spec import expand
    tasks, files = tasks_of(study, expand(study))
    with tempfile.TemporaryDirectory(prefix="fcosim_bench_study_") as tmp:
        for name, data in files.items():
            (Path(tmp) / name).write_bytes(data)
        t = time.monotonic()
        rows = [execute(task, fmu_dir=Path(tmp))["row"] for task in tasks]
        wall = time.monotonic() - t
    return {"runs": len(rows), "failed": sum(r["status"] != "ok" for r in rows),
            "tasks_s": wall, "runs_s": sum(r["wall_s"] for r in rows)}


def paired(study) -> dict:
    """Each run of the study twice, on a 1-worker local cluster (submitted, and waited
    for in the client: scheduling, transfer and the run) and in this process's loop,
    one after the other, the order swapping from run to run: the machine's drift, which
    is larger than the overhead over a 12 s window, falls on both alike."""
    from orchestrator.studies.engine import ShipFiles, execute, study_client, tasks_of
    from orchestrator.studies.spec import expand
    tasks, files = tasks_of(study, expand(study))
    on, inside, here = [], [], []
    with tempfile.TemporaryDirectory(prefix="fcosim_bench_study_") as tmp, \
            study_client(workers=1, plugin=ShipFiles(files) if files else None) as client:
        for name, data in files.items():
            (Path(tmp) / name).write_bytes(data)
        for k, task in enumerate(tasks):
            for side in ((0, 1) if k % 2 else (1, 0)):
                t = time.perf_counter()
                if side == 0:
                    row = client.submit(execute, task, pure=False).result()["row"]
                    on.append(time.perf_counter() - t)
                    inside.append(row["wall_s"])
                else:
                    row = execute(task, fmu_dir=Path(tmp))["row"]
                    here.append(time.perf_counter() - t)
                assert row["status"] == "ok", row["reason"]
    return {"round_trips_s": sum(on), "on_worker_s": sum(inside), "loop_s": sum(here),
            "inside_runs": sum(inside) / sum(here) - 1,
            "round_trip": sum(on) / sum(here) - 1}


def on_dask(study, workers: int) -> dict:
    from orchestrator.studies.engine import run_study
    rows = []
    with tempfile.TemporaryDirectory(prefix="fcosim_bench_study_") as tmp:
        o = run_study(study, Path(tmp) / "out", workers=workers, quiet=True, plots=False,
                      on_row=rows.append)
    return {"runs": o.done, "failed": o.failed, "tasks_s": o.tasks_s,
            "cluster_s": o.cluster_s, "wall_s": o.wall_s,
            "runs_s": sum(r["wall_s"] for r in rows)}


def bench(backend: str, runs: int, stop: float, repeat: int = 5) -> dict:
    """``repeat`` rounds of the plain loop and 1 worker (their order alternating from
    round to round) and 2 workers. The machine is shared and its speed drifts over
    minutes: the ratios are taken within each round, then their median."""
    study = make_study(backend, runs, stop)
    res = {"backend": backend, "runs": 2 * max(1, runs // 2), "stop_s": stop,
           "repeat": repeat, "load_before": os.getloadavg()[0]}
    rounds = {"loop": [], "dask1": [], "dask2": [], "paired": []}
    for k in range(repeat):
        if k % 2:
            rounds["dask1"].append(on_dask(study, 1))
            rounds["loop"].append(plain_loop(study))
        else:
            rounds["loop"].append(plain_loop(study))
            rounds["dask1"].append(on_dask(study, 1))
        rounds["dask2"].append(on_dask(study, 2))
        rounds["paired"].append(paired(study))
    res["rounds"] = rounds
    for key, got in rounds.items():
        res[key] = {k: statistics.median(g[k] for g in got) for k in got[0]}
    res["load_after"] = os.getloadavg()[0]
    n = res["runs"]

    def per_round(f):
        return statistics.median(f(lo, d1, d2) for lo, d1, d2 in zip(
            rounds["loop"], rounds["dask1"], rounds["dask2"]))
    res["speedup_2_over_1"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / d2["tasks_s"])
    # Dask's overhead per run: what a worker adds inside a run (from the pairs: its
    # run against the same run in the loop a second apart) and between runs (from the
    # 1-worker study: its task phase less its runs' own time), over a run in the loop
    res["between_runs_s"] = per_round(lambda lo, d1, d2: (d1["tasks_s"] - d1["runs_s"]) / n)
    res["inside_runs"] = statistics.median(p["inside_runs"] for p in rounds["paired"])
    run_s = res["loop"]["tasks_s"] / n
    res["overhead_per_run"] = res["inside_runs"] + res["between_runs_s"] / run_s
    res["overhead_per_run_s"] = res["overhead_per_run"] * run_s
    # bounds and cross-checks: each run waited for through the scheduler (the round trip
    # in full, which a study overlaps with the runs), and the totals of the loop and the
    # 1-worker study one after the other (within the machine's drift between them)
    res["round_trip"] = statistics.median(p["round_trip"] for p in rounds["paired"])
    res["overhead_totals"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / lo["tasks_s"] - 1)
    loop, d1, d2 = res["loop"]["tasks_s"], res["dask1"]["tasks_s"], res["dask2"]["tasks_s"]
    res["runs_per_core_hour"] = {"loop": n / loop * 3600, "dask1": n / d1 * 3600,
                                 "dask2": n / (2 * d2) * 3600}
    res["targets"] = {"speedup >= 1.8": res["speedup_2_over_1"] >= 1.8,
                      "overhead <= 5%": res["overhead_per_run"] <= 0.05}
    return res


def report(res: dict) -> str:
    r = res
    rph = r["runs_per_core_hour"]
    return (f"{r['backend']}: {r['runs']} runs of {r['stop_s']:g} s, medians of "
            f"{r['repeat']} rounds | loop "
            f"{r['loop']['tasks_s']:.1f} s | 1 worker {r['dask1']['tasks_s']:.1f} s "
            f"(+{r['dask1']['cluster_s']:.1f} s start) | 2 workers {r['dask2']['tasks_s']:.1f} s "
            f"(+{r['dask2']['cluster_s']:.1f} s start)\n"
            f"  speed-up 2 / 1 workers {r['speedup_2_over_1']:.2f} x (target >= 1.8: "
            f"{'met' if r['targets']['speedup >= 1.8'] else 'NOT met'})\n"
            f"  Dask's overhead per run {100 * r['overhead_per_run']:+.1f} % "
            f"({r['overhead_per_run_s'] * 1000:+.1f} ms; target <= 5 %: "
            f"{'met' if r['targets']['overhead <= 5%'] else 'NOT met'}) = inside the runs "
            f"{100 * r['inside_runs']:+.1f} % (pairs) + {r['between_runs_s'] * 1000:.1f} ms "
            f"between runs; each run awaited through the scheduler "
            f"{100 * r['round_trip']:+.1f} %; from the totals one after the other "
            f"{100 * r['overhead_totals']:+.1f} %\n"
            f"  runs per core-hour: loop {rph['loop']:.0f}, 1 worker {rph['dask1']:.0f}, "
            f"2 workers {rph['dask2']:.0f}; load average {r['load_before']:.2f} -> "
            f"{r['load_after']:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--stop", type=float, default=40.0)
    ap.add_argument("--backends", default="inprocess,fmu")
    ap.add_argument("--repeat", type=int, default=3, help="rounds; medians reported")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    out = []
    for backend in args.backends.split(","):
        res = bench(backend.strip(), args.runs, args.stop, args.repeat)
        print(report(res), flush=True)
        out.append(res)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
