"""Run the presets beyond the paper through FMUs and draw docs/beyond's figures and tables.

    python docs/beyond/make_figures.py [--out results/beyond] [--stop 160] [--fig docs/beyond]
                                       [--presets kinematic,v6,...]

Each preset runs through FMUs with ``formation-cosim run NAME --out OUT/NAME`` (rows in
``OUT/NAME/results.csv``, written at 17 digits, which read back bit for bit; metrics
in ``OUT/NAME/metrics.json``) and again in process here; the tables say whether both
gave the same rows bit for bit. Every number and figure is computed here, from the recorded
columns alone, and written to ``FIG/table.md`` and ``FIG/NAME*.png``.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from controllers.tracker import VelocityTracker  # noqa: E402
from orchestrator.formation.metrics import (T_SETTLE, chattering, formation_metrics,  # noqa: E402
                                          min_clearance, rms)
from orchestrator.formation.files import load_preset, obstacles_of  # noqa: E402
from orchestrator.running.master import simulate  # noqa: E402
from orchestrator.files.csv import read_csv  # noqa: E402
from orchestrator.running.results import RunResult  # noqa: E402
from orchestrator.formation.roles import formation_of  # noqa: E402

PRESETS = ("kinematic", "v6", "dynamic", "dynamic-saturated", "delayed-link", "lossy-link",
           "obstacles")

#: presets drawn over the kinematic wedge (same reference, robots and start)
COMPARED = ("dynamic", "delayed-link", "lossy-link", "obstacles")

#: errors after this time are "late" (the start transient is over)
T_LATE = 40.0

#: chattering is measured over the first and the last WINDOW seconds after T_SETTLE
WINDOW = 40.0

COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:olive"]
DPI = 100


def robots_of(net):
    return [formation_of(net).leader, *formation_of(net).followers]


def sources(net):
    """``{destination: source}`` of every wire."""
    return {c.dst: c.src for c in net.connections}


def run(name, stop, out):
    """The preset through FMUs with the command a user types, ``formation-cosim run``
    (in a process of its own), then in process here; the rows of both, compared."""
    net = load_preset(name)
    net.experiment.stop = stop
    folder = out / name
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", name, "--stop", repr(stop),
           "--out", str(folder), "--force", "--quiet", "--on-limit", "flag"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall_cli = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
    header, rows = read_csv(folder / "results.csv")
    summary = json.loads((folder / "summary.json").read_text())
    fmu = RunResult(rows=rows, columns=header[1:], status=summary["status"], backend="fmu",
                    warnings=list(summary["flags"]))
    t0 = time.perf_counter()
    inproc = simulate(net, backend="inprocess", on_limit="flag")
    wall_in = time.perf_counter() - t0
    same = fmu.columns == inproc.columns and np.array_equal(fmu.rows, inproc.rows)
    return net, fmu, dict(fmu_s=summary["wall_s"], cli_s=wall_cli, inprocess_s=wall_in,
                          same=bool(same), status=fmu.status, warnings=fmu.warnings)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def true_errors(net, col):
    """``{follower: (e_L, e_Psi)}`` from the plants' poses (docs/math.md, section 2),
    whatever the follower's controller received over its link."""
    out = {}
    for f, lead in formation_of(net).followers.items():
        p = net.blocks[f"{f}_ctrl"].parameters
        th = col(f"{lead}.theta")
        lx = col(f"{lead}.x") - p["d_l"] * np.cos(th) - col(f"{f}.x")
        ly = col(f"{lead}.y") - p["d_l"] * np.sin(th) - col(f"{f}.y")
        psi = wrap(np.arctan2(ly, lx) - th + math.pi)
        out[f] = (p["L_d"] - np.hypot(lx, ly), wrap(p["Psi_d"] - psi))
    return out


