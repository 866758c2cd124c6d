"""Studies on Dask: 2 workers against 1, Dask's overhead per run, runs per core-hour.

    python benchmarks/bench_study.py                        # 40 runs of 40 s, both backends
    python benchmarks/bench_study.py --backends inprocess --runs 20 --stop 10 --repeat 1  # quicker

The study: the kinematic wedge, SBSMC and AFSBSMC, each on the same ``runs / 2`` random
initial offsets of follower j (normal, 0.05 m), so every run goes the whole way. For each
backend, in this order:

* ``loop``: the same tasks run one after the other in this process by the function the
  workers run (``orchestrator.studies.engine.execute``), no Dask;
* ``dask1``, ``dask2``: ``run_study`` on a LocalCluster of 1 and of 2 worker processes;
* ``side_by_side``: a 1-worker study and the same tasks in a plain loop at the same
  time, each on a core of its own: the worker with this process (its scheduler, nanny
  and client) on one, a new Python process without Dask running the loop on the other.

Measured, in ``--repeat`` rounds (loop and 1 worker in alternating order, the two cores
of ``side_by_side`` swapping): the task phase of each study (first task submitted to
last row written; the cluster's start apart). Targets: dask2 / dask1 speed-up >= 1.8
(within each round, the median of the rounds); Dask's overhead per run <= 5 %: the
study's task phase over the loop's beside it, minus 1 (the median of the rounds). Side
by side, both see the machine's drift of the same seconds, which on this shared host
moves a 12 s window by 10 % and more; the totals of the loop and of the 1-worker study
one after the other are reported beside it, and the time between runs (the 1-worker
study's task phase less its runs' own time). Runs per core-hour = runs / (task phase x
workers) x 3600. The load average is printed with the numbers.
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


def side_by_side(study, runs: int, stop: float, swap: bool) -> dict:
    """A 1-worker study (``run_study``) and the same runs in a plain loop *at the same
    time*, each on a core of its own: on one core the worker with this process (its
    scheduler, nanny and client: every cost of Dask's), on the other a new Python
    process without Dask running ``plain_loop``. Both see the machine's drift of the
    same seconds. ``swap`` exchanges the cores."""
    import subprocess
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        return {}
    dask_core, loop_core = (cores[1], cores[0]) if swap else (cores[0], cores[1])
    child = subprocess.Popen([sys.executable, __file__, "--loop-child", study.backend,
                              "--runs", str(runs), "--stop", str(stop), "--core",
                              str(loop_core)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        os.sched_setaffinity(0, {dask_core})     # the cluster's processes inherit it
        child.stdin.write("go\n")
        child.stdin.flush()
        study_side = on_dask(study, 1)
        loop = json.loads(child.stdout.readline())
        child.wait(timeout=600)
    finally:
        os.sched_setaffinity(0, set(cores))
        if child.poll() is None:
            child.kill()
    return {"dask_s": study_side["tasks_s"], "loop_s": loop["tasks_s"], "dask_core": dask_core,
            "overhead": study_side["tasks_s"] / loop["tasks_s"] - 1,
            "inside_runs": study_side["runs_s"] / loop["runs_s"] - 1}


def _loop_child(backend: str, runs: int, stop: float, core: int) -> None:
    """``side_by_side``'s other process: pinned, ready, then the loop on "go"."""
    os.sched_setaffinity(0, {core})
    study = make_study(backend, runs, stop)
    from orchestrator.studies.engine import tasks_of   # the imports before the start
    from orchestrator.studies.spec import expand
    tasks_of(study, expand(study))
    print("ready", flush=True)
    sys.stdin.readline()
    print(json.dumps(plain_loop(study)), flush=True)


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
    rounds = {"loop": [], "dask1": [], "dask2": [], "side_by_side": []}
    for k in range(repeat):
        if k % 2:
            rounds["dask1"].append(on_dask(study, 1))
            rounds["loop"].append(plain_loop(study))
        else:
            rounds["loop"].append(plain_loop(study))
            rounds["dask1"].append(on_dask(study, 1))
        rounds["dask2"].append(on_dask(study, 2))
        rounds["side_by_side"].append(side_by_side(study, runs, stop, swap=bool(k % 2)))
    res["rounds"] = rounds
    for key, got in rounds.items():
        res[key] = {k: statistics.median(g[k] for g in got) for k in got[0]}
    res["load_after"] = os.getloadavg()[0]
    n = res["runs"]

    def per_round(f):
        return statistics.median(f(lo, d1, d2) for lo, d1, d2 in zip(
            rounds["loop"], rounds["dask1"], rounds["dask2"]))
    res["speedup_2_over_1"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / d2["tasks_s"])
    # Dask's overhead per run: the 1-worker study against the plain loop run beside it
    # at the same time (``side_by_side``), the median of the rounds. Beside it the
    # totals of the loop and the study one after the other, which the machine's drift
    # between the two windows moves as much as the overhead (on one core, the only
    # number there is)
    res["overhead_totals"] = per_round(lambda lo, d1, d2: d1["tasks_s"] / lo["tasks_s"] - 1)
    sides = [x for x in rounds["side_by_side"] if x]
    res["overhead_per_run"] = (statistics.median(x["overhead"] for x in sides) if sides
                               else res["overhead_totals"])
    res["overhead_rounds"] = [x["overhead"] for x in sides]
    res["inside_runs"] = statistics.median(x["inside_runs"] for x in sides) if sides else None
    res["overhead_per_run_s"] = res["overhead_per_run"] * res["loop"]["tasks_s"] / n
    # of which between runs (the 1-worker study alone: its task phase less its runs'
    # own time)
    res["between_runs_s"] = per_round(lambda lo, d1, d2: (d1["tasks_s"] - d1["runs_s"]) / n)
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
            f"({r['overhead_per_run_s'] * 1000:+.1f} ms; rounds "
            f"{', '.join(f'{100 * x:+.1f}' for x in r['overhead_rounds'])} %; target <= 5 %: "
            f"{'met' if r['targets']['overhead <= 5%'] else 'NOT met'}), the study beside the "
            f"loop; of which inside the runs "
            f"{100 * (r['inside_runs'] or 0):+.1f} %, {r['between_runs_s'] * 1000:.1f} ms "
            f"between runs; from the totals one after the other "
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
    ap.add_argument("--loop-child", metavar="BACKEND", help=argparse.SUPPRESS)
    ap.add_argument("--core", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.loop_child:
        _loop_child(args.loop_child, args.runs, args.stop, args.core)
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
