"""Studies on Dask: 2 workers against 1, Dask's overhead per run, runs per core-hour.

    python benchmarks/bench_study.py                        # 40 runs of 40 s, both backends
    python benchmarks/bench_study.py --backends inprocess --runs 20 --stop 10 --repeat 1  # quicker

The study: the kinematic wedge, SBSMC and AFSBSMC, each on the same ``runs / 2`` random
initial offsets of follower j (normal, 0.05 m), so every run goes the whole way. For each
backend, in this order:

* ``loop``: the same tasks run one after the other in this process by the function the
  workers run (``orchestrator.studies.engine.execute``), no Dask;
* ``dask1``, ``dask2``: ``run_study`` on a LocalCluster of 1 and of 2 worker processes.

Measured: the task phase of each study (first task submitted to last row written), and
the cluster's start apart, in ``--repeat`` rounds (loop and 1 worker in alternating
order); each ratio is taken within a round, and the median of the rounds is reported.
Targets: dask2 / dask1 speed-up >= 1.8; Dask's overhead per run, ``(dask1 - loop) /
loop``, <= 5 %, split into the time between runs (scheduling, transfer, the table) and
the runs' own time on the worker against the loop's. Runs per core-hour = runs / (task phase x
workers) x 3600. The load average is printed with the numbers: on a shared machine the
speed-up says as much about the other users as about Dask.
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


def fresh_loop(backend: str, runs: int, stop: float) -> dict:
    """``plain_loop`` in a new Python process, as a worker is one: a process that has
    run nothing yet (the loop in this process runs warm from the rounds before it)."""
    import subprocess
    out = subprocess.run([sys.executable, __file__, "--loop-child", backend, "--runs",
                          str(runs), "--stop", str(stop)], capture_output=True, text=True,
                         check=True, timeout=3600)
    return json.loads(out.stdout.strip().splitlines()[-1])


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
    rounds = {"loop": [], "dask1": [], "dask2": [], "warm_loop": []}
    for k in range(repeat):
        if k % 2:
            rounds["dask1"].append(on_dask(study, 1))
            rounds["loop"].append(fresh_loop(backend, runs, stop))
        else:
            rounds["loop"].append(fresh_loop(backend, runs, stop))
            rounds["dask1"].append(on_dask(study, 1))
        rounds["dask2"].append(on_dask(study, 2))
        rounds["warm_loop"].append(plain_loop(study))
    res["rounds"] = rounds
    for key, got in rounds.items():
        res[key] = {k: statistics.median(g[k] for g in got) for k in got[0]}
    res["load_after"] = os.getloadavg()[0]
    n = res["runs"]

    def per_round(f):
        return statistics.median(f(lo, d1, d2) for lo, d1, d2 in zip(
            rounds["loop"], rounds["dask1"], rounds["dask2"]))
    res["speedup_2_over_1"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / d2["tasks_s"])
    res["overhead_per_run"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / lo["tasks_s"] - 1)
    res["overhead_per_run_s"] = per_round(lambda lo, d1, d2: (d1["tasks_s"] - lo["tasks_s"]) / n)
    # of which: between the runs (scheduling, transfer, the table) and inside them
    res["between_runs_s"] = per_round(lambda lo, d1, d2: (d1["tasks_s"] - d1["runs_s"]) / n)
    res["inside_runs"] = per_round(lambda lo, d1, d2: d1["runs_s"] / lo["runs_s"] - 1)
    # the same loop in this process, warm from the rounds before (not the yardstick: a
    # worker is a new process each study; shown for what warming up is worth)
    res["overhead_vs_warm_loop"] = statistics.median(
        d1["tasks_s"] / w["tasks_s"] - 1 for d1, w in zip(rounds["dask1"], rounds["warm_loop"]))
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
            f"{'met' if r['targets']['speedup >= 1.8'] else 'NOT met'}); Dask overhead per "
            f"run {100 * r['overhead_per_run']:+.1f} % ({r['overhead_per_run_s'] * 1000:+.0f} ms; "
            f"target <= 5 %: {'met' if r['targets']['overhead <= 5%'] else 'NOT met'}; "
            f"{r['between_runs_s'] * 1000:.1f} ms between runs, the runs themselves "
            f"{100 * r['inside_runs']:+.1f} %; against the loop in this process, warm: "
            f"{100 * r['overhead_vs_warm_loop']:+.1f} %)\n"
            f"  runs per core-hour: loop {rph['loop']:.0f}, 1 worker {rph['dask1']:.0f}, "
            f"2 workers {rph['dask2']:.0f}; load average {r['load_before']:.2f} -> "
            f"{r['load_after']:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--stop", type=float, default=40.0)
    ap.add_argument("--backends", default="inprocess,fmu")
    ap.add_argument("--repeat", type=int, default=5, help="rounds; medians reported")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--loop-child", metavar="BACKEND", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.loop_child:                     # fresh_loop's process: the loop, as JSON
        print(json.dumps(plain_loop(make_study(args.loop_child, args.runs, args.stop))))
        return 0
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
