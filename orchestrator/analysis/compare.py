"""``formation-cosim compare``: every controller in every scenario, through FMUs, on the
engine of many runs (``orchestrator.batch``: parallel processes, one progress display,
Ctrl-C and SIGTERM stop at a step); ``compare.md``, ``compare.json``, the trade-off
figure, and each run's folder ``runs/SCENARIO-CONTROLLER/`` written as ``paper`` writes
its runs (the figures' columns every 10th row; ``formation-cosim plot`` reads it).

Each run is the paper's wedge with the controller under test in the three followers'
slots (the leader keeps its AFSBSMC, so every controller follows the same leader).
Per controller and scenario, over the followers ``j, k, l``:

- RMS of ``e_L`` and ``e_Psi`` per follower over all rows, and the mean of the six;
- chattering: total variation per second of ``v`` and ``omega`` over
  ``[t_settle, t_end]`` (``metrics.chattering``), per follower and their mean;
- control effort: RMS of ``v`` and ``omega`` over all rows (mean over followers);
- peak ``|v|`` and ``|omega|`` over the followers and the run;
- settling time: the first time after which every follower stays within
  ``settle_L`` of ``L_d`` and ``settle_Psi`` of ``Psi_d`` to the end (None: never).
"""
from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from blocks.names import did_you_mean

from ..errors import NetworkError, RunInterrupted
from ..formation.metrics import T_SETTLE, chattering, rms
from ..formation.roles import formation_of, role_of
from .plots import controller_colors

__all__ = ["run_compare", "compare_metrics", "prebuild", "compare_markdown", "default_controllers",
           "SCENARIOS", "SETTLE_L", "SETTLE_PSI"]

log = logging.getLogger(__name__)

SCENARIOS = ("kinematic", "disturbed")
SETTLE_L = 0.1      # [m]
SETTLE_PSI = 0.1    # [rad]


def default_controllers() -> List[str]:
    """Every registered controller, in registry order."""
    from blocks import registry
    return registry.names_with_role("controller")


def _settling_time(t: np.ndarray, inside: np.ndarray) -> Optional[float]:
    """First ``t_k`` from which ``inside`` holds to the end; None if it ends outside."""
    if not len(inside) or not inside[-1]:
        return None
    out = np.flatnonzero(~inside)
    return float(t[0]) if not len(out) else float(t[out[-1] + 1])


def compare_metrics(column, followers: Sequence[str], t_settle: float = T_SETTLE,
                    settle_L: float = SETTLE_L, settle_Psi: float = SETTLE_PSI) -> dict:
    """The metrics of one run from its recorded columns (``column(name)``)."""
    t = column("time")
    m = {"rms": {}, "tv_per_s": {}, "effort_rms": {}}
    inside = np.ones(len(t), dtype=bool)
    peak_v = peak_w = 0.0
    for f in followers:
        eL, eP = column(f"{f}_ctrl.e_L"), column(f"{f}_ctrl.e_Psi")
        v, w = column(f"{f}_ctrl.v"), column(f"{f}_ctrl.omega")
        m["rms"][f] = {"L": rms(eL), "Psi": rms(eP)}
        m["tv_per_s"][f] = {"v": chattering(t, v, t_settle)["tv_per_s"],
                            "omega": chattering(t, w, t_settle)["tv_per_s"]}
        m["effort_rms"][f] = {"v": rms(v), "omega": rms(w)}
        with np.errstate(invalid="ignore"):
            inside &= (np.abs(eL) <= settle_L) & (np.abs(eP) <= settle_Psi)
        peak_v = max(peak_v, float(np.max(np.abs(v))) if len(v) else float("nan"))
        peak_w = max(peak_w, float(np.max(np.abs(w))) if len(w) else float("nan"))
    mean = lambda d, key: float(np.mean([d[f][key] for f in followers]))  # noqa: E731
    m["mean_rms"] = float(np.mean([m["rms"][f][k] for f in followers for k in ("L", "Psi")]))
    m["mean_tv_per_s"] = {"v": mean(m["tv_per_s"], "v"), "omega": mean(m["tv_per_s"], "omega")}
    m["mean_effort_rms"] = {"v": mean(m["effort_rms"], "v"),
                            "omega": mean(m["effort_rms"], "omega")}
    m["peak"] = {"v": peak_v, "omega": peak_w}
    m["settling_time"] = _settling_time(t, inside)
    return m