def clearance_series(net, col, obstacles):
    """``{robot: clearance(t)}``: the distance from the nearest obstacle's boundary to
    the robot's body line, axle midpoint to look-ahead point (as ``min_clearance``)."""
    out = {}
    for q in robots_of(net):
        d = net.blocks[q].parameters.get("d", 0.25)
        x, y, th = col(f"{q}.x"), col(f"{q}.y"), col(f"{q}.theta")
        ax, ay = x - d * np.cos(th), y - d * np.sin(th)
        best = np.full(len(x), np.inf)
        for ox, oy, o_r in obstacles:
            dx, dy = x - ax, y - ay
            s = np.clip(((ox - ax) * dx + (oy - ay) * dy) / np.maximum(dx * dx + dy * dy, 1e-300),
                        0.0, 1.0)
            best = np.minimum(best, np.hypot(ax + s * dx - ox, ay + s * dy - oy) - o_r)
        out[q] = best
    return out


def requested(net, col, q):
    """The wheel commands ``q``'s tracker asks for before its bound: the same block
    with ``tau_max = u_max = 0``, fed the recorded inputs row by row."""
    params = dict(net.blocks[f"{q}_track"].parameters, tau_max=0.0, u_max=0.0)
    tracker = VelocityTracker(name=f"{q}_track", **params)
    tracker.initialize(0.0)
    src = sources(net)
    inputs = np.column_stack([col(src[f"{q}_track.{i.name}"]) for i in VelocityTracker.INPUTS])
    out = np.empty((len(inputs), len(VelocityTracker.OUTPUTS)))
    for k, row in enumerate(inputs):
        tracker.set_inputs(list(row))
        out[k] = tracker.outputs()
    return {o.name: out[:, n] for n, o in enumerate(VelocityTracker.OUTPUTS)}


def windowed_chattering(net, col):
    """Total variation per second of every robot's ``v`` and ``omega`` over the first
    and the last ``WINDOW`` seconds after ``T_SETTLE``."""
    t = col("time")
    windows = [(T_SETTLE, min(T_SETTLE + WINDOW, t[-1])), (max(t[-1] - WINDOW, T_SETTLE), t[-1])]
    chat = {}
    for q in robots_of(net):
        chat[q] = {}
        for ch in ("v", "omega"):
            u = col(f"{q}_ctrl.{ch}")
            chat[q][ch] = [chattering(t[t <= b + 1e-9], u[t <= b + 1e-9], a)["tv_per_s"]
                           for a, b in windows]
    return windows, chat


#: presets run again in process with the adaptation off (gamma = 0 in every Afsbsmc)
FROZEN = ("dynamic-saturated", "lossy-link", "obstacles")


def frozen(name, stop):
    """The preset with fixed fuzzy consequents: ``gamma = 0`` in every controller."""
    net = load_preset(name)
    net.experiment.stop = stop
    for b in net.blocks.values():
        if b.fmu == "Afsbsmc":
            b.parameters["gamma"] = 0.0
    r = simulate(net, backend="inprocess", on_limit="flag")
    _, chat = windowed_chattering(net, r.column)
    true = true_errors(net, r.column)
    return {"chattering": chat,
            "true_rms": {f: {"L": rms(eL), "Psi": rms(eP)} for f, (eL, eP) in true.items()}}


