"""Figures of recorded runs (matplotlib, no display unless asked).

A run is read back from its folder (its results, in any format the recorder writes,
``summary.json`` and, for a formation, ``formation.json``: who follows whom, each
robot's controller and look-ahead distance ``d``) into a ``RunData``. Every figure takes a list of runs and draws one
panel per run where curves of two runs would hide each other; robots are told apart by
colour (``robot_colors``), controllers by ``controller_colors``, which reads the block
registry so that a controller it has never seen still gets a colour of its own.

- ``formation_figure``: paths, oriented robot glyphs at snapshot instants, the wedge
  links, the reference (``draw_formation`` draws one panel; extend it there);
- ``errors_figure``: ``e_L`` and ``e_Psi`` of every follower against time;
- ``velocities_figure``: ``v`` and ``omega`` of every robot, with zoom panels where the
  runs differ most (``zoom_window``), drawn from every row: a run whose rows were
  thinned (``run``'s default, ``--output-interval N``) kept its zoom window
  (``formation.reader.whole_window``) whole, and the zoom is chosen inside it;
- ``variables_figure``: any columns (globs such as ``*_ctrl.e_L``) against time;
- ``plot_run``: what ``formation-cosim plot RUN_DIR`` writes.

A figure drawn from thinned rows says so under its title ("every 10th row (0.05 s);
every row in 20-20.5 s", ``RunData.thinning``), and a zoom drawn from thinned rows
says that it cannot show switching faster than its rows.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from blocks import registry  # noqa: E402

from ..errors import OrchestratorError  # noqa: E402
from ..formation.metrics import T_SETTLE  # noqa: E402
from ..formation.reader import ZOOM_WIDTH, thinning, thinning_note, zoom_start  # noqa: E402
from ..formation.roles import formation_info, formation_of  # noqa: E402
from ..running.recorder import names_matching  # noqa: E402

__all__ = ["RunData", "load_run", "formation_info", "formation_json", "write_formation", "robot_colors",
           "controller_colors", "draw_formation", "glyph", "formation_figure",
           "errors_figure", "velocities_figure", "variables_figure", "zoom_window",
           "snapshot_instants", "plot_run", "time_index", "run_colors", "run_title",
           "FORMATION_FILE"]

FORMATION_FILE = "formation.json"
REFERENCE_COLOR = "tab:blue"
LEADER_COLOR = "tab:green"
#: followers' colours, in order; blue (the reference) and green (the leader) left out,
#: and red and black, the paper's controllers' (a zoom panel draws a robot's velocity in
#: its controller's colour: robot l must not be AFSBSMC's red)
FOLLOWER_COLORS = ("tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                   "tab:cyan", "tab:gray")
GLYPH_SIZE = 0.16          # [m], the length of a robot's glyph


# --------------------------------------------------------------------- runs on disk

@dataclass
class RunData:
    """The columns of one run, and its formation when it has one.

    ``formation``: ``{"reference", "leader", "followers": {follower: leader},
    "controllers": {robot: instance}, "blocks": {robot: controller block}, "d": {robot:
    d [m]}}``, or ``None`` (a network without robots, or one whose formation is not
    known: robots are then found by their ``x, y, theta`` columns, with no links)."""

    columns: Dict[str, np.ndarray]
    formation: Optional[dict] = None
    label: str = ""
    status: str = "ok"
    reason: str = ""
    stop: Optional[float] = None          # the requested stop time [s]
    meta: dict = field(default_factory=dict)
    source: Optional[Path] = None         # the results file it was read from
    _thinning: Optional[tuple] = field(default=None, repr=False, compare=False)

    @property
    def t(self) -> np.ndarray:
        return self.columns["time"]

    @property
    def step(self) -> Optional[float]:
        """The run's communication step [s] (``summary.json``), if known."""
        h = (self.meta.get("experiment") or {}).get("step")
        return float(h) if h else None

    @property
    def thinning(self) -> Tuple[int, List[Tuple[float, float]]]:
        """``(every, whole)``: the rows kept, every how many steps, and the windows
        kept at every step (``formation.reader.thinning``)."""
        if self._thinning is None:
            self._thinning = thinning(self.t, self.step)
        return self._thinning

    def thinning_note(self) -> str:
        every, whole = self.thinning
        if every <= 1:
            return ""
        h = self.step or float(np.min(np.diff(self.t)))
        return thinning_note(every, h, whole)

    @property
    def t_end(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def col(self, name: str) -> Optional[np.ndarray]:
        return self.columns.get(name)

    @property
    def robots(self) -> List[str]:
        if self.formation:
            return [self.formation["leader"], *self.formation["followers"]]
        names = {c.rsplit(".", 1)[0] for c in self.columns if "." in c}
        return sorted(n for n in names if all(f"{n}.{v}" in self.columns
                                              for v in ("x", "y", "theta")))

    @property
    def leader(self) -> Optional[str]:
        return self.formation["leader"] if self.formation else None

    @property
    def followers(self) -> List[str]:
        if self.formation:
            return list(self.formation["followers"])
        return [r for r in self.robots if self.ctrl(r) and f"{self.ctrl(r)}.e_L" in self.columns]

    def links(self) -> List[Tuple[str, str]]:
        return list((self.formation or {}).get("followers", {}).items())

    def ctrl(self, robot: str) -> Optional[str]:
        name = ((self.formation or {}).get("controllers") or {}).get(robot, f"{robot}_ctrl")
        return name if any(c.startswith(name + ".") for c in self.columns) else None

    def d(self, robot: str) -> float:
        return float(((self.formation or {}).get("d") or {}).get(robot) or 0.0)

    @property
    def reference(self) -> Optional[str]:
        ref = (self.formation or {}).get("reference", "reference")
        return ref if f"{ref}.x" in self.columns and f"{ref}.y" in self.columns else None

    @property
    def controller(self) -> Optional[str]:
        """The followers' controller block (the most common one), e.g. ``"Sbsmc"``."""
        blocks = [b for r, b in ((self.formation or {}).get("blocks") or {}).items()
                  if r in self.followers]
        return max(set(blocks), key=blocks.count) if blocks else None

    def ended_early(self) -> bool:
        return self.stop is not None and self.t_end < self.stop - 1e-9


def formation_json(info: dict) -> str:
    """The text of ``formation.json`` for ``info`` (``formation_info``)."""
    return json.dumps(info, indent=2)


def write_formation(net, folder: Path) -> Optional[Path]:
    """Write ``formation.json`` for ``plot`` and ``animate``; nothing without a formation."""
    info = formation_info(net)
    if info is None:
        return None
    path = Path(folder) / FORMATION_FILE
    path.write_text(formation_json(info), encoding="utf-8")
    return path


def load_run(folder: Path) -> RunData:
    """Read a run folder written by ``run``, ``paper`` or the peers, whatever format
    its rows are in (``orchestrator.files.folder.RunFolder``)."""
    from ..files.folder import RunFolder, read_json
    run = RunFolder(folder)
    header, rows = run.read()
    columns = {name: rows[:, k] for k, name in enumerate(header)}
    meta = run.summary
    formation = read_json(run.path / FORMATION_FILE)
    stop = (meta.get("experiment") or {}).get("stop")
    return RunData(columns, formation, label=meta.get("network", run.path.name),
                   status=meta.get("status", "ok"), reason=meta.get("reason", ""),
                   stop=stop, meta=meta, source=run.results)


# --------------------------------------------------------------------------- colours

def robot_colors(robots: Sequence[str], leader: Optional[str] = None) -> Dict[str, str]:
    """The leader green (as in the paper), every follower a colour of its own."""
    out, k = {}, 0
    for r in robots:
        if r == leader:
            out[r] = LEADER_COLOR
        else:
            out[r] = FOLLOWER_COLORS[k % len(FOLLOWER_COLORS)]
            k += 1
    return out


#: Controller colours: the paper's two as in its figures, then one per further controller,
#: none of them a robot's or the reference's (``FOLLOWER_COLORS``: each at least 0.3 from
#: every one of those in RGB, ``tests/test_plots.py``)
_PAPER_COLORS = {"Sbsmc": "black", "Afsbsmc": "tab:red"}
_PALETTE = ("navy", "magenta", "gold", "lime", "darkviolet", "maroon")


def controller_colors(names: Optional[Sequence[str]] = None) -> Dict[str, str]:
    """A plot colour per controller name: the paper's two as in its figures (SBSMC
    black, AFSBSMC red), the other built-ins from a fixed palette in registry order,
    then the user blocks in ``names``; a built-in keeps its colour in every figure.
    Without ``names``: every built-in controller's."""
    ordered = registry.names_with_role("controller")
    ordered += [n for n in (names or []) if n not in ordered]
    out, k = {}, 0
    for n in ordered:
        if n in _PAPER_COLORS:
            out[n] = _PAPER_COLORS[n]
        else:
            out[n] = _PALETTE[k % len(_PALETTE)]
            k += 1
    return out if names is None else {n: out[n] for n in names}


def run_colors(runs: Sequence[RunData]) -> List[str]:
    names = [r.controller or r.label for r in runs]
    colors = controller_colors(list(dict.fromkeys(names)))
    return [colors[n] for n in names]


# ------------------------------------------------------------------------- drawing

def glyph(x: float, y: float, theta: float, d: float = 0.0,
          size: float = GLYPH_SIZE) -> np.ndarray:
    """Vertices of a robot's glyph: an arrowhead on the axle midpoint ``(x - d cos,
    y - d sin)`` pointing along ``theta``, for the look-ahead point ``(x, y)``."""
    c, s = math.cos(theta), math.sin(theta)
    px, py = x - d * c, y - d * s
    pts = [(size * 0.65, 0.0), (-size * 0.35, size * 0.4), (-size * 0.15, 0.0),
           (-size * 0.35, -size * 0.4)]
    return np.array([(px + c * a - s * b, py + s * a + c * b) for a, b in pts])


def snapshot_instants(t_end: float, t0: float = 0.0) -> List[float]:
    """Five instants for the formation snapshots: for the paper's 160 s, 0, 20, 50, 90
    and 130 s (the eight's period is 80 s, so 20 and 100 s would coincide)."""
    span = t_end - t0
    return [t0 + f * span for f in (0.0, 0.125, 0.3125, 0.5625, 0.8125)]


def time_index(t: np.ndarray, ti: float) -> int:
    return int(min(max(np.searchsorted(t, ti - 1e-9), 0), len(t) - 1))


def draw_formation(ax, run: RunData, instants: Optional[Sequence[float]] = None,
                   colors: Optional[Dict[str, str]] = None, legend: bool = True) -> None:
    """One panel of the formation: the reference path (blue), every robot's path in its
    colour, and at each instant the robots as oriented glyphs, the links from each
    leader's axle point to its follower's look-ahead point (dashed), the reference
    point (x) and the time. Later additions to the scene (obstacles) go here."""
    t = run.t
    robots = run.robots
    colors = colors or robot_colors(robots, run.leader)
    ref = run.reference
    if ref:
        ax.plot(run.col(f"{ref}.x"), run.col(f"{ref}.y"), color=REFERENCE_COLOR, lw=1.0,
                alpha=0.7, label="reference", zorder=1)
    for r in robots:
        name = f"{r} (leader)" if r == run.leader else r
        ax.plot(run.col(f"{r}.x"), run.col(f"{r}.y"), color=colors[r], lw=0.9, alpha=0.85,
                label=name, zorder=2)
    if not len(t):
        return
    if instants is None:
        instants = snapshot_instants(run.t_end, float(t[0]))
    placed: List[Tuple[float, float]] = []
    for ti in instants:
        if ti > run.t_end + 1e-9:
            continue
        k = time_index(t, ti)
        pose = {r: (run.col(f"{r}.x")[k], run.col(f"{r}.y")[k], run.col(f"{r}.theta")[k])
                for r in robots}
        for f, lead in run.links():
            if f in pose and lead in pose:
                xl, yl, thl = pose[lead]
                dl = run.d(lead)
                ax.plot([xl - dl * math.cos(thl), pose[f][0]],
                        [yl - dl * math.sin(thl), pose[f][1]],
                        color="0.35", lw=0.8, ls="--", zorder=3)
        for r, (x, y, th) in pose.items():
            ax.add_patch(Polygon(glyph(x, y, th, run.d(r)), closed=True, fc=colors[r],
                                 ec="black", lw=0.5, zorder=4))
            ax.plot([x], [y], "o", color=colors[r], ms=2.0, zorder=5)
        if ref:
            ax.plot([run.col(f"{ref}.x")[k]], [run.col(f"{ref}.y")[k]], "x",
                    color=REFERENCE_COLOR, ms=6, mew=1.5, zorder=5)
        _label_instant(ax, t[k], list(pose.values()), placed)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    if legend:
        handles, labels = ax.get_legend_handles_labels()
        ax.legend(handles, labels, loc="best", fontsize=7, framealpha=0.85)


def _label_instant(ax, t: float, poses, placed: List[Tuple[float, float]]) -> None:
    """Write ``"t s"`` next to the first robot (the leader), on the side where it is
    farthest from every earlier label and every glyph of its own instant."""
    xs, ys = np.array([p[0] for p in poses]), np.array([p[1] for p in poses])
    ax0, ay0 = float(xs[0]), float(ys[0])
    best, best_gap = (ax0, ay0 + 0.3), -1.0
    for radius in (0.32, 0.5):
        for a in np.linspace(0, 2 * math.pi, 12, endpoint=False) + math.pi / 2:
            px, py = ax0 + radius * math.cos(a), ay0 + 0.8 * radius * math.sin(a)
            gaps = [math.hypot(px - qx, py - qy) for qx, qy in placed]
            gaps += list(np.hypot(xs - px, ys - py))
            gap = min(gaps)
            if gap > best_gap:
                best, best_gap = (px, py), gap
        if best_gap > 0.3:
            break
    placed.append(best)
    ax.annotate(f"{t:g} s", best, fontsize=7, ha="center", va="center", zorder=6,
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="0.6", lw=0.5,
                          alpha=0.9))


