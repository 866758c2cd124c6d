"""SSP 1.0: a network as ``SystemStructure.ssd`` plus its FMUs under ``resources/``.

What we write is the standard form, read by libcosim and by fmpy's ``simulate_ssp``:

* the literal prefixes ``ssd:``, ``ssc:``, ``ssv:``, ``osp:`` (libcosim matches the
  prefixes, not the namespaces);
* every connector with its type (``ssc:Real``). Each component declares all its
  outputs, and the inputs that are wired: fmpy 0.3.32 crashes on a declared input
  without a wire, and libcosim refuses a wire to an undeclared connector;
* parameters inline, one ``ssv:ParameterSet`` per component, with names relative to the
  component (``d``, not ``i.d``), as the standard and libcosim read them;
* the step as an ``osp:FixedStepAlgorithm`` annotation of ``ssd:DefaultExperiment``;
* each annotation of the network (``Network.annotations``; the formation layer's
  ``[formation]``) as an ``ssc:Annotation`` of the system in its layer's type and
  namespace, which other tools ignore; the layer's ``Annotation`` writes and reads
  its content.

fmpy applies a parameter only when its name carries the component's name as a prefix,
and it matches that prefix without a dot boundary (component ``i`` would take
``i_ctrl.k1``). ``fmpy_parameter_set`` gives fmpy the set it needs.

Every FMI 2.0 type is written: connectors as ``ssc:Real``, ``ssc:Integer``,
``ssc:Boolean``, ``ssc:String`` or ``ssc:Enumeration name="..."`` with the enumeration
defined under ``ssd:Enumerations``; parameters in their own type.

Reading is for files from others: the archive is opened with the checks of
``orchestrator.fmi.archive`` (no ``..``, absolute paths or links, size limits), each
member read and parsed once with a bound on the bytes parsed in all, the XML with
defusedxml (no DTD, no entities), and each component's FMU stays inside the archive
until a run extracts it into its temporary folder (``"net.ssp!resources/X.fmu"``).
"""
from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path, PurePosixPath
from typing import Dict, List, Optional, Tuple

from ..errors import NetworkError, OutputExistsError
from ..files.atomic import atomic_path, write_bytes
from ..fmi.archive import (MAX_PARSED_BYTES, MAX_XML_BYTES, SSP_MEMBER_SEP, ArchiveReader,
                           check_members, open_archive, outside_archive, parse_xml,
                           split_member)
from ..running.checks import check_network
from .network import Experiment, Network, annotation_kind, annotation_names

__all__ = ["export_ssp", "load_ssp", "load_ssd", "load_system", "fmpy_parameter_set", "NS", "SSP_MEMBER_SEP",
           "split_member"]

log = logging.getLogger(__name__)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_TYPE = "com.opensimulationplatform"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_NAME = "SystemStructure.ssd"
#: the one parameter set of a system we write, as libcosim's own files name it: a host
#: that applies a set chosen by name applies every component's values
PARAMETER_SET = "initialValues"
#: how the network is meant to be run (``--stepping``, ``--algebraic-loops``), in an
#: annotation of ssd:DefaultExperiment that other tools ignore
RUN_TYPE = "org.formation-cosim.run"
RUN_NS = {**NS, "fc": "urn:formation-cosim:ssp:1"}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")

for _prefix, _uri in RUN_NS.items():
    ET.register_namespace(_prefix, _uri)


def _q(tag: str, ns: Dict[str, str] = NS) -> str:
    prefix, local = tag.split(":")
    return f"{{{ns[prefix]}}}{local}"


def _annotation_ns(kind) -> Dict[str, str]:
    """The namespaces an annotation's content may use: its own besides SSP's."""
    prefix, uri = kind.ssp_namespace
    if not prefix:
        return NS
    ET.register_namespace(prefix, uri)
    return {**NS, prefix: uri}


def _num(x: float) -> str:
    """``repr`` keeps every bit of a double, so a round trip is exact."""
    return repr(float(x))