def metrics(net, r):
    col = r.column
    t = col("time")
    late = t >= min(T_LATE, t[-1] / 2)
    m = formation_metrics(col, formation_of(net))
    true = true_errors(net, col)
    windows, chat = windowed_chattering(net, col)
    row = {"rms": m["rms"], "leader_rms": m["leader_rms"], "chattering": m["chattering"],
           "chattering_windows": {"windows": windows, "tv_per_s": chat},
           "true_rms": {f: {"L": rms(eL), "Psi": rms(eP)} for f, (eL, eP) in true.items()},
           "max_eL_late": {f: float(np.max(np.abs(eL[late]))) for f, (eL, _) in true.items()}}
    robots = robots_of(net)
    if net.blocks[robots[0]].fmu == "WmrDynamicPlant":
        dyn = {}
        for q in robots:
            p = net.blocks[q].parameters
            motor = bool(p.get("motor", 0.0))
            kind, limit = ("voltage", p.get("u_max", 0.0)) if motor else ("torque", p.get("tau_max", 0.0))
            applied = np.maximum(np.abs(col(f"{q}.{kind}_R")), np.abs(col(f"{q}.{kind}_L")))
            ask = requested(net, col, q)
            key = ("u_R", "u_L") if motor else ("tau_R", "tau_L")
            asked = np.maximum(np.abs(ask[key[0]]), np.abs(ask[key[1]]))
            dyn[q] = {"kind": kind, "limit": limit,
                      "peak_applied": float(applied.max()), "peak_requested": float(asked.max()),
                      "share_at_limit": float(np.mean(applied >= limit - 1e-9)) if limit > 0 else 0.0,
                      "peak_torque": float(np.max(np.abs(np.r_[col(f"{q}.torque_R"), col(f"{q}.torque_L")]))),
                      "peak_current": float(np.max(np.abs(np.r_[col(f"{q}.current_R"), col(f"{q}.current_L")]))),
                      "peak_v": float(np.max(col(f"{q}.v"))),
                      "peak_v_command": float(np.max(col(sources(net)[f"{q}_track.v_c"]))),
                      "work_J": float(col(f"{q}.work")[-1]), "loss_J": float(col(f"{q}.loss")[-1]),
                      "energy_J": float(col(f"{q}.energy")[-1]),
                      "balance_J": float(np.max(np.abs(col(f"{q}.energy") - col(f"{q}.energy")[0]
                                                       - col(f"{q}.work") + col(f"{q}.loss"))))}
        row["dynamics"] = dyn
    links = [q for q in formation_of(net).followers if f"{q}_link.lost" in r.columns]
    if links:
        row["lost_share"] = {q: float(col(f"{q}_link.lost")[-1]) / len(t) for q in links}
    obstacles = obstacles_of(net)
    if obstacles:
        d = {q: net.blocks[q].parameters.get("d", 0.25) for q in robots}
        row["clearance"] = min_clearance(col, robots, obstacles, d)
        rep = {q: col(f"{q}_avoid.repulsion") for q in robots}
        row["pushed_share"] = {q: float(np.mean(v > 0)) for q, v in rep.items()}
    return row


# -- figures ------------------------------------------------------------------------

def _paths(ax, name, net, col, base=None):
    ax.plot(col("reference.x"), col("reference.y"), "k--", lw=0.8, label="reference")
    for c, q in zip(COLORS, robots_of(net)):
        ax.plot(col(f"{q}.x"), col(f"{q}.y"), color=c, lw=0.9, label=q)
        ax.plot(col(f"{q}.x")[0], col(f"{q}.y")[0], "o", color=c, ms=4)
    for n, (ox, oy, o_r) in enumerate(obstacles_of(net)):
        ax.add_patch(Circle((ox, oy), o_r, facecolor="0.25", edgecolor="k", zorder=5,
                            label="obstacle" if n == 0 else None))
    ax.set_aspect("equal", adjustable="box")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.3 * (hi - lo))          # room for the legend above the paths
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: look-ahead points (dots: start)", fontsize=10)
    ax.legend(fontsize=7, ncol=2, loc="upper right", framealpha=0.85)


