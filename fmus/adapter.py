"""The one slave of a block, whatever the FMI version; ``fmus.base`` (FMI 2.0 on
pythonfmu) and ``fmus.base3`` (FMI 3.0 on pythonfmu3) add only what their library needs
in its own words.

Two layers, neither of which imports pythonfmu or pythonfmu3 (an FMU bundles this
module with the one library of its version):

- ``BlockAdapter``: one block behind value references. It numbers the block's
  variables outputs first, then inputs, then parameters (``0 .. n-1``), reads and
  writes them in batches, and keeps the rule that parameters may be set until
  initialization mode is left (FMI 2.0 and 3.0 both allow it for ``fixed``/``exact``
  parameters): they are checked when initialization mode is entered, and again when it
  is left if one changed. It also holds what a model description says of the block:
  its model attributes, its variables, its units, its ``DefaultExperiment`` (the
  block's own ``DEFAULT_EXPERIMENT``, none when it declares none) and which inputs
  each output depends on. Its error messages name the instance and the FMI call.
- ``AdapterSlave``: the calls both libraries make by the same names
  (``enter_initialization_mode``, ``exit_initialization_mode``, ``do_step``), written
  once over the adapter. A version's slave is ``class BlockSlave(AdapterSlave,
  Fmi2Slave)`` with its library's variable class, status and ``DefaultExperiment``.
"""
from __future__ import annotations

import math
import numbers
import reprlib
from typing import Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

from blocks import UNITS, Block, BlockError

from . import __version__

__all__ = ["BlockAdapter", "AdapterSlave", "OUTPUT", "INPUT", "PARAMETER", "UNITS",
           "EXPERIMENT_KEYS", "keep_module_alive", "output_problem"]

OUTPUT, INPUT, PARAMETER = 0, 1, 2

#: a block's ``DEFAULT_EXPERIMENT`` keys -> the keyword of pythonfmu's (and
#: pythonfmu3's) ``DefaultExperiment``
EXPERIMENT_KEYS = {"start": "start_time", "stop": "stop_time", "step": "step_size",
                   "tolerance": "tolerance"}

# pythonfmu 0.7.0's native loader runs the slave module's code once more at every
# fmi2Instantiate and then drops one reference to the module's globals that it never
# took (PyModule_GetDict returns a borrowed one); pythonfmu3's loader does the same.
# With a slave module as small as ours, the second instance of an FMU in one process
# then finds the module freed and crashes. Each slave module calls
# keep_module_alive(globals()) at import and at each of those re-runs, which balances
# that reference exactly.
_KEPT: list = []


def keep_module_alive(module_globals: dict) -> None:
    _KEPT.append(module_globals)


_SHOWN = reprlib.Repr()
_SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxtuple, _SHOWN.maxlist = 40, 40, 3, 3


#: the types of a tuple of outputs that need no closer look
_FLOATS = {float}


def output_problem(block_class: type, values) -> Optional[str]:
    """What is wrong with ``values``, returned by an instance of ``block_class``'s
    ``outputs()``: not one number per declared output, in ``OUTPUTS`` order (``"returned
    ...; expected ..."``, to follow ``outputs()`` in a message); None when nothing is. The one check of a block's outputs, in process
    (``orchestrator.fmi.inprocess``) and behind FMI 2.0 and 3.0 (``BlockAdapter``)."""
    names = [o.name for o in block_class.OUTPUTS]
    expected = f"expected {len(names)}, one per output: {', '.join(names)}"
    if not isinstance(values, (tuple, list)):
        return f"returned {_SHOWN.repr(values)}; {expected}"
    if len(values) != len(names):
        return (f"returned {len(values)} values {_SHOWN.repr(tuple(values))}; "
                f"{expected}")
    for name, value in zip(names, values):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f"returned {_SHOWN.repr(value)} for output {name}; expected a number"
    return None


