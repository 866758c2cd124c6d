"""The Reference FMUs of the Modelica Association (BSD 2-clause, the sources and their
licence in ``tests/data/reference_fmus/``), built by the tests: ``reference_fmu(name,
folder)`` compiles ``NAME/model.c`` with the framework's FMI 2.0 co-simulation sources
and zips it with its ``modelDescription.xml``, as their CMake build does."""
from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import pytest

from thirdparty import compiler

SOURCES = Path(__file__).parent / "data" / "reference_fmus"
NAMES = ("Dahlquist", "Feedthrough")


def reference_fmu(name: str, folder: Path) -> Path:
    """``folder/NAME.fmu``, the Reference FMU ``name`` for FMI 2.0 on linux64."""
    cc = compiler()
    if cc is None:
        pytest.skip("no C compiler to build the Reference FMUs")
    folder = Path(folder)
    build = folder / f"{name}-build"
    build.mkdir(parents=True, exist_ok=True)
    (build / "all.c").write_text('#define FMI_VERSION 2\n#include "fmi2Functions.c"\n'
                                 '#include "model.c"\n#include "cosimulation.c"\n')
    lib = build / f"{name}.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-DFMI_VERSION=2", "-DDISABLE_PREFIX",
                    f"-I{SOURCES / 'include'}", f"-I{SOURCES / 'src'}",
                    f"-I{SOURCES / name}", str(build / "all.c"), "-o", str(lib)],
                   check=True, timeout=120, capture_output=True)
    out = folder / f"{name}.fmu"
    with zipfile.ZipFile(out, "w") as z:
        z.write(SOURCES / name / "FMI2.xml", "modelDescription.xml")
        z.write(lib, f"binaries/linux64/{name}.so")
    return out
