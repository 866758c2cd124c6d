"""What recording costs: a 160 s in-process run of the kinematic wedge recording every
output (``--record all``, 65 columns, 32,001 rows, 46 MB of CSV) against the same run
recording one column (``--output-variables i.x``), and ``run``'s default
(``--record reader``) beside them.

    python benchmarks/bench_recorder.py            # target: all / one <= 1.15
    python benchmarks/bench_recorder.py --repeat 7 --json out.json

Each repeat runs the three as whole processes (``formation-cosim run ... --quiet``,
as a user types it) one after the other, so that the machine's load falls on all of
them alike; the script prints each process's wall and CPU time (user + system), the
medians side by side, the size of each results file, and the cost of formatting the
rows alone (``files.g17.format_17g`` against ``np.savetxt``, ns per value, on the rows
of the first ``--record all`` run). It exits 1 if the median wall time of ``all``
exceeds ``TARGET`` times that of ``one``.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TARGET = 1.15
RUN = ["run", "kinematic", "--backend", "inprocess", "--quiet"]
VARIANTS = {"all": ["--record", "all"], "one": ["--output-variables", "i.x"],
            "reader": []}


def cli() -> list:
    """``formation-cosim`` of this checkout (its code first on the path)."""
    return [sys.executable, "-c", "import sys; from orchestrator.cli import entry; "
            "sys.argv[0] = 'formation-cosim'; sys.exit(entry())"]


def timed(args: list, env: dict) -> tuple:
    """``(wall, cpu)`` [s] of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(args, check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def formatting(results: Path, rows: int = 8192, repeat: int = 5) -> dict:
    """ns per value of ``format_17g`` and ``np.savetxt`` on ``rows`` rows of
    ``results``, in the recorder's chunks of 512 rows (the best of ``repeat``)."""
    import numpy as np
    from orchestrator.files.g17 import fast_path, format_17g, format_17g_slow
    from orchestrator.running.observers import CHUNK_ROWS
    data = np.loadtxt(results, delimiter=",", skiprows=1, max_rows=rows)
    chunks = [data[k:k + CHUNK_ROWS] for k in range(0, len(data), CHUNK_ROWS)]
    out = {"fast_path": fast_path(), "values": int(data.size)}
    for name, f in (("format_17g", format_17g), ("savetxt", format_17g_slow)):
        best = min(_once(f, chunks) for _ in range(repeat))
        out[f"{name}_ns_per_value"] = round(best / data.size * 1e9, 1)
    assert b"".join(map(format_17g, chunks)) == b"".join(map(format_17g_slow, chunks))
    return out


def _once(f, chunks) -> float:
    started = time.perf_counter()
    for c in chunks:
        f(c)
    return time.perf_counter() - started


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop", type=float, default=160.0)
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    walls = {k: [] for k in VARIANTS}
    cpus = {k: [] for k in VARIANTS}
    sizes = {}
    fmt = None
    with tempfile.TemporaryDirectory(prefix="fcosim_bench_recorder_") as tmp:
        for i in range(args.repeat):
            for name, extra in VARIANTS.items():
                out = Path(tmp) / f"{name}-{i}"
                wall, cpu = timed(cli() + RUN + ["--stop", str(args.stop), "--out", str(out)]
                                  + extra, env)
                walls[name].append(wall)
                cpus[name].append(cpu)
                sizes[name] = (out / "results.csv").stat().st_size
                print(f"{i + 1}/{args.repeat} {name:6s} wall {wall:5.2f} s  cpu {cpu:5.2f} s",
                      flush=True)
                if fmt is None and name == "all":
                    fmt = formatting(out / "results.csv")
                shutil.rmtree(out)
    med = {k: statistics.median(v) for k, v in walls.items()}
    med_cpu = {k: statistics.median(v) for k, v in cpus.items()}
    ratio = med["all"] / med["one"]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\n{'':8s}{'wall [s]':>10s}{'cpu [s]':>10s}{'results.csv':>14s}")
    for k in VARIANTS:
        print(f"{k:8s}{med[k]:10.2f}{med_cpu[k]:10.2f}{sizes[k] / 1e6:11.1f} MB")
    print(f"all / one: wall {ratio:.3f} (target <= {TARGET}), cpu "
          f"{med_cpu['all'] / med_cpu['one']:.3f}; medians of {args.repeat}, "
          f"{os.cpu_count()} cores, load average {load:.1f} at the end")
    print(f"formatting {fmt['values']} values: format_17g {fmt['format_17g_ns_per_value']} "
          f"ns/value, np.savetxt {fmt['savetxt_ns_per_value']} ns/value "
          f"(fast path: {fmt['fast_path']})")
    if args.json:
        args.json.write_text(json.dumps({
            "stop_s": args.stop, "repeat": args.repeat, "wall_s": walls, "cpu_s": cpus,
            "median_wall_s": med, "median_cpu_s": med_cpu, "results_bytes": sizes,
            "ratio_all_to_one": ratio, "target": TARGET, "formatting": fmt,
            "cores": os.cpu_count(), "load_average": load}, indent=2))
    return 0 if ratio <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
