"""Wall time of the paper's 160 s wedge (10 instances, 32,001 rows): our master through
FMUs and in-process, each run in a fresh process, interleaved, median of N.

    python benchmarks/run_times.py [--repeat 3] [--json benchmarks/run_times.json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

CODE = """
import json, resource, time
from orchestrator.formation import preset
from orchestrator.master import simulate
net = preset('kinematic', 'afsbsmc')
t = time.perf_counter()
r = simulate(net, backend='{backend}')
wall = time.perf_counter() - t
print(json.dumps({{'wall_s': wall, 'us_per_step': wall / r.steps * 1e6, 'rows': len(r.rows),
                  'peak_rss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=Path(__file__).with_suffix(".json"))
    args = ap.parse_args()
    from fmus.build import build_fmus
    build_fmus()
    runs = {"fmu": [], "inprocess": []}
    for _ in range(args.repeat):
        for backend in runs:           # interleaved
            out = subprocess.run([sys.executable, "-c", CODE.format(backend=backend)],
                                 check=True, capture_output=True, text=True).stdout
            runs[backend].append(json.loads(out.strip().splitlines()[-1]))
    report = {}
    for backend, rs in runs.items():
        report[backend] = {k: statistics.median(r[k] for r in rs) for k in rs[0]}
        report[backend]["all_wall_s"] = [round(r["wall_s"], 3) for r in rs]
    report["fmu_over_inprocess"] = report["fmu"]["wall_s"] / report["inprocess"]["wall_s"]
    for backend in runs:
        r = report[backend]
        print(f"{backend:10s} median {r['wall_s']:.3f} s  {r['us_per_step']:.1f} us/step  "
              f"peak {r['peak_rss_mb']:.0f} MB  runs {r['all_wall_s']}")
    print(f"FMU / in-process: {report['fmu_over_inprocess']:.2f}")
    args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