# -- writing ---------------------------------------------------------------------------
def export_ssp(net: Network, out: Path, fmu_dir: Optional[Path] = None,
               force: bool = False, unpacked: bool = False) -> Path:
    """Write ``net`` as an SSP archive at ``out``; return the path. With ``unpacked``,
    ``out`` is a folder that gets the archive's members as files
    (``SystemStructure.ssd``, ``resources/*.fmu``): the form libcosim and other SSP
    tools also read.

    The network gets the checks ``run`` makes (every FMU checked and instantiated
    once, names, types, causality, parameters, algebraic loops), so an archive that
    would not run is never written. Each file appears complete or not at all.
    """
    out = Path(out)
    if unpacked:
        if out.exists() and not out.is_dir():
            raise NetworkError(f"{out}: is a file; --unpacked writes a folder")
        if out.is_dir() and any(out.iterdir()) and not force:
            raise OutputExistsError(f"{out}: the folder is not empty; pass --force to "
                                    "write into it")
    else:
        if out.suffix.lower() != ".ssp":
            raise NetworkError(f"{out}: an SSP file must end in .ssp")
        if out.is_dir():
            raise NetworkError(f"{out}: is a folder; give the path of the .ssp file to write")
        if out.exists() and not force:
            raise OutputExistsError(f"{out}: the file exists; pass --force to overwrite it")
    with check_network(net, fmu_dir, net.algebraic_loops or "refuse") as checked:
        paths, sched = checked.paths, checked.schedule
        members = _resource_names(paths)
        root = _ssd_tree(net, sched, members)
        xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
        # one member per file, however many instances and spellings of it
        files = {members[n]: paths[n] for n in paths}
        if unpacked:
            for member in sorted(files):
                target = out / member
                target.parent.mkdir(parents=True, exist_ok=True)
                write_bytes(target, Path(files[member]).read_bytes())
            write_bytes(out / SSD_NAME, xml)      # last: the folder is whole once it is there
            return out
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, xml)
            for member in sorted(files):
                z.write(files[member], member, compress_type=zipfile.ZIP_STORED)
    return out


def _resource_names(paths: Dict[str, Path]) -> Dict[str, str]:
    """``resources/<stem>.fmu`` per instance; one member per distinct file."""
    by_file: Dict[Path, str] = {}
    used = set()
    out = {}
    for name, path in paths.items():
        key = Path(path).resolve()
        if key not in by_file:
            stem, n = Path(path).stem, 1
            member = f"resources/{stem}.fmu"
            while member in used:
                n += 1
                member = f"resources/{stem}_{n}.fmu"
            used.add(member)
            by_file[key] = member
        out[name] = by_file[key]
    return out


def _connector_type(parent: ET.Element, var) -> None:
    """``ssc:Real``, ``ssc:Integer``, ``ssc:Boolean`` or ``ssc:String``; an
    Enumeration as ``ssc:Integer`` (its value), which libcosim and fmpy take (libcosim
    aborts on ``ssc:Enumeration``)."""
    ET.SubElement(parent, _q(f"ssc:{'Integer' if var.type == 'Enumeration' else var.type}"))


def _parameter_value(p: ET.Element, var, value) -> None:
    if var.type == "Real":
        ET.SubElement(p, _q("ssv:Real"), {"value": _num(value)})
    elif var.type == "Boolean":
        ET.SubElement(p, _q("ssv:Boolean"), {"value": "true" if value else "false"})
    elif var.type in ("Integer", "Enumeration"):       # an Enumeration by its value
        ET.SubElement(p, _q("ssv:Integer"), {"value": str(int(value))})
    else:
        ET.SubElement(p, _q("ssv:String"), {"value": str(value)})


def _connectors(name: str, itf, wired: set) -> List[tuple]:
    """``(variable, kind)`` of the connectors a component declares: the wired inputs
    and the outputs, less the unwired String outputs (fmpy cannot read a String
    connector; a wired one stays)."""
    conns = [(itf.inputs[v], "input") for v in itf.inputs if f"{name}.{v}" in wired]
    conns += [(itf.outputs[v], "output") for v in itf.outputs
              if itf.outputs[v].type != "String" or f"{name}.{v}" in wired]
    return conns