def run_title(run: RunData) -> str:
    """``"kinematic-afsbsmc, followers: Sbsmc"`` when a swap made the name wrong, and
    the real end of a run that stopped early."""
    text = run.label
    ctrl = run.controller
    if ctrl and ctrl.lower() not in re.split(r"[^a-z0-9]+", text.lower()):
        text += f", followers: {ctrl}"
    if run.ended_early():
        text += f" (stopped at t = {run.t_end:g} s)"
    return text


def _panel_title(ax, run: RunData, color: str) -> None:
    ax.set_title(run_title(run), color=color, fontsize=10)


def _save(fig, path: Path, show: bool = False) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    if show:
        _show(fig)
    plt.close(fig)
    return path


def _show(fig) -> None:
    backend = matplotlib.get_backend().lower()
    if backend == "agg":
        for name in ("TkAgg", "QtAgg", "GTK3Agg"):
            try:
                plt.switch_backend(name)
                break
            except Exception:  # noqa: BLE001 - try the next GUI toolkit
                continue
        else:
            raise OrchestratorError("--show: no graphical matplotlib backend (Tk, Qt, GTK) "
                                    "is available; open the written files instead")
    plt.show()


def _span(runs: Sequence[RunData]) -> str:
    return f"t = 0-{max(r.t_end for r in runs):g} s"


