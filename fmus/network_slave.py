"""``NetworkSlave``: a whole network behind FMI 2.0 co-simulation (``export-fmu``).

Thin, as the block slaves are: the generated subclass (``fmus.build.build_network``)
sets ``spec``, the plan ``orchestrator.running.export_fmu.export_plan`` made (the
FMU's inputs, outputs, parameters as ``instance.param`` and their feed-through), and
``session``, the class that runs the network (``NetworkSession``). This slave keeps
the values a host sets before the run starts, makes the session when the host leaves
initialization mode (or first reads an output in it) and hands every call to it.
"""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .adapter import keep_module_alive

__all__ = ["NetworkSlave", "keep_module_alive"]

INPUT, OUTPUT, PARAMETER = "input", "output", "parameter"


class NetworkSlave(Fmi2Slave):
    """Base of an exported network's slave; a subclass sets ``spec`` and ``session``."""

    spec: dict = {}
    session: type = type(None)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        spec = self.spec
        self.description = (f"the network {spec['name']} as one FMU: its blocks stepped "
                            "in process by formation-cosim's master")
        self.author = "formation-cosim developers"
        self.license = "MIT"
        exp = spec["experiment"]
        self.default_experiment = DefaultExperiment(start_time=exp["start"],
                                                    stop_time=exp["stop"],
                                                    step_size=exp["step"])
        self.kinds = []                 # vr -> (kind, name)
        self.values: Dict[str, float] = {**spec["inputs"], **spec["parameters"]}
        for name in spec["inputs"]:
            self._add(INPUT, name, Fmi2Causality.input, Fmi2Variability.continuous, None)
        for name in spec["outputs"]:
            self._add(OUTPUT, name, Fmi2Causality.output, Fmi2Variability.continuous, None)
        for name in spec["parameters"]:
            self._add(PARAMETER, name, Fmi2Causality.parameter, Fmi2Variability.fixed,
                      Fmi2Initial.exact)
        self.running = None
        self.start_time, self.stop_time = exp["start"], None

    def _add(self, kind, name, causality, variability, initial) -> None:
        vr = len(self.kinds)
        self.kinds.append((kind, name))
        self.register_variable(Real(name, causality=causality, variability=variability,
                                    initial=initial,
                                    getter=lambda vr=vr: self.get_real([vr])[0],
                                    setter=lambda v, vr=vr: self.set_real([vr], [v])))

    # -- the life cycle ----------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self.start_time, self.stop_time = float(start_time), stop_time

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
        try:
            self._session().do_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - reported to the host as a discard
            self.log(f"{self.instance_name}: {exc}", Fmi2Status.error)
            return False
        return True

    def terminate(self) -> None:
        if self.running is not None:
            self.running.close()
            self.running = None

    # -- values ------------------------------------------------------------------------
    def get_real(self, vrs):
        kinds = [self.kinds[vr] for vr in vrs]
        outs = [name for kind, name in kinds if kind == OUTPUT]
        got = iter(self._session().get(outs) if outs else ())
        return [next(got) if kind == OUTPUT else self.values[name] for kind, name in kinds]

    def set_real(self, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            kind, name = self.kinds[vr]
            if kind == OUTPUT:
                raise ValueError(f"{name} is an output and cannot be set")
            if kind == PARAMETER and self.running is not None:
                raise ValueError(f"parameter {name} is fixed once the network runs; set "
                                 "it before fmi2ExitInitializationMode")
            self.values[name] = float(value)
            if kind == INPUT and self.running is not None:
                self.running.set_input(name, float(value))

    # -- modelDescription.xml ----------------------------------------------------------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        """Units on every variable, and a true ModelStructure: each output lists the
        inputs it reflects at the same time point (``spec['depends']``)."""
        root = super().to_xml(model_options)
        units = self.spec["units"]
        unit_defs = Element("UnitDefinitions")
        for unit in sorted({u for u in units.values() if u}):
            SubElement(unit_defs, "Unit", name=unit)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_defs)
        for sv, (_, name) in zip(root.find("ModelVariables"), self.kinds):
            if units.get(name):
                sv.find("Real").set("unit", units[name])
        index = {name: str(vr + 1) for vr, (_, name) in enumerate(self.kinds)}
        params = [index[p] for p in self.spec["parameters"]]
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for name in self.spec["outputs"]:
            deps = [index[i] for i in self.spec["depends"][name]]
            SubElement(outputs, "Unknown", index=index[name], dependencies=" ".join(deps))
            SubElement(initial, "Unknown", index=index[name],
                       dependencies=" ".join(sorted(deps + params, key=int)))
        return root
