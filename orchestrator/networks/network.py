"""Networks as data: blocks, wires and the experiment, read from and written to TOML.

A network is what a user draws in Simulink: instances of blocks with parameter values,
connections ``from = "i_ctrl.v"`` -> ``to = "i.v"``, and the experiment. Example::

    [experiment]
    start = 0.0
    stop = 160.0
    step = 0.005

    [blocks.i]
    fmu = "WmrPlant"                 # a built-in FMU name, or a path to an .fmu
    parameters = { x0 = 0.0, y0 = -0.2, theta0 = 0.3 }

    [[connections]]
    from = "i_ctrl.v"
    to = "i.v"

A network may carry *annotations*: tables of a layer above the core (the formation
layer's ``[formation]``, ``orchestrator.formation.roles``), as SSP systems carry
``ssc:Annotation`` elements. The core keeps each one as an opaque value under its
name in ``Network.annotations``, and reads, checks, copies and writes it through the
layer's ``Annotation`` (registered with ``register_annotation``); a network without
annotations runs through exactly the same code.
"""
from __future__ import annotations

import copy
import importlib
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..errors import NetworkError

__all__ = ["BlockSpec", "Connection", "Experiment", "Network", "Annotation",
           "register_annotation", "annotation_kind", "annotation_names", "load_toml",
           "read_toml", "save_toml", "split_ref", "number"]

#: an instance name: what a block, a robot and an SSP component may be called
INSTANCE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def split_ref(ref: str, where: str) -> Tuple[str, str]:
    """``"i_ctrl.v"`` -> ``("i_ctrl", "v")``; refuse anything else with a message."""
    if not isinstance(ref, str) or ref.count(".") < 1:
        raise NetworkError(f"{where}: {ref!r} is not of the form INSTANCE.VARIABLE "
                           "(for example \"i_ctrl.v\")")
    inst, var = ref.split(".", 1)
    if not INSTANCE_NAME.fullmatch(inst) or not var:
        raise NetworkError(f"{where}: {ref!r} is not of the form INSTANCE.VARIABLE")
    return inst, var


