"""``formation-cosim paper``: the four co-simulations of the paper's section 6 through
FMUs, Tables 2-3 beside the paper's numbers, Figures 4-9, chattering quantified and one
animation per scenario.

The four runs go to the engine of many runs (``orchestrator.batch``): worker processes,
at most one per core and one per run, with one progress display over all of them. The
output folder is locked for the whole job, so a second ``paper`` into it is refused
while the first runs. Each run is written as ``formation-cosim run`` writes one, into
``runs/SCENARIO-CONTROLLER/`` (readable by ``formation-cosim plot`` and ``animate``):
streamed to disk, its metrics from every row, and by default what ``run`` records by
default (``formation.reader``: the columns a reader uses, every ``READER_EVERY``-th row,
and every row of the zoom window from ``t_settle``, so that the velocity zooms drawn
from the CSVs show the chattering at the step itself; ``record="all"``: every output at
every step).

Ctrl-C or SIGTERM stops the workers at a step boundary; the runs finished and the rows
computed so far are kept, and the tables and figures are made of what exists (the
animations are left out). A run
that fails (a divergence, a NaN), a chattering window past the end, or an interruption
ends in one line and a non-zero exit, after everything has been written.
"""
from __future__ import annotations

import logging
import math
import signal
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

from blocks import registry as _registry

from ..errors import OrchestratorError, RunInterrupted, SimulationError
from ..formation.metrics import T_SETTLE
from ..formation.reader import READER_EVERY, reader_wanted

__all__ = ["run_paper", "tables_markdown", "PAPER_TABLES", "SCENARIOS", "CONTROLLER_RUNS",
           "record_options"]

log = logging.getLogger(__name__)

SCENARIOS = ("kinematic", "disturbed")
#: the paper's two controllers, as ``--controller`` keys (from the registry)
CONTROLLER_RUNS = tuple(n.lower() for n in _registry.PAPER_CONTROLLERS)

#: The paper's Tables 2 and 3 (RMS of the formation errors; docs/scenario.md).
PAPER_TABLES = {
    "kinematic": {"sbsmc": {"j": {"L": 0.037, "Psi": 0.086}, "k": {"L": 0.057, "Psi": 0.021},
                            "l": {"L": 0.083, "Psi": 0.026}},
                  "afsbsmc": {"j": {"L": 0.027, "Psi": 0.044}, "k": {"L": 0.037, "Psi": 0.017},
                              "l": {"L": 0.035, "Psi": 0.006}}},
    "disturbed": {"sbsmc": {"j": {"L": 0.038, "Psi": 0.082}, "k": {"L": 0.053, "Psi": 0.016},
                            "l": {"L": 0.091, "Psi": 0.036}},
                  "afsbsmc": {"j": {"L": 0.030, "Psi": 0.045}, "k": {"L": 0.035, "Psi": 0.012},
                              "l": {"L": 0.044, "Psi": 0.012}}},
}
TITLES = {"kinematic": "pure kinematic", "disturbed": "kinematic with disturbances"}
NUMBERS = {"kinematic": (4, 5, 6), "disturbed": (7, 8, 9)}


# ------------------------------------------------------------------------- workers

def record_options(record: str = "figures"):
    """What each run of ``paper`` and ``compare`` writes (``running.job.OutputOptions``):
    ``record="figures"``: what ``run`` records by default (``formation.reader``: the
    reader's columns, every ``READER_EVERY``-th row and the last, every row of the zoom
    window); ``"all"``: every output at every step."""
    from ..running.job import OutputOptions
    return OutputOptions(record="all" if record == "all" else "reader")


