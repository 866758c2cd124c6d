"""Our master against its peers on the paper's 160 s wedge, the FMI floor, scaling and
memory. One command, every run in a fresh process, runs interleaved, medians:

    python benchmarks/bench.py                   # ~6 min on 2 cores
    python benchmarks/bench.py --repeat 5 --json out.json --plot docs/scaling.png
    python benchmarks/bench.py --quick           # 10 s runs: a smoke test of the script

What it measures, all on the same FMUs, the same 5 ms step and the same recorded
outputs (every output of every instance, 32,001 rows):

* ``fmu``: our master, FMU backend (the product), whole ``simulate()`` call;
* ``fmu3``: the same on the FMI 3.0 FMUs of the same blocks (``build --fmi 3``);
* ``inprocess``: our master on the plain-Python blocks;
* ``libcosim``: libcosim (libcosimpy) on our exported SSP, with a time-series observer
  on every output;
* ``fmpy-ssp``: fmpy's ``simulate_ssp`` on the same SSP (it records every connector);
* ``floor``: fmpy's raw ``fmi2SetReal``/``fmi2GetReal``/``fmi2DoStep`` on an empty
  pythonfmu slave, per call; then, alternating 15 times in one process, a bare loop
  of raw calls with the wedge's call pattern and our master on ten empty slaves wired
  with that pattern: the median ratio is the master's own overhead;
* ``floor3``: the same raw calls in FMI 3.0 (``fmi3SetFloat64``/``fmi3GetFloat64``/
  ``fmi3DoStep``) on an empty pythonfmu3 slave, per call, beside the FMI 2.0 ones;
* ``scaling``: binary leader-follower trees of 4, 16 and 64 robots (10, 34, 130 FMU
  instances), time per step of the stepping loop (without instantiation) against
  instances, with the least-squares slope;
* ``memory``: peak RSS of 160 s and 1,600 s runs: streamed to disk as ``formation-cosim
  run`` makes them (both backends; target: the long run's peak within 1.2x of the
  short's), and through ``simulate()`` keeping every row in memory (the API).

Targets checked and printed: master overhead <= 1.2 x floor; libcosim / fmu >= 2;
fmpy-ssp / fmu >= 3; fmu / inprocess <= 3 (2 is the aim); time per step linear in the
number of instances; a streamed run's memory flat in its length.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


# -- children: each prints one JSON line ------------------------------------------------
def _peak_mib() -> float:
    """The peak RSS of this process's own memory (``VmHWM``). Not ``ru_maxrss``: Linux
    carries that over ``exec`` from the process that forked this child, so every
    child would report at least the parent's size."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child_ours(args) -> dict:
    from orchestrator.formation.builder import FormationSpec, build_network, preset, tree
    from orchestrator.running.master import simulate
    if args.tree:
        net = build_network(FormationSpec(tree(args.tree)), name=f"tree{args.tree}")
    else:
        net = preset("kinematic", "afsbsmc")
    net.experiment.stop = args.stop
    fmu_dir = ROOT / "fmus" / "build"
    if args.fmi == "3":                      # the blocks' FMI 3.0 FMU files
        from fmus.build import build_fmus
        files = build_fmus(fmi="3")
        for spec in net.blocks.values():
            spec.fmu = str(files[spec.fmu])
    t = time.perf_counter()
    r = simulate(net, backend=args.backend, fmu_dir=fmu_dir)
    wall = time.perf_counter() - t
    if args.save:
        import numpy as np
        np.savez(args.save, columns=np.array(["time"] + r.columns), rows=r.rows[1:])
    return {"wall_s": wall, "us_per_step": wall / r.steps * 1e6,
            "loop_us_per_step": r.loop_s / r.steps * 1e6, "rows": len(r.rows),
            "columns": len(r.columns), "instances": len(net.blocks),
            "calls_per_step": r.calls_per_step, "sets_skipped": r.sets_skipped,
            "rows_mib": r.rows.nbytes / 2**20,
            "peak_mib": _peak_mib()}