class BlockAdapter:
    """One block behind value references, for the FMI version ``fmi`` (``"2"`` or
    ``"3"``, which only names the calls in messages); see the module's docstring."""

    def __init__(self, block_class: type, instance_name: str, fmi: str) -> None:
        self.block_class = block_class
        self.instance_name = instance_name
        self.enter_call = f"fmi{fmi}EnterInitializationMode"
        self.exit_call = f"fmi{fmi}ExitInitializationMode"
        self.block: Block = block_class(name=instance_name)
        self.start_time = 0.0
        self.time = 0.0           # the current communication point [s]
        self.kinds: List[Tuple[int, object]] = []     # vr -> (kind, index or attribute)
        self.declarations = []                        # vr -> the block's declaration
        for k, o in enumerate(block_class.OUTPUTS):
            self._add(OUTPUT, k, o)
        for i in block_class.INPUTS:
            self._add(INPUT, i.name, i)
        for p in block_class.PARAMETERS:
            self._add(PARAMETER, p.name, p)
        self.n_outputs = len(block_class.OUTPUTS)
        self._plans: Dict[tuple, Optional[List[int]]] = {}
        self.stale = False      # a parameter changed after the block was initialized
        self.fixed = False      # initialization mode was left: parameters are fixed

    def _add(self, kind: int, key, decl) -> None:
        self.kinds.append((kind, key))
        self.declarations.append(decl)

    def variables(self) -> Iterator[Tuple[int, int, object]]:
        """``(value reference, kind, declaration)`` for every variable, in order."""
        for vr, ((kind, _), decl) in enumerate(zip(self.kinds, self.declarations)):
            yield vr, kind, decl

    def scalar(self, vr: int):
        """The value of one variable (for the libraries' per-variable getters)."""
        kind, key = self.kinds[vr]
        if kind == OUTPUT:
            return self.outputs()[key]
        return getattr(self.block, key)

    def outputs(self) -> tuple:
        """The block's outputs, checked (``output_problem``): a wrong number of
        values or one that is not a number raises ``BlockError`` naming the instance,
        the output, what was returned and what was expected."""
        out = self.block.outputs()
        # the types in one C-level pass (a generator over the values cost the hot get
        # about half as much again); anything but a tuple of floats is looked at closely
        if (type(out) is not tuple or len(out) != self.n_outputs
                or {*map(type, out)} != _FLOATS):
            problem = output_problem(self.block_class, out)
            if problem:
                raise BlockError(f"{self.instance_name}: outputs() {problem}")
        return out

    # -- the model description -------------------------------------------------------
    def describe(self, slave, experiment_class: type) -> None:
        """Set the model attributes both libraries read from the slave (description,
        author, version, license, default experiment); ``experiment_class`` is the
        library's ``DefaultExperiment``."""
        slave.description = self.block_class.DESCRIPTION
        slave.author = "formation-cosim developers"
        slave.version = __version__
        slave.license = "MIT"
        experiment = self.default_experiment()
        slave.default_experiment = (None if experiment is None else experiment_class(
            **{EXPERIMENT_KEYS[k]: v for k, v in experiment.items()}))

    def default_experiment(self) -> Optional[Dict[str, float]]:
        """The block's ``DEFAULT_EXPERIMENT`` checked (known keys, finite numbers), or
        None when it declares none."""
        declared = getattr(self.block_class, "DEFAULT_EXPERIMENT", None)
        if declared is None:
            return None
        where = f"{self.block_class.__name__}.DEFAULT_EXPERIMENT"
        if not isinstance(declared, Mapping):
            raise BlockError(f"{where} must be None or a dict of {', '.join(EXPERIMENT_KEYS)} "
                             f"[s], got {type(declared).__name__}")
        out = {}
        for key, value in declared.items():
            if key not in EXPERIMENT_KEYS:
                raise BlockError(f"{where}: unknown key {key!r}; the keys are "
                                 f"{', '.join(EXPERIMENT_KEYS)}")
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value)):
                raise BlockError(f"{where}: {key} = {value!r} must be a finite number")
            out[key] = float(value)
        return out

    def register(self, slave, variable: Callable[..., object]) -> None:
        """Register every variable with ``slave``, each made by
        ``variable(kind, decl, description=..., getter=..., setter=...)`` (the
        library's class with its causality and variability for ``kind``); the
        library's value references must be the adapter's."""
        for vr, kind, decl in self.variables():
            var = variable(kind, decl, description=f"{decl.description} [{decl.unit}]",
                           getter=(lambda vr=vr: self.scalar(vr)),
                           setter=(None if kind == OUTPUT else
                                   (lambda value, vr=vr: self.set([vr], [value]))))
            slave.register_variable(var)
            if var.value_reference != vr:
                raise RuntimeError(f"{self.block_class.__name__}: value reference "
                                   f"{var.value_reference} != {vr}")

    def units(self, extra: Sequence[str] = ()) -> List[Tuple[str, Dict[str, str]]]:
        """``(unit, SI base-unit exponents)`` of every unit the variables use (and
        ``extra``), sorted: ``blocks.UNITS`` or the block's ``UNIT_DEFINITIONS``."""
        known = {**UNITS, **self.block_class.UNIT_DEFINITIONS}
        return [(u, known[u]) for u in sorted({*(d.unit for d in self.declarations), *extra})]

    def output_dependencies(self) -> List[Tuple[int, List[int], List[int]]]:
        """``(output vr, input vrs it depends on, parameter vrs)`` per output: the
        inputs from its ``depends``, the parameters for the initial unknowns."""
        vr_of = {(kind, decl.name): vr for vr, kind, decl in self.variables()}
        params = [vr for vr, kind, _ in self.variables() if kind == PARAMETER]
        out = []
        for vr, kind, decl in self.variables():
            if kind == OUTPUT:
                out.append((vr, sorted(vr_of[(INPUT, d)] for d in decl.depends), params))
        return out

    # -- life cycle ------------------------------------------------------------------
    def setup(self, start_time: float) -> None:
        self.start_time = self.time = float(start_time)

    def enter_initialization(self) -> None:
        self.block.initialize(self.start_time)
        self.stale = False

    def exit_initialization(self) -> None:
        if self.stale:            # a parameter set in initialization mode
            self.block.initialize(self.start_time)
            self.stale = False
        self.fixed = True

    def step(self, t: float, h: float) -> Optional[str]:
        """Advance; ``None``, or the reason the step failed (the slave reports it as a
        discard with that message, so the host can still free the instance)."""
        try:
            self.block.step(t, h)
        except Exception as exc:  # noqa: BLE001 - reported to the host, not hidden
            return f"{self.instance_name}: step from t = {t!r} s failed: {exc!r}"
        self.time = t + h
        return None

    # -- batched access --------------------------------------------------------------
    def get(self, vrs: Sequence[int]) -> List[float]:
        key = tuple(vrs)
        plan = self._plans.get(key, False)
        if plan is False:
            kinds = [self.kinds[vr] for vr in vrs]
            plan = [k[1] for k in kinds] if all(k[0] == OUTPUT for k in kinds) else None
            self._plans[key] = plan
        block = self.block
        if self.stale:
            block.initialize(self.start_time)
            self.stale = False
        if plan is not None:
            if not block.initialized:
                raise BlockError(f"{self.instance_name}: outputs are defined only after "
                                 f"{self.enter_call}")
            out = self.outputs()
            return [out[k] for k in plan]
        return [self.scalar(vr) for vr in vrs]

    def set(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        block = self.block
        kinds = self.kinds
        for vr, value in zip(vrs, values):
            kind, name = kinds[vr]
            if kind == INPUT:
                setattr(block, name, value)
            elif kind == PARAMETER:
                if self.fixed:
                    raise BlockError(f"{self.instance_name}: parameter {name} is fixed; set "
                                     f"it before {self.exit_call}")
                block.set_parameter(name, value)
                self.stale = block.initialized
            else:
                raise BlockError(f"{self.instance_name}: "
                                 f"{self.block_class.OUTPUTS[name].name} is an output and "
                                 "cannot be set")
        block.invalidate()


class AdapterSlave:
    """What the slaves of both FMI versions do alike; the first base of
    ``fmus.base.BlockSlave`` and ``fmus.base3.BlockSlave3``, before the library's
    slave class. A version's slave sets ``FMI``, ``ERROR`` (its library's error
    status), ``EXPERIMENT`` (its ``DefaultExperiment``) and ``variable``; a generated
    subclass sets ``block_class``."""

    block_class: type = Block
    FMI: str = ""                       # "2" or "3"
    ERROR: object = None                # the library's error status
    EXPERIMENT: Optional[type] = None   # the library's DefaultExperiment

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(self.block_class, self.instance_name, self.FMI)
        self.block = self.adapter.block
        self.adapter.describe(self, self.EXPERIMENT)
        self.adapter.register(self, self.variable)

    def variable(self, kind: int, decl, **common):
        """The library's variable for one declaration (see ``BlockAdapter.register``)."""
        raise NotImplementedError

    # -- FMI life cycle: the same names in pythonfmu and pythonfmu3 --------------------
    def enter_initialization_mode(self) -> None:
        self.adapter.enter_initialization()

    def exit_initialization_mode(self) -> None:
        self.adapter.exit_initialization()

    def do_step(self, current_time: float, step_size: float) -> bool:
        # An exception escaping into the library is reported as fatal and leaves the
        # instance unusable; a failing step is reported as a discard instead, with the
        # reason in the log, so the host can still terminate and free it.
        problem = self.adapter.step(current_time, step_size)
        if problem is not None:
            self.log(problem, self.ERROR)
            return False
        return True
