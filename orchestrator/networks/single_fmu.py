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

An input file (``--input FILE.csv``) is fmpy's: a first column ``time`` and one
column per input, read by ``fmpy.util.read_csv``, applied as ``simulate_fmu``'s
``Input`` applies it (its own ``Input.interpolate``): Real inputs of continuous
variability linearly interpolated at ``t_k`` (after the event at a repeated time),
the others (discrete Real, Integer, Boolean, Enumeration) held from the last row at or
before ``t_k``, the first and the last rows held outside the table; set at ``t_0``
before the initialization ends and at each ``t_k`` before the step from it
(``Network.input_signals``). fmpy also steps to an input event between two
communication points; this master steps on the grid, so such a file is refused naming
the time.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Dict, Optional

from ..errors import NetworkError
from .network import Experiment, Network

__all__ = ["is_fmu", "fmu_network", "default_experiment", "parse_start", "read_input"]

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
                start_values: Optional[Dict[str, object]] = None,
                step: Optional[float] = None, input_file: Optional[Path] = None) -> Network:
    """The network of the one FMU at ``path``: see the module's docstring; ``stop``
    and ``step`` the caller's, ``input_file`` fmpy's input file."""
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
    if step is not None:
        net.experiment.step = float(step)
    net.add(name, str(path.resolve()), **dict(start_values or {}))
    if input_file is not None:
        net.input_signals[name] = read_input(Path(input_file), md, net.experiment)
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


def read_input(path: Path, md, experiment: Experiment):
    """fmpy's input file ``path`` for the FMU of ``md`` as the structured array
    ``simulate_fmu(input=...)`` takes, refused in one line where this master would not
    apply it as fmpy does: a column that is no input (fmpy ignores it), a String input
    (fmpy sets none), an event between the points of the grid ``experiment`` steps on."""
    import numpy as np
    from fmpy.simulation import Input
    from fmpy.util import read_csv
    where = f"--input {path}"
    try:
        signals = read_csv(str(path))
    except OSError as exc:
        raise NetworkError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    except (ValueError, IndexError) as exc:
        raise NetworkError(f"{where}: not fmpy's input file (a time column, then one "
                           f"number column per input): {exc}") from None
    names = signals.dtype.names
    if names[0] != "time":
        raise NetworkError(f"{where}: the first column is {names[0]!r}; fmpy's input file "
                           "starts with a time column named time")
    if len(signals) and np.any(np.diff(signals["time"]) < 0):
        raise NetworkError(f"{where}: the times go back; give them in order (a time "
                           "twice is an event)")
    variables = {v.name: v for v in md.modelVariables}
    for col in names[1:]:
        v = variables.get(col)
        if v is None or v.causality != "input":
            inputs = [n for n, x in variables.items() if x.causality == "input"]
            raise NetworkError(f"{where}: column {col!r} is not an input of the FMU; its "
                               f"inputs are {', '.join(inputs) or 'none'}")
        if v.type not in ("Real", "Float64", "Integer", "Int32", "Boolean", "Enumeration"):
            raise NetworkError(f"{where}: column {col!r}: {v.type} inputs are not set from "
                               "an input file (fmpy sets none)")
        if v.shape:
            raise NetworkError(f"{where}: column {col!r} is an array; give scalar inputs")
    t0, h, n = experiment.start, experiment.step, experiment.steps()
    for t_event in map(float, Input.findEvents(signals, md)):
        if not (t0 < t_event < experiment.stop):
            continue
        k = round((t_event - t0) / h)
        if not math.isclose(t0 + k * h, t_event) or not 0 < k < n:   # fmpy's isclose
            raise NetworkError(
                f"{where}: an input event at t = {t_event!r} s falls between the "
                f"communication points t_0 + k h (h = {h!r} s); fmpy steps to it, this "
                "master steps on the grid: choose a --step that puts it on the grid")
    return signals
