"""A whole network as one FMI 2.0 or 3.0 co-simulation FMU (``formation-cosim export-fmu``).

Two halves, both here so that what the FMU holds and what runs inside it are read in
one place:

- ``export_fmu(net, out, ...)`` plans the FMU: its inputs (the network's unwired
  inputs, and the inputs ``inputs`` names, whose wires it cuts), its outputs
  (``outputs``, by default what the network's annotations suggest:
  ``Annotation.exported``, for a formation every robot's pose and every follower's
  ``e_L``, ``e_Psi``), its parameters (every block's, as ``instance.param``) and which
  outputs feed through from which inputs (the schedule's dependencies followed along
  the wires). That plan is a JSON table written into the FMU's generated slave
  (``fmus.network_slave``), built by ``fmus.build.build_network``.
- ``NetworkSession``, which the slave makes when it leaves initialization mode: the
  network run by our master in the FMU's process on the in-process backend, one
  ``Master.steps`` resumption per step of the network, a whole number of them per
  ``fmi2DoStep``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from blocks import registry

from ..errors import NetworkError, fmt_time
from ..fmi.cache import FmuCache
from ..networks.network import Experiment, Network, annotation_kind, split_ref
from .master import Master, RunOptions, interfaces_of
from .schedule import plan

__all__ = ["export_fmu", "export_plan", "NetworkSession"]

#: steps of the network an FMU host may take when it gives no stop time
_OPEN_END = 10 ** 9


def _names(refs: Sequence[str], what: str, known: Sequence[str], hint: str) -> List[str]:
    out = []
    for ref in refs:
        inst, var = split_ref(ref, f"--{what} {ref}")
        name = f"{inst}.{var}"
        if name not in known:
            raise NetworkError(f"--{what} {ref}: no {hint} {name!r} in the network; use "
                               f"INSTANCE.VAR, for example {known[0] if known else '?'}")
        if name not in out:
            out.append(name)
    return out


def export_plan(net: Network, inputs: Sequence[str] = (), outputs: Sequence[str] = (),
                stepping: str = "zero-delay", algebraic_loops: str = "refuse") -> dict:
    """The table the FMU's slave holds (see the module's docstring)."""
    for name, b in net.blocks.items():
        if not registry.is_builtin(str(b.fmu)):
            raise NetworkError(f"block {name!r}: export-fmu bundles the built-in blocks "
                               f"({', '.join(registry.builtin_names())}), not {b.fmu!r}")
    itfs = interfaces_of(net, fmu_dir=None, cache=FmuCache(), backend="inprocess")
    every_input = [f"{n}.{i}" for n, itf in itfs.items() for i in itf.inputs]
    cut = _names(inputs, "input", every_input, "input")
    net = net.copy()
    net.connections = [c for c in net.connections if c.dst not in cut]
    sched = plan(net, itfs, algebraic_loops)
    fmu_inputs = list(sched.unconnected)
    if outputs:
        fmu_outputs = _names(outputs, "output", sched.columns, "numeric output")
    else:
        suggested = [annotation_kind(k).exported(net, v, sched.columns)
                     for k, v in net.annotations.items()]
        fmu_outputs = [c for cols in suggested if cols for c in cols] or list(sched.columns)
    start_of = {f"{n}.{i}": float(v.start) for n, itf in itfs.items()
                for i, v in itf.inputs.items()}
    parameters = {}
    for n, itf in itfs.items():
        for p, v in itf.parameters.items():
            value = net.blocks[n].parameters.get(p, v.start)
            parameters[f"{n}.{p}"] = float(value)
    exp = net.experiment
    exp.steps()                            # refuses a step that does not divide
    return {"name": net.name, "network": net.to_dict(),
            "stepping": stepping, "algebraic_loops": algebraic_loops,
            "inputs": {i: start_of[i] for i in fmu_inputs},
            "outputs": fmu_outputs,
            "units": {c: _unit(itfs, c) for c in [*fmu_inputs, *fmu_outputs, *parameters]},
            "parameters": parameters,
            "depends": {o: _feed_through(o, sched, fmu_inputs) for o in fmu_outputs},
            "experiment": {"start": exp.start, "stop": exp.stop, "step": exp.step}}


def _unit(itfs, ref: str) -> str:
    inst, var = ref.split(".", 1)
    v = next((x for x in itfs[inst].variables if x.name == var), None)
    return (v.unit or "") if v is not None else ""


def _feed_through(output: str, sched, fmu_inputs: List[str]) -> List[str]:
    """The FMU's inputs ``output`` reflects at the same time point: the inputs its
    unit's output depends on, followed back along the wires to unwired ones."""
    found, seen = [], set()
    todo = [output]
    while todo:
        inst, var = todo.pop().split(".", 1)
        for i in sched.interfaces[inst].depends.get(var, ()):
            ref = f"{inst}.{i}"
            if ref in seen:
                continue
            seen.add(ref)
            if ref in fmu_inputs:
                found.append(ref)
            elif (inst, i) in sched.sources:
                todo.append(".".join(sched.sources[(inst, i)]))
    return [i for i in fmu_inputs if i in found]


