"""What ``info`` and ``validate`` print: an FMU's variables (as fmpy's ``info``
shows them: type, causality, variability, start, unit, description), a network's
blocks, typed wires and schedule, and the verdict of the checks ``run`` makes."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional, Tuple

from ..errors import NetworkError
from ..fmi.units import FmuCache, interface_of, resolve_fmu
from ..fmi.check import PLATFORM, PLATFORM3
from ..networks.network import Network
from .checks import check_network
from .master import interfaces_of
from .schedule import Loop, plan

__all__ = ["fmu_info_lines", "network_info_lines", "validate", "variable_table", "listing"]


def listing(names, most: int = 24) -> str:
    """``a, b, c``; a long list as its first names and how many more."""
    names = list(names)
    if len(names) <= most:
        return ", ".join(names)
    return ", ".join(names[:most]) + f" and {len(names) - most} more"


def variable_table(variables) -> List[str]:
    head = ("Name", "Type", "Causality", "Variability", "Start", "Unit", "Description")
    rows = [head] + [(v.name, (v.fmi_type or v.type)
                      + (f" ({v.declared_type})" if v.declared_type else ""),
                      v.causality, v.variability, "" if v.start is None else v.start,
                      v.unit, v.description) for v in variables]
    width = [max(len(str(r[k])) for r in rows) for k in range(len(head) - 1)]
    return ["  " + "  ".join(str(c).ljust(w) for c, w in zip(r, width)) + "  " + r[-1]
            for r in rows]


def fmu_info_lines(target: str, fmu_dir: Optional[Path]) -> List[str]:
    """What ``info`` prints of one FMU: every variable fmpy's ``info`` shows, whether
    or not this master runs it; what ``run`` would refuse is marked with the master's
    own words (``info`` shows, the master decides)."""
    cache = FmuCache()
    try:
        path = resolve_fmu(target, fmu_dir=fmu_dir, where=target, cache=cache)
        refusal = None
        try:
            md = cache.model_description(path, target)
            itf = interface_of(target, where=target, cache=cache, fmu_dir=fmu_dir)
        except NetworkError as exc:
            md, itf, refusal = _unchecked_model_description(path, exc), None, str(exc)
    finally:
        cache.close()
    cs, me = md.coSimulation, md.modelExchange
    kinds = [k for k, x in (("Co-Simulation", cs), ("Model Exchange", me)) if x is not None]
    ident = (cs or me).modelIdentifier if (cs or me) is not None else "-"
    lines = [f"{target}: {itf.description if itf else (md.description or md.modelName)}",
             "",
             f"  FMI version       {md.fmiVersion}",
             f"  FMI type          {', '.join(kinds) or '-'}",
             f"  Model name        {md.modelName}",
             f"  Model identifier  {ident}",
             f"  GUID              {md.guid}",
             f"  Platform checked  {PLATFORM3 if md.fmiVersion.startswith('3') else PLATFORM}",
             f"  Generation tool   {md.generationTool or '-'}",
             f"  Variables         {len(md.modelVariables)}"]
    de = md.defaultExperiment
    if de is not None:
        lines.append(f"  Default experiment  start {de.startTime}, stop {de.stopTime}, "
                     f"step {de.stepSize}")
    if refusal is not None:
        lines += ["", f"run refuses it: {refusal}", "", "Variables (as fmpy reads them):"]
        return lines + variable_table([_Shown(v) for v in md.modelVariables])
    lines.append("  run               runs it")
    lines += ["", "Variables:"] + variable_table(itf.variables)
    enums = [v for v in itf.variables if v.items]
    for v in enums:
        lines.append(f"  {v.name}: " + ", ".join(f"{n} = {k}" for n, k in v.items))
    lines += ["", "Outputs and the inputs they reflect at the same time point:"]
    for o, deps in itf.depends.items():
        lines.append(f"  {o}  <- {', '.join(deps) if deps else '(no feed-through)'}")
    return lines


class _Shown:
    """One of fmpy's model variables in the fields ``variable_table`` shows."""

    def __init__(self, v) -> None:
        self.name, self.type, self.fmi_type = v.name, v.type, None
        self.declared_type = v.declaredType.name if v.declaredType is not None else None
        self.causality, self.variability = v.causality, v.variability
        self.start, self.unit = v.start, v.unit or ""
        self.description = v.description or ""


