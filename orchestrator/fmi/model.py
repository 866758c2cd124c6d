"""What a master knows of a unit without running it: typed variables, their
dependencies, and the FMI status codes by name (FMI 2.0 and 3.0 share them).

An ``Interface`` is read from a modelDescription (any FMI 2.0 co-simulation FMU, or an
FMI 3.0 one that ``check_fmu`` accepted) or from a plain-Python block class (the
in-process backend); all give the same shape. An FMI 3.0 variable keeps its own type
in ``Variable.fmi_type`` (``Float64``, ``Int32``, ``Int64``...) and behaves as the FMI
2.0 type of the same kind in ``Variable.type`` (Float64 as Real, Int32 and Int64 as
Integer), so FMI 2.0 and 3.0 units are wired together as FMI 2.0 units are.
Parameter values given by a user (TOML, ``--set``, SSP) are checked against the
variable's type here, once, by ``coerce_value``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Dict, List, Optional, Tuple

from ..errors import NetworkError
from .check import FMI3_TYPES

__all__ = ["Status", "TYPES", "NUMERIC", "Variable", "Interface", "interface_from_block",
           "interface_from_model_description", "coerce_value", "wire_compatible",
           "INT32", "INT64"]


class Status(IntEnum):
    """fmi2Status, and fmi3Status with the same codes. A call returning more than
    ``WARNING`` failed."""

    OK = 0
    WARNING = 1
    DISCARD = 2
    ERROR = 3
    FATAL = 4
    PENDING = 5

    @classmethod
    def label(cls, code: int) -> str:
        try:
            return cls(code).name.lower()
        except ValueError:
            return f"illegal status {code}"


#: FMI 2.0 variable types; Enumeration travels through fmi2Get/SetInteger
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
#: the types recorded as numbers (Booleans as 0/1)
NUMERIC = ("Real", "Integer", "Boolean", "Enumeration")
INT32 = (-2 ** 31, 2 ** 31 - 1)
INT64 = (-2 ** 63, 2 ** 63 - 1)


@dataclass(frozen=True)
class Variable:
    """One scalar variable, as fmpy's ``info`` shows it."""

    name: str
    vr: int
    type: str = "Real"
    causality: str = "local"
    variability: str = "continuous"
    start: Optional[str] = None
    unit: str = ""
    description: str = ""
    items: Tuple[Tuple[str, int], ...] = ()       # Enumeration: (name, value)
    declared_type: str = ""
    fmi_type: str = ""          # FMI 3.0: its own type (Float64, Int32, Int64, ...)

    @property
    def call_type(self) -> str:
        """The type of the fmi2Get/Set call: Enumeration is Integer."""
        return "Integer" if self.type == "Enumeration" else self.type


@dataclass
class Interface:
    """What the master needs to know of a unit: typed variables by causality, and for
    each output the inputs it reflects at the same time point (ModelStructure)."""

    inputs: Dict[str, Variable] = field(default_factory=dict)
    outputs: Dict[str, Variable] = field(default_factory=dict)
    parameters: Dict[str, Variable] = field(default_factory=dict)
    depends: Dict[str, Tuple[str, ...]] = field(default_factory=dict)   # output -> inputs
    description: str = ""
    variables: List[Variable] = field(default_factory=list)             # all, in order
    #: outputs whose model description declares no dependencies: by FMI each one
    #: depends on every input (``depends`` says so), assumed rather than declared
    assumed: Tuple[str, ...] = ()

    def ft_inputs(self) -> set:
        return {i for deps in self.depends.values() for i in deps}

    def ft_outputs(self) -> List[str]:
        return [o for o in self.outputs if self.depends.get(o)]


def interface_from_block(cls) -> Interface:
    """The interface of a plain-Python block class (every variable Real)."""
    itf = Interface(description=cls.DESCRIPTION)
    for k, p in enumerate(cls.PARAMETERS):
        v = Variable(p.name, k, "Real", "parameter", "fixed", repr(float(p.default)),
                     p.unit, p.description)
        itf.parameters[p.name] = v
        itf.variables.append(v)
    for k, i in enumerate(cls.INPUTS):
        v = Variable(i.name, k, "Real", "input", "continuous", repr(float(i.start)),
                     i.unit, i.description)
        itf.inputs[i.name] = v
        itf.variables.append(v)
    for k, o in enumerate(cls.OUTPUTS):
        v = Variable(o.name, k, "Real", "output", "continuous", None, o.unit,
                     o.description)
        itf.outputs[o.name] = v
        itf.depends[o.name] = tuple(o.depends)
        itf.variables.append(v)
    return itf


