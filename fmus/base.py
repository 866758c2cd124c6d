"""``BlockSlave``: the FMI 2.0 slave of a block, on pythonfmu's ``Fmi2Slave``.

Everything that does not depend on the FMI version (the block, its value references,
batched reads and writes, the parameter rules of initialization mode, a failing step
reported as a discard, the model attributes and the default experiment) is
``fmus.adapter``; this module holds only what pythonfmu needs in its own words:

- ``Real`` variables with FMI 2.0's causality, variability and ``initial``;
- ``setup_experiment(start, stop, tolerance)`` and ``get_real``/``set_real``;
- the units: pythonfmu writes neither ``UnitDefinitions`` nor a variable's ``unit``,
  so ``to_xml`` adds both;
- a true ModelStructure: pythonfmu lists outputs without ``dependencies`` (which FMI
  2.0 reads as "depends on every input") and omits ``InitialUnknowns`` (which fmpy's
  validation requires); ``to_xml`` writes both from the block's ``depends``, by FMI
  2.0's 1-based variable index.
"""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .adapter import INPUT, OUTPUT, PARAMETER, UNITS, AdapterSlave, keep_module_alive

__all__ = ["BlockSlave", "UNITS", "keep_module_alive", "model_structure"]

_CAUSALITY = {OUTPUT: Fmi2Causality.output, INPUT: Fmi2Causality.input,
              PARAMETER: Fmi2Causality.parameter}


class BlockSlave(AdapterSlave, Fmi2Slave):
    """Base of every FMI 2.0 slave; a subclass sets ``block_class`` (``fmus.build``
    generates them)."""

    FMI = "2"
    ERROR = Fmi2Status.error
    EXPERIMENT = DefaultExperiment

    def variable(self, kind: int, decl, **common) -> Real:
        fixed = kind == PARAMETER
        return Real(decl.name, causality=_CAUSALITY[kind],
                    variability=Fmi2Variability.fixed if fixed else Fmi2Variability.continuous,
                    initial=Fmi2Initial.exact if fixed else None, **common)

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self.adapter.setup(start_time)

    def get_real(self, vrs):
        return self.adapter.get(vrs)

    def set_real(self, vrs, values) -> None:
        self.adapter.set(vrs, values)

    # -- modelDescription.xml ----------------------------------------------------------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        unit_defs = Element("UnitDefinitions")
        for name, exponents in self.adapter.units():
            SubElement(SubElement(unit_defs, "Unit", name=name), "BaseUnit", exponents)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_defs)
        for sv, decl in zip(root.find("ModelVariables"), self.adapter.declarations):
            real = sv.find("Real")
            if real is None:
                real = SubElement(sv, "Real")
            real.set("unit", decl.unit)
        model_structure(root, self.adapter.output_dependencies())
        return root


def model_structure(root: Element, deps) -> None:
    """Replace pythonfmu's ModelStructure of ``root`` by the true one of ``deps``,
    ``(output vr, input vrs, parameter vrs)`` per output (``fmus.network2`` too)."""
    root.remove(root.find("ModelStructure"))
    structure = SubElement(root, "ModelStructure")
    outputs = SubElement(structure, "Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    for vr, inputs, params in deps:
        # FMI 2.0 names a variable by its 1-based index in ModelVariables
        SubElement(outputs, "Unknown", index=str(vr + 1),
                   dependencies=" ".join(str(i + 1) for i in inputs))
        SubElement(initial, "Unknown", index=str(vr + 1),
                   dependencies=" ".join(str(i + 1) for i in sorted(inputs + params)))