def _unchecked_model_description(path: Path, refusal: NetworkError):
    """fmpy's reading of an FMU the master refuses, for ``info`` to show; one that
    fmpy cannot read either is refused with the master's reason."""
    from fmpy import read_model_description
    try:
        return read_model_description(str(path), validate=False)
    except Exception:  # noqa: BLE001 - fmpy raises many kinds on a bad archive
        raise refusal from None


def feed_through_order(p) -> str:
    """The schedule's feed-through order, with the loops of its first phase (which
    ``Schedule.describe`` leaves out, so that a network that is one loop read
    "(no feed-through blocks)")."""
    first = ["{" + ", ".join(it.units) + "}" for it in (p.phases[0] if p.phases else [])
             if isinstance(it, Loop)]
    if not first:
        return p.describe()
    return " -> ".join(first + ([p.describe()] if p.ft_order else []))


def network_info_lines(net: Network, fmu_dir: Optional[Path],
                       algebraic_loops: str = "refuse",
                       stepping: str = "zero-delay") -> List[str]:
    cache = FmuCache()
    try:
        itfs = interfaces_of(net, fmu_dir=fmu_dir, cache=cache)
    finally:
        cache.close()
    refusal = None
    try:
        p = plan(net, itfs, algebraic_loops, delayed=stepping == "jacobi")
    except NetworkError as exc:
        if algebraic_loops == "iterate":
            raise
        # info shows the loops; run refuses them, in these words
        p, refusal = plan(net, itfs, "iterate"), str(exc)
    e = net.experiment
    lines = [f"{net.name}: {len(net.blocks)} blocks, {len(net.connections)} wires, "
             f"t = {e.start}..{e.stop} s, step {e.step} s ({e.steps()} steps)"]
    for n, b in net.blocks.items():
        lines.append(f"  {n}: {b.fmu}")
    lines.append("wires:")
    for (di, dv), (si, sv) in sorted(p.sources.items(),
                                     key=lambda kv: (p.names.index(kv[1][0]), kv[1][1])):
        src, dst = itfs[si].outputs[sv], itfs[di].inputs[dv]
        typ = src.type if src.type == dst.type else f"{src.type} -> {dst.type}"
        lines.append(f"  {si}.{sv} -> {di}.{dv}  ({typ})")
    lines.append(f"feed-through order: {feed_through_order(p)}")
    for lp in p.loops:
        lines.append(f"algebraic loop of {', '.join(lp.units)}: {lp.wires}")
    if refusal is not None:
        lines.append(f"run refuses it: {refusal}")
    elif p.loops and stepping == "zero-delay":
        lines.append("run iterates each loop to a fixed point at every step")
    elif p.loops and stepping == "jacobi":
        lines.append("run (jacobi) steps every unit on the values of the last exchange, "
                     "as libcosim does: one step of delay on every wire, so no loop is "
                     "solved")
    elif p.loops:
        lines.append(f"run ({stepping}) steps every unit, then moves the values: each "
                     "loop is iterated at the start time only, and one step late after")
    lines.append("schedule of one time point:")
    lines += [f"  {x}" for x in p.order_lines()]
    if p.string_columns:
        lines.append(f"String outputs (in strings.csv, not results.csv): "
                     f"{listing(p.string_columns)}")
    if p.unconnected:
        lines.append(f"unconnected inputs (keep their start values): {listing(p.unconnected)}")
    return lines


def validate(net: Network, fmu_dir: Optional[Path],
             algebraic_loops: str = "refuse") -> Tuple[List[str], str]:
    """``(warnings, verdict)``; a refusal raises the error ``run`` would raise.
    fmpy's own validation of each FMU is reported as warnings."""
    from fmpy.validation import validate_fmu
    warnings: List[str] = []
    with check_network(net, fmu_dir, algebraic_loops) as checked:
        p = checked.schedule
        for path in sorted({q.resolve() for q in checked.paths.values()}):
            shown = checked.cache.shown.get(path, str(path))
            try:
                problems = validate_fmu(str(path))
            except Exception as exc:  # noqa: BLE001 - fmpy's validation is advice only
                problems = [f"fmpy could not validate it ({type(exc).__name__}: {exc})"]
            warnings += [f"{shown}: fmpy: {pr}" for pr in problems]
    if p.unconnected:
        n = len(p.unconnected)
        what = ("1 input is not connected (it keeps its start value)" if n == 1 else
                f"{n} inputs are not connected (they keep their start values)")
        warnings.append(f"{what}: {listing(p.unconnected)}")
    return warnings, (f"valid ({len(net.blocks)} blocks, {len(net.connections)} wires, "
                      f"feed-through order {feed_through_order(p)})")