def number(value, where: str, *, minimum: Optional[float] = None, positive: bool = False,
           whole: bool = False) -> float:
    """A number read from a file or the command line, as a float: the one check every
    such number goes through (networks, formation files, ``--set``, ``--limit``, poses,
    angles). Refused in one ``NetworkError`` naming ``where`` and the value: a boolean,
    text or a table (not a number), an integer beyond a double (a 400-digit one), an
    infinite value or NaN (TOML's ``inf``, ``nan``, ``1e400``); with ``minimum``, one
    below it; with ``positive``, one <= 0; with ``whole``, one with a fraction."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NetworkError(f"{where} = {value!r} is not a number")
    try:
        x = float(value)
    except OverflowError:
        raise NetworkError(f"{where} = {value} is too large for a double") from None
    if not math.isfinite(x):
        raise NetworkError(f"{where} = {value!r} must be a finite number")
    if positive and not x > 0:
        raise NetworkError(f"{where} = {value!r} must be > 0")
    if minimum is not None and x < minimum:
        raise NetworkError(f"{where} = {value!r} must be >= {minimum!r}")
    if whole and not x.is_integer():
        raise NetworkError(f"{where} = {value!r} must be a whole number")
    return x


def _value(value, where: str):
    """A parameter value as written: a number, true/false or text. Its type is checked
    against the variable's (``orchestrator.fmi.model.coerce_value``) when the FMU is
    known; a float must be finite (``number``: TOML reads ``inf``, ``nan`` and
    ``1e400``)."""
    if isinstance(value, float):
        number(value, where)
    if isinstance(value, (bool, int, float, str)):
        return value
    raise NetworkError(f"{where} = {value!r}: give a number, true/false or \"text\"")


@dataclass
class BlockSpec:
    name: str
    fmu: str                 # a block name, or a path as written (see Network.base)
    parameters: Dict[str, object] = field(default_factory=dict)   # number, bool or text


@dataclass(frozen=True)
class Connection:
    src: str        # "instance.variable" of an output
    dst: str        # "instance.variable" of an input
    #: a linear transformation on a Real wire, ``dst = factor * src + offset`` (SSP's
    #: ``ssc:LinearTransformation``); the default moves the value unchanged
    factor: float = 1.0
    offset: float = 0.0

    @property
    def transformed(self) -> bool:
        return (self.factor, self.offset) != (1.0, 0.0)


@dataclass
class Experiment:
    start: float = 0.0
    stop: float = 160.0
    step: float = 0.005

    def steps(self) -> int:
        """``N = round((stop - start) / step)``, refusing a step that does not divide."""
        for key in ("start", "stop", "step"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise NetworkError(f"experiment: {key} = {value!r} must be a finite number")
        if self.step <= 0:
            raise NetworkError(f"experiment: step = {self.step!r} s must be > 0")
        if self.stop <= self.start:
            raise NetworkError(f"experiment: stop = {self.stop!r} s must be after "
                               f"start = {self.start!r} s")
        span = self.stop - self.start
        ratio = span / self.step
        if not math.isfinite(ratio):            # a step of 1e-320 s, say
            raise NetworkError(
                f"experiment: step = {self.step!r} s is too small for the interval "
                f"[{self.start!r}, {self.stop!r}] s (the number of steps is not finite); "
                "choose a larger step")
        n = int(round(ratio))
        if n < 1 or abs(n * self.step - span) > 1e-9 * max(1.0, abs(span)):
            raise NetworkError(
                f"experiment: step = {self.step!r} s does not divide the interval "
                f"[{self.start!r}, {self.stop!r}] s; choose a step such that "
                "(stop - start) / step is a whole number")
        return n


class Annotation:
    """A table that a layer above the core adds to networks, and what the core may
    ask of it. The core never looks inside the value; it calls these methods:

    * ``from_table(table, where)``: the value of a TOML table (``NetworkError`` on a
      bad one); ``to_table(value)``: the table back;
    * ``check(net, value)``: the value against the network's instances;
    * ``to_ssp(parent, value, q)`` / ``from_ssp(element, where, q)``: the content of
      its ``ssc:Annotation`` (``ssp_type``) in an SSD, ``q("prefix:Tag")`` making a
      qualified tag in the namespace ``ssp_namespace = (prefix, uri)``;
    * the run's hooks, each optional (the defaults do nothing): ``watch(net, value,
      columns)``: bounds and counters (``orchestrator.running.observers.Bound``,
      ``Counter``) the master adds to the user's ``--limit`` bounds, and
      ``describe(value, column)``: what a column past a bound means, for any bound;
      ``kept_columns(value)``: the columns its summary part reads (a run recorded to
      disk keeps them); ``recording(net, value, columns, t0, t_end, t_settle)``: what
      a run records by default (``--record reader``), as ``(columns, every, whole)``:
      the columns its readers use, every how many rows, and the time windows kept at
      every row whenever rows are thinned (``None``: every output at every row);
      ``summary(value, result, t_settle, rows)``: its part of
      ``summary.json`` (``t_settle`` as the caller gave it, None for the layer's
      default; ``rows`` recorded); ``exported(net, value, columns)``: the outputs a
      network exported as one FMU has by default (``export-fmu``; None: every one).
    """

    name: str = ""
    ssp_type: str = ""
    ssp_namespace: Tuple[str, str] = ("", "")

    def from_table(self, table, where: str):
        raise NotImplementedError

    def to_table(self, value) -> dict:
        raise NotImplementedError

    def check(self, net: "Network", value) -> None:
        pass

    def to_ssp(self, parent, value, q) -> None:
        raise NotImplementedError

    def from_ssp(self, element, where: str, q):
        raise NotImplementedError

    def watch(self, net: "Network", value, columns: Sequence[str]) -> tuple:
        return [], []

    def describe(self, value, column: str) -> Optional[Tuple[str, str]]:
        return None

    def kept_columns(self, value) -> List[str]:
        return []

    def recording(self, net: "Network", value, columns: Sequence[str], t0: float,
                  t_end: float, t_settle: Optional[float]):
        return None

    def summary(self, value, result, t_settle: Optional[float], rows: int) -> dict:
        return {}

    def exported(self, net: "Network", value, columns: Sequence[str]) -> Optional[List[str]]:
        return None


#: The annotations of the layers the project ships, as data: table name ->
#: ``"module:attribute"`` of its ``Annotation``, imported when a network first uses
#: that name (as ``blocks.registry`` names its built-in blocks), so that the core
#: imports nothing of those layers. Other layers call ``register_annotation``.
SHIPPED_ANNOTATIONS: Dict[str, str] = {
    "formation": "orchestrator.formation.roles:FORMATION",
}

_ANNOTATIONS: Dict[str, Annotation] = {}


def register_annotation(kind: Annotation) -> Annotation:
    """Make ``kind.name`` a table that networks may carry."""
    _ANNOTATIONS[kind.name] = kind
    return kind


def annotation_names() -> List[str]:
    return sorted(set(_ANNOTATIONS) | set(SHIPPED_ANNOTATIONS))


def annotation_kind(name: str) -> Annotation:
    """The ``Annotation`` of the table ``name``; ``NetworkError`` for an unknown one."""
    if name not in _ANNOTATIONS:
        if name not in SHIPPED_ANNOTATIONS:
            raise NetworkError(f"network annotation {name!r}: no layer reads it; the "
                               f"annotations are {', '.join(annotation_names())} "
                               "(a layer of its own calls register_annotation)")
        module, _, attr = SHIPPED_ANNOTATIONS[name].partition(":")
        register_annotation(getattr(importlib.import_module(module), attr))
    return _ANNOTATIONS[name]


@dataclass
class Network:
    blocks: Dict[str, BlockSpec] = field(default_factory=dict)
    connections: List[Connection] = field(default_factory=list)
    experiment: Experiment = field(default_factory=Experiment)
    #: the annotations of layers above the core, by table name (see ``Annotation``)
    annotations: Dict[str, object] = field(default_factory=dict)
    name: str = "network"
    #: the folder relative FMU paths are resolved against (the network file's)
    base: Optional[Path] = None
    #: how the network's file says it is meant to be run (an SSD's annotation, an OSP
    #: structure's algorithm): a stepping strategy and what to do with algebraic loops,
    #: None for the run's defaults; the command line's options override them
    stepping: Optional[str] = None
    algebraic_loops: Optional[str] = None
    #: inputs set from a table of time points rather than wires, by instance: fmpy's
    #: input file (``networks.single_fmu.read_input``), as fmpy's ``Input`` applies it
    input_signals: Dict[str, object] = field(default_factory=dict)

    def run_choice(self, key: str, given: Optional[str], default: str) -> str:
        """``given`` (a command-line option) if any, else the network's own
        ``stepping`` or ``algebraic_loops``, else ``default``."""
        return given or getattr(self, key) or default

    def add(self, name: str, fmu: str, **parameters) -> BlockSpec:
        if not isinstance(name, str) or not INSTANCE_NAME.fullmatch(name):
            raise NetworkError(f"block name {name!r}: use letters, digits and _ only")
        if name in self.blocks:
            raise NetworkError(f"duplicate block name {name!r}; every instance needs "
                               "its own name")
        self.blocks[name] = BlockSpec(name, fmu, dict(parameters))
        return self.blocks[name]

    def connect(self, src: str, dst: str, factor: float = 1.0, offset: float = 0.0) -> None:
        self.connections.append(Connection(src, dst, factor, offset))

    def check_structure(self) -> None:
        """Checks that need no FMU: names, references to instances, two sources on
        one input, the experiment. Variables are checked against the FMUs by the
        master (``orchestrator.running.master.plan``)."""
        self.experiment.steps()
        seen: Dict[str, str] = {}
        for n, c in enumerate(self.connections, 1):
            where = f"connection {n} ({c.src} -> {c.dst})"
            for ref in (c.src, c.dst):
                inst, _ = split_ref(ref, where)
                if inst not in self.blocks:
                    raise NetworkError(f"{where}: unknown instance {inst!r}; the instances "
                                       f"are {', '.join(self.blocks)}")
            if c.dst in seen:
                raise NetworkError(f"{where}: input {c.dst} has two sources, {seen[c.dst]} "
                                   f"and {c.src}; an input takes exactly one wire")
            seen[c.dst] = c.src
        self.check_annotations()

    def check_annotations(self) -> None:
        """Each annotation against the network (``Annotation.check``)."""
        for name, value in self.annotations.items():
            annotation_kind(name).check(self, value)

    def copy(self) -> "Network":
        return Network(
            blocks={k: BlockSpec(b.name, b.fmu, dict(b.parameters))
                    for k, b in self.blocks.items()},
            connections=list(self.connections), experiment=Experiment(**vars(self.experiment)),
            annotations=copy.deepcopy(self.annotations), name=self.name, base=self.base,
            stepping=self.stepping, algebraic_loops=self.algebraic_loops,
            input_signals=dict(self.input_signals))

    # -- TOML ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"name": self.name, "experiment": vars(self.experiment).copy(),
             "blocks": {k: {"fmu": b.fmu, "parameters": dict(b.parameters)}
                        for k, b in self.blocks.items()},
             "connections": [{"from": c.src, "to": c.dst, **(
                 {"factor": c.factor, "offset": c.offset} if c.transformed else {})}
                 for c in self.connections]}
        for name, value in self.annotations.items():
            d[name] = annotation_kind(name).to_table(value)
        return d

    @classmethod
    def from_dict(cls, data: dict, where: str = "network") -> "Network":
        if not isinstance(data, dict):
            raise NetworkError(f"{where}: expected a table at the top level")
        known = {"name", "experiment", "blocks", "connections", *annotation_names()}
        extra = set(data) - known
        if extra:
            raise NetworkError(f"{where}: unknown key {sorted(extra)[0]!r}; the keys are "
                               f"{', '.join(sorted(known))}")
        net = cls(name=str(data.get("name", "network")))
        exp = data.get("experiment", {})
        if not isinstance(exp, dict) or set(exp) - {"start", "stop", "step"}:
            raise NetworkError(f"{where}: [experiment] takes start, stop and step only")
        for key, value in exp.items():
            setattr(net.experiment, key, number(value, f"{where}: experiment.{key}"))
        blocks = data.get("blocks", {})
        if not isinstance(blocks, dict) or not blocks:
            raise NetworkError(f"{where}: [blocks] must hold at least one block")
        for name, spec in blocks.items():
            if not isinstance(spec, dict) or "fmu" not in spec or not isinstance(spec["fmu"], str):
                raise NetworkError(f"{where}: block {name!r} needs fmu = \"NAME_OR_PATH\"")
            if set(spec) - {"fmu", "parameters"}:
                raise NetworkError(f"{where}: block {name!r} takes fmu and parameters only")
            params = spec.get("parameters", {})
            if not isinstance(params, dict):
                raise NetworkError(f"{where}: blocks.{name}.parameters must be a table")
            net.add(name, spec["fmu"], **{
                str(k): _value(v, f"{where}: {name}.{k}") for k, v in params.items()})
        conns = data.get("connections", [])
        if not isinstance(conns, list):
            raise NetworkError(f"{where}: connections must be an array of tables")
        for n, c in enumerate(conns, 1):
            if not isinstance(c, dict) or not {"from", "to"} <= set(c) <= {
                    "from", "to", "factor", "offset"}:
                raise NetworkError(f"{where}: connection {n} needs exactly from and to "
                                   "(and, for a Real wire, factor and offset if any)")
            net.connect(c["from"], c["to"], *(
                number(c.get(k, d), f"{where}: connection {n}: {k}")
                for k, d in (("factor", 1.0), ("offset", 0.0))))
        for name in data:
            if name in known - {"name", "experiment", "blocks", "connections"}:
                net.annotations[name] = annotation_kind(name).from_table(data[name], where)
        net.check_structure()
        return net


def read_toml(path: Path, what: str = "network file") -> dict:
    """The table of the TOML file at ``path`` (a network, a formation, a study), or
    one ``NetworkError`` naming the file: unreadable, not UTF-8, malformed, or nested
    deeper than the parser can follow (Python's TOML parser recurses once per level of
    arrays and inline tables, and fails near 340 levels; no file of this project needs
    more than four)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise NetworkError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise NetworkError(f"{path}: not a UTF-8 text file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise NetworkError(f"{path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise NetworkError(f"{path}: arrays or tables nested too deep to read (hundreds "
                           f"of levels); a {what} needs only a few") from None


def load_toml(path: Path, data: Optional[dict] = None) -> Network:
    """The network of the TOML file at ``path`` (``data``: its table, read already)."""
    path = Path(path)
    net = Network.from_dict(read_toml(path) if data is None else data, where=str(path))
    net.source = path
    net.base = path.resolve().parent
    return net


def save_toml(net: Network, path: Path) -> None:
    import tomli_w       # here: a network exported as one FMU reads no TOML to write
    Path(path).write_text(tomli_w.dumps(net.to_dict()), encoding="utf-8")
