"""Mutation testing of the core modules, package by package, and a report of survivors.

    python tools/mutation.py                    # every group, one worker, then the report
    python tools/mutation.py controllers plant  # some groups
    python tools/mutation.py --report-only      # the report of what was run so far

It runs mutmut (configured in ``pyproject.toml`` under ``[tool.mutmut]``: what is
mutated and which fast tests run) once per group, each under ``nice`` with a time box,
and writes ``mutants/report.md``: per module the mutants killed, survived and not
covered, the score, and every survivor with its diff, marked when
``tests/mutation/EQUIVALENT.md`` lists it as an equivalent mutant with its reason.
mutmut keeps its results in ``mutants/``, so a second run only tests what changed.
See docs/testing.md.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MUTANTS = ROOT / "mutants"
EQUIVALENT = ROOT / "tests" / "mutation" / "EQUIVALENT.md"

#: group -> mutmut name pattern (module path with dots, then the mutant's function)
GROUPS = {
    "blocks": "blocks.*",
    "plant": "plant.*",
    "controllers": "controllers.*",
    "metrics": "orchestrator.formation.metrics.*",
    "roles": "orchestrator.formation.roles.*",
    "network": "orchestrator.networks.network.*",
    "ssp": "orchestrator.networks.ssp.*",
    "master": "orchestrator.running.master.*",
    "schedule": "orchestrator.running.schedule.*",
    "stepping": "orchestrator.running.stepping.*",
    "results": "orchestrator.running.results.*",
}

#: mutmut's exit codes of a test run that failed: 1 and 3 (pytest's failures), -11 (the
#: test process crashed with SIGSEGV: a mutant that makes ctypes write a float where a
#: pointer belongs, say; the suite failed as surely)
KILLED = {1, 3, -11}
TIMEOUT = {36, 24, -24, 152, 255}
STATUS = {0: "survived", 5: "no tests", 33: "no tests", 34: "skipped", 35: "suspicious",
          None: "not checked", 37: "caught by type check", -9: "killed by a signal"}


def status(code) -> str:
    if code in KILLED:
        return "killed"
    if code in TIMEOUT:
        return "timeout"
    return STATUS.get(code, "suspicious")


def run_group(name: str, pattern: str, workers: int, box: float) -> int:
    """``mutmut run`` on one group, killed (its whole process group) after ``box`` s."""
    cmd = [sys.executable, "-m", "mutmut", "run", "--max-children", str(workers), pattern]
    print(f"== {name}: {' '.join(cmd[2:])} (time box {box:.0f} s)", flush=True)
    started = time.monotonic()
    proc = subprocess.Popen(["nice", "-n", "10", *cmd], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=box)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        print(f"   {name}: stopped at the time box; the rest stays 'not checked'", flush=True)
        return 124
    if proc.returncode:
        print(f"   {name}: mutmut exited with {proc.returncode}:\n{err[-2000:]}", flush=True)
    print(f"   {name}: {time.monotonic() - started:.0f} s", flush=True)
    return proc.returncode


def equivalents() -> dict:
    """``{mutant name: reason}`` from the lines ``- `name`: reason`` of EQUIVALENT.md."""
    out = {}
    if EQUIVALENT.exists():
        for line in EQUIVALENT.read_text(encoding="utf-8").splitlines():
            m = re.match(r"^- `([^`]+)`: (.+)$", line.strip())
            if m:
                out[m.group(1)] = m.group(2)
    return out


def results() -> dict:
    """``{source file: {mutant name: status}}`` from mutmut's ``.meta`` files."""
    out = {}
    for meta in sorted(MUTANTS.rglob("*.py.meta")):
        data = json.loads(meta.read_text(encoding="utf-8"))
        codes = data.get("exit_code_by_key", {})
        if codes:
            rel = meta.relative_to(MUTANTS).as_posix()[:-len(".meta")]
            out[rel] = {k: status(v) for k, v in codes.items()}
    return out


def group_counts(per_file: dict, eq: dict) -> dict:
    """``{group: counts}`` over the mutants whose names match the group's pattern."""
    from fnmatch import fnmatchcase
    out = {}
    for group, pattern in GROUPS.items():
        g = dict.fromkeys(("n", "killed", "timeout", "survived", "equivalent", "no tests",
                           "not checked", "other"), 0)
        for mutants in per_file.values():
            for name, s in mutants.items():
                if not fnmatchcase(name, pattern):
                    continue
                g["n"] += 1
                if s == "survived" and name in eq:
                    g["equivalent"] += 1
                else:
                    g[s if s in g else "other"] += 1
        if g["n"]:
            out[group] = g
    return out