def figure(name, net, r, base, fig_dir):
    col = r.column
    t = col("time")
    true = true_errors(net, col)
    obstacles = obstacles_of(net)
    if obstacles:
        fig, grid = plt.subplots(2, 2, figsize=(12, 8.4))
        axes = [grid[0, 0], grid[0, 1], grid[1, 1], grid[1, 0]]
    else:
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    _paths(axes[0], name, net, col)
    lw = 0.5 if "lossy" in name else 0.8
    base_err = true_errors(net, base.column) if base is not None else None
    for ax, n, e, unit in ((axes[1], 0, "e_L", "m"), (axes[2], 1, "e_Psi", "rad")):
        for c, f in zip(COLORS[1:], formation_of(net).followers):
            ax.plot(t, true[f][n], color=c, lw=lw, alpha=0.85, label=f)
            if base_err is not None:
                ax.plot(base.column("time"), base_err[f][n], color="k", lw=0.6, ls=(0, (4, 2)),
                        alpha=0.9, zorder=4, label="kinematic" if f == "j" else None)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{e} [{unit}]")
        ax.set_title(f"{e} from the poses" + (" (black dashed: kinematic wedge)"
                                              if base_err is not None else ""), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    if obstacles:
        ax = axes[3]
        for c, (q, cl) in zip(COLORS, clearance_series(net, col, obstacles).items()):
            ax.plot(t, cl, color=c, lw=0.9, label=q)
        a = next(b.parameters for b in net.blocks.values() if b.fmu == "ObstacleAvoidance")
        ax.axhline(a.get("margin", 0.0), color="k", lw=0.7, ls=":", label="margin")
        ax.axhline(a.get("margin", 0.0) + a.get("rho_0", 0.0), color="0.5", lw=0.7, ls="--",
                   label="margin + rho_0")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylim(-0.05, 0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("clearance [m]")
        ax.set_title("body line to the nearest obstacle", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="upper right")
    fig.tight_layout()
    fig.savefig(fig_dir / f"{name}.png", dpi=DPI)
    plt.close(fig)


def figure_actuators(name, net, r, fig_dir, row):
    col = r.column
    t = col("time")
    robots = robots_of(net)
    src = sources(net)
    dyn = row["dynamics"]
    kind = dyn[robots[0]]["kind"]
    limit = dyn[robots[0]]["limit"]
    unit = "V" if kind == "voltage" else "N m"
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.0))
    for c, q in zip(COLORS, robots):
        axes[0].plot(t, col(f"{q}.v"), color=c, lw=0.9, label=q)
        axes[0].plot(t, col(src[f"{q}_track.v_c"]), color=c, lw=0.6, ls=":")
        axes[1].plot(t, col(f"{q}.{kind}_R"), color=c, lw=0.7, label=q)
        axes[2].plot(t, col(f"{q}.current_R") if kind == "voltage" else col(f"{q}.torque_R"),
                     color=c, lw=0.7, label=q)
    axes[0].set_ylim(-0.1, 0.45)
    axes[0].axhline(0.22, color="k", lw=0.7, ls="--", label="0.22 m/s (Burger max.)")
    axes[0].set_title("v of the plants (dotted: the command, clipped by the axes)", fontsize=10)
    axes[0].set_ylabel("v [m/s]")
    if limit > 0:
        for s in (-1, 1):
            axes[1].axhline(s * limit, color="k", lw=0.7, ls="--",
                            label=f"+-{limit:g} {unit} bound" if s > 0 else None)
    late = t >= 2.0
    span = max(float(np.max(np.abs(col(f"{q}.{kind}_R")[late]))) for q in robots)
    peak = max(dyn[q]["peak_applied"] for q in robots)
    axes[1].set_ylim(-1.15 * max(span, limit), 1.15 * max(span, limit))
    axes[1].set_title(f"right wheel {kind}, scaled to t >= 2 s (peak {peak:.3g} {unit})",
                      fontsize=10)
    axes[1].set_ylabel(f"{kind} [{unit}]")
    if kind == "voltage":
        axes[2].set_title("right armature current", fontsize=10)
        axes[2].set_ylabel("current [A]")
    else:
        span = max(float(np.max(np.abs(col(f"{q}.torque_R")[late]))) for q in robots)
        axes[2].set_xlim(-0.1, 3.0)
        axes[2].set_title("right wheel torque, first 3 s", fontsize=10)
        axes[2].set_ylabel("torque [N m]")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(fig_dir / f"{name}_actuators.png", dpi=DPI)
    plt.close(fig)