def interface_from_model_description(md) -> Interface:
    """The interface of an FMU from fmpy's ``ModelDescription`` (FMI 2.0 or 3.0). In
    both, an ``<Output>``/``<Unknown>`` without a ``dependencies`` attribute depends on
    every input."""
    itf = Interface(description=md.description or "")
    fmi3 = str(md.fmiVersion or "").startswith("3.")
    for sv in md.modelVariables:
        dt = sv.declaredType
        items = ()
        if sv.type == "Enumeration" and dt is not None:
            items = tuple((it.name, int(it.value)) for it in dt.items)
        unit = sv.unit or (dt.unit if dt is not None and dt.unit else "") or ""
        typ = _FMI3_AS.get(sv.type, sv.type) if fmi3 else sv.type
        v = Variable(sv.name, int(sv.valueReference), typ, sv.causality or "local",
                     sv.variability or "continuous",
                     None if sv.start is None else _start_text(sv.start), unit,
                     sv.description or "", items, dt.name if dt is not None else "",
                     sv.type if fmi3 else "")
        itf.variables.append(v)
        if v.causality == "input":
            itf.inputs[v.name] = v
        elif v.causality == "output":
            itf.outputs[v.name] = v
        elif v.causality == "parameter":
            itf.parameters[v.name] = v
    all_inputs = tuple(itf.inputs)
    declared = set()
    for u in md.outputs:
        # FMI 2.0: no dependencies attribute = depends on every input
        deps = all_inputs if u.dependencies is None else tuple(
            d.name for d in u.dependencies if d.causality == "input")
        itf.depends[u.variable.name] = deps
        if u.dependencies is not None:
            declared.add(u.variable.name)
    for o in itf.outputs:
        itf.depends.setdefault(o, all_inputs)
    itf.assumed = tuple(o for o in itf.outputs if o not in declared and all_inputs)
    return itf


#: FMI 3.0 types the master connects -> the FMI 2.0 type they behave as
_FMI3_AS = FMI3_TYPES


def _start_text(start) -> str:
    # fmpy gives an FMI 3.0 start value as text, possibly a list of texts
    return " ".join(map(str, start)) if isinstance(start, (list, tuple)) else str(start)


def wire_compatible(src: Variable, dst: Variable) -> bool:
    """FMI joins equal types, and Enumeration with Integer."""
    ints = ("Integer", "Enumeration")
    return src.type == dst.type or (src.type in ints and dst.type in ints)


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, str) else str(value)


def coerce_value(var: Variable, value, where: str):
    """``value`` (a TOML/--set/SSP value: bool, int, float or str) in the type of
    ``var``, or one NetworkError naming ``where``, the type and the value.

    Real from a number; Integer from an integral value within int32; Boolean from
    true/false; String from text; Enumeration by item name or value."""
    typ = var.type

    def refuse(what: str):
        raise NetworkError(f"{where}: {typ} parameter, {_text(value)} is refused: {what}")

    if typ == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            refuse("give a number")
        try:
            return float(value)
        except OverflowError:
            refuse("too large for a double")
    if typ in ("Integer", "Enumeration"):
        if typ == "Enumeration" and isinstance(value, str):
            for name, number in var.items:
                if name == value:
                    return number
            refuse("not an item of the enumeration; items: "
                   + ", ".join(f"{n} ({k})" for n, k in var.items))
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            refuse("give a whole number" + (" or an item name" if var.items else ""))
        if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
            refuse("not a whole number")
        number = int(value)
        bits, (lo, hi) = (64, INT64) if var.fmi_type in ("Int64", "Enumeration") else (32, INT32)
        if not lo <= number <= hi:
            refuse(f"outside the {bits}-bit range {lo}..{hi}")
        if typ == "Enumeration" and var.items and number not in {k for _, k in var.items}:
            refuse("not a value of the enumeration; items: "
                   + ", ".join(f"{n} ({k})" for n, k in var.items))
        return number
    if typ == "Boolean":
        if not isinstance(value, bool):
            refuse("give true or false")
        return value
    if typ == "String":
        if not isinstance(value, str):
            refuse('give text (in TOML: "...", with --set: NAME="text")')
        if "\0" in value:
            refuse("text with a NUL character")
        return value
    raise NetworkError(f"{where}: variables of type {typ} are not supported")