def _share_y(axes) -> None:
    """One y range for ``axes`` when their own ranges are alike (within 3x), so that
    two controllers compare at a glance; a diverged run keeps its own range."""
    lims = np.array([ax.get_ylim() for ax in axes])
    spans = lims[:, 1] - lims[:, 0]
    if len(axes) > 1 and spans.min() > 0 and spans.max() <= 3.0 * spans.min():
        for ax in axes:
            ax.set_ylim(lims[:, 0].min(), lims[:, 1].max())


def _thinned_note(runs: Sequence[RunData]) -> str:
    """The rows a figure is drawn from when some run was thinned: ``"rows: every
    10th row (0.05 s); ..."`` (each run's note, named when runs differ)."""
    notes = [(r.label, r.thinning_note()) for r in runs]
    if not any(n for _, n in notes):
        return ""
    if len(runs) == 1 or len({n for _, n in notes}) == 1:
        return f"rows: {notes[0][1]}"
    return "rows: " + "; ".join(f"{label}: {n or 'every row'}" for label, n in notes)


def _suptitle(fig, runs: Sequence[RunData], title: str) -> None:
    """The figure's title with the real time span; one run's title names the run; a
    second line says when the rows were thinned."""
    head = title or (run_title(runs[0]) if len(runs) == 1 else "")
    text = f"{head} ({_span(runs)})" if head else _span(runs)
    note = _thinned_note(runs)
    fig.suptitle(f"{text}\n{note}" if note else text, fontsize=11)