def _one_run(task: dict) -> dict:
    """Worker: one controller in one scenario through FMUs, into its run folder
    (``batch.engine.run_one``, recorded as ``paper`` records its runs)."""
    from ..batch.engine import run_one
    from ..batch.pools import step_reporter
    from ..formation.builder import preset
    from ..running.master import RunOptions
    from .paper import record_options
    from .plots import FORMATION_FILE, formation_info, formation_json
    net = preset(task["scenario"], task["block"])
    net.experiment.stop, net.experiment.step = task["stop"], task["step"]
    followers = list(formation_of(net).followers)
    info = formation_info(net)
    need = [f"{f}_ctrl.{v}" for f in followers for v in ("e_L", "e_Psi", "v", "omega")]
    started = time.perf_counter()
    one = run_one(net, Path(task["out"]) / task["folder"],
                  options=RunOptions(backend="fmu", progress=step_reporter(task["index"])),
                  output=record_options(), t_settle=task["t_settle"],
                  force=task["force"], keep=need, files={FORMATION_FILE: formation_json(info)})
    s = one.summary or {}
    run = {"controller": task["label"], "block": task["block"], "scenario": task["scenario"],
           "status": "failed" if one.error else s.get("status", "failed"),
           "reason": one.error or s.get("reason", ""),
           "folder": task["folder"] if one.summary else None,
           "wall_s": round(time.perf_counter() - started, 3)}
    rows = int(s.get("rows", 0))
    if rows > 1:
        run["rows"] = rows
        run["metrics"] = compare_metrics(one.columns.column, followers, task["t_settle"])
    else:
        run["rows"], run["metrics"] = 0, None
    return run


def _labels(controllers: Sequence[str]) -> Dict[str, str]:
    """Label -> block reference of each controller the user named."""
    from blocks import BlockError, registry
    from ..batch.engine import block_label
    out: Dict[str, str] = {}
    for text in controllers:
        try:
            ref = registry.controller_ref(text.strip())
            label = block_label(ref)
            if registry.is_block_ref(ref):
                role = role_of(ref)
                if role != "controller":
                    raise BlockError(f"{text}: its ports are those of a {role}, not of a "
                                     "formation controller (docs/blocks.md)")
        except BlockError as exc:
            raise NetworkError(f"compare --controllers: {exc}") from None
        if label in out and out[label] != ref:
            raise NetworkError(f"compare --controllers: two controllers are named {label!r} "
                               f"({out[label]} and {ref}); rename one class")
        out[label] = ref
    return out


def prebuild(refs: Sequence[str]) -> None:
    """Build every FMU the runs need once, before the workers start."""
    from blocks import registry
    from fmus.build import build_block, build_fmus
    build_fmus(names=["WmrPlant", "EightTrajectory", "StepDisturbance", "Afsbsmc"])
    for ref in refs:
        if registry.is_block_ref(ref):
            build_block(ref)