def _empty_units(fmu: Path, n: int):
    import ctypes
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    where = extract(str(fmu))
    units = []
    for k in range(n):
        s = FMU2Slave(guid=md.guid, unzipDirectory=where, instanceName=f"e{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        units.append(s)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return units, vr, ctypes


def _median_us_per_call(body, calls: int, repeat: int = 5) -> float:
    """The median over ``repeat`` runs of ``body()`` of its time per call [us]."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        body()
        times.append((time.perf_counter() - t) / calls * 1e6)
    return statistics.median(times)


def child_floor(args) -> dict:
    """Per-call cost of the raw calls on an empty slave; then, alternating in this one
    process, a bare loop of raw calls with the wedge's call pattern and our master
    driving ten empty slaves wired with that pattern (its stepping loop alone)."""
    from orchestrator.running.master import simulate
    from orchestrator.networks.network import Network
    units, vr, ctypes = _empty_units(Path(args.fmu), 10)
    from fmpy.fmi2 import fmi2ValueReference
    u_vr = (fmi2ValueReference * 1)(vr["u"])
    y_vr = (fmi2ValueReference * 1)(vr["y"])
    buf = (ctypes.c_double * 1)(0.0)
    fns = [(u.dll.fmi2SetReal, u.dll.fmi2GetReal, u.dll.fmi2DoStep, u.component)
           for u in units]
    n = args.steps

    def timed(body) -> float:
        return _median_us_per_call(body, n * len(fns))

    def sets():
        for _ in range(n):
            for s, g, d, c in fns:
                s(c, u_vr, 1, buf)

    def gets():
        for _ in range(n):
            for s, g, d, c in fns:
                g(c, y_vr, 1, buf)

    def steps():
        t = 0.0
        for _ in range(n):
            for s, g, d, c in fns:
                d(c, t, 0.005, 1)
            t += 0.005

    per_call = {"set_us": timed(sets), "get_us": timed(gets), "step_us": timed(steps)}
    # the wedge's pattern: 2 units get+step, 8 units set+get+step
    pattern = fns[:2], fns[2:]

    def raw_loop() -> float:
        t = 0.0
        started = time.perf_counter()
        for _ in range(n):
            for s, g, d, c in pattern[0]:
                g(c, y_vr, 1, buf)
            for s, g, d, c in pattern[1]:
                s(c, u_vr, 1, buf)
                g(c, y_vr, 1, buf)
            for s, g, d, c in fns:
                d(c, t, 0.005, 1)
            t += 0.005
        return (time.perf_counter() - started) / n * 1e6

    net = Network(name="empty")
    net.experiment.stop = n * net.experiment.step
    for k in range(10):
        net.add(f"e{k}", str(args.fmu))
    for k in range(2, 10):
        net.connect(f"e{k - 1}.y" if k > 2 else "e0.y", f"e{k}.u")

    def master() -> tuple:
        r = simulate(net)
        return r.loop_s / r.steps * 1e6, r

    loops, masters, ratios = [], [], []
    for _ in range(15):                      # alternating: the same machine noise
        raw = raw_loop()
        ours, r = master()
        loops.append(raw)
        masters.append(ours)
        ratios.append(ours / raw)
    for u in units:
        u.terminate()
        u.freeInstance()
    return dict(per_call, raw_loop_us_per_step=statistics.median(loops),
                empty_master_us_per_step=statistics.median(masters),
                master_over_floor=statistics.median(ratios),
                best_master_over_best_floor=min(masters) / min(loops),
                all_ratios=[round(x, 3) for x in ratios], calls_per_step=r.calls_per_step,
                sets_skipped=r.sets_skipped, peak_mib=_peak_mib())


EMPTY3 = '''"""The FMI 3.0 floor: an empty pythonfmu3 slave (u in, y = time reached out)."""
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64


class Empty3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = self.y = self.time = 0.0
        self.register_variable(Float64("u", causality=Fmi3Causality.input, start=0.0,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("y", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))

    def do_step(self, current_time, step_size):
        self.y = self.time = current_time + step_size
        return True
'''


def child_floor3(args) -> dict:
    """Per-call cost of FMI 3.0's raw calls on the empty pythonfmu3 slave, ten
    instances, as ``child_floor`` does for FMI 2.0."""
    import ctypes
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3ValueReference
    md = read_model_description(str(args.fmu))
    where = extract(str(args.fmu))
    units = []
    for k in range(10):
        s = FMU3Slave(guid=md.guid, unzipDirectory=where, instanceName=f"e{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        units.append(s)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    u_vr = (fmi3ValueReference * 1)(vr["u"])
    y_vr = (fmi3ValueReference * 1)(vr["y"])
    buf = (ctypes.c_double * 1)(0.0)
    flags = [ctypes.c_bool() for _ in range(3)]
    last = ctypes.c_double()
    refs = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
    fns = [(u.dll.fmi3SetFloat64, u.dll.fmi3GetFloat64, u.dll.fmi3DoStep, u.component)
           for u in units]
    n = args.steps

    def timed(body) -> float:
        return _median_us_per_call(body, n * len(fns))

    def sets():
        for _ in range(n):
            for s, g, d, c in fns:
                s(c, u_vr, 1, buf, 1)

    def gets():
        for _ in range(n):
            for s, g, d, c in fns:
                g(c, y_vr, 1, buf, 1)

    def steps():
        t = 0.0
        for _ in range(n):
            for s, g, d, c in fns:
                d(c, t, 0.005, True, *refs)
            t += 0.005

    out = {"set_us": timed(sets), "get_us": timed(gets), "step_us": timed(steps)}
    for u in units:
        u.terminate()
        u.freeInstance()
    return dict(out, peak_mib=_peak_mib())


def child_peer(args) -> dict:
    from orchestrator.running.peers import run_fmpy_ssp, run_libcosim
    if args.peer == "libcosim":
        columns, rows, wall = run_libcosim(Path(args.ssp), args.stop)
    else:
        columns, rows, wall = run_fmpy_ssp(Path(args.ssp), args.stop, 0.005)
    if args.save:
        import numpy as np
        np.savez(args.save, columns=np.array(columns), rows=rows)
    return {"wall_s": wall, "us_per_step": wall / len(rows) * 1e6, "rows": len(rows),
            "columns": len(columns) - 1, "peak_mib": _peak_mib()}


def child_streamed(args) -> dict:
    """A run as ``formation-cosim run`` makes it: rows streamed to a CSV in a folder of
    its own, the metrics read back from disk, nothing held in memory."""
    import shutil
    from orchestrator.formation.builder import preset
    from orchestrator.running.job import run_into
    from orchestrator.running.master import RunOptions
    net = preset("kinematic", "afsbsmc")
    net.experiment.stop = args.stop
    out = Path(tempfile.mkdtemp(prefix="fcosim_bench_run_"))
    try:
        t = time.perf_counter()
        r, s, _ = run_into(net, out / "run", options=RunOptions(
            backend=args.backend, fmu_dir=ROOT / "fmus" / "build"))
        wall = time.perf_counter() - t
        size = (out / "run" / "results.csv").stat().st_size
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return {"wall_s": wall, "rows": s["rows"], "csv_mib": size / 2**20,
            "peak_mib": _peak_mib()}


CHILDREN = {"ours": child_ours, "floor": child_floor, "floor3": child_floor3,
            "peer": child_peer, "streamed": child_streamed}


def child_main(argv) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("task", choices=CHILDREN)
    ap.add_argument("--backend", default="fmu")
    ap.add_argument("--fmi", default="2")
    ap.add_argument("--stop", type=float, default=160.0)
    ap.add_argument("--tree", type=int, default=0)
    ap.add_argument("--fmu")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--peer")
    ap.add_argument("--ssp")
    ap.add_argument("--save")
    args = ap.parse_args(argv)
    print(json.dumps(CHILDREN[args.task](args)))
    return 0


# -- the parent ----------------------------------------------------------------------
def run_child(*argv) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "child", *map(str, argv)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"benchmark child {' '.join(map(str, argv))} failed:\n"
                         f"{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def median_of(runs, key):
    return statistics.median(r[key] for r in runs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per contender (median)")
    ap.add_argument("--stop", type=float, default=160.0, help="stop time of the wedge [s]")
    ap.add_argument("--scaling-stop", type=float, default=10.0)
    ap.add_argument("--memory-stop", type=float, default=1600.0)
    ap.add_argument("--quick", action="store_true", help="10 s runs, 1 repeat, no 1,600 s")
    ap.add_argument("--json", type=Path, default=None,
                    help="report file (default benchmarks/bench.json; --quick: "
                         "benchmarks/bench-quick.json)")
    ap.add_argument("--plot", type=Path, default=None, help="write the scaling plot here")
    ap.add_argument("--only-memory", action="store_true",
                    help="measure the memory only, and update it in an existing --json "
                         "report")
    ap.add_argument("--only-floor", action="store_true",
                    help="measure the floor and the empty master only, and update them "
                         "in an existing --json report")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeat, args.stop, args.scaling_stop, args.memory_stop = 1, 10.0, 2.0, 20.0
    if args.json is None:
        args.json = HERE / ("bench-quick.json" if args.quick else "bench.json")
    sys.path.insert(0, str(ROOT))
    from fmus.build import build_fmus, build_script
    from orchestrator.formation.builder import preset
    from orchestrator.networks.ssp import export_ssp
    build_fmus()
    build_fmus(fmi="3")
    tmp = Path(tempfile.mkdtemp(prefix="fcosim_bench_"))
    empty = build_script(HERE / "empty_slave.py", tmp / "Empty.fmu")
    (tmp / "empty3_slave.py").write_text(EMPTY3)
    empty3 = build_script(tmp / "empty3_slave.py", tmp / "Empty3.fmu", fmi="3")
    if args.only_memory:
        report = json.loads(args.json.read_text())
        short = run_child("ours", "--backend", "fmu", "--stop", args.stop)
        report["memory"] = _memory(args.memory_stop, short, args.stop)
        report["targets"] = _targets(report)
        _print(report)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        return 0 if all(report["targets"].values()) else 1
    if args.only_floor:
        report = json.loads(args.json.read_text())
        floors = [run_child("floor", "--fmu", empty, "--steps", 10000)
                  for _ in range(args.repeat)]
        report["floor"] = _floor(floors, report["floor"]["calls_per_step"],
                                 report["floor"].get("sets_skipped_per_run", 0))
        report["floor3"] = _floor3([run_child("floor3", "--fmu", empty3, "--steps", 10000)
                                    for _ in range(args.repeat)], report["floor"])
        report["targets"] = _targets(report)
        _print(report)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        return 0 if all(report["targets"].values()) else 1
    net = preset("kinematic", "afsbsmc")
    net.experiment.stop = args.stop
    ssp = export_ssp(net, tmp / "kinematic.ssp", fmu_dir=ROOT / "fmus" / "build")
    contenders = {
        "fmu": ("ours", "--backend", "fmu", "--stop", args.stop),
        "fmu3": ("ours", "--backend", "fmu", "--fmi", "3", "--stop", args.stop),
        "inprocess": ("ours", "--backend", "inprocess", "--stop", args.stop),
        "libcosim": ("peer", "--peer", "libcosim", "--ssp", ssp, "--stop", args.stop),
        "fmpy-ssp": ("peer", "--peer", "fmpy-ssp", "--ssp", ssp, "--stop", args.stop),
    }
    runs = {k: [] for k in contenders}
    floors, floors3 = [], []
    saved = {name: tmp / f"{name}.npz" for name in contenders}
    for rep in range(args.repeat):                      # interleaved
        for name, cargs in contenders.items():
            extra = ("--save", saved[name]) if rep == 0 else ()
            runs[name].append(run_child(*cargs, *extra))
            print(f"  run {rep + 1}/{args.repeat} {name:10s} "
                  f"{runs[name][-1]['wall_s']:7.2f} s", file=sys.stderr)
        floors.append(run_child("floor", "--fmu", empty, "--steps", 10000))
        floors3.append(run_child("floor3", "--fmu", empty3, "--steps", 10000))
    report = {"stop_s": args.stop, "step_s": 0.005, "repeat": args.repeat,
              "machine": _machine(), "contenders": {}}
    for name, rs in runs.items():
        report["contenders"][name] = {
            "wall_s": median_of(rs, "wall_s"), "us_per_step": median_of(rs, "us_per_step"),
            "peak_mib": median_of(rs, "peak_mib"), "rows": rs[0]["rows"],
            "loop_us_per_step": (median_of(rs, "loop_us_per_step")
                                 if "loop_us_per_step" in rs[0] else None),
            "columns": rs[0]["columns"], "all_wall_s": [round(r["wall_s"], 3) for r in rs]}
    c = report["contenders"]
    fmu = c["fmu"]["wall_s"]
    ratios = {"libcosim_over_fmu": c["libcosim"]["wall_s"] / fmu,
              "fmpy_ssp_over_fmu": c["fmpy-ssp"]["wall_s"] / fmu,
              "fmu_over_inprocess": fmu / c["inprocess"]["wall_s"],
              "fmu3_over_fmu": c["fmu3"]["wall_s"] / fmu,
              "fmu3_over_fmu_loop": (c["fmu3"]["loop_us_per_step"]
                                     / c["fmu"]["loop_us_per_step"])}
    report["floor"] = _floor(floors, runs["fmu"][0]["calls_per_step"],
                             runs["fmu"][0]["sets_skipped"])
    report["floor3"] = _floor3(floors3, report["floor"])
    report["ratios"] = ratios
    from orchestrator.formation.roles import formation_of
    report["results"] = _result_differences(saved, formation_of(net))
    report["scaling"] = _scaling(args.scaling_stop, args.repeat)
    report["memory"] = _memory(args.memory_stop, c["fmu"], args.stop)
    report["targets"] = _targets(report)
    report["quick"] = args.quick
    _print(report)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    if args.plot:
        _plot(report["scaling"], args.plot)
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)
    if args.quick:
        print("(--quick: 10 s runs are dominated by start-up; the targets are judged on "
              "the full run only)")
        return 0
    return 0 if all(report["targets"].values()) else 1


def _targets(r: dict) -> dict:
    """The issue's targets, judged on a report."""
    return {
        "master_overhead_le_1.2x_floor": r["floor"]["master_over_floor"] <= 1.2,
        "libcosim_ge_2x": r["ratios"]["libcosim_over_fmu"] >= 2.0,
        "fmpy_ssp_ge_3x": r["ratios"]["fmpy_ssp_over_fmu"] >= 3.0,
        "fmu_le_3x_inprocess": r["ratios"]["fmu_over_inprocess"] <= 3.0,
        "scaling_linear_r2_ge_0.99": r["scaling"]["r2"] >= 0.99,
        "streamed_peak_long_le_1.2x_short": all(
            r["memory"][f"streamed_{b}"]["long_over_short"] <= 1.2
            for b in ("fmu", "inprocess")),
    }


def _floor(floors, calls_per_step: int, skipped: int) -> dict:
    floor = {k: median_of(floors, k) for k in (
        "set_us", "get_us", "step_us", "raw_loop_us_per_step", "empty_master_us_per_step",
        "master_over_floor", "best_master_over_best_floor")}
    floor["calls_per_step"] = calls_per_step
    floor["sets_skipped_per_run"] = skipped
    floor["calls_x_per_call_us"] = 8 * floor["set_us"] + 10 * (floor["get_us"]
                                                               + floor["step_us"])
    floor["empty_master_sets_skipped"] = floors[0]["sets_skipped"]
    floor["all_ratios"] = [x for f in floors for x in f["all_ratios"]]
    return floor


def _floor3(floors3, floor: dict) -> dict:
    """FMI 3.0's per-call floor (medians) and its ratio to FMI 2.0's, call by call."""
    out = {k: median_of(floors3, k) for k in ("set_us", "get_us", "step_us")}
    out.update({f"{k}_over_fmi2": out[k] / floor[k] for k in ("set_us", "get_us", "step_us")})
    return out


def _result_differences(saved: dict, formation) -> dict:
    """RMS of each follower's errors in each contender's rows ``k = 1..N`` (the rows
    every contender has), and the largest difference of each to ours."""
    import numpy as np
    from orchestrator.formation.metrics import rms
    out = {}
    for name, path in saved.items():
        d = np.load(path)
        cols = list(d["columns"])
        rows = d["rows"]
        out[name] = {f: {ch: rms(rows[:, cols.index(f"{f}_ctrl.e_{ch}")])
                         for ch in ("L", "Psi")} for f in formation.followers}
        out[name]["mean_of_six"] = float(np.mean([v for f in formation.followers
                                                  for v in out[name][f].values()]))
    return out


def _machine() -> dict:
    import os
    import platform
    return {"python": platform.python_version(), "cpus": os.cpu_count(),
            "platform": platform.platform()}


def _scaling(stop: float, repeat: int) -> dict:
    """Loop time per step of trees of 4, 16 and 64 robots, interleaved, median of
    ``repeat`` fresh processes each."""
    import numpy as np
    sizes = (4, 16, 64)
    runs = {n: [] for n in sizes}
    for _ in range(repeat):
        for n in sizes:
            runs[n].append(run_child("ours", "--backend", "fmu", "--stop", stop, "--tree", n))
    points = []
    for n in sizes:
        us = median_of(runs[n], "loop_us_per_step")
        inst = runs[n][0]["instances"]
        points.append({"robots": n, "instances": inst, "us_per_step": us,
                       "us_per_instance_step": us / inst,
                       "all_us_per_step": [round(r["loop_us_per_step"], 1) for r in runs[n]]})
    x = np.array([p["instances"] for p in points], float)
    y = np.array([p["us_per_step"] for p in points], float)
    slope, intercept = np.polyfit(x, y, 1)
    fit = slope * x + intercept
    r2 = 1 - np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2)
    return {"stop_s": stop, "repeat": repeat, "points": points,
            "slope_us_per_instance": float(slope), "intercept_us": float(intercept),
            "r2": float(r2)}


