"""``NetworkSlave3``: a whole network behind FMI 3.0 co-simulation, on pythonfmu3
(``fmus.network_slave`` does the work): ``Float64`` variables with their units, the
``time`` variable FMI 3.0 requires, and a true ModelStructure, as ``fmus.base3`` has
for a block."""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element

from pythonfmu3 import DefaultExperiment, Fmi3Causality, Fmi3Status, Fmi3Variability, Float64
from pythonfmu3.enums import Fmi3Initial

from .base3 import _unit, model_structure
from .network_slave import INPUT, OUTPUT, PARAMETER, NetworkCore, keep_module_alive

__all__ = ["NetworkSlave3", "keep_module_alive"]

_CAUSALITY = {OUTPUT: Fmi3Causality.output, INPUT: Fmi3Causality.input,
              PARAMETER: Fmi3Causality.parameter}


class NetworkSlave3(NetworkCore):
    """Base of an exported network's FMI 3.0 slave; the generated class names
    ``Fmi3Slave`` itself after it (pythonfmu3 finds the slave class by its line)."""

    ERROR = Fmi3Status.error
    EXPERIMENT = DefaultExperiment

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.register_units([_unit(name, exponents)
                             for name, exponents in self.unit_definitions(extra=("s",))])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time [s]", unit="s",
                                       getter=lambda: self._time()))

    def _time(self) -> float:
        return self.running.t if self.running is not None else self.start_time

    def variable(self, kind: str, name: str, **common) -> Float64:
        fixed = kind == PARAMETER
        return Float64(name, causality=_CAUSALITY[kind],
                       variability=Fmi3Variability.fixed if fixed else Fmi3Variability.continuous,
                       initial=Fmi3Initial.exact if fixed else None, **common)

    def setup_experiment(self, start_time: float) -> None:
        self.start_time = float(start_time)

    def get_float64(self, vrs):
        time_vr = len(self.kinds)
        got = iter(self.get_values([vr for vr in vrs if vr != time_vr]))
        return [self._time() if vr == time_vr else next(got) for vr in vrs]

    def set_float64(self, vrs, values) -> None:
        self.set_values(vrs, values)

    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        model_structure(root, self.dependencies())
        return root