def formation_figure(runs: Sequence[RunData], path: Path, title: str = "",
                     instants: Optional[Sequence[float]] = None) -> Path:
    """One formation panel per run (same axes), robots in their colours."""
    n = len(runs)
    fig, axes = plt.subplots(1, n, figsize=(6.2 * n, 5.2), squeeze=False)
    for ax, run, color in zip(axes[0], runs, run_colors(runs)):
        draw_formation(ax, run, instants, legend=ax is axes[0][0])
        if n > 1:
            _panel_title(ax, run, color)
    # the same limits on every panel, so that the paths compare at a glance, unless one
    # run went far off (a divergence): then each panel keeps its own
    lims = np.array([(*ax.get_xlim(), *ax.get_ylim()) for ax in axes[0]])
    spans = np.maximum(lims[:, 1] - lims[:, 0], lims[:, 3] - lims[:, 2])
    if spans.max() <= 2.0 * spans.min():
        for ax in axes[0]:
            ax.set_xlim(lims[:, 0].min(), lims[:, 1].max())
            ax.set_ylim(lims[:, 2].min(), lims[:, 3].max())
    _suptitle(fig, runs, title)
    return _save(fig, path)


def _time_panels(runs, rows, title, ylabel, ylabel_units, robots_of):
    """A grid: one row per variable, one column per run; robots in their colours."""
    n = len(runs)
    fig, axes = plt.subplots(len(rows), n, figsize=(5.8 * n, 2.9 * len(rows)),
                             sharex="col", squeeze=False)
    for j, (run, color) in enumerate(zip(runs, run_colors(runs))):
        colors = robot_colors(run.robots or robots_of(run), run.leader)
        for i, var in enumerate(rows):
            ax = axes[i][j]
            for r in robots_of(run):
                c = run.ctrl(r)
                y = run.col(f"{c}.{var}") if c else None
                if y is None:           # a block between (avoidance): its controller's
                    y = run.col(f"{r}_ctrl.{var}")
                if y is not None:
                    ax.plot(run.t, y, color=colors.get(r, "0.3"), lw=0.7,
                            label=f"{r} (leader)" if r == run.leader else r)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(f"{ylabel[i]} [{ylabel_units[i]}]")
            if i == 0 and n > 1:
                _panel_title(ax, run, color)
        axes[-1][j].set_xlabel("t [s]")
    for row in axes:
        _share_y(row)
    axes[0][0].legend(fontsize=7, ncol=4, loc="best")
    _suptitle(fig, runs, title)
    return fig, axes


