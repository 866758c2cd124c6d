"""The FMUs in a host that is not Python: a small C program (tests/native/host.c) loads
WmrPlant's binary with dlopen. pythonfmu's bridge leaves the Python C API to the host
process, so the program needs a Python shared library loaded first (LD_PRELOAD), as
docs/interop.md says. Skipped where there is no C compiler or no shared libpython."""
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

HOST = Path(__file__).parent / "native" / "host.c"


def libpython():
    """The shared library of the Python running the tests, or None (a static build)."""
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    return lib if ".so" in name and lib.is_file() else None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C host is for Linux")
def test_a_native_host_runs_the_plant_with_libpython_preloaded(tmp_path, fmu_paths):
    cc = shutil.which("cc") or shutil.which("gcc")
    lib = libpython()
    if cc is None or lib is None or not lib.is_file():
        pytest.skip("needs a C compiler and a shared libpython "
                    f"(cc: {cc}, libpython: {lib})")
    exe = tmp_path / "host"
    subprocess.run([cc, "-O1", "-o", str(exe), str(HOST), "-ldl"], check=True)
    unpacked = tmp_path / "fmu"
    with zipfile.ZipFile(fmu_paths["WmrPlant"]) as z:
        z.extractall(unpacked)
    guid = ET.parse(unpacked / "modelDescription.xml").getroot().get("guid")
    args = [str(exe), str(unpacked / "binaries" / "linux64" / "WmrPlant.so"), guid,
            (unpacked / "resources").as_uri()]
    bare = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert bare.returncode == 2 and "undefined symbol: _Py" in bare.stdout, bare.stdout
    # the embedded interpreter finds its standard library from PYTHONHOME when the
    # library is not the system's (pyenv, a venv's base)
    env = {"LD_PRELOAD": str(lib), "PATH": "/usr/bin:/bin", "PYTHONHOME": sys.base_prefix}
    run = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    x = float(run.stdout.strip().split("=")[1])
    assert x == pytest.approx(0.2, abs=1e-12)
