"""``BlockSlave3``: the FMI 3.0 slave of a block, on pythonfmu3's ``Fmi3Slave``, from the
same block class and the same ``fmus.adapter`` as the FMI 2.0 slave (``fmus.base``).

What pythonfmu3 needs in its own words, and nothing else:

- ``Float64`` variables with FMI 3.0's causality, variability and ``initial``, each
  with its ``unit``, and the units registered as pythonfmu3's ``Unit`` (it writes
  ``UnitDefinitions`` itself);
- ``time``, the one ``independent`` variable FMI 3.0 requires, after the block's;
- ``setup_experiment(start)`` and ``get_float64``/``set_float64``;
- a true ModelStructure: each ``<Output>`` lists the value references of the inputs it
  depends on (``dependencies=""`` where it depends on none), and every output is an
  ``<InitialUnknown>`` that depends on those inputs and on the parameters.
"""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import (DefaultExperiment, Fmi3Causality, Fmi3Slave, Fmi3Status,
                        Fmi3Variability, Float64)
from pythonfmu3.enums import Fmi3Initial
from pythonfmu3.unit import Unit

from .adapter import INPUT, OUTPUT, PARAMETER, AdapterSlave, keep_module_alive

__all__ = ["BlockSlave3", "keep_module_alive", "model_structure"]

_CAUSALITY = {OUTPUT: Fmi3Causality.output, INPUT: Fmi3Causality.input,
              PARAMETER: Fmi3Causality.parameter}


class BlockSlave3(AdapterSlave, Fmi3Slave):
    """Base of the FMI 3.0 slaves; a subclass sets ``block_class``."""

    FMI = "3"
    ERROR = Fmi3Status.error
    EXPERIMENT = DefaultExperiment

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.register_units([_unit(name, exponents)
                             for name, exponents in self.adapter.units(extra=("s",))])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time [s]", unit="s",
                                       getter=lambda: self.adapter.time))

    def variable(self, kind: int, decl, **common) -> Float64:
        fixed = kind == PARAMETER
        return Float64(decl.name, causality=_CAUSALITY[kind],
                       variability=Fmi3Variability.fixed if fixed else Fmi3Variability.continuous,
                       initial=Fmi3Initial.exact if fixed else None, unit=decl.unit, **common)

    def setup_experiment(self, start_time: float) -> None:
        self.adapter.setup(start_time)

    def get_float64(self, vrs):
        return self.adapter.get(vrs)

    def set_float64(self, vrs, values) -> None:
        self.adapter.set(vrs, values)

    # -- modelDescription.xml ----------------------------------------------------------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        model_structure(root, self.adapter.output_dependencies())
        return root


def model_structure(root: Element, deps) -> None:
    """Replace pythonfmu3's ModelStructure of ``root`` by the true one of ``deps``,
    ``(output vr, input vrs, parameter vrs)`` per output (``fmus.network3`` too)."""
    old = root.find("ModelStructure")
    index = list(root).index(old)
    root.remove(old)
    structure = Element("ModelStructure")
    root.insert(index, structure)
    for vr, inputs, _ in deps:
        SubElement(structure, "Output", valueReference=str(vr),
                   dependencies=" ".join(map(str, inputs)))
    for vr, inputs, params in deps:
        SubElement(structure, "InitialUnknown", valueReference=str(vr),
                   dependencies=" ".join(map(str, sorted(inputs + params))))


def _unit(name: str, exponents: Dict[str, str]) -> Unit:
    """pythonfmu3's ``Unit`` from FMI's base-unit exponents (strings, as in
    ``blocks.UNITS``)."""
    return Unit(name, **{k: (float(v) if k in ("factor", "offset") else int(v))
                         for k, v in exponents.items()})
