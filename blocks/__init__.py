"""The block protocol shared by every model in this project, free of FMI.

A *block* is one box of the paper's Simulink diagram: named parameters, named inputs,
named outputs, and discrete-time semantics (docs/math.md section 6):

- ``initialize(start_time)`` checks the parameters and sets the initial state;
- ``set_inputs(values)`` (or ``set_input(name, value)``) gives it the inputs at ``t_k``;
- ``outputs()`` returns the outputs at ``t_k``; an output that lists inputs in its
  ``depends`` reflects those inputs at once (direct feed-through, no step in between);
- ``step(t_k, h)`` advances the internal state from ``t_k`` to ``t_k + h`` with the
  inputs held.

The FMU slaves in ``fmus/`` are thin wrappers over exactly these calls, and the
in-process backend of the orchestrator runs the same objects, so both give the same
numbers.

>>> from plant import WmrPlant
>>> p = WmrPlant(d=0.25, x0=1.0)
>>> p.initialize(0.0)
>>> p.outputs()
(1.0, 0.0, 0.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, ClassVar, Dict, Optional, Sequence, Tuple

__all__ = [
    "Block",
    "BlockError",
    "UNITS",
    "Input",
    "Output",
    "Param",
    "ParameterError",
    "any_finite",
    "nonnegative",
    "positive",
]


class BlockError(Exception):
    """Base class of every error a block raises."""


class ParameterError(BlockError, ValueError):
    """A parameter value is refused; the message names the block, the parameter and
    the value, and says what is allowed."""


# -- parameter checks: each returns None when the value is fine, else what is allowed --

def any_finite(value: float) -> Optional[str]:
    return None if math.isfinite(value) else "must be a finite number"


def nonnegative(value: float) -> Optional[str]:
    return None if math.isfinite(value) and value >= 0.0 else "must be finite and >= 0"


def positive(value: float) -> Optional[str]:
    return None if math.isfinite(value) and value > 0.0 else "must be finite and > 0"


#: Unit names a declaration may use -> their SI base-unit exponents (as FMI 2.0's
#: ``BaseUnit`` attributes). A block that needs another unit declares it in its class
#: attribute ``UNIT_DEFINITIONS`` in the same form.
UNITS: Dict[str, Dict[str, str]] = {
    "m": {"m": "1"},
    "rad": {"rad": "1"},
    "s": {"s": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "m/s2": {"m": "1", "s": "-2"},
    "rad/s2": {"rad": "1", "s": "-2"},
    "1/s": {"s": "-1"},
    "1/m": {"m": "-1"},
    "1": {},
    "kg": {"kg": "1"},
    "kg.m2": {"kg": "1", "m": "2"},
    "N.m": {"kg": "1", "m": "2", "s": "-2"},
    "J": {"kg": "1", "m": "2", "s": "-2"},
    "V": {"kg": "1", "m": "2", "s": "-3", "A": "-1"},
    "A": {"A": "1"},
    "Ohm": {"kg": "1", "m": "2", "s": "-3", "A": "-2"},
    "H": {"kg": "1", "m": "2", "s": "-2", "A": "-2"},
    "V.s/rad": {"kg": "1", "m": "2", "s": "-2", "A": "-1", "rad": "-1"},
    "m4/s": {"m": "4", "s": "-1"},
    "N.m.s/rad": {"kg": "1", "m": "2", "s": "-1", "rad": "-1"},
}


@dataclass(frozen=True)
class Param:
    """A parameter: fixed during a run, set before initialization."""

    name: str
    default: float
    unit: str
    description: str
    check: Callable[[float], Optional[str]] = any_finite


@dataclass(frozen=True)
class Input:
    """An input: may change at every communication point."""

    name: str
    start: float
    unit: str
    description: str


@dataclass(frozen=True)
class Output:
    """An output; ``depends`` lists the inputs it reflects at the same time point."""

    name: str
    unit: str
    description: str
    depends: Tuple[str, ...] = field(default=())


class Block:
    """Base class: holds parameters and inputs as attributes named like the paper.

    Subclasses declare ``PARAMETERS``, ``INPUTS``, ``OUTPUTS`` and implement
    ``_reset(start_time)``, ``_evaluate() -> tuple`` (outputs in ``OUTPUTS`` order, a
    pure function of the inputs and the state) and ``_advance(t, h)``.
    """

    PARAMETERS: ClassVar[Tuple[Param, ...]] = ()
    INPUTS: ClassVar[Tuple[Input, ...]] = ()
    OUTPUTS: ClassVar[Tuple[Output, ...]] = ()
    DESCRIPTION: ClassVar[str] = ""
    #: Optional: units beyond ``UNITS`` used by the declarations, same form.
    UNIT_DEFINITIONS: ClassVar[Dict[str, Dict[str, str]]] = {}
    #: Optional: the experiment the block is meant to be run for, which its FMU declares
    #: as its ``DefaultExperiment``: any of ``start``, ``stop``, ``step`` [s] and
    #: ``tolerance``. None: the FMU declares no default experiment.
    DEFAULT_EXPERIMENT: ClassVar[Optional[Dict[str, float]]] = None

    def __init__(self, name: Optional[str] = None, **parameters: float) -> None:
        self.name = name or type(self).__name__
        for p in self.PARAMETERS:
            setattr(self, p.name, p.default)
        for i in self.INPUTS:
            setattr(self, i.name, i.start)
        self._input_names = tuple(i.name for i in self.INPUTS)
        self._param_names = {p.name for p in self.PARAMETERS}
        for key, value in parameters.items():
            self.set_parameter(key, value)
        self._cache: Optional[tuple] = None
        self._initialized = False

    # -- parameters --------------------------------------------------------------
    def set_parameter(self, name: str, value: float) -> None:
        if name not in self._param_names:
            known = ", ".join(p.name for p in self.PARAMETERS)
            raise ParameterError(
                f"{self.name}: unknown parameter {name!r}; the parameters of "
                f"{type(self).__name__} are: {known}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{self.name}: parameter {name} = {value!r} is not a number") from None
        setattr(self, name, value)
        self._cache = None

    def parameters(self) -> Dict[str, float]:
        return {p.name: getattr(self, p.name) for p in self.PARAMETERS}

    def check_parameters(self) -> None:
        """Raise ParameterError naming the first refused parameter and its value."""
        for p in self.PARAMETERS:
            value = getattr(self, p.name)
            problem = p.check(value)
            if problem:
                raise ParameterError(
                    f"{self.name}: parameter {p.name} = {value!r} is refused: it "
                    f"{problem} [{p.unit}]. Set {self.name}.{p.name} to an allowed value.")
        self._check_more()

    def _check_more(self) -> None:
        """Checks that involve several parameters; override where needed."""

    # -- discrete-time protocol ------------------------------------------------------
    def initialize(self, start_time: float = 0.0) -> None:
        self.check_parameters()
        self._reset(float(start_time))
        self._cache = None
        self._initialized = True

    def set_input(self, name: str, value: float) -> None:
        if name not in self._input_names:
            raise BlockError(f"{self.name}: unknown input {name!r}; inputs are "
                             f"{', '.join(self._input_names)}")
        setattr(self, name, float(value))
        self._cache = None

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set every input at once, in ``INPUTS`` order."""
        for name, value in zip(self._input_names, values):
            setattr(self, name, value)
        self._cache = None

    def outputs(self) -> tuple:
        """The outputs at the current time point, in ``OUTPUTS`` order."""
        if self._cache is None:
            self._cache = self._evaluate()
        return self._cache

    @property
    def initialized(self) -> bool:
        """Whether ``initialize`` has run, so that outputs are defined."""
        return self._initialized

    def invalidate(self) -> None:
        """Forget the cached outputs: call after setting input attributes directly."""
        self._cache = None

    def output(self, name: str) -> float:
        for k, o in enumerate(self.OUTPUTS):
            if o.name == name:
                return self.outputs()[k]
        raise BlockError(f"{self.name}: unknown output {name!r}")

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` with the current inputs held."""
        if self._cache is None:
            self._cache = self._evaluate()
        self._advance(t, h)
        self._cache = None

    # -- for subclasses ------------------------------------------------------------
    def _reset(self, start_time: float) -> None:
        raise NotImplementedError

    def _evaluate(self) -> tuple:
        raise NotImplementedError

    def _advance(self, t: float, h: float) -> None:
        raise NotImplementedError

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}(name={self.name!r}, {params})"
