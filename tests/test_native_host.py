"""The FMUs in a host that is not Python: a small C program (tests/native/host.c) loads
an FMU's binary with dlopen in a process with no Python and nothing set up for one
(no LD_PRELOAD, no PYTHONHOME, PATH=/usr/bin:/bin only). The FMU's binary is the
Python loader of fmus/loader (docs/interop.md): it finds and loads a CPython shared
library, then pythonfmu's bridge. The host's outputs equal fmpy's run of the same FMU
with the same inputs and steps, bit for bit. Skipped where there is no C compiler or
not Linux."""
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
import pythonfmu

from blocks import registry

from conftest import BARE, TIMEOUT, c_compiler

HOST = Path(__file__).parent / "native" / "host.c"
STEPS = 200
# parameters of the blocks that do not move with their defaults and fixed inputs
PARAMETERS = {"StepDisturbance": {"rho0": 0.1, "t_1": 0.25, "a_1": 0.2}}

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the native host and the loader are for Linux")


def libpython():
    """The shared library of the Python running the tests, or None (a static build)."""
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    return lib if ".so" in name and lib.is_file() else None


@pytest.fixture
def own_libpython():
    """The shared library of the Python running the tests (skips a static build)."""
    lib = libpython()
    if lib is None:
        pytest.skip("the Python running the tests has no shared library")
    return lib


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """tests/native/host.c compiled, with fmpy's FMI headers."""
    import fmpy
    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run([c_compiler(), "-std=c99", "-O1", "-ffp-contract=off", "-Wall", "-o", str(exe), str(HOST),
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-ldl"],
                   check=True, timeout=TIMEOUT)
    return exe


@pytest.fixture(scope="module")
def fmu3_paths(tmp_path_factory):
    from fmus.build import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmi3"), fmi=3)


class Unpacked:
    """An FMU extracted into ``folder``, with what a host needs to run it."""

    def __init__(self, fmu: Path, folder: Path):
        from fmpy import read_model_description
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        self.folder = folder
        self.md = read_model_description(str(fmu))
        self.fmi = "3" if self.md.fmiVersion.startswith("3") else "2"
        self.identifier = self.md.coSimulation.modelIdentifier
        self.platform = "x86_64-linux" if self.fmi == "3" else "linux64"
        self.binary = folder / "binaries" / self.platform / f"{self.identifier}.so"
        self.resources = (str(folder / "resources") + "/" if self.fmi == "3"
                          else (folder / "resources").as_uri())
        self.token = self.md.guid if self.fmi == "2" else self.md.instantiationToken
        real = {"Real", "Float64"}
        kinds = {v.type for v in self.md.modelVariables
                 if v.causality in ("input", "output")}
        assert kinds <= real, f"{fmu.name}: the host drives Real/Float64 only, not {kinds}"
        ins = [v for v in self.md.modelVariables if v.causality == "input"]
        # ramps that make every block move: input i is 0.1 + 0.05 i + 0.002 k at step k
        self.inputs = [(v.valueReference, 0.1 + 0.05 * i, 0.002) for i, v in enumerate(ins)]
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output"]
        vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.parameters = [(vr[k], val) for k, val in
                           PARAMETERS.get(self.identifier, {}).items()]
        # [s] the FMU's own step, else the formation's 5 ms
        self.step = float(getattr(self.md.defaultExperiment, "stepSize", None) or 0.005)

    def native(self, host, env, binary=None, steps=STEPS):
        """``(rows, completed process)`` of the C host's run (rows None if it failed)."""
        args = self.native_args(host, binary, steps)
        run = subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT, env=env)
        rows = None
        if run.returncode == 0:
            rows = [[float.fromhex(x).hex() for x in line.split()[1:]]
                    for line in run.stdout.splitlines()]
        return rows, run

    def native_args(self, host, binary=None, steps=STEPS):
        """The C host's command line for this FMU."""
        return [str(host), self.fmi, str(binary or self.binary), self.token, self.resources,
                str(steps), self.step.hex(),
                ",".join(f"{vr}={val.hex()}" for vr, val in self.parameters) or "-",
                ",".join(f"{vr}={base.hex()}:{slope.hex()}" for vr, base, slope in self.inputs)
                or "-",
                ",".join(str(vr) for vr in self.outputs) or "-"]

    def fmpy(self, steps=STEPS):
        """The same calls as the C host's, made by fmpy in this (Python) process."""
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave
        cls = FMU3Slave if self.fmi == "3" else FMU2Slave
        slave = cls(guid=self.token, unzipDirectory=str(self.folder),
                    modelIdentifier=self.identifier, instanceName="fmpy")
        slave.instantiate()
        vrs = [vr for vr, _, _ in self.inputs]

        def ramp(k):    # as the C host computes it
            return [base + float(k) * slope for _, base, slope in self.inputs]
        set_, get = ((slave.setFloat64, slave.getFloat64) if self.fmi == "3"
                     else (slave.setReal, slave.getReal))
        set_([vr for vr, _ in self.parameters], [v for _, v in self.parameters])
        set_(vrs, ramp(0))
        if self.fmi == "3":
            slave.enterInitializationMode(startTime=0.0)
        else:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        rows = [[float(x).hex() for x in get(self.outputs)]]
        for k in range(steps):
            set_(vrs, ramp(k))
            slave.doStep(k * self.step, self.step)
            rows.append([float(x).hex() for x in get(self.outputs)])
        slave.terminate()
        slave.freeInstance()
        slave.freeLibrary()
        return rows