def _ssd_tree(net: Network, sched, members) -> ET.Element:
    wired = {c.dst for c in net.connections} | {c.src for c in net.connections}
    root = ET.Element(_q("ssd:SystemStructureDescription"),
                      {"name": net.name, "version": "1.0"})
    system = ET.SubElement(root, _q("ssd:System"), {"name": net.name})
    elements = ET.SubElement(system, _q("ssd:Elements"))
    left_out = []
    for name, b in net.blocks.items():
        comp = ET.SubElement(elements, _q("ssd:Component"),
                             {"name": name, "type": FMU_TYPE, "source": members[name]})
        itf = sched.interfaces[name]
        conns = _connectors(name, itf, wired)
        left_out += [f"{name}.{v}" for v in itf.outputs
                     if (itf.outputs[v], "output") not in conns]
        if conns:
            cs = ET.SubElement(comp, _q("ssd:Connectors"))
            for var, kind in conns:
                c = ET.SubElement(cs, _q("ssd:Connector"), {"name": var.name, "kind": kind})
                _connector_type(c, var)
        if b.parameters:
            binds = ET.SubElement(comp, _q("ssd:ParameterBindings"))
            bind = ET.SubElement(binds, _q("ssd:ParameterBinding"))
            values = ET.SubElement(bind, _q("ssd:ParameterValues"))
            pset = ET.SubElement(values, _q("ssv:ParameterSet"),
                                 {"version": "1.0", "name": PARAMETER_SET})
            params = ET.SubElement(pset, _q("ssv:Parameters"))
            for pname, value in sched.parameters[name].items():
                p = ET.SubElement(params, _q("ssv:Parameter"), {"name": pname})
                _parameter_value(p, itf.parameters[pname], value)
    if left_out:
        log.warning("%s: unwired String outputs are not SSP connectors (fmpy's "
                    "simulate_ssp cannot read them): %s", net.name, ", ".join(left_out))
    if net.connections:
        cons = ET.SubElement(system, _q("ssd:Connections"))
        for c in net.connections:
            si, sv = c.src.split(".", 1)
            di, dv = c.dst.split(".", 1)
            con = ET.SubElement(cons, _q("ssd:Connection"), {
                "startElement": si, "startConnector": sv,
                "endElement": di, "endConnector": dv})
            if c.transformed:
                ET.SubElement(con, _q("ssc:LinearTransformation"),
                              {"factor": _num(c.factor), "offset": _num(c.offset)})
    if net.annotations:
        anns = ET.SubElement(system, _q("ssd:Annotations"))
        for name, value in net.annotations.items():
            kind = annotation_kind(name)
            ns = _annotation_ns(kind)
            ann = ET.SubElement(anns, _q("ssc:Annotation"), {"type": kind.ssp_type})
            kind.to_ssp(ann, value, lambda tag: _q(tag, ns))
    e = net.experiment
    exp = ET.SubElement(root, _q("ssd:DefaultExperiment"),
                        {"startTime": _num(e.start), "stopTime": _num(e.stop)})
    anns = ET.SubElement(exp, _q("ssd:Annotations"))
    ann = ET.SubElement(anns, _q("ssc:Annotation"), {"type": OSP_TYPE})
    ET.SubElement(ET.SubElement(ann, _q("osp:Algorithm")), _q("osp:FixedStepAlgorithm"),
                  {"baseStepSize": _num(e.step)})
    run = {k: v for k, v in (("stepping", net.stepping),
                             ("algebraicLoops", net.algebraic_loops)) if v}
    if run:
        ann = ET.SubElement(anns, _q("ssc:Annotation"), {"type": RUN_TYPE})
        ET.SubElement(ann, _q("fc:Run", RUN_NS), run)
    return root


