"""``NetworkSlave``: a whole network behind FMI 2.0 co-simulation, on pythonfmu
(``fmus.network_slave`` does the work). pythonfmu writes no units and no true
ModelStructure: ``to_xml`` adds both, as ``fmus.base`` does for a block."""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .base import model_structure
from .network_slave import INPUT, OUTPUT, PARAMETER, NetworkCore, keep_module_alive

__all__ = ["NetworkSlave", "keep_module_alive"]

_CAUSALITY = {OUTPUT: Fmi2Causality.output, INPUT: Fmi2Causality.input,
              PARAMETER: Fmi2Causality.parameter}


class NetworkSlave(NetworkCore, Fmi2Slave):
    """Base of an exported network's FMI 2.0 slave."""

    ERROR = Fmi2Status.error
    EXPERIMENT = DefaultExperiment

    def variable(self, kind: str, name: str, unit=None, **common) -> Real:
        fixed = kind == PARAMETER
        return Real(name, causality=_CAUSALITY[kind],
                    variability=Fmi2Variability.fixed if fixed else Fmi2Variability.continuous,
                    initial=Fmi2Initial.exact if fixed else None, **common)

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self.start_time, self.stop_time = float(start_time), stop_time

    def get_real(self, vrs):
        return self.get_values(vrs)

    def set_real(self, vrs, values) -> None:
        self.set_values(vrs, values)

    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        units = self.spec["units"]
        unit_defs = Element("UnitDefinitions")
        for name, exponents in self.unit_definitions():
            SubElement(SubElement(unit_defs, "Unit", name=name), "BaseUnit", exponents)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_defs)
        for sv, (_, name) in zip(root.find("ModelVariables"), self.kinds):
            if units.get(name):
                sv.find("Real").set("unit", units[name])
        model_structure(root, self.dependencies())
        return root
