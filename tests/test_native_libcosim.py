"""libcosim, a C++ co-simulation engine nobody here wrote, in a native C program
(tests/native/libcosim_host.c) with no Python and nothing set up for one, runs the
exported wedge SSP equal to libcosimpy bit for bit. Skipped where there is no C
compiler, no libcosimpy or not Linux."""
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import BARE, TIMEOUT, c_compiler

LIBCOSIM_HOST = Path(__file__).parent / "native" / "libcosim_host.c"
# [s] of the wedge in libcosim: 400 steps of 5 ms
LIBCOSIM_STOP = 2.0

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the native host and the loader are for Linux")


def _libcosim_columns(lines):
    """``{column: [hex value per step]}`` of the libcosim host's lines (libcosim's own
    log lines, which it writes to the same stream, start with '[')."""
    head, *rows = [line.split() for line in lines if line and not line.startswith("[")]
    return {col: [float.fromhex(r[k]).hex() for r in rows]
            for k, col in enumerate(head) if k > 0}


def test_libcosim_in_a_bare_native_process_runs_the_wedge_ssp_equal_to_libcosimpy(
        tmp_path):
    """A C++ co-simulation engine nobody here wrote, from the package registries:
    libcosim (libcosimpy's wheel ships its C API as a shared library), driven by a
    native C program with no Python and nothing set up for one, runs the exported
    wedge SSP and its ten FMUs in its own process; every output at every step equals
    libcosimpy's run of the same SSP in a Python process, bit for bit."""
    libcosimpy = pytest.importorskip("libcosimpy")
    import numpy as np
    from orchestrator.formation.builder import preset
    from orchestrator.networks.ssp import export_ssp
    from orchestrator.running.peers import run_in_child
    lib_dir = Path(libcosimpy.__file__).parent / "libcosimc"
    exe = tmp_path / "libcosim_host"
    subprocess.run([c_compiler(), "-std=c99", "-O1", "-Wall", "-o", str(exe), str(LIBCOSIM_HOST),
                    f"-L{lib_dir}", "-lcosimc", f"-Wl,-rpath,{lib_dir}"],
                   check=True, timeout=TIMEOUT)
    net = preset("kinematic")
    ssp = export_ssp(net, tmp_path / "wedge.ssp")
    steps = int(round(LIBCOSIM_STOP / net.experiment.step))
    native = subprocess.run([str(exe), str(ssp), str(steps)], capture_output=True,
                            text=True, timeout=TIMEOUT, env=BARE)
    assert native.returncode == 0, native.stdout[-2000:] + native.stderr[-2000:]
    assert "formation-cosim loader: Python" in native.stdout
    ours = _libcosim_columns(native.stdout.splitlines())
    # libcosimpy in a Python child process, as the project runs it
    run_in_child("libcosim", ssp, LIBCOSIM_STOP, net.experiment.step, tmp_path / "lc.npz",
                 timeout=TIMEOUT)
    data = np.load(tmp_path / "lc.npz")
    theirs = {col: [float(x).hex() for x in data["rows"][:, k]]
              for k, col in enumerate(data["columns"]) if col != "time"}
    assert set(ours) == set(theirs) and len(ours) > 40, (sorted(ours), sorted(theirs))
    for col in sorted(ours):
        assert len(ours[col]) == steps and ours[col] == theirs[col], col
