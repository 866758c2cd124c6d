"""The Open Simulation Platform's system structure, ``OspSystemStructure.xml``, read as
libcosim's ``osp_config_parser`` reads it, into a network.

=============================  ==========================================================
``<StartTime>``, ``<EndTime>``  the experiment's start and stop (no EndTime: the
                               caller's stop, else start + 1 s, said in one line)
``<BaseStepSize>``             the step (none: libcosim's 0.1 s, said in one line)
``<Algorithm>``                ``fixedStep`` (libcosim's default): the network's stepping
                               is ``jacobi``, libcosim's, and its loops are run
                               (``--algebraic-loops iterate``: libcosim never refuses
                               one); ``ecco`` (its adaptive step) is refused, naming
                               ``fixedStep``
``<Simulator>``                a block; ``source`` relative to the file (``proxyfmu://``
                               refused); a ``stepSize`` other than the base step refused
                               (multi-rate stepping is not run here)
``<InitialValue>``             a parameter, of type Real, Integer, Boolean or String
``<VariableConnection>``       a wire, from whichever end the FMU declares an output
                               (or a calculated parameter), as libcosim connects it
``<VariableGroupConnection>``  the groups of ``<modelName>_OspModelDescription.xml``
                               (beside the FMU, else beside this file), flattened into
                               wires: their nested groups pair by pair, then their
                               variables in order, as libcosim does
``<Functions>``, signals       refused in one line
=============================  ==========================================================
"""
from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from ..errors import NetworkError
from .network import Experiment, Network
from .ssp import read_xml_file

__all__ = ["OSP_FILE", "is_osp", "load_osp"]

log = logging.getLogger(__name__)

OSP_FILE = "OspSystemStructure.xml"
#: libcosim's default base step when a structure gives none [s]
LIBCOSIM_STEP = 0.1
_TYPES = ("Real", "Integer", "Boolean", "String")


def is_osp(path: Path) -> bool:
    """A file whose name says it is an OSP system structure, or a folder holding one."""
    path = Path(path)
    if path.is_dir():
        return (path / OSP_FILE).is_file()
    return path.suffix.lower() == ".xml" and path.name.startswith("OspSystemStructure")


def _local(tag) -> str:
    return tag.split("}", 1)[-1] if isinstance(tag, str) else ""


def _children(el: ET.Element, name: str) -> List[ET.Element]:
    """The child elements called ``name``, in any namespace (OSP files use a default
    namespace or none)."""
    return [c for c in el if _local(c.tag) == name]


def _child(el: ET.Element, name: str) -> Optional[ET.Element]:
    found = _children(el, name)
    return found[0] if found else None


def _read_xml(path: Path, where: str) -> ET.Element:
    return read_xml_file(path, where)[0]


def _number(el: Optional[ET.Element], what: str, where: str) -> Optional[float]:
    if el is None:
        return None
    try:
        value = float((el.text or "").strip())
    except ValueError:
        raise NetworkError(f"{where}: <{what}> {el.text!r} is not a number") from None
    if not math.isfinite(value):
        raise NetworkError(f"{where}: <{what}> {el.text!r} is not a finite number")
    return value


def _attribute(el: ET.Element, key: str, where: str) -> str:
    value = el.get(key)
    if value is None or not value.strip():
        raise NetworkError(f"{where}: <{_local(el.tag)}> needs the attribute {key!r}")
    return value