def _one_run(task: dict) -> dict:
    """Worker: one scenario x controller into its run folder (``batch.engine.run_one``);
    returns the summary and the columns the figures need (every row)."""
    from ..batch.engine import run_one
    from ..batch.pools import step_reporter, stopping
    from ..formation.builder import preset
    from ..running.master import RunOptions
    from .plots import formation_info, formation_json, FORMATION_FILE
    scen, ctrl = task["scenario"], task["controller"]
    base = {"scenario": scen, "controller": ctrl, "folder": f"runs/{scen}-{ctrl}"}
    if stopping():
        return dict(base, skipped=True)
    net = preset(scen, ctrl)
    net.experiment.stop, net.experiment.step = task["stop"], task["step"]
    for spec in net.blocks.values():         # --fmi 3: the blocks' FMI 3.0 FMU files
        spec.fmu = task.get("fmu_files", {}).get(spec.fmu, spec.fmu)
    info = formation_info(net)
    options = RunOptions(backend=task["backend"], fmu_dir=task["fmu_dir"],
                         progress=step_reporter(task["index"]))
    one = run_one(net, Path(task["out"]) / base["folder"], options=options,
                  output=record_options(task["record"]), t_settle=task["t_settle"],
                  force=task["force"], keep=reader_wanted(info),
                  files={FORMATION_FILE: formation_json(info)})
    if one.summary is None:                  # refused before the first row
        if one.interrupted:
            return dict(base, skipped=True)
        s = {"network": net.name, "status": "failed", "reason": one.error, "rows": 0,
             "wall_s": 0.0, "experiment": vars(net.experiment).copy()}
        return dict(base, summary=s, data=None, formation=info)
    return dict(base, summary=one.summary, data=one.columns.data(), formation=info,
                interrupted=one.interrupted)


def _one_animation(task: dict) -> Optional[str]:
    from ..batch.pools import stopping
    from .animate import animate_runs
    from .plots import RunData
    if stopping():
        return None
    runs = [RunData(d["data"], d["formation"], label=d["label"], stop=d["stop"])
            for d in task["runs"]]
    return animate_runs(runs, Path(task["path"]), speed=task["speed"], fps=10.0,
                        title=task["title"]).name


# -------------------------------------------------------------------------- parent

def _run_all(tasks: List[dict], jobs: int, bar):
    """Run ``tasks`` on the engine of many runs; ``bar`` shows the steps of all of
    them. ``(results in task order, the engine's Done)``."""
    from ..batch.engine import StepTally, run_many
    from ..batch.pools import local_pool
    tally = StepTally(bar, {t["index"]: int(round(t["stop"] / t["step"])) for t in tasks})
    with local_pool(jobs, tally) as pool:
        done = run_many(_one_run, tasks, pool)
    out = []
    for t in tasks:
        r = done.results.get(t["index"])
        base = {"scenario": t["scenario"], "controller": t["controller"],
                "folder": f"runs/{t['scenario']}-{t['controller']}"}
        if r is None:
            r = dict(base, skipped=True)
        elif isinstance(r, BaseException):       # a worker died: say which run
            r = dict(base, error=f"{type(r).__name__}: {r}")
        out.append(r)
    return out, done


