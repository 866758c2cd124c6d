"""Figures of a study's table (matplotlib, no display).

- each metric against each numeric grid factor, one line per controller: the median
  over the runs at that value (random draws, other factors), the band from the 10th to
  the 90th percentile when there is more than one; the failed runs in a strip of their
  own under each panel (a cross per factor value where a run failed, a row per
  controller), counted in the legend;
- a heat map per controller when the grid has two numeric factors (median per cell);
- the distribution of the metrics per controller when a factor is random;
- error against chattering, one point per run.

Every factor axis carries its unit, the one its block's parameter declares
(``blocks.Param``'s ``unit``; ``factor_label``). Failed runs are left out of lines,
bands, maps and distributions, and counted; a finished run whose metric is NaN (a
follower that never settled, an empty chattering window) is not a failure: it is
"n/a" where it is counted.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.plots import controller_colors  # noqa: E402
from .spec import CONTROLLER, Study  # noqa: E402

__all__ = ["study_figures", "METRICS", "factor_unit", "factor_label"]

#: column -> axis label
METRICS = {
    "rms.mean.L": "RMS e_L, followers' mean [m]",
    "rms.mean.Psi": "RMS e_Psi, followers' mean [rad]",
    "chattering.followers.v.tv_per_s": "TV(v)/s, followers' mean [m/s^2]",
    "chattering.followers.omega.tv_per_s": "TV(omega)/s, followers' mean [rad/s^2]",
    "settle.max": "settling time, latest follower [s]",
}
_BAND = (10, 90)


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _value(row: dict, col: str) -> float:
    v = row.get(col)
    return float("nan") if v is None else float(v)


def _groups(rows: Sequence[dict]) -> Dict[str, List[dict]]:
    out: Dict[str, List[dict]] = {}
    for r in rows:
        out.setdefault(str(r.get(CONTROLLER, "")), []).append(r)
    return out


def _metrics(rows: Sequence[dict], random: bool) -> List[str]:
    cols = [m for m in METRICS if any(m in r for r in rows)]
    return cols if random else [m for m in cols if m != "settle.max"]


def _label(name: str) -> str:
    return name.upper() if name else "runs"


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _styles(groups) -> Dict[str, dict]:
    """A controller's colour as in every other figure (``analysis.plots.controller_colors``: SBSMC black,
    AFSBSMC red ...) and a marker of its own, so lines that coincide both show."""
    from blocks import registry
    keys = registry.controller_keys()
    names = {g: keys.get(g.lower(), g) for g in groups}
    try:
        colors = controller_colors(list(dict.fromkeys(names.values())))
    except Exception:  # noqa: BLE001 - a name the registry cannot place: matplotlib's
        colors = {}
    return {g: {"color": colors.get(names[g]), "marker": _MARKERS[k % len(_MARKERS)]}
            for k, g in enumerate(groups)}


def factor_unit(net, factor: str) -> str:
    """The unit of the study factor ``factor`` on the base network ``net``: the unit
    its block declares for the parameter it changes (``blocks.Param``; a pulse's is
    that of the disturbance's ``a_1``), ``""`` when it is not known (an FMU file's
    block, ``controller``)."""
    from blocks import registry
    from .spec import _targets
    units = set()
    try:
        targets = _targets(net, factor)
    except Exception:  # noqa: BLE001 - a factor without a parameter has no unit
        return ""
    for how, inst, param in targets:
        fmu = net.blocks[inst].fmu
        if not registry.is_builtin(fmu):
            return ""
        declared = {p.name: p.unit for p in registry.get(fmu).PARAMETERS}
        units.add(declared.get("a_1" if how == "pulse" else param, ""))
    return units.pop() if len(units) == 1 else ""


def factor_label(net, factor: str) -> str:
    """``factor`` with its unit for an axis: ``disturbance.a_1 [m/s]``."""
    unit = factor_unit(net, factor) if net is not None else ""
    return f"{factor} [{unit}]" if unit and unit != "1" else factor


def _base_network(study: Study):
    """The study's base network, for the factors' units; None when it cannot be read
    (a figure never fails for want of a unit)."""
    from .engine import base_networks
    try:
        return next(iter(base_networks(study).values()))
    except Exception:  # noqa: BLE001 - the figure goes on without units
        return None


def _failed(group, factor: str) -> List[float]:
    """The factor values of the runs of ``group`` that failed (one per run)."""
    return [float(r[factor]) for r in group if r["status"] != "ok"]


def _against(study: Study, rows, factor: str, folder: Path, net=None) -> Path:
    metrics = _metrics(rows, bool(study.randoms))
    groups = _groups(rows)
    styles = _styles(groups)
    failed = {ctrl: _failed(group, factor) for ctrl, group in groups.items()}
    strip = any(failed.values())
    fig, axes = plt.subplots(2 if strip else 1, len(metrics), squeeze=False, sharex="col",
                             figsize=(4.6 * len(metrics), 4.6 if strip else 3.6),
                             gridspec_kw={"height_ratios": [4, 1]} if strip else None)
    fig.subplots_adjust(wspace=0.4, hspace=0.12)
    xlabel = factor_label(net, factor)
    for k, m in enumerate(metrics):
        ax = axes[0][k]
        for ctrl, group in groups.items():
            xs = sorted({float(r[factor]) for r in group})
            med, lo, hi = [], [], []
            for x in xs:
                ok = np.array([_value(r, m) for r in group
                               if float(r[factor]) == x and r["status"] == "ok"])
                ok = ok[np.isfinite(ok)]
                med.append(np.median(ok) if len(ok) else np.nan)
                lo.append(np.percentile(ok, _BAND[0]) if len(ok) else np.nan)
                hi.append(np.percentile(ok, _BAND[1]) if len(ok) else np.nan)
            n = len(failed[ctrl])
            label = _label(ctrl) + (f" ({n} failed)" if n else "")
            line, = ax.plot(xs, med, ms=4, mfc="none", label=label, **styles[ctrl])
            if any(h > l_ for h, l_ in zip(hi, lo) if np.isfinite(h) and np.isfinite(l_)):
                ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_ylabel(METRICS[m])
        ax.grid(alpha=0.3)
        if strip:
            low = axes[1][k]
            for row, (ctrl, xs) in enumerate(failed.items()):
                low.plot(xs, [row] * len(xs), "x", ls="none", ms=7,
                         color=styles[ctrl]["color"] or f"C{row}")
            low.set_yticks(range(len(failed)), [_label(c) for c in failed], fontsize=7)
            low.set_ylim(-0.6, len(failed) - 0.4)
            low.set_ylabel("failed", fontsize=8)
            low.grid(alpha=0.3, axis="x")
        axes[-1][k].set_xlabel(xlabel)
    axes[0][0].legend(fontsize=8)
    n_failed = sum(len(v) for v in failed.values())
    what = f"failed runs, {n_failed} in all, below" if n_failed else "no run failed"
    fig.suptitle(f"{study.name}: metrics against {factor} (median, {_BAND[0]}-{_BAND[1]} % "
                 f"band; {what})", fontsize=10)
    return _save(fig, folder / f"against-{factor}.png")


def _heat(study: Study, rows, fx: str, fy: str, folder: Path, net=None) -> Path:
    metrics = [m for m in ("rms.mean.L", "chattering.followers.v.tv_per_s")
               if any(m in r for r in rows)]
    groups = _groups(rows)
    fig, axes = plt.subplots(len(groups), len(metrics), squeeze=False,
                             figsize=(4.8 * len(metrics), 3.8 * len(groups)))
    fig.subplots_adjust(wspace=0.35, hspace=0.45)
    for i, (ctrl, group) in enumerate(groups.items()):
        xs = sorted({float(r[fx]) for r in group})
        ys = sorted({float(r[fy]) for r in group})
        for j, m in enumerate(metrics):
            grid = np.full((len(ys), len(xs)), np.nan)
            empty = np.full((len(ys), len(xs)), "n/a", dtype=object)
            for a, y in enumerate(ys):
                for b, x in enumerate(xs):
                    at = [r for r in group if float(r[fx]) == x and float(r[fy]) == y]
                    v = [_value(r, m) for r in at if r["status"] == "ok"]
                    v = [u for u in v if np.isfinite(u)]
                    if v:
                        grid[a, b] = np.median(v)
                    elif at and all(r["status"] != "ok" for r in at):
                        empty[a, b] = "failed"      # NaN metrics of finished runs: n/a
            ax = axes[i][j]
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=7, rotation=45)
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=7)
            for a in range(len(ys)):
                for b in range(len(xs)):
                    ax.text(b, a, empty[a, b] if np.isnan(grid[a, b]) else f"{grid[a, b]:.3g}",
                            ha="center", va="center", fontsize=6, color="white")
            ax.set_xlabel(factor_label(net, fx))
            ax.set_ylabel(factor_label(net, fy))
            ax.set_title(f"{_label(ctrl)}: {METRICS[m]}", fontsize=9)
            fig.colorbar(im, ax=ax)
    return _save(fig, folder / f"heat-{fx}-{fy}.png")


def _distributions(study: Study, rows, folder: Path) -> Path:
    metrics = _metrics(rows, True)
    groups = _groups(rows)
    styles = _styles(groups)
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.9 * len(metrics), 3.8), squeeze=False)
    fig.subplots_adjust(wspace=0.45)
    for ax, m in zip(axes[0], metrics):
        data, names = [], []
        for ctrl, group in groups.items():
            v = np.array([_value(r, m) for r in group if r["status"] == "ok"])
            data.append(v[np.isfinite(v)])
            n_failed = sum(1 for r in group if r["status"] != "ok")
            n_nan = len(v) - len(data[-1])
            said = [f"{n_failed} failed"] if n_failed else []
            said += [f"{n_nan} {'not settled' if m == 'settle.max' else 'n/a'}"] if n_nan else []
            names.append(_label(ctrl) + "".join(f"\n{x}" for x in said))
        box = ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops=dict(ms=2))
        for k, ctrl in enumerate(groups):
            color = styles[ctrl]["color"]
            if color is not None:
                for part in ("boxes", "medians"):
                    box[part][k].set_color(color)
        ax.set_xticks(range(1, len(names) + 1), names, fontsize=7, rotation=30, ha="right")
        values = np.concatenate([d for d in data if len(d)]) if any(len(d) for d in data) \
            else np.array([])
        if len(values) and values.min() > 0 and values.max() / values.min() > 50:
            ax.set_yscale("log")            # chattering across controllers spans decades
        ax.set_ylabel(METRICS[m])
        ax.grid(alpha=0.3)
    n = len(rows) // max(1, len(groups))
    fig.suptitle(f"{study.name}: {n} draws per controller (box: quartiles, whiskers 5-95 %)",
                 fontsize=10)
    return _save(fig, folder / "distributions.png")


def _tradeoff(study: Study, rows, folder: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5.2, 4.0))
    x_col, y_col = "chattering.followers.v.tv_per_s", "rms.mean.L"
    groups = _groups(rows)
    styles = _styles(groups)
    for ctrl, group in groups.items():
        ok = [r for r in group if r["status"] == "ok"]
        ax.plot([_value(r, x_col) for r in ok], [_value(r, y_col) for r in ok], ls="none",
                ms=3, alpha=0.7, label=_label(ctrl), **styles[ctrl])
    xs = [_value(r, x_col) for r in rows if r["status"] == "ok"]
    xs = [x for x in xs if np.isfinite(x)]
    if xs and min(xs) > 0 and max(xs) / min(xs) > 50:
        ax.set_xscale("log")
    ax.set_xlabel(METRICS[x_col])
    ax.set_ylabel(METRICS[y_col])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{study.name}: error against chattering, one point per run", fontsize=9)
    return _save(fig, folder / "tradeoff.png")


def study_figures(study: Study, rows: Sequence[dict], folder: Path) -> List[Path]:
    """Every figure that fits the study's factors, into ``folder``; their paths."""
    rows = list(rows)
    if not rows or not any("rms.mean.L" in r for r in rows):
        return []
    numeric = [f.name for f in study.grid if f.name != CONTROLLER and len(f.values) > 1]
    net = _base_network(study) if numeric else None
    paths = [_against(study, rows, f, folder, net) for f in numeric]
    if len(numeric) == 2:
        paths.append(_heat(study, rows, numeric[0], numeric[1], folder, net))
    if study.randoms:
        paths.append(_distributions(study, rows, folder))
    paths.append(_tradeoff(study, rows, folder))
    return paths
