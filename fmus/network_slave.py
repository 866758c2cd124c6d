"""A whole network behind FMI co-simulation (``export-fmu``): what the FMI 2.0 slave
(``fmus.network2.NetworkSlave``, pythonfmu) and the FMI 3.0 one
(``fmus.network3.NetworkSlave3``, pythonfmu3) do alike.

Thin, as the block slaves are: the generated subclass (``fmus.build.build_network``)
sets ``spec``, the plan ``orchestrator.running.export_fmu.export_plan`` made (the
FMU's inputs, outputs, parameters as ``instance.param``, their units and the inputs
each output feeds through from), and ``session``, the class that runs the network
(``NetworkSession``). The slave keeps the values a host sets before the run starts,
makes the session when the host leaves initialization mode (or first reads an output
in it) and hands every call to it.
"""
from __future__ import annotations

from typing import Dict, List, Tuple

from blocks import UNITS

from .adapter import keep_module_alive

__all__ = ["NetworkCore", "keep_module_alive", "INPUT", "OUTPUT", "PARAMETER"]

INPUT, OUTPUT, PARAMETER = "input", "output", "parameter"


class NetworkCore:
    """The first base of both versions' slaves, before the library's slave class. A
    version's slave sets ``ERROR`` and ``EXPERIMENT`` (its library's error status and
    ``DefaultExperiment``) and ``variable(kind, name, **common)``."""

    spec: dict = {}
    session: type = type(None)
    ERROR: object = None
    EXPERIMENT: type = type(None)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        spec = self.spec
        self.description = (f"the network {spec['name']} as one FMU: its blocks stepped "
                            "in process by formation-cosim's master")
        self.author = "formation-cosim developers"
        self.license = "MIT"
        exp = spec["experiment"]
        self.default_experiment = self.EXPERIMENT(start_time=exp["start"],
                                                  stop_time=exp["stop"],
                                                  step_size=exp["step"])
        self.kinds: List[Tuple[str, str]] = []          # vr -> (kind, name)
        self.values: Dict[str, float] = {**spec["inputs"], **spec["parameters"]}
        for kind, names in ((INPUT, spec["inputs"]), (OUTPUT, spec["outputs"]),
                            (PARAMETER, spec["parameters"])):
            for name in names:
                vr = len(self.kinds)
                self.kinds.append((kind, name))
                self.register_variable(self.variable(
                    kind, name, unit=spec["units"].get(name) or None,
                    getter=lambda vr=vr: self.get_values([vr])[0],
                    setter=lambda v, vr=vr: self.set_values([vr], [v])))
        self.running = None
        self.start_time, self.stop_time = exp["start"], None

    def variable(self, kind: str, name: str, **common):
        raise NotImplementedError

    def unit_definitions(self, extra=()) -> List[Tuple[str, Dict[str, str]]]:
        """``(unit, SI base-unit exponents)`` of every unit the variables use (and
        ``extra``)."""
        used = {u for u in self.spec["units"].values() if u} | set(extra)
        return [(u, UNITS.get(u, {})) for u in sorted(used)]

    def dependencies(self) -> List[Tuple[int, List[int], List[int]]]:
        """``(output vr, input vrs it feeds through from, parameter vrs)`` per output."""
        vr = {name: k for k, (_, name) in enumerate(self.kinds)}
        params = [vr[p] for p in self.spec["parameters"]]
        return [(vr[o], [vr[i] for i in self.spec["depends"][o]], params)
                for o in self.spec["outputs"]]

    # -- the life cycle ----------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        self._session()

    def _session(self):
        if self.running is None:
            spec = self.spec
            self.running = self.session(
                spec, {p: self.values[p] for p in spec["parameters"]},
                {i: self.values[i] for i in spec["inputs"]}, self.start_time,
                self.stop_time)
        return self.running

    def do_step(self, current_time: float, step_size: float) -> bool:
        # a failing step is a discard with the reason logged, as a block's is
        try:
            self._session().do_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - reported to the host
            self.log(f"{self.instance_name}: {exc}", self.ERROR)
            return False
        return True

    def terminate(self) -> None:
        if self.running is not None:
            self.running.close()
            self.running = None

    # -- values ------------------------------------------------------------------------
    def get_values(self, vrs) -> List[float]:
        kinds = [self.kinds[vr] for vr in vrs]
        outs = [name for kind, name in kinds if kind == OUTPUT]
        got = iter(self._session().get(outs) if outs else ())
        return [next(got) if kind == OUTPUT else self.values[name] for kind, name in kinds]

    def set_values(self, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            kind, name = self.kinds[vr]
            if kind == OUTPUT:
                raise ValueError(f"{name} is an output and cannot be set")
            if kind == PARAMETER and self.running is not None:
                raise ValueError(f"parameter {name} is fixed once the network runs; set "
                                 "it before ExitInitializationMode")
            self.values[name] = float(value)
            if kind == INPUT and self.running is not None:
                self.running.set_input(name, float(value))