def run_compare(out: Path, controllers: Optional[Sequence[str]] = None,
                scenarios: Optional[Sequence[str]] = None, stop: float = 160.0,
                step: float = 0.005, t_settle: float = T_SETTLE, jobs: Optional[int] = None,
                force: bool = False, fmt: str = "png", quiet: bool = False) -> dict:
    """Run every controller in every scenario on the engine of many runs
    (``orchestrator.batch``) and write the comparison into ``out``, which is locked for
    the whole job; each run's folder is ``out/runs/SCENARIO-CONTROLLER/``."""
    from ..batch.engine import StepTally, run_many, safe_name
    from ..batch.pools import local_pool, worker_count
    from ..formation.builder import PRESETS
    from ..progress import NoProgress, Progress
    from ..running.store import OutputFolder
    started = time.perf_counter()
    labels = _labels(list(controllers) if controllers else default_controllers())
    scenarios = list(scenarios) if scenarios else list(SCENARIOS)
    for s in scenarios:
        if s not in PRESETS:
            raise NetworkError(f"compare --scenarios: unknown scenario {s!r}; the scenarios "
                               f"are {', '.join(PRESETS)}{did_you_mean(s, PRESETS)}")
    if not (stop > 0 and step > 0 and np.isfinite(stop) and np.isfinite(step)):
        raise NetworkError(f"compare: --stop {stop} and --step {step} must be positive")
    if not 0.0 <= t_settle < stop:
        raise NetworkError(f"compare: --t-settle {t_settle:g} s must be in [0, --stop "
                           f"{stop:g} s): the chattering is measured over [t_settle, stop]")
    with OutputFolder(out, force) as folder:
        out = folder.path
        prebuild(list(labels.values()))
        tasks = [dict(index=n, label=label, block=ref, scenario=s,
                      stop=stop, step=step, t_settle=t_settle, out=str(out), force=force,
                      folder=f"runs/{s}-{safe_name(label, 'controller')}")
                 for n, (s, (label, ref)) in enumerate((s, lr) for s in scenarios
                                                      for lr in labels.items())]
        if len({t["folder"] for t in tasks}) < len(tasks):
            raise NetworkError("compare --controllers: two controllers' names give one "
                               "folder name; rename one class")
        jobs = worker_count(jobs, len(tasks), "compare")
        bar = Progress(unit="step", desc=f"compare ({len(tasks)} runs)") if not quiet \
            else NoProgress()
        tally = StepTally(bar, {t["index"]: int(round(stop / step)) for t in tasks})
        try:
            with local_pool(jobs, tally) as pool:
                done = run_many(_one_run, tasks, pool)
        finally:
            bar.close()
        runs = []
        for t in tasks:
            r = done.results.get(t["index"])
            if r is None or isinstance(r, BaseException):
                why = ("not started: the comparison was stopped" if r is None
                       else f"{type(r).__name__}: {r}")
                r = {"controller": t["label"], "block": t["block"], "scenario": t["scenario"],
                     "status": "failed", "reason": why, "wall_s": 0.0, "rows": 0,
                     "metrics": None}
            runs.append(r)
        summary = {"controllers": labels, "scenarios": scenarios,
                   "experiment": {"start": 0.0, "stop": stop, "step": step},
                   "t_settle": t_settle, "settle": {"L": SETTLE_L, "Psi": SETTLE_PSI},
                   "jobs": jobs, "runs": runs}
        summary["figure"] = _tradeoff_figure(runs, out / f"tradeoff.{fmt}").name
        summary["wall_s_total"] = round(time.perf_counter() - started, 3)
        folder.write_json("compare.json", summary)
        folder.write_text("compare.md", compare_markdown(summary))
    if not quiet:
        print((out / "compare.md").read_text())
        print(f"wrote {out} in {summary['wall_s_total']:.1f} s ({len(runs)} runs, {jobs} "
              "processes)")
    if done.signum is not None:
        exc = RunInterrupted(f"compare: {done.describe()}; the runs finished are in {out}")
        exc.exit_code = done.exit_code
        raise exc
    return summary


