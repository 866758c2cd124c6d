"""This tree against another revision of it, side by side: is any run slower?

    python benchmarks/bench_revisions.py --base HEAD~5             # 160 s wedge, 5 rounds
    python benchmarks/bench_revisions.py --base 781f6ba --repeat 9 --stop 40

The other revision is checked out into a temporary git worktree (removed afterwards).
Each round runs every case once in each tree, in a fresh process through the command
line a user types (``formation-cosim run ...``, the same in every revision), the
order of the two trees alternating from round to round, so both see the same drift of
a shared machine. Reported per case: the medians of the stepping loop alone
(``summary.json``'s ``wall_s``) and of the whole process, and their ratio this tree /
base, with the ratio of each round. FMUs are built in each tree before the first
round (a warm-up run), so no round pays for a build.

The cases: the paper's wedge through the FMUs (the product) and in process, the
disturbed wedge through the FMUs, and libcosim's Jacobi stepping of the wedge.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CASES = {
    "fmu": ["run", "kinematic"],
    "inprocess": ["run", "kinematic", "--backend", "inprocess"],
    "disturbed-fmu": ["run", "disturbed"],
    "jacobi-fmu": ["run", "kinematic", "--stepping", "jacobi"],
}


def run_once(tree: Path, argv, stop: float, scratch: Path) -> dict:
    out = Path(tempfile.mkdtemp(prefix="run-", dir=scratch))
    shutil.rmtree(out)
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "orchestrator", *argv, "--stop", str(stop), "--out",
           str(out), "--quiet", "--output-variables", "*_ctrl.e_L"]
    t = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True,
                          timeout=1800)
    whole = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {' '.join(argv)} failed ({proc.returncode}): "
                         f"{proc.stderr.strip()[-400:]}")
    loop = json.loads((out / "summary.json").read_text())["wall_s"]
    shutil.rmtree(out, ignore_errors=True)
    return {"loop_s": loop, "process_s": whole}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", required=True, help="the git revision to compare with")
    ap.add_argument("--repeat", type=int, default=5, help="rounds (default 5)")
    ap.add_argument("--stop", type=float, default=160.0, help="stop time [s] (default 160)")
    ap.add_argument("--cases", default=",".join(CASES),
                    help=f"comma-separated, of {', '.join(CASES)}")
    ap.add_argument("--json", type=Path, default=None, help="write every round here")
    args = ap.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        ap.error(f"unknown case {unknown[0]!r}: use {', '.join(CASES)}")
    scratch = Path(tempfile.mkdtemp(prefix="bench-revisions-"))
    base = scratch / "base"
    try:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base),
                        args.base], check=True, capture_output=True, timeout=120)
        trees = {"base": base, "head": ROOT}
        for name, tree in trees.items():          # warm-up: builds the FMUs of each tree
            for c in cases:
                run_once(tree, CASES[c], 0.1, scratch)
        rounds = {c: {"base": [], "head": []} for c in cases}
        for r in range(args.repeat):
            order = ["base", "head"] if r % 2 == 0 else ["head", "base"]
            for c in cases:
                for name in order:
                    rounds[c][name].append(run_once(trees[name], CASES[c], args.stop, scratch))
        report = {"base": args.base, "stop_s": args.stop, "repeat": args.repeat,
                  "load_average": os.getloadavg(), "cases": {}}
        print(f"this tree / {args.base}, {args.stop:g} s, {args.repeat} rounds, medians "
              "(ratio per round):")
        for c in cases:
            b, h = rounds[c]["base"], rounds[c]["head"]
            med = {k: (statistics.median(x[k] for x in b), statistics.median(x[k] for x in h))
                   for k in ("loop_s", "process_s")}
            per_round = [hh["loop_s"] / bb["loop_s"] for bb, hh in zip(b, h)]
            report["cases"][c] = {"rounds": rounds[c], "median": med,
                                  "loop_ratio": med["loop_s"][1] / med["loop_s"][0],
                                  "process_ratio": med["process_s"][1] / med["process_s"][0]}
            print(f"  {c:14s} loop {med['loop_s'][0]:.3f} -> {med['loop_s'][1]:.3f} s "
                  f"({report['cases'][c]['loop_ratio']:.3f} x; "
                  f"{', '.join(f'{x:.3f}' for x in per_round)}), process "
                  f"{med['process_s'][0]:.2f} -> {med['process_s'][1]:.2f} s "
                  f"({report['cases'][c]['process_ratio']:.3f} x)")
        if args.json:
            args.json.write_text(json.dumps(report, indent=2))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                       capture_output=True, timeout=120)
        shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