def errors_figure(runs: Sequence[RunData], path: Path, title: str = "") -> Path:
    """(a) ``e_L = L_d - L`` [m] and (b) ``e_Psi = wrap(Psi_d - Psi)`` [rad] of every
    follower, one column per run."""
    fig, _ = _time_panels(runs, ("e_L", "e_Psi"), title, ("(a) e_L", "(b) e_Psi"),
                          ("m", "rad"), lambda r: r.followers)
    return _save(fig, path)


def zoom_window(t: np.ndarray, signals: Sequence[np.ndarray], width: float,
                t_from: float = 0.0, mode: str = "total") -> Tuple[float, float]:
    """The window ``[a, a + width]`` (within ``t >= t_from`` when there is room,
    ``formation.reader.zoom_start``) where ``signals`` move the most: ``mode="total"``,
    the largest sum of their total variations; ``"difference"``, the largest spread
    between their total variations (where two controllers behave most differently)."""
    if len(t) < 3:
        return (float(t[0]) if len(t) else 0.0, float(t[-1]) if len(t) else width)
    start = zoom_start(float(t[0]), float(t[-1]), t_from, width)
    m = t >= start - 1e-9
    tv = []
    for s in signals:
        s = np.nan_to_num(np.asarray(s[:len(t)])[m], nan=0.0, posinf=0.0, neginf=0.0)
        tv.append(np.concatenate(([0.0], np.cumsum(np.abs(np.diff(s))))))
    n = min(len(x) for x in tv)
    tw = t[m][:n]
    h = float(np.median(np.diff(tw))) if n > 1 else width
    w = max(1, int(round(width / h)))
    if n <= w:
        return float(tw[0]), float(tw[-1])
    per = np.array([x[w:n] - x[:n - w] for x in tv])
    score = per.sum(axis=0) if mode == "total" else per.max(axis=0) - per.min(axis=0)
    a = int(np.argmax(score))
    return float(tw[a]), float(tw[a + w])


