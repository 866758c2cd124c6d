"""The schedule of a network: pure data, computed once before a run, no FMI calls.

The dependency graph has *variables* as nodes: a wire joins an output to an input, and
inside a unit an output depends on the inputs its ModelStructure lists (the inputs it
reflects at the same time point). Each output gets a *phase*: 0 when it depends on no
wired input, else one more than the latest phase of the outputs wired to the inputs
it depends on. At each time point the zero-delay master goes through the phases in
order; in a phase it visits each unit with outputs of that phase, sets the inputs
those outputs depend on (their sources are read by then) and reads the outputs. A unit
is visited as often as its outputs' phases differ; the inputs no output depends on are
set just before ``fmi2DoStep``. A strongly connected set of variables is an algebraic
loop, reported with its wires, or iterated alone (``algebraic_loops="iterate"``).

Every walk of the graph is iterative, so a network of any size fits the stack.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple, Union

from ..errors import NetworkError
from ..fmi.model import NUMERIC, Interface, coerce_value, wire_compatible
from ..networks.network import Network, split_ref

__all__ = ["Visit", "Loop", "Schedule", "plan", "strongly_connected"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Visit:
    """Set ``sets`` (inputs) of ``unit``, then read ``gets`` (outputs)."""

    unit: str
    sets: Tuple[str, ...]
    gets: Tuple[str, ...]


@dataclass(frozen=True)
class Loop:
    """An algebraic loop: its visits are swept until the outputs settle."""

    visits: Tuple[Visit, ...]
    wires: str

    @property
    def units(self) -> List[str]:
        return list(dict.fromkeys(v.unit for v in self.visits))


@dataclass
class Schedule:
    """Everything resolved once, before the loop."""

    names: List[str]                                  # instances, declaration order
    interfaces: Dict[str, Interface]
    columns: List[str]                                # numeric outputs "inst.var"
    string_columns: List[str]                         # String outputs "inst.var"
    sources: Dict[Tuple[str, str], Tuple[str, str]]   # (inst, input) -> (inst, output)
    phases: List[List[Union[Visit, Loop]]]            # zero-delay order at each t_k
    late: Dict[str, Tuple[str, ...]]                  # inputs set before fmi2DoStep
    unconnected: List[str]
    parameters: Dict[str, Dict[str, object]]          # typed values per instance
    loops: List[Loop] = field(default_factory=list)
    #: (inst, input) -> (factor, offset) of the wires that transform a Real value
    transforms: Dict[Tuple[str, str], Tuple[float, float]] = field(default_factory=dict)
    #: inst -> (signals, inputs) set from a table of time points (fmpy's input file,
    #: ``Network.input_signals``), not from wires
    tables: Dict[str, Tuple[object, Tuple[str, ...]]] = field(default_factory=dict)

    @property
    def outputs(self) -> Dict[str, List[str]]:
        return {n: list(self.interfaces[n].outputs) for n in self.names}

    @property
    def ft_order(self) -> List[List[str]]:
        """Units visited after phase 0, in order (a loop as one group)."""
        out = []
        for phase in self.phases[1:]:
            for item in phase:
                group = item.units if isinstance(item, Loop) else [item.unit]
                if group not in out:
                    out.append(group)
        return out

    @property
    def static_units(self) -> List[str]:
        """Units read only in phase 0 (no output reflects a wired input)."""
        later = {u for g in self.ft_order for u in g}
        return [n for n in self.names if n not in later]

    def connected_inputs(self, unit: str) -> List[str]:
        return [i for i in self.interfaces[unit].inputs if (unit, i) in self.sources]

    def describe(self) -> str:
        """The units visited after phase 0, in order (a loop as ``{a, b}``)."""
        parts = ["{" + ", ".join(g) + "}" if len(g) > 1 else g[0] for g in self.ft_order]
        if len(parts) > 12:                  # a long chain: its ends and its length
            parts = parts[:5] + [f"... ({len(parts) - 10} more)"] + parts[-5:]
        return " -> ".join(parts) or "(no feed-through blocks)"

    def order_lines(self) -> List[str]:
        """The schedule of one time point, one line per visit, for ``info``."""
        lines = []
        for k, phase in enumerate(self.phases):
            for item in phase:
                visits = item.visits if isinstance(item, Loop) else (item,)
                tag = " (algebraic loop, iterated)" if isinstance(item, Loop) else ""
                for v in visits:
                    sets = f"set {', '.join(v.sets)}; " if v.sets else ""
                    lines.append(f"phase {k}: {v.unit}: {sets}get {', '.join(v.gets)}{tag}")
        for n in self.names:
            if self.late[n]:
                lines.append(f"before the step: {n}: set {', '.join(self.late[n])}")
        return lines


def strongly_connected(n: int, succ: Sequence[Sequence[int]]) -> List[List[int]]:
    """Tarjan's strongly connected components of nodes ``0..n-1``, iteratively;
    returned in topological order (a component before those it reaches)."""
    index = [-1] * n
    low = [0] * n
    on = [False] * n
    stack: List[int] = []
    out: List[List[int]] = []
    counter = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        work = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on[root] = True
        while work:
            v, i = work[-1]
            edges = succ[v]
            if i < len(edges):
                work[-1] = (v, i + 1)
                w = edges[i]
                if index[w] < 0:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on[w] = True
                    work.append((w, 0))
                elif on[w] and index[w] < low[v]:
                    low[v] = index[w]
                continue
            work.pop()
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on[w] = False
                    comp.append(w)
                    if w == v:
                        break
                out.append(sorted(comp))
    out.reverse()
    return out


def _check_wires(net: Network, interfaces: Dict[str, Interface]):
    sources: Dict[Tuple[str, str], Tuple[str, str]] = {}
    for n, c in enumerate(net.connections, 1):
        where = f"connection {n} ({c.src} -> {c.dst})"
        si, sv = split_ref(c.src, where)
        di, dv = split_ref(c.dst, where)
        s_itf, d_itf = interfaces[si], interfaces[di]
        if sv not in s_itf.outputs:
            what = "an input" if sv in s_itf.inputs else (
                "a parameter" if sv in s_itf.parameters else "not a variable")
            raise NetworkError(f"{where}: {c.src} is {what} of {net.blocks[si].fmu}; a wire "
                               f"starts at an output (outputs: "
                               f"{', '.join(s_itf.outputs) or 'none'})")
        if dv not in d_itf.inputs:
            what = "an output" if dv in d_itf.outputs else (
                "a parameter" if dv in d_itf.parameters else "not a variable")
            raise NetworkError(f"{where}: {c.dst} is {what} of {net.blocks[di].fmu}; a wire "
                               f"ends at an input (inputs: {', '.join(d_itf.inputs) or 'none'})")
        src, dst = s_itf.outputs[sv], d_itf.inputs[dv]
        if not wire_compatible(src, dst):
            raise NetworkError(f"{where}: {c.src} is {src.type} and {c.dst} is {dst.type}; a "
                               "wire joins variables of one type (Enumeration and Integer "
                               "also join); convert in a block between them")
        if c.transformed and not (src.type == dst.type == "Real"):
            raise NetworkError(f"{where}: a linear transformation (factor {c.factor!r}, "
                               f"offset {c.offset!r}) needs two Real variables; {c.src} is "
                               f"{src.type} and {c.dst} is {dst.type}")
        sources[(di, dv)] = (si, sv)
    return sources


def _parameters(net: Network, interfaces: Dict[str, Interface]):
    typed: Dict[str, Dict[str, object]] = {}
    source = getattr(net, "source", None)
    at = f"{source}: " if source is not None else ""
    for name, b in net.blocks.items():
        itf = interfaces[name]
        typed[name] = {}
        for p, value in b.parameters.items():
            if p not in itf.parameters:
                raise NetworkError(
                    f"{at}block {name!r} ({b.fmu}): unknown parameter {p!r}; its parameters "
                    f"are {', '.join(itf.parameters) or 'none'}")
            typed[name][p] = coerce_value(itf.parameters[p], value,
                                          f"{at}block {name!r}: parameter {p!r}")
    return typed


def plan(net: Network, interfaces: Dict[str, Interface],
         algebraic_loops: str = "refuse", delayed: bool = False) -> Schedule:
    """Check names, types and causality; order the variables (see the module).
    ``delayed``: every unit steps on the values of the last exchange (Jacobi, as
    libcosim steps), so a loop of variables is no algebraic loop: it is planned (for
    ``info``), neither refused nor iterated."""
    net.check_structure()
    typed = _parameters(net, interfaces)
    sources = _check_wires(net, interfaces)
    names = list(net.blocks)
    columns, string_columns = [], []
    from ..files.csv import header_problem
    for n in names:
        for o, var in interfaces[n].outputs.items():
            problem = header_problem(f"{n}.{o}")
            if problem:
                raise NetworkError(
                    f"block {n!r} ({net.blocks[n].fmu}): output {o!r} has {problem} in "
                    "its name, which would not read back from results.csv (fmpy's "
                    "read_csv splits the header at commas); refusing it")
            (columns if var.type in NUMERIC else string_columns).append(f"{n}.{o}")

    # A unit outside every loop of units is one node for all its outputs: visited
    # once per time point, as few FMI calls as its outputs allow. Only the units on a
    # loop of units get a node per output, so that a loop of units that is not a loop
    # of variables (A.y1 -> B.u1, B.y1 -> A.u2, A.y1 not depending on u2) is no loop.
    index = {n: k for k, n in enumerate(names)}
    unit_succ: List[List[int]] = [[] for _ in names]
    for (di, dv), (si, _) in sources.items():
        if dv in interfaces[di].ft_inputs():
            unit_succ[index[si]].append(index[di])
    split = set()
    for comp in strongly_connected(len(names), unit_succ):
        if len(comp) > 1 or comp[0] in unit_succ[comp[0]]:
            split.update(names[k] for k in comp)

    node: Dict[Tuple[str, str, str], int] = {}
    keys: List[Tuple[str, str, str]] = []

    def add(key) -> int:
        node[key] = len(keys)
        keys.append(key)
        return node[key]

    for n in names:
        if n in split:
            for o in interfaces[n].outputs:
                add(("o", n, o))
        elif interfaces[n].outputs:
            add(("u", n, ""))
        for i in interfaces[n].inputs:
            if (n, i) in sources:
                add(("i", n, i))

    def onode(n: str, o: str) -> int:
        return node[("o", n, o)] if n in split else node[("u", n, "")]

    succ: List[List[int]] = [[] for _ in keys]
    pred: List[List[Tuple[int, int]]] = [[] for _ in keys]     # (node, weight)
    for (di, dv), (si, sv) in sources.items():
        a, b = onode(si, sv), node[("i", di, dv)]
        succ[a].append(b)
        pred[b].append((a, 1))
    for n in names:
        for o, deps in interfaces[n].depends.items():
            b = onode(n, o)
            for i in deps:
                a = node.get(("i", n, i))
                if a is not None and b not in succ[a]:
                    succ[a].append(b)
                    pred[b].append((a, 0))
    comps = strongly_connected(len(keys), succ)
    comp_of = [0] * len(keys)
    for c, comp in enumerate(comps):
        for v in comp:
            comp_of[v] = c
    level = [0] * len(keys)
    loops_found: List[Tuple[List[int], str]] = []
    for c, comp in enumerate(comps):
        inside = set(comp)
        lv = 0
        for v in comp:
            for p, w in pred[v]:
                if p not in inside:
                    lv = max(lv, level[p] + w)
        for v in comp:
            level[v] = lv
        if len(comp) > 1 or comp[0] in succ[comp[0]]:
            loops_found.append((comp, _cycle_text(comp, succ, keys)))
    for comp, wires in loops_found:
        if delayed:
            continue
        if algebraic_loops != "iterate":
            raise NetworkError(_loop_refusal(comp, wires, keys, interfaces))
        log.info("algebraic loop %s: solved by fixed-point iteration", wires)

    in_loop = {v: k for k, (comp, _) in enumerate(loops_found) for v in comp}
    n_phases = 1 + max((level[onode(n, o)] for n in names
                        for o in interfaces[n].outputs), default=0)
    done_sets = {n: set() for n in names}

    def visit_of(n: str, outs: List[str]) -> Visit:
        itf = interfaces[n]
        need = {i for o in outs for i in itf.depends.get(o, ())
                if (n, i) in sources and i not in done_sets[n]}
        sets = tuple(i for i in itf.inputs if i in need)
        done_sets[n].update(sets)
        return Visit(n, sets, tuple(outs))

    # outputs by phase, then by unit (declaration order kept); loops by phase
    plain: List[Dict[str, List[str]]] = [{} for _ in range(n_phases)]
    looped: List[Dict[int, Dict[str, List[str]]]] = [{} for _ in range(n_phases)]
    for n in names:
        for o in interfaces[n].outputs:
            v = onode(n, o)
            if v in in_loop:
                looped[level[v]].setdefault(in_loop[v], {}).setdefault(n, []).append(o)
            else:
                plain[level[v]].setdefault(n, []).append(o)
    phases: List[List[Union[Visit, Loop]]] = []
    loops: List[Loop] = []
    for k in range(n_phases):
        phase: List[Union[Visit, Loop]] = []
        # loops first: a plain output of this phase may depend on a loop's input
        for li in sorted(looped[k]):
            lp = Loop(tuple(visit_of(n, outs) for n, outs in looped[k][li].items()),
                      loops_found[li][1])
            loops.append(lp)
            phase.append(lp)
        for n, outs in plain[k].items():
            phase.append(visit_of(n, outs))
        phases.append(phase)
    late = {n: tuple(i for i in interfaces[n].inputs
                     if (n, i) in sources and i not in done_sets[n]) for n in names}
    tables = _tables(net, interfaces, sources)
    unconnected = [f"{n}.{i}" for n in names for i in interfaces[n].inputs
                   if (n, i) not in sources and i not in tables.get(n, ((), ()))[1]]
    transforms = {split_ref(c.dst, "connection"): (c.factor, c.offset)
                  for c in net.connections if c.transformed}
    return Schedule(names, interfaces, columns, string_columns, sources, phases, late,
                    unconnected, typed, loops, transforms, tables)


def _loop_refusal(comp: List[int], wires: str, keys, interfaces) -> str:
    """Why a loop is refused, and the ways out. Where its units declare no output
    dependencies (FMI: then every output depends on every input), the loop may be
    only assumed: libcosim steps such a system with one step of delay."""
    units = list(dict.fromkeys(keys[v][1] for v in comp))
    assumed = [u for u in units if interfaces[u].assumed
               and any(keys[v][1] == u and (keys[v][0] == "u" or keys[v][2] in
                                            interfaces[u].assumed) for v in comp)]
    if assumed:
        return (f"algebraic loop: {wires}. {', '.join(assumed)} "
                f"{'declares' if len(assumed) == 1 else 'declare'} no output dependencies, "
                "so by FMI every output depends on every input at the same time point; "
                "pass --stepping jacobi (every unit steps on the values of the last "
                "exchange, as libcosim does) or --algebraic-loops iterate (fixed-point "
                "iteration of these variables)")
    return (f"algebraic loop: {wires}. Each output on it depends on its unit's input "
            "at the same time point; break the loop (a block with a delay) or pass "
            "--algebraic-loops iterate for fixed-point iteration of these variables")


def _tables(net: Network, interfaces: Dict[str, Interface], sources):
    """The inputs each instance takes from its table (``Network.input_signals``):
    inputs of the unit that no wire drives."""
    out = {}
    for name, signals in net.input_signals.items():
        if name not in interfaces:
            raise NetworkError(f"input signals for {name!r}: no such instance")
        cols = tuple(signals.dtype.names[1:])
        for col in cols:
            if col not in interfaces[name].inputs:
                raise NetworkError(f"input signals of {name!r}: {col!r} is not an input")
            if (name, col) in sources:
                raise NetworkError(f"input signals of {name!r}: {name}.{col} also has a "
                                   "wire; an input takes one source")
        out[name] = (signals, cols)
    return out


def _cycle_text(comp: List[int], succ, keys) -> str:
    """The wires of one cycle through the component, from its first output."""
    inside = set(comp)
    start = min((v for v in comp if keys[v][0] == "o"), default=comp[0])
    path, seen = [start], {start: 0}
    v = start
    while True:
        v = next(w for w in succ[v] if w in inside)
        if v in seen:
            path = path[seen[v]:] + [v]
            break
        seen[v] = len(path)
        path.append(v)
    wires = []
    for a, b in zip(path, path[1:]):
        if keys[a][0] == "o" and keys[b][0] == "i":
            wires.append(f"{keys[a][1]}.{keys[a][2]} -> {keys[b][1]}.{keys[b][2]}")
    return ", ".join(wires)