def _without_record(fmu, tmp_path):
    """The FMU ``fmu`` unpacked, the Python recorded in it gone (its library, its home
    and its executable under ``tmp_path/gone``, which does not exist)."""
    fmu = Unpacked(fmu, tmp_path / "fmu")
    (fmu.folder / "resources" / "formation_cosim_python.txt").write_text(
        f"{tmp_path}/gone/libpython3.11.so\n{tmp_path}/gone\n{tmp_path}/gone/python\n")
    return fmu


def _loaded_note(stderr):
    m = re.search(r"formation-cosim loader: Python (\S+) from (\S+) \(([^)]*)\)", stderr)
    return m and (m.group(2), m.group(3))


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("name", registry.builtin_names())
def test_every_builtin_fmu_runs_in_a_bare_native_host_equal_to_fmpy_bit_for_bit(
        name, fmi, host, fmu_paths, fmu3_paths, tmp_path, own_libpython):
    fmu = Unpacked((fmu_paths if fmi == "2" else fmu3_paths)[name], tmp_path / "fmu")
    rows, run = fmu.native(host, BARE)
    assert run.returncode == 0, run.stdout + run.stderr
    # the loader loaded the Python the FMU was built with: the one running this test
    lib, origin = _loaded_note(run.stderr)
    assert origin == "the Python the FMU was built with", run.stderr
    assert Path(lib).resolve() == own_libpython.resolve()
    assert len(rows) == STEPS + 1 and len(rows[0]) == len(fmu.outputs)
    expected = fmu.fmpy()
    assert rows == expected       # every output at every point, bit for bit
    assert len({tuple(r) for r in rows}) > 1, f"{name} did not move"


def test_the_fmus_binary_is_the_loader_and_pythonfmus_bridge_is_beside_it(fmu_paths,
                                                                          own_libpython):
    bridge = Path(pythonfmu.__file__).parent / "resources" / "binaries" \
        / "linux64" / "libpythonfmu-export.so"
    with zipfile.ZipFile(fmu_paths["WmrPlant"]) as z:
        binary = z.read("binaries/linux64/WmrPlant.so")
        assert z.read("binaries/linux64/libpythonfmu-export.so") == bridge.read_bytes()
        lib, home, _ = z.read("resources/formation_cosim_python.txt").decode().splitlines()
    assert binary != bridge.read_bytes()
    assert Path(lib).resolve() == own_libpython.resolve() and home == sys.base_prefix


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_the_loader_exports_every_function_of_the_bridge_and_nothing_else(
        fmi, fmu_paths, fmu3_paths, tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("needs nm (binutils)")
    fmu = Unpacked((fmu_paths if fmi == "2" else fmu3_paths)["WmrPlant"], tmp_path / "fmu")

    def exports(lib):
        out = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True,
                             text=True, check=True, timeout=TIMEOUT).stdout
        return {line.split()[-1] for line in out.splitlines() if " T " in line}
    bridge = exports(fmu.binary.with_name("libpythonfmu-export.so"))
    fmi_functions = {f for f in bridge if f.startswith(f"fmi{fmi}")}
    assert len(fmi_functions) == (34 if fmi == "2" else 75)
    assert exports(fmu.binary) == fmi_functions


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_the_record_is_found_under_a_folder_with_a_space(fmi, host, fmu_paths, fmu3_paths,
                                                         tmp_path):
    """FMI 2.0 gives the resources as a file: URI (%20 for the space), FMI 3.0 as a path."""
    fmu = Unpacked((fmu_paths if fmi == "2" else fmu3_paths)["WmrPlant"],
                   tmp_path / "an FMU")
    assert (" " in fmu.resources) == (fmi == "3")
    rows, run = fmu.native(host, BARE, steps=5)
    assert run.returncode == 0, run.stdout + run.stderr
    assert _loaded_note(run.stderr)[1] == "the Python the FMU was built with"