def _memory(stop: float, short: dict, short_stop: float) -> dict:
    """Peak RSS of runs as the CLI makes them (streamed to disk) at the short and the
    long stop, both backends, and of ``simulate()`` keeping every row (the API)."""
    out = {"in_memory": {"short": {"stop_s": short_stop, "rows": short["rows"],
                                   "peak_mib": short["peak_mib"]}}}
    long = run_child("ours", "--backend", "fmu", "--stop", stop)
    out["in_memory"]["long"] = {"stop_s": stop, "rows": long["rows"],
                                "rows_mib": long["rows_mib"], "peak_mib": long["peak_mib"]}
    for backend in ("fmu", "inprocess"):
        a = run_child("streamed", "--backend", backend, "--stop", short_stop)
        b = run_child("streamed", "--backend", backend, "--stop", stop)
        out[f"streamed_{backend}"] = {
            "short": {"stop_s": short_stop, "rows": a["rows"], "peak_mib": a["peak_mib"],
                      "csv_mib": a["csv_mib"]},
            "long": {"stop_s": stop, "rows": b["rows"], "peak_mib": b["peak_mib"],
                     "csv_mib": b["csv_mib"], "wall_s": b["wall_s"]},
            "long_over_short": b["peak_mib"] / a["peak_mib"]}
    return out