def export_fmu(net: Network, out: Path, inputs: Sequence[str] = (),
               outputs: Sequence[str] = (), stepping: str = "zero-delay",
               algebraic_loops: str = "refuse", fmi: str = "2") -> Path:
    """Write ``net`` as the co-simulation FMU ``out``, FMI 2.0 or 3.0 (``fmi="3"``)."""
    from fmus.build import build_network
    spec = export_plan(net, inputs, outputs, stepping, algebraic_loops)
    return build_network(_model_name(Path(out).stem), json.dumps(spec, sort_keys=True),
                         Path(out), fmi=fmi)


def _model_name(stem: str) -> str:
    """A Python class name (the FMU's model name) from the file's name."""
    name = "".join(c if c.isalnum() else "_" for c in stem) or "Network"
    return name if name[0].isalpha() else f"N{name}"


class NetworkSession:
    """The network of ``spec`` run by the master, one step of the network at a time,
    with ``parameters`` (``instance.param`` -> value) and ``inputs`` (the FMU's
    inputs' values) from ``start`` to ``stop`` (None: open-ended)."""

    def __init__(self, spec: dict, parameters: Dict[str, float], inputs: Dict[str, float],
                 start: float, stop: Optional[float]) -> None:
        net = Network.from_dict(spec["network"], where=f"the network of {spec['name']}")
        for ref, value in parameters.items():
            inst, p = ref.split(".", 1)
            net.blocks[inst].parameters[p] = value
        h = net.experiment.step
        n = _OPEN_END if stop is None else max(1, math.ceil((stop - start) / h - 1e-9))
        net.experiment = Experiment(start=start, stop=start + n * h, step=h)
        self.h = h
        self.master = Master(net, RunOptions(backend="inprocess", keep_rows=False,
                                             stepping=spec["stepping"],
                                             algebraic_loops=spec["algebraic_loops"]))
        self._opened = self.master.opened()
        self._opened.__enter__()
        try:
            self._steps = self.master.steps()
            self.t = next(self._steps)
            values = self.master.values
            self._col = {c: values.num[c] for c in spec["outputs"]}
            self._set = {}
            for ref in spec["inputs"]:
                inst, var = ref.split(".", 1)
                self._set[ref] = self.master.units[inst].writer("Real", [var])
            self.dirty = False
            for ref, value in inputs.items():
                self.set_input(ref, value)
        except BaseException:
            self.close()
            raise

    def set_input(self, ref: str, value: float) -> None:
        setter, buf = self._set[ref]
        buf[0] = value
        if setter() > 1:
            raise NetworkError(f"{ref} = {value!r} at t = {fmt_time(self.t)} s refused")
        self.dirty = True

    def _fresh(self) -> None:
        if self.dirty:
            self.master.reread(self.t)
            self.dirty = False

    def get(self, refs: Sequence[str]) -> List[float]:
        self._fresh()
        y = self.master.values.y
        return [float(y[self._col[r]]) for r in refs]

    def do_step(self, t: float, step: float) -> None:
        """Step from ``t`` (the current time point) by ``step``, a whole number of the
        network's steps."""
        h = self.h
        m = round(step / h)
        if m < 1 or abs(m * h - step) > 1e-9 * max(h, abs(step)):
            raise NetworkError(f"communication step {step!r} s at t = {fmt_time(t)} s: "
                               f"give a whole multiple of the network's step {h!r} s")
        if abs(t - self.t) > 1e-9 * max(1.0, abs(t)):
            raise NetworkError(f"a step from t = {fmt_time(t)} s: the network is at "
                               f"t = {fmt_time(self.t)} s")
        self._fresh()
        for _ in range(m):
            try:
                self.t = next(self._steps)
            except StopIteration:
                raise NetworkError(f"a step past the stop time "
                                   f"{fmt_time(self.master.net.experiment.stop)} s the "
                                   "host gave") from None

    def close(self) -> None:
        steps = getattr(self, "_steps", None)
        if steps is not None:
            steps.close()
        self._opened.__exit__(None, None, None)