def test_pythonfmus_bridge_alone_fails_in_a_bare_native_host(host, fmu_paths, tmp_path):
    """What the loader is for: the bridge without it cannot be loaded."""
    fmu = Unpacked(fmu_paths["WmrPlant"], tmp_path / "fmu")
    bridge = fmu.binary.with_name("libpythonfmu-export.so")
    rows, run = fmu.native(host, BARE, binary=bridge)
    assert run.returncode == 2 and "undefined symbol: _Py" in run.stdout, run.stdout


def test_a_native_host_with_python_preloaded_is_used_as_it_is(
        host, fmu_paths, tmp_path, own_libpython):
    """With LD_PRELOAD (and PYTHONHOME), as before the loader: the process has Python,
    so the loader loads none and says nothing; the results are the same."""
    fmu = Unpacked(fmu_paths["WmrPlant"], tmp_path / "fmu")
    env = dict(BARE, LD_PRELOAD=str(own_libpython), PYTHONHOME=sys.base_prefix)
    rows, run = fmu.native(host, env, steps=50)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "formation-cosim loader" not in run.stderr
    assert rows == fmu.fmpy(steps=50)


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_missing_library_in_the_variable_is_refused_in_one_line(
        fmi, host, fmu_paths, fmu3_paths, tmp_path):
    fmu = Unpacked((fmu_paths if fmi == "2" else fmu3_paths)["WmrPlant"], tmp_path / "fmu")
    missing = tmp_path / "nowhere" / "libpython3.11.so"
    rows, run = fmu.native(host, dict(BARE, FORMATION_COSIM_LIBPYTHON=str(missing)))
    assert run.returncode == 3, run.stdout + run.stderr
    line, = [s for s in run.stderr.splitlines() if "formation-cosim loader" in s]
    assert (f"FORMATION_COSIM_LIBPYTHON={missing}: {missing}: cannot open shared object "
            "file: No such file or directory; set it to a CPython 3 shared library") in line
    # it did not quietly take the recorded Python instead
    assert _loaded_note(run.stderr) is None


def test_a_library_that_is_not_python_is_refused(host, fmu_paths, tmp_path):
    fmu = Unpacked(fmu_paths["WmrPlant"], tmp_path / "fmu")
    rows, run = fmu.native(host, dict(BARE, FORMATION_COSIM_LIBPYTHON="libm.so.6"))
    assert run.returncode == 3
    assert "FORMATION_COSIM_LIBPYTHON=libm.so.6: libm.so.6 is not a CPython 3 shared " \
           "library" in run.stderr


def test_the_variable_wins_over_the_recorded_python(host, fmu_paths, tmp_path,
                                                    own_libpython):
    fmu = _without_record(fmu_paths["WmrPlant"], tmp_path)
    lib = str(own_libpython)
    rows, run = fmu.native(host, dict(BARE, FORMATION_COSIM_LIBPYTHON=lib), steps=20)
    assert run.returncode == 0, run.stderr
    assert _loaded_note(run.stderr) == (lib, "FORMATION_COSIM_LIBPYTHON")
    assert rows == fmu.fmpy(steps=20)


def _system_python3():
    """``(library, prefix)`` the python3 in /usr/bin reports, or None."""
    if not Path("/usr/bin/python3").exists():
        return None
    ask = Path(__file__).parent.parent / "fmus" / "loader" / "ask_python.py"
    lib, home, _ = subprocess.run(["/usr/bin/python3", str(ask)], capture_output=True,
                                  text=True, timeout=TIMEOUT, env=BARE).stdout.splitlines()
    return (lib, home) if lib else None