def _print(r: dict) -> None:
    c, f, ra = r["contenders"], r["floor"], r["ratios"]
    print(f"wedge, {r['stop_s']:g} s, 5 ms step, median of {r['repeat']} fresh processes")
    print(f"{'':12s} {'wall [s]':>9s} {'us/step':>9s} {'peak MiB':>9s} {'vs fmu':>7s}")
    for name, x in c.items():
        print(f"{name:12s} {x['wall_s']:9.2f} {x['us_per_step']:9.1f} {x['peak_mib']:9.0f} "
              f"{x['wall_s'] / c['fmu']['wall_s']:7.2f}")
    print(f"floor per call: set {f['set_us']:.2f} us, get {f['get_us']:.2f} us, "
          f"step {f['step_us']:.2f} us; {f['calls_per_step']} calls/step -> "
          f"{f['calls_x_per_call_us']:.1f} us; raw loop {f['raw_loop_us_per_step']:.1f} us/step")
    if "floor3" in r:
        f3 = r["floor3"]
        print(f"FMI 3.0 floor per call (pythonfmu3): set {f3['set_us']:.2f} us "
              f"({f3['set_us_over_fmi2']:.2f} x FMI 2.0), get {f3['get_us']:.2f} us "
              f"({f3['get_us_over_fmi2']:.2f} x), step {f3['step_us']:.2f} us "
              f"({f3['step_us_over_fmi2']:.2f} x)")
    print(f"our master on empty slaves: {f['empty_master_us_per_step']:.1f} us/step, "
          f"median ratio {f['master_over_floor']:.2f} x the raw loop "
          f"(alternating runs: {min(f['all_ratios']):.2f} to {max(f['all_ratios']):.2f}; "
          f"best over best {f['best_master_over_best_floor']:.2f})")
    s = r["scaling"]
    print("scaling: " + ", ".join(f"{p['robots']} robots ({p['instances']} FMUs) "
                                  f"{p['us_per_step']:.0f} us/step" for p in s["points"])
          + f"; slope {s['slope_us_per_instance']:.1f} us per instance-step, r2 {s['r2']:.4f}")
    print("RMS of the followers' errors (rows 1..N), mean of six: " + ", ".join(
        f"{k} {v['mean_of_six']:.4f}" for k, v in r["results"].items()))
    m = r["memory"]["in_memory"]
    print(f"memory, simulate() keeping rows: {m['short']['rows']} rows peak "
          f"{m['short']['peak_mib']:.0f} MiB; {m['long']['rows']} rows "
          f"({m['long']['rows_mib']:.0f} MiB of rows) peak {m['long']['peak_mib']:.0f} MiB")
    for b in ("fmu", "inprocess"):
        m = r["memory"][f"streamed_{b}"]
        print(f"memory, streamed run ({b}): {m['short']['rows']} rows peak "
              f"{m['short']['peak_mib']:.0f} MiB; {m['long']['rows']} rows "
              f"({m['long']['csv_mib']:.0f} MiB of CSV) peak {m['long']['peak_mib']:.0f} MiB: "
              f"{m['long_over_short']:.2f}x")
    for k, ok in r["targets"].items():
        print(f"  target {k}: {'ok' if ok else 'MISSED'}")


def _plot(s: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = [p["instances"] for p in s["points"]]
    y = [p["us_per_step"] / 1000 for p in s["points"]]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(x, y, "o", label="measured")
    xs = [0, max(x) * 1.05]
    ax.plot(xs, [(s["slope_us_per_instance"] * v + s["intercept_us"]) / 1000 for v in xs],
            "-", lw=1, label=f"fit: {s['slope_us_per_instance']:.1f} us per instance")
    for p in s["points"]:
        ax.annotate(f"{p['robots']} robots", (p["instances"], p["us_per_step"] / 1000),
                    textcoords="offset points", xytext=(4, -12), fontsize=8)
    ax.set_xlabel("FMU instances")
    ax.set_ylabel("wall time per step [ms]")
    ax.set_title("Scaling of the FMU backend (binary trees)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "child":
        sys.path.insert(0, str(ROOT))
        sys.exit(child_main(sys.argv[2:]))
    sys.exit(main())