def velocities_figure(runs: Sequence[RunData], path: Path, title: str = "",
                      t_settle: float = T_SETTLE, zoom_width: float = ZOOM_WIDTH) -> Path:
    """(a) ``v`` [m/s] and (b) ``omega`` [rad/s] of every robot, one column per run,
    and a zoom column: for ``v`` the window where the runs' chattering differs most
    (one run: where it moves most), for ``omega`` the window of largest total
    variation, each on the follower where that is largest, every run in its
    controller's colour. Where the rows were thinned, the zoom is chosen inside the
    windows kept at every row (``RunData.thinning``)."""
    n = len(runs)
    zoom = True
    fig = plt.figure(figsize=(5.2 * n + (3.6 if zoom else 0), 6.2))
    grid = fig.add_gridspec(2, n + zoom, width_ratios=[3] * n + ([2] if zoom else []))
    colors_runs = run_colors(runs)
    axes = [[None] * n for _ in range(2)]
    for j, (run, color) in enumerate(zip(runs, colors_runs)):
        colors = robot_colors(run.robots, run.leader)
        for i, var in enumerate(("v", "omega")):
            ax = fig.add_subplot(grid[i, j], sharex=axes[0][j] if i else None)
            axes[i][j] = ax
            for r in run.robots:
                c = run.ctrl(r)
                y = run.col(f"{c}.{var}") if c else None
                if y is not None:
                    ax.plot(run.t, y, color=colors[r], lw=0.6 if r != run.leader else 1.0,
                            label=f"{r} (leader)" if r == run.leader else r, alpha=0.9)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("(a) v [m/s]" if var == "v" else "(b) omega [rad/s]")
            if i == 0 and n > 1:
                _panel_title(ax, run, color)
            if i == 1:
                ax.set_xlabel("t [s]")
    for row in axes:
        _share_y(row)
    axes[0][0].legend(fontsize=7, ncol=4, loc="best")
    if zoom:
        for i, (var, unit, mode) in enumerate((("v", "m/s", "difference" if n > 1 else "total"),
                                               ("omega", "rad/s", "total"))):
            ax = fig.add_subplot(grid[i, n])
            _zoom_panel(ax, runs, colors_runs, var, unit, mode, t_settle, zoom_width)
            for a in axes[i]:
                a.axvspan(*ax.get_xlim(), color="0.85", zorder=0)
    _suptitle(fig, runs, title)
    fig.tight_layout()
    return _save(fig, path)


def _zoom_rows(run: RunData, t_settle: float) -> Tuple[List[np.ndarray], float, bool]:
    """Where ``run``'s zoom may be chosen: ``(masks of rows, t_from, whole)``: every
    row after ``t_settle``; for thinned rows, each window kept at every row (``whole``
    False when there is none: the zoom is then drawn from the thinned rows)."""
    every, windows = run.thinning
    if every <= 1:
        return [np.ones(len(run.t), bool)], t_settle, True
    if not windows:
        return [np.ones(len(run.t), bool)], t_settle, False
    return ([(run.t >= a - 1e-9) & (run.t <= b + 1e-9) for a, b in windows], 0.0, True)