def run_paper(out: Path, stop: float = 160.0, step: float = 0.005, force: bool = False,
              t_settle: float = T_SETTLE, fmt: str = "png", backend: str = "fmu",
              jobs=None, quiet: bool = False, record: str = "figures",
              animation: str = "gif", fmi: str = "2") -> dict:
    """Run the four co-simulations and write tables, figures and animations to ``out``;
    return the summary. ``fmi="3"``: the blocks run as FMI 3.0 FMUs (built into
    ``fmi3/`` of the user's FMU cache, ``fmus.build.default_out``). Raise ``SimulationError`` (after writing) when a run failed or
    a metric could not be computed, ``RunInterrupted`` when stopped by a signal; a
    second job into an ``out`` in use is refused (``running.store.OutputFolder``)."""
    from fmus.build import build_fmus
    from ..batch.pools import worker_count
    from ..progress import NoProgress, Progress
    from ..running.store import OutputFolder
    if record not in ("figures", "all"):
        raise OrchestratorError(f"paper: record = {record!r}: use figures or all")
    if animation not in ("gif", "mp4", "none"):
        raise OrchestratorError(f"paper: animation = {animation!r}: use gif, mp4 or none")
    if animation == "mp4":
        from .animate import ffmpeg_available
        if not ffmpeg_available():
            raise OrchestratorError("paper: --animation mp4 needs ffmpeg, which is not "
                                    "installed; use --animation gif")
    for name, value in (("stop", stop), ("step", step)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise OrchestratorError(f"paper: --{name} {value}: give a positive number of "
                                    "seconds")
    started = time.perf_counter()
    with OutputFolder(out, force) as folder:
        out = folder.path
        fmu_dir, fmu_files = None, {}
        if backend == "fmu":
            paths = build_fmus(fmi=fmi)
            fmu_dir = next(iter(paths.values())).parent
            if str(fmi) != "2":
                fmu_files = {name: str(path) for name, path in paths.items()}
        tasks = [dict(index=n, scenario=s, controller=c, stop=stop, step=step, out=str(out),
                      t_settle=t_settle, backend=backend, fmu_dir=fmu_dir, record=record,
                      fmu_files=fmu_files, force=force)
                 for n, (s, c) in enumerate((s, c) for s in SCENARIOS
                                            for c in CONTROLLER_RUNS)]
        jobs = worker_count(jobs, len(tasks))
        bar = Progress(unit="step", desc=f"paper ({len(tasks)} runs)") if not quiet \
            else NoProgress()
        try:
            results, done = _run_all(tasks, jobs, bar)
        finally:
            bar.close()
        signum = done.signum
        if signum is None and any(r.get("interrupted") for r in results):
            signum = signal.SIGINT                 # Ctrl-C reached a worker only
        summary = _summarize(results, out, stop, step, t_settle, backend, record)
        # the figures of what exists, stopped or not (as the tables); not the animations
        summary["figures"] = _figures(results, out, fmt, stop, t_settle)
        if signum is None and animation != "none":
            summary["animations"], signum = _animations(results, out, stop, animation, jobs)
        summary["wall_s_total"] = round(time.perf_counter() - started, 3)
        summary["problems"] = _problems(summary, signum)
        folder.write_json("summary.json", summary)
        folder.write_text("tables.md", tables_markdown(summary))
    if not quiet:
        print((out / "tables.md").read_text(encoding="utf-8"))
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
        print(f"wrote {out} in {summary['wall_s_total']:.1f} s ({size / 1e6:.1f} MB)")
    if signum is not None:
        exc = RunInterrupted(f"paper: stopped by {signal.Signals(signum).name}; "
                             f"{_kept(summary)} kept in {out}")
        exc.exit_code = 128 + int(signum)
        raise exc
    if summary["problems"]:
        first = summary["problems"][0]
        more = len(summary["problems"]) - 1
        raise SimulationError(f"paper: {first}" + (f" (and {more} more, see {out}/tables.md)"
                                                   if more else f"; see {out}/tables.md"))
    return summary


def _kept(summary: dict) -> str:
    ok = [r for r in summary["runs"] if r["status"] == "ok"]
    part = [r for r in summary["runs"] if r["status"] != "ok" and r["rows"]]
    return f"{len(ok)} finished run(s) and {len(part)} partial one(s)"


def _summarize(results, out, stop, step, t_settle, backend, record) -> dict:
    runs = []
    for r in results:
        s = r.get("summary") or {}
        status = s.get("status", "failed")
        reason = s.get("reason", "")
        if r.get("skipped"):
            status, reason = "skipped", "not started: the paper was stopped"
        elif r.get("error"):
            status, reason = "failed", r["error"]
        t_end = float(r["data"]["time"][-1]) if r.get("data") and len(r["data"]["time"]) else None
        runs.append({"scenario": r["scenario"], "controller": r["controller"],
                     "rms": s.get("rms"), "leader_rms": s.get("leader_rms"),
                     "leader_final": s.get("leader_final"), "chattering": s.get("chattering"),
                     "guard_hits": s.get("guard_hits"), "rows": s.get("rows", 0),
                     "t_end": t_end, "wall_s": s.get("wall_s", 0.0), "status": status,
                     "reason": reason,
                     "folder": r["folder"],
                     "csv": f"{r['folder']}/results.csv" if s.get("rows") else None})
    return {"runs": runs, "paper": PAPER_TABLES, "t_settle": t_settle,
            "experiment": {"start": 0.0, "stop": stop, "step": step},
            "backend": backend, "figures": [], "animations": [],
            "record": {"mode": record, "every": 1 if record == "all" else READER_EVERY}}


def _run_data(results, scen) -> list:
    from .plots import RunData
    runs = []
    for r in results:
        if r["scenario"] == scen and r.get("data") and len(r["data"]["time"]) >= 2:
            s = r["summary"]
            runs.append(RunData(r["data"], r["formation"], label=r["controller"].upper(),
                                status=s.get("status", "ok"), reason=s.get("reason", ""),
                                stop=(s.get("experiment") or {}).get("stop")))
    return runs


def _figures(results, out: Path, fmt: str, stop: float, t_settle: float) -> List[str]:
    """Figures 4-9 of the runs that have rows."""
    from . import plots
    names = []
    for scen in SCENARIOS:
        runs = _run_data(results, scen)
        if not runs:
            continue
        a, b, c = NUMBERS[scen]
        t_end = max(r.t_end for r in runs)
        instants = [ti for ti in (0.0, 20.0, 50.0, 90.0, 130.0) if ti <= t_end] \
            if t_end >= 130.0 else None
        names.append(plots.formation_figure(
            runs, out / f"fig{a}_formation_{scen}.{fmt}",
            f"Fig. {a}: formation control, {TITLES[scen]}", instants).name)
        names.append(plots.errors_figure(
            runs, out / f"fig{b}_errors_{scen}.{fmt}",
            f"Fig. {b}: formation errors, {TITLES[scen]}").name)
        names.append(plots.velocities_figure(
            runs, out / f"fig{c}_velocities_{scen}.{fmt}",
            f"Fig. {c}: velocities, {TITLES[scen]}", t_settle=t_settle).name)
    return names


def _animations(results, out: Path, stop: float, kind: str, jobs: int):
    """One animation per scenario, both controllers side by side, drawn in parallel on
    the engine of many runs: ``(names, signal)``, the signal that stopped it or None."""
    from ..batch.engine import run_many
    from ..batch.pools import local_pool
    tasks = []
    for scen in SCENARIOS:
        runs = _run_data(results, scen)
        if not runs:
            continue
        thin = [{"data": {k: v[::READER_EVERY] if len(v) > 2 * READER_EVERY else v
                          for k, v in r.columns.items()},
                 "formation": r.formation, "label": r.label, "stop": r.stop} for r in runs]
        span = max(r.t_end for r in runs)
        tasks.append({"runs": thin, "path": str(out / f"animation_{scen}.{kind}"),
                      "speed": max(1.0, span / 16.0),     # about 16 s of animation
                      "title": f"{TITLES[scen].capitalize()}: formation"})
    if not tasks:
        return [], None
    with local_pool(min(jobs, len(tasks))) as pool:
        done = run_many(_one_animation, tasks, pool)
    for r in done.results.values():
        if isinstance(r, BaseException):
            raise r
    return [done.results[i] for i in sorted(done.results) if done.results[i]], done.signum


def _window_empty(summary) -> bool:
    t_end = max((r["t_end"] or 0.0) for r in summary["runs"]) if summary["runs"] else 0.0
    return summary["t_settle"] >= t_end - 2 * summary["experiment"]["step"]


def _problems(summary: dict, signum) -> List[str]:
    """One line per thing that makes this reproduction incomplete."""
    out = []
    for r in summary["runs"]:
        if r["status"] == "ok":
            continue
        name = f"{r['scenario']}-{r['controller']}"
        if r["status"] == "skipped":
            out.append(f"{name} was not run (stopped before it started)")
        else:
            at = f" at t = {r['t_end']:g} s" if r.get("t_end") is not None else ""
            out.append(f"{name} stopped{at}: {r['reason']}")
    if _window_empty(summary) and signum is None:
        t_end = max((r["t_end"] or 0.0) for r in summary["runs"])
        out.append(f"the chattering window starts at --t-settle {summary['t_settle']:g} s, "
                   f"at or after the end of the runs ({t_end:g} s): its cells are n/a; "
                   "choose a --t-settle below --stop")
    return out


# -------------------------------------------------------------------------- tables

def _run(summary, scen, ctrl):
    return next(r for r in summary["runs"] if r["scenario"] == scen and r["controller"] == ctrl)


def _fmt(x, spec=".3f") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def tables_markdown(summary: dict) -> str:
    """tables.md: Tables 2 and 3 beside the paper's, the chattering table, the runs,
    each explained; cells of failed runs marked, cells that cannot be computed n/a."""
    exp = summary["experiment"]
    ctrls = [c for c in CONTROLLER_RUNS]
    lines = ["# Reproduction of the paper's section 6", ""]
    lines.append(f"Runs of t = {exp['start']:g}..{exp['stop']:g} s at h = {exp['step']:g} s "
                 f"through the FMUs ({summary['backend']} backend), the wedge i, j, k, l on "
                 "the eight-shaped reference (docs/scenario.md). The paper's values are "
                 "from its Tables 2 and 3; exact agreement is impossible, since the paper "
                 "gives neither its trajectory nor its initial poses (docs/scenario.md). "
                 "What should reproduce: errors of order 1e-2, AFSBSMC at or below SBSMC, "
                 "SBSMC's chattering and its absence under AFSBSMC.")
    marks = {}
    for r in summary["runs"]:
        if r["status"] != "ok":
            marks[r["scenario"], r["controller"]] = "*"
    for scen, table in (("kinematic", "Table 2"), ("disturbed", "Table 3")):
        lines += ["", f"## {table}: RMS of the formation errors, {scen}", "",
                  "RMS over every recorded row of `e_L = L_d - L` [m] and `e_Psi = "
                  "wrap(Psi_d - Psi)` [rad] of each follower (docs/metrics.md).", "",
                  "| follower - error [unit] | paper SBSMC | ours SBSMC | paper AFSBSMC | "
                  "ours AFSBSMC |", "|---|---|---|---|---|"]
        means = {c: [] for c in ctrls}
        for f in ("j", "k", "l"):
            for var, unit in (("L", "m"), ("Psi", "rad")):
                cells = []
                for c in ctrls:
                    ours = ((_run(summary, scen, c)["rms"] or {}).get(f) or {}).get(var)
                    means[c].append(ours)
                    cells += [f"{summary['paper'][scen][c][f][var]:.3f}",
                              _fmt(ours) + (marks.get((scen, c), "") if ours is not None else "")]
                lines.append(f"| {f} - {var} [{unit}] | " + " | ".join(cells) + " |")
        pm = {c: np.mean([summary["paper"][scen][c][f][v] for f in "jkl" for v in ("L", "Psi")])
              for c in ctrls}
        om = {c: (float(np.mean(means[c])) if all(m is not None for m in means[c]) else None)
              for c in ctrls}
        lines.append("| mean of six | " + " | ".join(
            f"{pm[c]:.3f} | {_fmt(om[c])}{marks.get((scen, c), '') if om[c] is not None else ''}"
            for c in ctrls) + " |")
    lines += ["", f"## Chattering of the followers' commands over [{summary['t_settle']:g} s, end]",
              "",
              "TV/s: total variation per second, `sum |u_k+1 - u_k| / (t_end - t_settle)`; "
              "ratio: SBSMC's TV/s over AFSBSMC's (how many times more the sign-switching "
              "law moves its command); sign changes: of the increments `u_k+1 - u_k`; HF "
              "power: the share of the command's power above 5 Hz (docs/metrics.md). The "
              "leader runs the same adaptive fuzzy law in both runs, so its row would "
              "always read 1 and is left out.", "",
              "| scenario | follower | command | SBSMC TV/s [unit/s] | AFSBSMC TV/s [unit/s] | ratio | SBSMC "
              "sign changes | AFSBSMC sign changes | SBSMC HF power | AFSBSMC HF power |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for scen in SCENARIOS:
        s_run, a_run = _run(summary, scen, "sbsmc"), _run(summary, scen, "afsbsmc")
        for f in ("j", "k", "l"):
            for ch, unit in (("v", "m/s"), ("omega", "rad/s")):
                cs = ((s_run["chattering"] or {}).get(f) or {}).get(ch) or {}
                ca = ((a_run["chattering"] or {}).get(f) or {}).get(ch) or {}
                ts, ta = cs.get("tv_per_s"), ca.get("tv_per_s")
                ratio = (ts / ta if ta else float("inf")) if ts is not None and ta is not None else None
                ms = marks.get((scen, "sbsmc"), "") if ts is not None else ""
                ma = marks.get((scen, "afsbsmc"), "") if ta is not None else ""
                lines.append(
                    f"| {scen} | {f} | {ch} [{unit}] | {_fmt(ts, '.4g')}{ms} | "
                    f"{_fmt(ta, '.4g')}{ma} | {_fmt(ratio, '.0f')} | "
                    f"{cs.get('sign_changes', 'n/a') if ts is not None else 'n/a'} | "
                    f"{ca.get('sign_changes', 'n/a') if ta is not None else 'n/a'} | "
                    f"{_fmt(cs.get('hf_power_ratio'), '.3g')} | {_fmt(ca.get('hf_power_ratio'), '.3g')} |")
                if ch == "omega" and ratio is not None and ratio < 3:
                    notes.append((scen, f))
    if notes:
        which = ", ".join(f"{f} ({s})" for s, f in notes)
        lines += ["", f"Where the omega ratio is near 1 ({which}), SBSMC's angular "
                  "command does not chatter in this window: `sigma*_2` stays away from "
                  "zero, so `sign(sigma*_2)` keeps one sign while `sign(sigma*_1)` still "
                  "switches and `v` chatters. Under the disturbance this is SBSMC's large "
                  "steady error (its switching gain g = 0.01 is below the pulses' 0.03-0.05 "
                  "m/s); without it, the surface is reached later on that channel. The "
                  "two laws then move omega alike, hence a ratio of 1."]
    if _window_empty(summary):
        lines += ["", f"The chattering window [{summary['t_settle']:g} s, end] is empty: "
                  "the runs end before it starts, so its cells are n/a (choose a "
                  "--t-settle below --stop)."]
    lines += ["", "## Runs", "",
              "Status ok: the run reached its stop time. A run marked * above stopped "
              "early; its cells are computed from the rows it has.", "",
              "| scenario | controller | status | rows | end [s] | leader RMS [m] | "
              "guard hits | wall [s] |", "|---|---|---|---|---|---|---|---|"]
    for r in summary["runs"]:
        gh = sum((r["guard_hits"] or {}).values())
        lines.append(f"| {r['scenario']} | {r['controller']} | {r['status']} | {r['rows']} | "
                     f"{_fmt(r.get('t_end'), 'g')} | {_fmt(r['leader_rms'], '.4f')} | {gh} | "
                     f"{r['wall_s']:.2f} |")
    for r in summary["runs"]:
        if r["status"] != "ok":
            lines.append(f"\n* {r['scenario']}-{r['controller']}: {r['reason']}")
    rec = summary.get("record", {})
    lines += ["", "## Files", "",
              "`summary.json` (every number above), `runs/SCENARIO-CONTROLLER/` (each run's "
              "`results.csv`, `summary.json` and `formation.json`: `formation-cosim plot` "
              "and `animate` read them), Figures 4-9 and one animation per scenario. "
              + ("The CSVs keep every output at every step (--record all)."
                 if rec.get("mode") == "all" else
                 f"The CSVs keep the columns a reader uses, every {rec.get('every', READER_EVERY)}th "
                 "row and every row of the zoom window (the metrics above use every row; "
                 "--record all keeps everything)."),
              ""]
    return "\n".join(lines)