def test_an_unfindable_recorded_python_falls_to_python3_on_path(host, fmu_paths, tmp_path):
    system = _system_python3()
    if system is None:
        pytest.skip("no /usr/bin/python3 with a shared library")
    fmu = _without_record(fmu_paths["WmrPlant"], tmp_path)
    rows, run = fmu.native(host, BARE, steps=20)
    assert run.returncode == 0, run.stdout + run.stderr
    assert _loaded_note(run.stderr) == (system[0], "python3 on PATH, /usr/bin/python3")
    assert f"home {system[1]}" in run.stderr
    assert len(rows) == 21


def _loader_cache():
    """Every libpython3.X.so.1.0 the dynamic loader's cache lists: ``{soname: path}``."""
    ldconfig = shutil.which("ldconfig") or "/sbin/ldconfig"
    cache = subprocess.run([ldconfig, "-p"], capture_output=True, text=True,
                           timeout=TIMEOUT).stdout if Path(ldconfig).exists() else ""
    return dict(re.findall(r"(libpython3\.\d+\.so\.1\.0) \(.*\) => (\S+)", cache))


def test_with_no_record_and_no_python3_the_loaders_search_is_last(host, fmu_paths, tmp_path):
    """The recorded Python unfindable and no python3 on PATH: the dynamic loader's own
    search for libpython3.X.so.1.0, the highest X first."""
    cached = _loader_cache()
    if not cached:
        pytest.skip("no libpython3.X.so.1.0 in the dynamic loader's cache")
    fmu = _without_record(fmu_paths["WmrPlant"], tmp_path)
    rows, run = fmu.native(host, {"PATH": str(tmp_path / "empty")}, steps=20)
    assert run.returncode == 0, run.stdout + run.stderr
    first = max(cached, key=lambda name: int(name.split(".")[1]))
    assert _loaded_note(run.stderr) == (first, "the dynamic loader's search")


def _can_hide_files():
    return shutil.which("unshare") is not None and subprocess.run(
        ["unshare", "-m", "true"], capture_output=True, timeout=TIMEOUT).returncode == 0


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_with_no_python_anywhere_instantiation_fails_naming_every_place_searched(
        fmi, host, fmu_paths, fmu3_paths, tmp_path):
    """No variable, the recorded Python gone, no python3 on PATH and every libpython of
    the loader's cache hidden (bound over by /dev/null in a mount namespace of the
    host's own): the instantiation fails with one line saying what was searched and
    how to point the FMU at a Python."""
    if not _can_hide_files():
        pytest.skip("needs unshare -m (a private mount namespace) to hide libpython")
    fmu = _without_record((fmu_paths if fmi == "2" else fmu3_paths)["WmrPlant"], tmp_path)
    mount = shutil.which("mount") or "/bin/mount"
    hide = " && ".join(f"{mount} --bind /dev/null {path}" for path in
                       sorted(set(_loader_cache().values()))) or "true"
    args = fmu.native_args(host, steps=5)
    run = subprocess.run([shutil.which("unshare"), "-m", "/bin/sh", "-c",
                          f'{hide} && exec "$@"', "sh", *args],
                         capture_output=True, text=True, timeout=TIMEOUT,
                         env={"PATH": str(tmp_path / "empty")})
    assert run.returncode == 3, run.stdout + run.stderr
    assert run.stdout == "instantiation failed\n"
    line, = [s for s in run.stderr.splitlines() if "formation-cosim loader" in s]
    for searched in ("no CPython 3 shared library found for this FMU's Python code; "
                     "searched FORMATION_COSIM_LIBPYTHON (not set)",
                     f"the Python the FMU was built with, {tmp_path}/gone/libpython3.11.so "
                     "(", f"python3 on PATH (none on {tmp_path / 'empty'})",
                     "libpython3.20.so.1.0 to libpython3.6.so.1.0 on the dynamic loader's "
                     "path (none)",
                     ". Set FORMATION_COSIM_LIBPYTHON to a libpython3.X.so"):
        assert searched in line, line


def test_a_python_host_gets_no_second_python(fmu_paths, tmp_path):
    """fmpy in this process: the loader sees Python loaded and loads no other."""
    def pythons():
        maps = Path("/proc/self/maps").read_text()
        return {Path(p).resolve() for p in re.findall(r"(/\S*libpython3[^/\s]*\.so\S*)", maps)}
    before = pythons()
    fmu = Unpacked(fmu_paths["WmrPlant"], tmp_path / "fmu")
    assert len(fmu.fmpy(steps=5)) == 6
    assert pythons() == before
