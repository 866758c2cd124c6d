"""FMUs that behave like third-party ones, made by the tests: ``tests/fmus/typed.c``
compiled with the system C compiler against the FMI 2.0 headers fmpy ships, zipped
with its modelDescription.xml. ``typed_fmu(folder, **change)`` writes one; the
changes make broken ones (no binary, a Windows binary only, a wrong GUID ...)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).parent
SOURCE = HERE / "fmus" / "typed.c"
GUID = "{5b7c3a52-typed-test-fmu}"

# (name, type, vr, causality, variability, start, declared type); order = index
VARIABLES = [
    ("x", "Real", 0, "output", "continuous", None, None),
    ("u_r", "Real", 1, "input", "continuous", "0.0", None),
    ("y_ft", "Real", 2, "output", "continuous", None, None),
    ("gain", "Real", 3, "parameter", "fixed", "1.0", None),
    ("u_late", "Real", 4, "input", "continuous", "0.0", None),
    ("n_i", "Integer", 0, "input", "discrete", "0", None),
    ("count", "Integer", 1, "output", "discrete", None, None),
    ("n_out", "Integer", 2, "output", "discrete", None, None),
    ("offset", "Integer", 3, "parameter", "fixed", "0", None),
    ("b_in", "Boolean", 0, "input", "discrete", "false", None),
    ("b_out", "Boolean", 1, "output", "discrete", None, None),
    ("flag", "Boolean", 2, "parameter", "fixed", "false", None),
    ("tick", "Boolean", 3, "output", "discrete", None, None),
    ("label", "String", 0, "parameter", "fixed", "L", None),
    ("s_out", "String", 1, "output", "discrete", None, None),
    ("s_in", "String", 2, "input", "discrete", "", None),
    ("s_echo", "String", 3, "output", "discrete", None, None),
    ("mode", "Enumeration", 4, "input", "discrete", "1", "Mode"),
    ("mode_out", "Enumeration", 5, "output", "discrete", None, "Mode"),
    ("level", "Enumeration", 6, "parameter", "fixed", "1", "Mode"),
]
#: output -> the inputs it reflects at the same time point
DEPENDS = {"x": [], "y_ft": ["u_r"], "count": [], "n_out": ["n_i"], "b_out": ["b_in"],
           "tick": [], "s_out": [], "s_echo": ["s_in"], "mode_out": ["mode"]}
ITEMS = [("Off", 1), ("Slow", 2), ("Fast", 3)]


def compiler():
    return shutil.which("cc") or shutil.which("gcc")


def headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def model_description(guid=GUID, identifier="typed", fmi_version="2.0", cosim=True,
                      names=None, generation_tool="handwritten C", order=(),
                      drop=()) -> str:
    """``order``: variables to list first, in that order (the rest follow as in
    ``VARIABLES``): the library reads them by value reference, whatever the order.
    ``drop``: variables left out (the library does not miss them)."""
    names = names or {}
    first = [v for n in order for v in VARIABLES if v[0] == n]
    variables = [v for v in first + [v for v in VARIABLES if v not in first]
                 if v[0] not in drop]
    index = {v[0]: k for k, v in enumerate(variables, 1)}
    out = [f'<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="{fmi_version}" modelName="typed" '
           f'guid="{guid}" generationTool="{generation_tool}" '
           'description="a C FMU with a variable of every type">']
    if cosim:
        out.append(f'  <CoSimulation modelIdentifier="{identifier}" '
                   'canHandleVariableCommunicationStepSize="true"/>')
    else:
        out.append(f'  <ModelExchange modelIdentifier="{identifier}"/>')
    out.append('  <TypeDefinitions><SimpleType name="Mode"><Enumeration>'
               + "".join(f'<Item name="{n}" value="{v}"/>' for n, v in ITEMS)
               + '</Enumeration></SimpleType></TypeDefinitions>')
    out.append('  <ModelVariables>')
    for name, typ, vr, caus, var, start, declared in variables:
        shown = names.get(name, name).replace('"', "&quot;")
        attrs = f'name="{shown}" valueReference="{vr}" causality="{caus}" variability="{var}"'
        if caus == "output":
            attrs += ' initial="calculated"'
        inner = ""
        if start is not None:
            inner += f' start="{start}"'
        if declared:
            inner += f' declaredType="{declared}"'
        out.append(f'    <ScalarVariable {attrs}><{typ}{inner}/></ScalarVariable>')
    out.append('  </ModelVariables>')
    out.append('  <ModelStructure><Outputs>')
    outputs = sorted((o for o in DEPENDS if o in index), key=index.get)   # by index
    for o in outputs:
        d = " ".join(str(index[i]) for i in DEPENDS[o] if i in index)
        out.append(f'    <Unknown index="{index[o]}" dependencies="{d}"/>')
    out.append('  </Outputs><InitialUnknowns>')
    for o in outputs:
        out.append(f'    <Unknown index="{index[o]}"/>')
    out.append('  </InitialUnknowns></ModelStructure>')
    out.append('</fmiModelDescription>')
    return "\n".join(out)


def library(folder: Path, true_value: int = 1) -> Path:
    """The shared library, compiled once per folder; ``true_value``: what its Boolean
    outputs return for true."""
    cc = compiler()
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler on Linux")
    lib = Path(folder) / ("typed.so" if true_value == 1 else f"typed_true{true_value}.so")
    if not lib.exists():
        Path(folder).mkdir(parents=True, exist_ok=True)
        subprocess.run([cc, "-shared", "-fPIC", "-O1", f"-I{headers()}",
                        f'-DTYPED_GUID="{GUID}"', f"-DTYPED_TRUE={true_value}", "-o",
                        str(lib), str(SOURCE)], check=True, timeout=120)
    return lib


def typed_fmu(folder: Path, name="typed.fmu", lib: Path = None, platform="linux64",
              identifier="typed", binary: bytes = None, resources=False, **md) -> Path:
    """Write an FMU; ``binary`` replaces the library's bytes, ``platform=None`` leaves
    the binary out, ``md`` changes the modelDescription (see ``model_description``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lib = lib or library(folder)
    path = folder / name
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", model_description(identifier=identifier, **md))
        if platform is not None:
            data = binary if binary is not None else lib.read_bytes()
            z.writestr(f"binaries/{platform}/{identifier}.so"
                       if platform.startswith("linux") else
                       f"binaries/{platform}/{identifier}.dll", data)
        if resources:
            z.writestr("resources/readme.txt", "nothing needed")
    return path