def load_osp(path: Path, stop: Optional[float] = None,
             step: Optional[float] = None) -> Network:
    """The network of the OSP system structure at ``path`` (a file, or a folder
    holding ``OspSystemStructure.xml``); ``stop`` and ``step`` are the caller's, used
    when the structure has no ``<EndTime>`` or no ``<BaseStepSize>``."""
    from ..fmi.units import FmuCache
    path = Path(path)
    if path.is_dir():
        path = path / OSP_FILE
    if not path.is_file():
        raise NetworkError(f"{path}: no such OSP system structure")
    where = str(path)
    root = _read_xml(path, where)
    if _local(root.tag) != "OspSystemStructure":
        raise NetworkError(f"{where}: the root element is <{_local(root.tag)}>, not "
                           "<OspSystemStructure>")
    name = path.parent.resolve().name if path.name == OSP_FILE else path.stem
    net = Network(name=name or "osp")
    net.experiment = _experiment(root, where, stop, step)
    algorithm = (_child(root, "Algorithm").text or "").strip() \
        if _child(root, "Algorithm") is not None else "fixedStep"
    if algorithm.lower() == "ecco":
        raise NetworkError(
            f"{where}: <Algorithm>ecco</Algorithm> (libcosim's adaptive step size) is not "
            "run here; write <Algorithm>fixedStep</Algorithm> to run it at the fixed "
            f"<BaseStepSize> of {net.experiment.step!r} s, as libcosim's fixedStep does")
    if algorithm.lower() != "fixedstep":
        raise NetworkError(f"{where}: <Algorithm>{algorithm}</Algorithm>: use fixedStep")
    # libcosim steps every unit, then transfers: a loop of feed-throughs is one step
    # late there like every wire, and settles at t_0 by iteration (libcosim iterates
    # its initialization once per simulator)
    net.stepping, net.algebraic_loops = "jacobi", "iterate"
    if _child(root, "Functions") is not None and len(_child(root, "Functions")):
        kinds = sorted({_local(f.tag) for f in _child(root, "Functions")})
        raise NetworkError(f"{where}: OSP functions ({', '.join(kinds)}) are not "
                           "supported; connect the simulators directly")
    simulators = _child(root, "Simulators")
    if simulators is None or not _children(simulators, "Simulator"):
        raise NetworkError(f"{where}: no <Simulators><Simulator>")
    cache = FmuCache()
    try:
        models = {}
        for sim in _children(simulators, "Simulator"):
            sname = _attribute(sim, "name", where)
            swhere = f"{where}: simulator {sname!r}"
            fmu = _source(sim, swhere, path.parent, net.experiment.step)
            net.add(sname, str(fmu), **_initial_values(sim, swhere))
            models[sname] = (fmu, cache.model_description(fmu))
        connections = _child(root, "Connections")
        for conn in (list(connections) if connections is not None else []):
            kind = _local(conn.tag)
            if kind == "VariableConnection":
                ends = [(_attribute(v, "simulator", where), _attribute(v, "name", where))
                        for v in _children(conn, "Variable")]
                pairs = [tuple(ends)] if len(ends) == 2 else None
                if pairs is None:
                    raise NetworkError(f"{where}: <VariableConnection> needs two <Variable>")
            elif kind == "VariableGroupConnection":
                pairs = _group_pairs(conn, models, path.parent, where)
            elif kind in ("SignalConnection", "SignalGroupConnection"):
                raise NetworkError(f"{where}: <{kind}> joins a function; OSP functions "
                                   "are not supported, connect the simulators directly")
            else:
                continue
            for a, b in pairs:
                _connect(net, models, a, b, where)
    finally:
        cache.close()
    net.check_structure()
    net.source = path
    net.base = path.resolve().parent
    return net


def _experiment(root: ET.Element, where: str, stop: Optional[float],
                given: Optional[float] = None) -> Experiment:
    start = _number(_child(root, "StartTime"), "StartTime", where) or 0.0
    step = _number(_child(root, "BaseStepSize"), "BaseStepSize", where)
    if step is None and given is not None:
        step = given                    # the user's --step: nothing to warn about
    elif step is None:
        step = LIBCOSIM_STEP
        log.warning("%s: no <BaseStepSize>; libcosim's %s s (give another with --step)",
                    where, step)
    end = _number(_child(root, "EndTime"), "EndTime", where)
    if end is None:
        end = stop
    if end is None:
        end = start + 1.0
        log.warning("%s: no <EndTime>; stopping at %s s (give the stop with --stop)",
                    where, end)
    return Experiment(start=start, stop=end, step=step)


def _source(sim: ET.Element, where: str, folder: Path, base_step: float) -> Path:
    source = _attribute(sim, "source", where)
    if source.startswith("proxyfmu://"):
        raise NetworkError(f"{where}: source {source!r}: proxyfmu (libcosim's FMU in a "
                           "separate process) is not supported; give the .fmu's path "
                           "(--isolate runs each FMU in a process of its own)")
    if "://" in source or source.startswith("file:"):
        raise NetworkError(f"{where}: source {source!r}: give a path relative to the "
                           "OspSystemStructure.xml")
    step = sim.get("stepSize")
    if step is not None:
        try:
            own = float(step)
        except ValueError:
            raise NetworkError(f"{where}: stepSize {step!r} is not a number") from None
        # libcosim counts time in nanoseconds: the same step is the same count
        if round(own * 1e9) != round(base_step * 1e9):
            raise NetworkError(
                f"{where}: stepSize={step} differs from <BaseStepSize> {base_step!r} s; "
                "multi-rate stepping is not supported yet: remove the stepSize or make "
                "it the base step")
    fmu = folder / source
    if not fmu.is_file():
        raise NetworkError(f"{where}: source {source!r}: no such file (resolved as {fmu})")
    return fmu


