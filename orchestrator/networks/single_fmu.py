"""One FMU as a network of one, as ``fmpy simulate X.fmu`` runs it.

``fmu_network("Dahlquist.fmu", stop=3.0)`` is a network with one block, named after
the FMU's model identifier, no wires, every output recorded (the master records every
output), and the experiment of the FMU's ``DefaultExperiment`` with fmpy's rules
(``fmpy.simulation.simulate_fmu``) where it says nothing:

* start: ``startTime``, else 0 s;
* stop: the caller's, else ``stopTime``, else start + 1 s;
* step: ``fixedInternalStepSize`` (FMI 3.0), else ``stepSize``, each doubled until the
  run has at most 1000 steps; else fmpy's ``auto_interval`` of the span (500 to 1000
  steps of a round number).

Start values (``--start NAME=VALUE``) are the block's parameters, typed as the
variable by the master (``orchestrator.fmi.model.coerce_value``).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, Optional

from ..errors import NetworkError
from .network import Experiment, Network

__all__ = ["is_fmu", "fmu_network", "default_experiment", "parse_start"]

#: fmpy's limit of communication points before it doubles a default step
MAX_DEFAULT_STEPS = 1000


def is_fmu(arg) -> bool:
    """Whether a command-line argument names an FMU file."""
    return str(arg).lower().endswith(".fmu")


def default_experiment(md, stop: Optional[float] = None) -> Experiment:
    """The experiment fmpy's ``simulate_fmu`` would run for the model description
    ``md`` (start, ``stop`` or the default's, step), in fmpy's rules."""
    from fmpy.util import auto_interval
    de = md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    if stop is None:
        stop = (float(de.stopTime) if de is not None and de.stopTime is not None
                else start + 1.0)
    stop = float(stop)
    cs = md.coSimulation
    fixed = getattr(cs, "fixedInternalStepSize", None) if cs is not None else None
    if fixed is not None:
        step = float(fixed)
    elif de is not None and de.stepSize is not None:
        step = float(de.stepSize)
    else:
        step = None
    if step is not None:
        while (stop - start) / step > MAX_DEFAULT_STEPS:
            step *= 2
    elif stop > start:
        step = float(auto_interval(stop - start))
    else:
        step = Experiment().step     # Experiment.steps() refuses stop <= start
    return Experiment(start=start, stop=stop, step=step)


def _instance_name(md, path: Path) -> str:
    """The block's name: the model identifier, in the letters a block name takes."""
    ident = (md.coSimulation.modelIdentifier if md.coSimulation is not None
             else md.modelName or path.stem)
    name = re.sub(r"[^A-Za-z0-9_]", "_", ident)
    return name if re.match(r"[A-Za-z_]", name) else f"fmu_{name}"


def fmu_network(path: Path, stop: Optional[float] = None,
                start_values: Optional[Dict[str, object]] = None) -> Network:
    """The network of the one FMU at ``path``: see the module's docstring."""
    from ..fmi.units import FmuCache
    path = Path(path)
    if not path.is_file():
        raise NetworkError(f"{path}: no such FMU file")
    cache = FmuCache()
    try:
        md = cache.model_description(path)    # the master's checks, its refusals
    finally:
        cache.close()
    name = _instance_name(md, path)
    net = Network(name=path.stem, experiment=default_experiment(md, stop))
    net.add(name, str(path.resolve()), **dict(start_values or {}))
    net.source = path
    net.base = path.resolve().parent
    return net


def parse_start(text: str, parse_value):
    """``NAME=VALUE`` of ``--start`` -> ``(name, value)``; the value as ``parse_value``
    (the CLI's) reads it, then typed as the variable by the master."""
    name, sep, value = str(text).partition("=")
    if not sep or not name.strip() or not value.strip():
        raise NetworkError(f"--start {text!r}: expected NAME=VALUE, for example k=2")
    return name.strip(), parse_value(value)