def _fmt(x, spec=".4f") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def compare_markdown(summary: dict) -> str:
    e = summary["experiment"]
    lines = ["# Controllers compared", "",
             f"The wedge, {e['stop']:g} s at h = {e['step']} s through the FMUs, the "
             "controller in the followers' slots (j, k, l; the leader keeps AFSBSMC). "
             f"Chattering: TV/s over [{summary['t_settle']:g} s, end]. Settling: every "
             f"follower within {summary['settle']['L']} m and {summary['settle']['Psi']} rad "
             "to the end.", ""]
    for scen in summary["scenarios"]:
        lines += [f"## {scen}", "",
                  "| controller | mean RMS | e_L RMS j / k / l [m] | e_Psi RMS j / k / l [rad] "
                  "| TV/s v | TV/s omega | RMS v | RMS omega | peak abs v | peak abs omega "
                  "| settling [s] | status |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in (r for r in summary["runs"] if r["scenario"] == scen):
            m = r["metrics"]
            if m is None:
                lines.append(f"| {r['controller']} | " + " | ".join(["n/a"] * 10)
                             + f" | {r['status']} |")
                continue
            fs = list(m["rms"])
            lines.append(
                f"| {r['controller']} | {_fmt(m['mean_rms'])} | "
                + " / ".join(_fmt(m["rms"][f]["L"]) for f in fs) + " | "
                + " / ".join(_fmt(m["rms"][f]["Psi"]) for f in fs) + " | "
                + f"{_fmt(m['mean_tv_per_s']['v'], '.4g')} | "
                  f"{_fmt(m['mean_tv_per_s']['omega'], '.4g')} | "
                  f"{_fmt(m['mean_effort_rms']['v'])} | {_fmt(m['mean_effort_rms']['omega'])} | "
                  f"{_fmt(m['peak']['v'], '.3g')} | {_fmt(m['peak']['omega'], '.3g')} | "
                  f"{_fmt(m['settling_time'], '.2f') if m['settling_time'] is not None else 'not settled'} | "
                  f"{r['status']} |")
        lines.append("")
    lines.append(f"Trade-off figure: `{summary.get('figure', '')}` (the followers' mean RMS "
                 "of e_L against the chattering of v, and of e_Psi against that of omega; one "
                 "point per controller and scenario).")
    lines.append("")
    return "\n".join(lines)


#: the trade-off's two panels, one unit per axis: (metric, error, x label, y label)
TRADEOFF_PANELS = (
    ("v", "L", "chattering: TV/s of v [m/s^2], followers' mean",
     "RMS of e_L [m], followers' mean"),
    ("omega", "Psi", "chattering: TV/s of omega [rad/s^2], followers' mean",
     "RMS of e_Psi [rad], followers' mean"),
)
SCENARIO_MARKERS = {"kinematic": "o", "disturbed": "s", "disturbed-as-printed": "^"}


def tradeoff_points(runs: List[dict], command: str, error: str) -> List[tuple]:
    """``(controller, scenario, chattering, error)`` of each run with metrics: the
    followers' mean TV/s of ``command`` (``v`` or ``omega``) and mean RMS of ``error``
    (``L`` or ``Psi``); points a log axis cannot draw (not finite, not positive) left
    out."""
    out = []
    for r in runs:
        m = r["metrics"]
        if m is None:
            continue
        x = m["mean_tv_per_s"][command]
        y = float(np.mean([e[error] for e in m["rms"].values()]))
        if np.isfinite(x) and np.isfinite(y) and x > 0 and y > 0:
            out.append((r["controller"], r["scenario"], x, y))
    return out


def _tradeoff_figure(runs: List[dict], path: Path) -> Path:
    import matplotlib.pyplot as plt
    fig = tradeoff_figure(runs)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def tradeoff_figure(runs: List[dict]):
    """Error against chattering: one panel per unit (the distance error against the
    chattering of v, the bearing error against that of omega), a point per controller
    and scenario; the controller is the colour and the scenario the marker, both named
    in the legend, so no label is printed over another."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    labels = list(dict.fromkeys(r["controller"] for r in runs))
    colors = controller_colors(labels)
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 5.0))
    for ax, (command, error, xlabel, ylabel) in zip(axes, TRADEOFF_PANELS):
        for ctrl, scen, x, y in tradeoff_points(runs, command, error):
            ax.scatter(x, y, color=colors[ctrl], marker=SCENARIO_MARKERS.get(scen, "D"),
                       s=60, edgecolor="k", linewidth=0.5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    scenarios = list(dict.fromkeys(r["scenario"] for r in runs))
    handles = [Line2D([], [], ls="", marker="o", color=colors[c], markeredgecolor="k",
                      label=c) for c in labels]
    handles += [Line2D([], [], ls="", marker=SCENARIO_MARKERS.get(s, "D"), color="w",
                       markeredgecolor="k", label=s) for s in scenarios]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5),
               frameon=False, bbox_to_anchor=(0.5, -0.02))
    fig.suptitle("Formation controllers: error against chattering")
    fig.tight_layout(rect=(0, 0.08 + 0.04 * ((len(handles) - 1) // 5), 1, 1))
    return fig