def _zoom_panel(ax, runs, colors_runs, var, unit, mode, t_settle, width) -> None:
    shortest = min(runs, key=lambda r: len(r.t))
    masks, t_from, whole = _zoom_rows(shortest, t_settle)
    best, window, score = None, (0.0, width), -1.0
    for r in shortest.followers or shortest.robots:
        sig = [run.col(f"{run.ctrl(r)}.{var}") for run in runs if run.ctrl(r)]
        if len(sig) != len(runs) or any(s is None for s in sig):
            continue
        for rows in masks:
            t = shortest.t[rows]
            part = [_at(run, s, t) for run, s in zip(runs, sig)]
            a, b = zoom_window(t, part, width, t_from, mode)
            m = (t >= a) & (t <= b)
            tv = [float(np.nansum(np.abs(np.diff(s[m])))) for s in part]
            sc = sum(tv) if mode == "total" else max(tv) - min(tv)
            if sc > score:
                best, window, score = r, (a, b), sc
    if best is None:
        ax.set_axis_off()
        return
    a, b = window
    for run, color in zip(runs, colors_runs):
        m = (run.t >= a) & (run.t <= b)
        ax.plot(run.t[m], run.col(f"{run.ctrl(best)}.{var}")[m], color=color, lw=0.9,
                label=run.label)
    ax.set_xlim(a, b)
    title = f"zoom: robot {best}, {a:.2f}-{b:.2f} s"
    if not whole:
        title += f"\nfrom {shortest.thinning_note()}: faster switching not shown"
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(f"{var} [{unit}]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def _at(run: RunData, signal: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``signal`` of ``run`` at the times ``t`` (rows of another run of the same grid;
    the rows themselves when the grids agree)."""
    if len(run.t) >= len(t) and len(t) and np.array_equal(run.t[:len(t)], t):
        return signal[:len(t)]
    k = np.clip(np.searchsorted(run.t, t - 1e-9), 0, len(run.t) - 1)
    return signal[k]


def variables_figure(run: RunData, patterns: Sequence[str], path: Path,
                     title: str = "", max_panels: int = 24) -> Path:
    """The columns ``patterns`` name (``names_matching``: an exact name, brackets and
    all, else a glob such as ``*_ctrl.e_L``) against time, one panel per pattern
    (several matches share a panel, each in its own colour)."""
    names = [c for c in run.columns if c != "time"]
    groups = []
    for p in patterns:
        hits = names_matching(names, p)
        if not hits:
            raise OrchestratorError(f"plot: no column matches {p!r}; the columns are "
                                    f"{', '.join(names[:12])}{' ...' if len(names) > 12 else ''}"
                                    " (globs such as '*_ctrl.e_L' work)")
        groups.append((p, hits))
    if len(groups) > max_panels:
        raise OrchestratorError(f"plot: {len(groups)} panels; name at most {max_panels} "
                                "variables or patterns")
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 1.2 + 2.0 * len(groups)),
                             sharex=True, squeeze=False)
    for ax, (p, hits) in zip(axes[:, 0], groups):
        for c in hits:
            ax.plot(run.t, run.columns[c], lw=0.8, label=c)
        ax.set_ylabel(p if len(hits) > 1 else hits[0], fontsize=8)
        ax.grid(alpha=0.3)
        if len(hits) > 1:
            ax.legend(fontsize=7, ncol=min(4, len(hits)), loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    note = _thinned_note([run])
    axes[0, 0].set_title(f"{title or run.label} ({_span([run])})" + (f"\n{note}" if note else ""),
                         fontsize=10)
    return _save(fig, path)


def plot_run(folder: Path, variables: Sequence[str] = (), fmt: str = "png",
             show: bool = False, out: Optional[Path] = None) -> List[Path]:
    """What ``formation-cosim plot`` draws into the run folder (or ``out``): with
    variables, ``variables.FMT``; otherwise, for a formation, ``formation.FMT``,
    ``errors.FMT`` and ``velocities.FMT``; for any other network every column (up to 24)
    in ``variables.FMT``."""
    run = load_run(folder)
    out = Path(out) if out else Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    if not len(run.t):
        raise OrchestratorError(f"{run.source or folder}: no rows to plot")
    paths = []
    if variables:
        paths.append(variables_figure(run, variables, out / f"variables.{fmt}"))
    elif run.robots:
        name = run_title(run)
        paths.append(formation_figure([run], out / f"formation.{fmt}", name))
        if run.followers:
            paths.append(errors_figure([run], out / f"errors.{fmt}",
                                       f"{name}: formation errors"))
        if any(run.ctrl(r) and run.col(f"{run.ctrl(r)}.v") is not None for r in run.robots):
            paths.append(velocities_figure([run], out / f"velocities.{fmt}",
                                           f"{name}: velocities",
                                           t_settle=run.meta.get("t_settle", 20.0)))
    else:
        names = [c for c in run.columns if c != "time"][:24]
        paths.append(variables_figure(run, names, out / f"variables.{fmt}"))
    if show:
        _show_files(paths)
    return paths


def _show_files(paths: Sequence[Path]) -> None:
    import matplotlib.image as mpimg
    figs = []
    for p in paths:
        if p.suffix.lower() != ".png":
            continue
        fig = plt.figure(figsize=(10, 7))
        ax = fig.add_axes([0, 0, 1, 1])
        ax.imshow(mpimg.imread(p))
        ax.set_axis_off()
        figs.append(fig)
    if not figs:
        raise OrchestratorError("--show: shows PNG figures; use --format png")
    _show(figs[0])