# -- tables -------------------------------------------------------------------------

def _per(d, fmt):
    return ", ".join(f"{k} {fmt(v)}" for k, v in d.items())


def _g(x):
    """Three significant digits, without an exponent up to 99999."""
    return f"{x:.3g}" if abs(x) < 1e5 and (x == 0 or abs(x) >= 1e-3) else f"{x:.2e}"


def tables(rows, stop):
    out = [f"Runs of {stop:g} s, h = 0.005 s; `python docs/beyond/make_figures.py"
           + (f" --stop {stop:g}" if stop != 160 else "") + "`.", "",
           "| preset | FMU = in-process | FMU run [s] | in process [s] | RMS e_L [m] | "
           f"RMS e_Psi [rad] | leader RMS [m] | max abs(e_L), t >= {min(T_LATE, stop / 2):g} s [m] |",
           "|---|---|---|---|---|---|---|---|"]
    for name, (row, run_) in rows.items():
        out.append(f"| {name} | {'yes' if run_['same'] else 'NO'} | {run_['fmu_s']:.1f} | "
                   f"{run_['inprocess_s']:.1f} | "
                   f"{_per(row['true_rms'], lambda v: format(v['L'], '.4f'))} | "
                   f"{_per(row['true_rms'], lambda v: format(v['Psi'], '.4f'))} | "
                   f"{row['leader_rms']:.4f} | {_per(row['max_eL_late'], lambda v: format(v, '.3f'))} |")
    first = next(iter(rows.values()))[0]["chattering_windows"]["windows"]
    (a0, b0), (a1, b1) = first
    out += ["", f"Chattering (`docs/metrics.md`): total variation per second of each robot's "
            f"command, over t in [{a0:g}, {b0:g}] s (early) and [{a1:g}, {b1:g}] s (late).", "",
            "| preset | robot | v early [m/s^2] | v late [m/s^2] | omega early [rad/s^2] | "
            "omega late [rad/s^2] |", "|---|---|---|---|---|---|"]
    for name, (row, _) in rows.items():
        for q, c in row["chattering_windows"]["tv_per_s"].items():
            out.append(f"| {name} | {q} | {_g(c['v'][0])} | {_g(c['v'][1])} | "
                       f"{_g(c['omega'][0])} | {_g(c['omega'][1])} |")
    for name, (row, _) in rows.items():
        if "dynamics" in row:
            dyn = row["dynamics"]
            kind = next(iter(dyn.values()))["kind"]
            unit = "V" if kind == "voltage" else "N m"
            out += ["", f"{name}: actuators ({kind} [{unit}]; peaks over both wheels).", "",
                    f"| robot | peak {kind} asked | peak {kind} applied | rows at the bound | "
                    "peak torque [N m] | peak current [A] | peak v command [m/s] | peak v [m/s] | "
                    "work [J] | loss [J] | max abs(energy balance) [J] |",
                    "|---|---|---|---|---|---|---|---|---|---|---|"]
            for q, v in dyn.items():
                out.append(f"| {q} | {v['peak_requested']:.3f} | {v['peak_applied']:.3f} | "
                           f"{100 * v['share_at_limit']:.1f} % | {v['peak_torque']:.3f} | "
                           f"{v['peak_current']:.3f} | {v['peak_v_command']:.3f} | "
                           f"{v['peak_v']:.3f} | {_g(v['work_J'])} | {_g(v['loss_J'])} | "
                           f"{v['balance_J']:.1e} |")
        if "lost_share" in row:
            out += ["", f"{name}: packets lost, and the RMS of the errors the controllers "
                    "computed from what they received.", "",
                    "| follower | packets lost | RMS e_L received [m] | RMS e_L true [m] | "
                    "RMS e_Psi received [rad] | RMS e_Psi true [rad] |", "|---|---|---|---|---|---|"]
            for q, s in row["lost_share"].items():
                out.append(f"| {q} | {100 * s:.1f} % | {row['rms'][q]['L']:.4f} | "
                           f"{row['true_rms'][q]['L']:.4f} | {row['rms'][q]['Psi']:.4f} | "
                           f"{row['true_rms'][q]['Psi']:.4f} |")
        if "clearance" in row:
            cl = row["clearance"]
            pairs = cl["robots"]
            closest = min(pairs, key=pairs.get)
            out += ["", f"{name}: smallest clearance of each robot's body line to each "
                    f"obstacle [m] (negative: inside), and the rows in which its avoidance "
                    f"block pushed. Closest pair of robots: {closest}, {pairs[closest]:.3f} m.", "",
                    "| robot | " + " | ".join(f"obstacle {n + 1}" for n in
                                             range(len(next(iter(cl['obstacles'].values())))))
                    + " | pushed |", "|---|" + "---|" * (len(next(iter(cl['obstacles'].values()))) + 1)]
            for q, v in cl["obstacles"].items():
                out.append(f"| {q} | " + " | ".join(f"{c:.3f}" for c in v)
                           + f" | {100 * row['pushed_share'][q]:.1f} % |")
    fz = {name: row["frozen"] for name, (row, _) in rows.items() if "frozen" in row}
    if fz:
        out += ["", "The same runs with the adaptation off (`gamma = 0` in every controller, in "
                "process): the followers' v chattering early -> late, and their RMS e_L, "
                "adaptive (gamma = 1) against fixed (gamma = 0).", "",
                "| preset | follower | v chattering, gamma = 1 [m/s^2] | v chattering, gamma = 0 "
                "[m/s^2] | RMS e_L, gamma = 1 [m] | RMS e_L, gamma = 0 [m] |",
                "|---|---|---|---|---|---|"]
        for name, f_row in fz.items():
            row = rows[name][0]
            for f in row["true_rms"]:
                a = row["chattering_windows"]["tv_per_s"][f]["v"]
                b = f_row["chattering"][f]["v"]
                out.append(f"| {name} | {f} | {_g(a[0])} -> {_g(a[1])} | {_g(b[0])} -> {_g(b[1])} | "
                           f"{row['true_rms'][f]['L']:.4f} | {f_row['true_rms'][f]['L']:.4f} |")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "beyond")
    ap.add_argument("--fig", type=Path, default=ROOT / "docs" / "beyond")
    ap.add_argument("--stop", type=float, default=160.0)
    ap.add_argument("--presets", default=",".join(PRESETS))
    args = ap.parse_args(argv)
    names = args.presets.split(",")
    unknown = [n for n in names if n not in PRESETS]
    if unknown:
        ap.error(f"unknown preset {unknown[0]!r}; choose from {', '.join(PRESETS)}")
    if any(n in COMPARED for n in names) and "kinematic" not in names:
        names.insert(0, "kinematic")          # the baseline the others are drawn over
    args.fig.mkdir(parents=True, exist_ok=True)
    rows, base = {}, None
    for name in names:
        net, r, run_ = run(name, args.stop, args.out)
        if name == "kinematic":
            base = r
        row = metrics(net, r)
        if name in FROZEN:
            row["frozen"] = frozen(name, args.stop)
        rows[name] = (row, run_)
        figure(name, net, r, base if name in COMPARED else None, args.fig)
        if "dynamics" in row:
            figure_actuators(name, net, r, args.fig, row)
        print(f"{name}: FMU {run_['fmu_s']:.1f} s, in process {run_['inprocess_s']:.1f} s, "
              f"same rows: {run_['same']}, status {run_['status']}"
              + (f", {len(run_['warnings'])} warnings" if run_["warnings"] else ""), flush=True)
        (args.out / name / "metrics.json").write_text(json.dumps({**row, "run": run_}, indent=2))
    text = tables(rows, args.stop)
    (args.fig / "table.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