def diff_of(mutant: str) -> str:
    proc = subprocess.run([sys.executable, "-m", "mutmut", "show", mutant], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    lines = [ln for ln in proc.stdout.splitlines()
             if ln.startswith(("-", "+")) and not ln.startswith(("---", "+++"))]
    return "\n".join(lines) or proc.stdout.strip()


def report(path: Path, with_diffs: bool = True) -> dict:
    eq = equivalents()
    per_file = results()
    lines = ["# Mutation testing report", "",
             "Score = (killed + timeout) / (checked - equivalent), per module. Command: "
             "`python tools/mutation.py` (docs/testing.md).", "",
             "| module | mutants | killed | timeout | survived | equivalent | no tests "
             "| not checked | score |", "|---|---|---|---|---|---|---|---|---|"]
    survivors, scores = [], {}
    tot = dict(n=0, killed=0, timeout=0, survived=0, eq=0, none=0, unchecked=0)
    for rel, mutants in per_file.items():
        c = {s: 0 for s in ("killed", "timeout", "survived", "no tests", "not checked")}
        n_eq = 0
        for name, s in mutants.items():
            if s == "survived" and name in eq:
                n_eq += 1
                continue
            c[s] = c.get(s, 0) + 1
            if s in ("survived", "no tests", "suspicious", "killed by a signal"):
                survivors.append((rel, name, s))
        checked = len(mutants) - c["not checked"] - n_eq
        detected = c["killed"] + c["timeout"]
        score = 100.0 * detected / checked if checked else float("nan")
        scores[rel] = score
        lines.append(f"| {rel} | {len(mutants)} | {c['killed']} | {c['timeout']} | "
                     f"{c['survived']} | {n_eq} | {c['no tests']} | {c['not checked']} | "
                     f"{score:.1f}% |")
        for key, val in (("n", len(mutants)), ("killed", c["killed"]),
                         ("timeout", c["timeout"]), ("survived", c["survived"]),
                         ("eq", n_eq), ("none", c["no tests"]),
                         ("unchecked", c["not checked"])):
            tot[key] += val
    checked = tot["n"] - tot["unchecked"] - tot["eq"]
    total_score = 100.0 * (tot["killed"] + tot["timeout"]) / checked if checked else float("nan")
    scores["total"] = total_score
    lines.append(f"| **total** | {tot['n']} | {tot['killed']} | {tot['timeout']} | "
                 f"{tot['survived']} | {tot['eq']} | {tot['none']} | {tot['unchecked']} | "
                 f"**{total_score:.1f}%** |")
    lines += ["", "## Per group", "",
              "| group | mutants | killed | timeout | survived | equivalent | no tests "
              "| not checked | score |", "|---|---|---|---|---|---|---|---|---|"]
    for group, g in group_counts(per_file, eq).items():
        checked = g["n"] - g["not checked"] - g["equivalent"]
        score = 100.0 * (g["killed"] + g["timeout"]) / checked if checked else float("nan")
        lines.append(f"| {group} | {g['n']} | {g['killed']} | {g['timeout']} | "
                     f"{g['survived']} | {g['equivalent']} | {g['no tests']} | "
                     f"{g['not checked']} | {score:.1f}% |")
    stale = sorted(set(eq) - {m for ms in per_file.values() for m, s in ms.items()
                             if s == "survived"})
    lines += ["", f"## Survivors not listed as equivalent ({len(survivors)})", ""]
    for rel, name, s in survivors:
        lines.append(f"### `{name}` ({s})")
        if with_diffs:
            lines += ["", "```diff", diff_of(name), "```"]
        lines.append("")
    if stale:
        lines += ["## Listed as equivalent but not (or no longer) a survivor", ""]
        lines += [f"- `{name}`" for name in stale]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return scores


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("groups", nargs="*", choices=[[], *GROUPS], metavar="GROUP",
                    help=f"groups to run (default: all): {', '.join(GROUPS)}")
    ap.add_argument("--workers", type=int, default=1,
                    help="mutmut worker processes (default 1: the machine is shared)")
    ap.add_argument("--time-box", type=float, default=1800.0,
                    help="seconds per group before it is stopped (default 1800)")
    ap.add_argument("--report", type=Path, default=MUTANTS / "report.md")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--no-diffs", action="store_true", help="list survivors without diffs")
    args = ap.parse_args(argv)
    if not args.report_only:
        for name in args.groups or GROUPS:
            run_group(name, GROUPS[name], args.workers, args.time_box)
    scores = report(args.report, not args.no_diffs)
    for rel, score in scores.items():
        print(f"{rel:45s} {score:5.1f}%")
    print(f"report: {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