# -- reading ---------------------------------------------------------------------------
def _check_member_name(member: str, where: str) -> str:
    if outside_archive(member) or ":" in member:
        raise NetworkError(f"{where}: {member!r} is not a path inside the archive; "
                           "an SSP refers to its FMUs as resources/NAME.fmu")
    return str(PurePosixPath(member.replace("\\", "/")))


def attribute(el: ET.Element, key: str, where: str) -> str:
    """The attribute ``key`` of ``el``, refused when absent or blank."""
    value = el.get(key)
    if value is None or not value.strip():
        raise NetworkError(f"{where}: <{_local(el.tag)}> needs the attribute {key!r}")
    return value


def _local(tag) -> str:
    return tag.split("}", 1)[-1] if isinstance(tag, str) else str(tag)


def _float(text: str, where: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise NetworkError(f"{where}: {text!r} is not a number") from None


class _InArchive:
    """The files an ``.ssp`` archive's SSD names: members of the archive, each read
    and parsed once (``ArchiveReader``); a component's FMU stays inside the archive
    (``"net.ssp!resources/X.fmu"``) until a run extracts it."""

    def __init__(self, path: Path, z: zipfile.ZipFile) -> None:
        self.path, self.where = path, f"{path}!{SSD_NAME}"
        self.reader, self.members = ArchiveReader(z, path), set(z.namelist())
        self.base = path.resolve().parent

    def ssd(self) -> ET.Element:
        return self.reader.xml(SSD_NAME, str(self.path))

    def xml(self, source: str, where: str) -> Tuple[ET.Element, str]:
        member = _check_member_name(source, where)
        return self.reader.xml(member, where), f"{self.path}!{member}"

    def fmu(self, source: str, where: str) -> str:
        member = _check_member_name(source, where)
        if member not in self.members:
            raise NetworkError(f"{where}: source {member!r} is not in the archive")
        return f"{self.path}{SSP_MEMBER_SEP}{member}"


class _InFolder:
    """The files a bare ``.ssd`` names (an unpacked SSP is one in its folder): paths
    relative to the SSD's folder, as libcosim reads them, ``../`` included (the SSD is
    the user's own file, as a network ``.toml`` is). Each XML file is read once, with
    the archive's bounds on its size and on the bytes parsed in all."""

    def __init__(self, ssd: Path) -> None:
        self.path, self.where = ssd, str(ssd)
        self.base = ssd.resolve().parent
        self.budget = MAX_PARSED_BYTES
        self._xml: Dict[Path, ET.Element] = {}

    def _file(self, source: str, where: str) -> Path:
        path = Path(source.replace("\\", "/"))
        if path.is_absolute() or ":" in source.split("/", 1)[0] or "\0" in source:
            raise NetworkError(f"{where}: {source!r} is not a path relative to the SSD's "
                               "folder")
        path = self.base / path
        if not path.is_file():
            raise NetworkError(f"{where}: {source!r}: no such file (resolved as {path})")
        return path

    def ssd(self) -> ET.Element:
        return self._parse(self.path, str(self.path))

    def xml(self, source: str, where: str) -> Tuple[ET.Element, str]:
        path = self._file(source, where)
        return self._parse(path, where), str(path)

    def _parse(self, path: Path, where: str) -> ET.Element:
        key = path.resolve()
        if key not in self._xml:
            self._xml[key], size = read_xml_file(path, where, self.budget)
            self.budget -= size
        return self._xml[key]

    def fmu(self, source: str, where: str) -> str:
        return str(self._file(source, where))


def read_xml_file(path: Path, where: str, limit: int = MAX_XML_BYTES
                  ) -> Tuple[ET.Element, int]:
    """``(root, bytes read)`` of an XML file from others (a bare SSD, an ``.ssv``, an
    OSP structure): at most ``limit`` bytes (and ``MAX_XML_BYTES``), parsed with the
    archive's defusedxml checks."""
    limit = min(limit, MAX_XML_BYTES)
    try:
        size = path.stat().st_size
        if size > limit:
            raise NetworkError(f"{where}: {path} is {size} bytes of XML, over the {limit} "
                               "bytes read from one system at most; refusing it")
        data = path.read_bytes()
    except OSError as exc:
        raise NetworkError(f"{where}: cannot read {path} ({exc.strerror or exc})") from None
    return parse_xml(data, str(path)), len(data)


def load_system(path: Path, step: Optional[float] = None) -> Network:
    """An SSP system in any of its forms: an ``.ssp`` archive, a bare ``.ssd`` (its
    files relative to it) or a folder holding ``SystemStructure.ssd`` (an unpacked
    SSP). ``step``: the caller's, for an SSD that gives none."""
    path = Path(path)
    if path.is_dir():
        if not (path / SSD_NAME).is_file():
            raise NetworkError(f"{path}: a folder without {SSD_NAME}, so not an unpacked "
                               "SSP")
        return load_ssd(path / SSD_NAME, step)
    if path.suffix.lower() == ".ssd":
        return load_ssd(path, step)
    return load_ssp(path, step)


def load_ssd(path: Path, step: Optional[float] = None) -> Network:
    """Read a bare SSD into a network whose FMUs are the files it names."""
    path = Path(path)
    if not path.is_file():
        raise NetworkError(f"{path}: no such SSD file")
    return _load_ssd(_InFolder(path), step)


def load_ssp(path: Path, step: Optional[float] = None) -> Network:
    """Read an SSP archive into a network whose blocks point into the archive."""
    path = Path(path)
    if not path.is_file():
        raise NetworkError(f"{path}: no such SSP file")
    with open_archive(path) as z:
        # we never unpack the whole archive, but refuse one that would be unsafe to
        check_members(z, path)
        return _load_ssd(_InArchive(path, z), step)


def _load_ssd(files, step: Optional[float] = None) -> Network:
    path, where = files.path, files.where
    root = files.ssd()
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise NetworkError(f"{where}: the root element is <{_local(root.tag)}>, not an SSP 1.0 "
                           "<ssd:SystemStructureDescription>")
    system = root.find("ssd:System", NS)
    if system is None:
        raise NetworkError(f"{where}: no <ssd:System>")
    stem = path.resolve().parent.name if path.name == SSD_NAME else path.stem
    net = Network(name=root.get("name") or system.get("name") or stem)
    comps, links = _flatten(system, files, where, ())
    if not comps:
        raise NetworkError(f"{where}: the system has no components")
    declared: Dict[str, Dict[str, str]] = {}
    for qual, el, params in comps:
        name = "_".join(qual)
        cwhere = f"{where}: component {'.'.join(qual)!r}"
        net.add(name, files.fmu(attribute(el, "source", cwhere), cwhere), **params)
        declared[name] = {c.get("name"): c.get("kind")
                          for c in el.findall("ssd:Connectors/ssd:Connector", NS)}
    for src, dst, factor, offset in _wires(links, declared, where):
        net.connect(src, dst, factor, offset)
    net.annotations = _annotations(system, where)
    net.experiment = _experiment(root, where, step)
    net.stepping, net.algebraic_loops = _run_annotation(root, where)
    net.check_structure()
    net.source = path
    net.base = files.base
    return net


def _flatten(system: ET.Element, files, where: str, path: Tuple[str, ...]):
    """``(components, links)`` of ``system`` and the systems nested in it:
    components as ``(qualified name, element, parameters)``, the parameters of the
    systems' own bindings (``"b.k"``, relative to the system) given to the component
    they name; links as pairs of connector ends ``(path, element, connector)``,
    ``element`` None for a system's own connector."""
    sw = where if not path else f"{where}: system {'.'.join(path)!r}"
    elements = system.find("ssd:Elements", NS)
    comps: List[tuple] = []
    links: List[tuple] = []
    subsystems = set()
    for el in (list(elements) if elements is not None else []):
        name = attribute(el, "name", sw)
        if el.tag == _q("ssd:System"):
            subsystems.add(name)
            inner, inner_links = _flatten(el, files, where, path + (name,))
            comps += inner
            links += inner_links
            continue
        cwhere = f"{where}: component {'.'.join(path + (name,))!r}"
        if el.tag != _q("ssd:Component"):
            raise NetworkError(f"{sw}: <ssd:{_local(el.tag)}> inside ssd:Elements is not "
                               "supported; only FMU components and systems")
        typ = el.get("type", FMU_TYPE)
        if typ != FMU_TYPE:
            raise NetworkError(f"{cwhere}: type {typ!r} is not supported; only FMUs "
                               f"({FMU_TYPE})")
        comps.append((path + (name,), el, _parameters(el, name, cwhere, files)))
    if path:
        _system_parameters(system, path, comps, files, sw)
    for n, c in enumerate(system.findall("ssd:Connections/ssd:Connection", NS), 1):
        cw = f"{sw}: connection {n}"
        ends = []
        for side in ("start", "end"):
            element = c.get(f"{side}Element")
            connector = attribute(c, f"{side}Connector", cw)
            if element in subsystems:           # a nested system's own connector
                ends.append((path + (element,), None, connector))
            else:
                ends.append((path, element, connector))
        shown = [".".join(x for x in (*e[0], e[1], e[2]) if x) for e in ends]
        links.append((ends[0], ends[1], cw, _transform(c, ends, f"{cw} ({shown[0]} -> "
                                                           f"{shown[1]})")))
    return comps, links


def _transform(c: ET.Element, ends, where: str) -> Tuple[float, float]:
    """``(factor, offset)`` of a connection's ``ssc:LinearTransformation`` (``(1, 0)``
    without one); other transformations are refused, and one on a system's own
    connector (it would have to follow the signal through the system)."""
    found = [t for t in c if _local(t.tag).endswith("Transformation")]
    if not found:
        return 1.0, 0.0
    t = found[0]
    if t.tag != _q("ssc:LinearTransformation"):
        uri = t.tag[1:].split("}", 1)[0] if t.tag.startswith("{") else ""
        prefix = next((p for p, u in NS.items() if u == uri), "")
        shown = f"{prefix}:{_local(t.tag)}" if prefix else _local(t.tag)
        raise NetworkError(f"{where}: <{shown}> on a connection is not supported; only "
                           "ssc:LinearTransformation on Real connectors")
    if any(e[1] is None for e in ends):
        raise NetworkError(f"{where}: a transformation on a system's own connector is not "
                           "supported; put it on a connection between components")
    return (_float(t.get("factor", "1"), f"{where}: factor"),
            _float(t.get("offset", "0"), f"{where}: offset"))


def _system_parameters(system, path, comps, files, where) -> None:
    """A nested system's parameter bindings, each to the component inside it whose
    name (relative to the system) prefixes the parameter's: ``b.k`` to ``b``."""
    values = _parameters(system, "", where, files)
    inside = {".".join(q[len(path):]): params for q, _, params in comps}
    for pname, value in values.items():
        owner = max((c for c in inside if pname.startswith(c + ".")), key=len, default=None)
        if owner is None:
            held = f"its components are {', '.join(inside)}" if inside else "it holds none"
            raise NetworkError(f"{where}: parameter {pname!r} names no component inside "
                               f"the system ({held})")
        inside[owner][pname[len(owner) + 1:]] = value


def _wires(links, declared, where):
    """The wires between components that ``links`` join, through any number of
    systems' own connectors: each output to every input it reaches, as SSP lets a
    connection run either way."""
    parent: Dict[tuple, tuple] = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    shown, first, transform = {}, {}, {}
    for k, (a, b, cw, tf) in enumerate(links):
        if tf != (1.0, 0.0):
            transform[frozenset((a, b))] = tf
        for e in (a, b):
            shown.setdefault(e, cw)
            first.setdefault(e, k)
            if e[1] is not None:
                name = "_".join(e[0] + (e[1],))
                if name not in declared:
                    raise NetworkError(f"{cw}: unknown component "
                                       f"{'.'.join(e[0] + (e[1],))!r}")
                if e[2] not in declared[name]:
                    raise NetworkError(f"{cw}: component {'.'.join(e[0] + (e[1],))!r} "
                                       f"declares no connector {e[2]!r}")
        parent[find(a)] = find(b)
    groups: Dict[tuple, List[tuple]] = {}
    for e in list(parent):
        groups.setdefault(find(e), []).append(e)
    out = []
    for ends in groups.values():
        units = [e for e in ends if e[1] is not None]
        if any(e[1] is None and not e[0] for e in ends):
            raise NetworkError(f"{shown[ends[0]]}: connections to the system's own "
                               "connectors are not supported; connect components directly")
        named = [("_".join(e[0] + (e[1],)), e[2], first[e]) for e in units]
        srcs = [f"{n}.{c}" for n, c, _ in named if declared[n].get(c) != "input"]
        dsts = [(k, f"{n}.{c}") for n, c, k in named if declared[n].get(c) == "input"]
        if len(srcs) > 1:
            raise NetworkError(f"{shown[ends[0]]}: {', '.join(srcs)} all drive one signal; "
                               "an input takes exactly one source")
        ends_of = {f"{'_'.join(e[0] + (e[1],))}.{e[2]}": e for e in units}
        out += [(k, srcs[0], d, transform.get(frozenset((ends_of[srcs[0]], ends_of[d])),
                                              (1.0, 0.0)))
                for k, d in dsts] if srcs else []
    # in the order of the connections that reach each input
    return [(src, dst, *tf) for _, src, dst, tf in sorted(out, key=lambda w: w[0])]


def _parameters(el: ET.Element, comp: str, where: str, files) -> Dict[str, object]:
    out: Dict[str, object] = {}
    for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        sets = b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
        source = b.get("source")
        if source is not None:
            s, shown = files.xml(source, where)
            if s.tag != _q("ssv:ParameterSet"):
                raise NetworkError(f"{shown}: not an ssv:ParameterSet")
            sets.append(s)
        prefix = b.get("prefix", "")
        for s in sets:
            for p in s.findall("ssv:Parameters/ssv:Parameter", NS):
                pname = prefix + attribute(p, "name", where)
                if pname.startswith(comp + "."):   # fmpy's form: "i.d"
                    pname = pname[len(comp) + 1:]
                pw = f"{where}: parameter {pname!r}"
                value = None
                for typ in _TYPES:
                    v = p.find(f"ssv:{typ}", NS)
                    if v is None:
                        continue
                    text = v.get("value") if typ == "String" else attribute(v, "value", pw)
                    if text is None:
                        raise NetworkError(f"{pw}: <ssv:String> needs the attribute 'value'")
                    if typ == "Boolean":
                        if text not in ("true", "false", "1", "0"):
                            raise NetworkError(f"{pw}: {text!r} is not a boolean")
                        value = text in ("true", "1")
                    elif typ == "Real":
                        value = _float(text, pw)
                    elif typ == "Integer":
                        try:
                            value = int(text)
                        except ValueError:
                            raise NetworkError(f"{pw}: {text!r} is not an integer") from None
                    else:                    # String, Enumeration (an item name)
                        value = text
                    break
                if value is None:
                    raise NetworkError(f"{pw}: no value (ssv:Real, ssv:Integer, "
                                       "ssv:Boolean, ssv:String or ssv:Enumeration)")
                out[pname] = value
    return out


def _annotations(system: ET.Element, where: str) -> Dict[str, object]:
    """The system's annotations of a known layer; the others (other tools') are left."""
    kinds = {k.ssp_type: k for k in map(annotation_kind, annotation_names())}
    out: Dict[str, object] = {}
    for ann in system.findall("ssd:Annotations/ssc:Annotation", NS):
        kind = kinds.get(ann.get("type"))
        if kind is not None and kind.name not in out:
            ns = _annotation_ns(kind)
            out[kind.name] = kind.from_ssp(ann, where, lambda tag: _q(tag, ns))
    return out


def _run_annotation(root: ET.Element, where: str) -> Tuple[Optional[str], Optional[str]]:
    """``(stepping, algebraic_loops)`` of our run annotation (``export-ssp --stepping
    ... --algebraic-loops ...``), None where it says nothing."""
    from ..running.master import STEPPINGS
    found = [None, None]
    for ann in root.findall("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", NS):
        run = ann.find("fc:Run", RUN_NS) if ann.get("type") == RUN_TYPE else None
        if run is None:
            continue
        for k, (key, allowed) in enumerate((("stepping", STEPPINGS),
                                            ("algebraicLoops", ("refuse", "iterate")))):
            value = run.get(key)
            if value is not None and value not in allowed:
                raise NetworkError(f"{where}: annotation {RUN_TYPE}: {key}={value!r}; use "
                                   f"{' or '.join(allowed)}")
            found[k] = value or found[k]
    return found[0], found[1]


def _experiment(root: ET.Element, where: str, given: Optional[float] = None) -> Experiment:
    """The SSD's experiment; without a step, ``given`` (the caller's ``--step``), else
    0.005 s and one line saying so."""
    e = Experiment()
    de = root.find("ssd:DefaultExperiment", NS)
    step = None
    if de is not None:
        if de.get("startTime") is not None:
            e.start = _float(de.get("startTime"), f"{where}: startTime")
        if de.get("stopTime") is not None:
            e.stop = _float(de.get("stopTime"), f"{where}: stopTime")
        for ann in de.findall("ssd:Annotations/ssc:Annotation", NS):
            if ann.get("type") == OSP_TYPE:
                algo = ann.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if algo is not None:
                    step = _float(attribute(algo, "baseStepSize", where),
                                  f"{where}: baseStepSize")
    if step is None and given is not None:
        e.step = given
    elif step is None:
        log.warning("%s: no osp:FixedStepAlgorithm step; using %s s (change it with "
                    "--step)", where, e.step)
    else:
        e.step = step
    return e


# -- fmpy ------------------------------------------------------------------------------
class _DotName(str):
    """A parameter name that fmpy's ``set_parameters`` matches only at a dot boundary.

    fmpy 0.3.32 tests ``name.startswith(component)``, so component ``i`` would take
    ``i_ctrl.k1`` and fail on a variable ``ctrl.k1``."""

    def startswith(self, prefix, *args):  # noqa: D401 - str API
        if isinstance(prefix, str) and not args:
            return str.startswith(self, prefix + ".")
        return str.startswith(self, prefix, *args)


def fmpy_parameter_set(net: Network):
    """The parameters of ``net`` as the one set fmpy's ``simulate_ssp`` applies, with
    names ``component.parameter``; ``net`` as read from an SSP we wrote (Enumerations
    by their value). fmpy 0.3.32 sets no String variable ("Unsupported type:
    String"): String parameters are left out, with one line saying so."""
    from fmpy.ssp.ssd import Parameter, ParameterSet
    pset = ParameterSet(name="formation-cosim")
    strings = [f"{n}.{p}" for n, b in net.blocks.items() for p, v in b.parameters.items()
               if isinstance(v, str)]
    if strings:
        log.warning("fmpy's simulate_ssp sets no String parameter; left at their start "
                    "values: %s", ", ".join(strings))
    for name, b in net.blocks.items():
        for pname, value in b.parameters.items():
            if f"{name}.{pname}" in strings:
                continue
            p = Parameter(name=_DotName(f"{name}.{pname}"))
            p.type = ("Boolean" if isinstance(value, bool) else "Integer"
                      if isinstance(value, int) else "String" if isinstance(value, str)
                      else "Real")
            p.value = value
            pset.parameters.append(p)
    return pset