def _initial_values(sim: ET.Element, where: str) -> Dict[str, object]:
    out: Dict[str, object] = {}
    values = _child(sim, "InitialValues")
    for iv in (_children(values, "InitialValue") if values is not None else []):
        var = _attribute(iv, "variable", where)
        vwhere = f"{where}: initial value {var!r}"
        typed = [c for c in iv if _local(c.tag) in _TYPES]
        if len(typed) != 1:
            raise NetworkError(f"{vwhere}: give one of <Real>, <Integer>, <Boolean>, "
                               "<String>")
        el = typed[0]
        typ, text = _local(el.tag), el.get("value")
        if text is None:
            raise NetworkError(f"{vwhere}: <{typ}> needs the attribute 'value'")
        if typ == "Real":
            try:
                out[var] = float(text)
            except ValueError:
                raise NetworkError(f"{vwhere}: {text!r} is not a number") from None
        elif typ == "Integer":
            try:
                out[var] = int(text)
            except ValueError:
                raise NetworkError(f"{vwhere}: {text!r} is not an integer") from None
        elif typ == "Boolean":
            if text.strip().lower() not in ("true", "false", "1", "0"):
                raise NetworkError(f"{vwhere}: {text!r} is not a boolean")
            out[var] = text.strip().lower() in ("true", "1")
        else:
            out[var] = text
    return out


def _causality(models, sim: str, var: str, where: str) -> str:
    if sim not in models:
        raise NetworkError(f"{where}: unknown simulator {sim!r}; the simulators are "
                           f"{', '.join(models)}")
    for v in models[sim][1].modelVariables:
        if v.name == var:
            return v.causality
    raise NetworkError(f"{where}: simulator {sim!r} has no variable {var!r}")


def _connect(net: Network, models, a: Tuple[str, str], b: Tuple[str, str],
             where: str) -> None:
    """The wire between ``a`` and ``b``, from ``a`` if it is an output (or a
    calculated parameter), else from ``b``: libcosim's ``connect_variables``."""
    cw = f"{where}: connection {a[0]}.{a[1]} - {b[0]}.{b[1]}"
    causality = _causality(models, *a, cw)
    _causality(models, *b, cw)
    src, dst = (a, b) if causality in ("output", "calculatedParameter") else (b, a)
    net.connect(f"{src[0]}.{src[1]}", f"{dst[0]}.{dst[1]}")


# -- variable groups -------------------------------------------------------------------
class _Group:
    def __init__(self, el: ET.Element) -> None:
        self.name = el.get("name", "")
        self.variables = [c.get("ref", "") for c in el if _local(c.tag) == "Variable"]
        self.groups = [_Group(c) for c in el if _local(c.tag) != "Variable"]


def _groups_of(sim: str, models, folder: Path, where: str) -> Dict[str, _Group]:
    """The top-level variable groups of a simulator's OspModelDescription."""
    fmu, md = models[sim]
    file = f"{md.modelName}_OspModelDescription.xml"
    for candidate in (Path(fmu).parent / file, folder / file):
        if candidate.is_file():
            root = _read_xml(candidate, where)
            groups = _child(root, "VariableGroups")
            return {g.name: g for g in map(_Group, list(groups) if groups is not None else [])}
    raise NetworkError(f"{where}: simulator {sim!r}: no {file} beside its FMU or this file, "
                       "which a <VariableGroupConnection> needs")


def _find(groups: Dict[str, _Group], name: str) -> Optional[_Group]:
    """The group ``name``: at the top, else nested (libcosim's search)."""
    if name in groups:
        return groups[name]
    for g in groups.values():
        found = _find({n.name: n for n in g.groups}, name)
        if found is not None:
            return found
    return None


def _group_pairs(conn: ET.Element, models, folder: Path, where: str):
    ends = [(_attribute(v, "simulator", where), _attribute(v, "name", where))
            for v in _children(conn, "VariableGroup")]
    if len(ends) != 2:
        raise NetworkError(f"{where}: <VariableGroupConnection> needs two <VariableGroup>")
    found = []
    for sim, gname in ends:
        if sim not in models:
            raise NetworkError(f"{where}: unknown simulator {sim!r}; the simulators are "
                               f"{', '.join(models)}")
        g = _find(_groups_of(sim, models, folder, where), gname)
        if g is None:
            raise NetworkError(f"{where}: simulator {sim!r} has no variable group {gname!r}")
        found.append(g)
    pairs: List[Tuple[Tuple[str, str], Tuple[str, str]]] = []

    def flatten(ga: _Group, gb: _Group) -> None:
        gw = f"{where}: groups {ends[0][0]}:{ga.name} and {ends[1][0]}:{gb.name}"
        if len(ga.groups) != len(gb.groups) or len(ga.variables) != len(gb.variables):
            raise NetworkError(f"{gw} differ in size ({len(ga.groups)} groups, "
                               f"{len(ga.variables)} variables against {len(gb.groups)}, "
                               f"{len(gb.variables)})")
        for a, b in zip(ga.groups, gb.groups):
            flatten(a, b)
        pairs.extend(((ends[0][0], a), (ends[1][0], b))
                     for a, b in zip(ga.variables, gb.variables))

    flatten(*found)
    return pairs
