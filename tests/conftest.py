"""Shared fixtures and helpers: the FMUs built once, and the CLI run the way a user
runs it (no traceback, no temporary folder left behind)."""
import atexit
import glob
import os
import shutil
import tempfile

import pytest

# A temporary folder of this test session alone (inherited by the runs it starts), so
# that the leak checks below see only our own folders, not those of other
# formation-cosim processes running on the same machine at the same time.
TMP = tempfile.mkdtemp(prefix="fcosim_tests_")
os.environ["TMPDIR"] = TMP
tempfile.tempdir = TMP
_OWNER = os.getpid()


@atexit.register
def _remove_session_tmp():
    if os.getpid() == _OWNER:          # not in a forked child (mutation testing forks)
        shutil.rmtree(TMP, ignore_errors=True)

# The test tiers (CONTRIBUTING.md): `pytest -m "not slow"` while editing, the whole
# suite before a merge. The marking is here, in one place: a test is slow when it uses a
# fixture below (its closure: fixtures of fixtures count), lives in a module of
# SLOW_MODULES, or is named in SLOW_TESTS, each with its reason.
SLOW_FIXTURES = {
    "fmu_paths": "builds the built-in blocks' FMUs (pythonfmu)",
    "faulty_fmu": "builds tests/fmus/faulty.py into an FMU",
    "fmu3_paths": "builds the FMI 3.0 FMUs",
    "wmr3": "builds the robot's FMI 3.0 FMU",
    "ref": "compiles the Reference FMUs (C)",
    "dask_cluster": "starts a dask scheduler and two workers",
    "default_run": "runs the 160 s wedge",
    "paper": "runs the paper's job through FMUs",
    "host": "compiles the native FMI host (C)",
}
SLOW_MODULES = {
    "test_study_cluster.py": "starts Dask clusters and kills their processes",
    "test_interop.py": "runs the SSP through libcosim and fmpy",
    "test_isolate.py": "runs FMUs in child processes, crashes included",
    "test_fuzz.py": "hundreds of generated networks and files",
}
SLOW_TESTS = {
    # name (without parameters): reason
    "test_every_command_of_the_page_runs_as_written":
        "runs every command of the docs: FMU builds, the paper's job, studies",
}


def slow_reason(item) -> str:
    """Why ``item`` is in the slow tier, or "" when it is not."""
    for name in getattr(item, "fixturenames", ()):
        if name in SLOW_FIXTURES:
            return SLOW_FIXTURES[name]
    module = os.path.basename(str(item.fspath))
    if module in SLOW_MODULES:
        return SLOW_MODULES[module]
    return SLOW_TESTS.get(getattr(item, "originalname", item.name), "")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if slow_reason(item):
            item.add_marker(pytest.mark.slow)


def leaked(folder):
    return sorted(glob.glob(f"{folder}/fcosim_fmus_*"))


def run_cli(capsys, *argv):
    """``(exit code, stdout, stderr)`` of ``formation-cosim *argv``, asserting that no
    traceback was printed and no temporary FMU folder was left behind. The command
    makes its temporary folders in a folder of its own, so other formation-cosim
    processes on the machine do not count."""
    from orchestrator.cli import main
    own = tempfile.mkdtemp(prefix="fcosim_test_")
    saved = tempfile.tempdir
    tempfile.tempdir = own
    try:
        code = main([str(a) for a in argv])
    finally:
        tempfile.tempdir = saved
    out, err = capsys.readouterr()
    try:
        assert "Traceback" not in err
        assert leaked(own) == [], "temporary FMU folders left behind"
    finally:
        shutil.rmtree(own, ignore_errors=True)
    return code, out, err


def lie_about_size(path, member, size):
    """Rewrite the zip ``path`` so that ``member`` claims to unpack to ``size`` bytes,
    in its local header and in its central-directory entry, as a zip bomb would."""
    import struct
    import zipfile
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    raw = bytearray(open(path, "rb").read())
    lh = info.header_offset
    assert raw[lh:lh + 4] == b"PK\x03\x04"
    raw[lh + 22:lh + 26] = struct.pack("<I", size)
    name, pos = info.filename.encode(), 0
    while True:
        pos = raw.find(b"PK\x01\x02", pos)
        assert pos >= 0, "central directory entry not found"
        n = struct.unpack("<H", raw[pos + 28:pos + 30])[0]
        if raw[pos + 46:pos + 46 + n] == name:
            raw[pos + 24:pos + 28] = struct.pack("<I", size)
            break
        pos += 4
    with open(path, "wb") as fh:
        fh.write(raw)
    return path


@pytest.fixture(scope="session")
def fmu_paths():
    """The five FMUs, built once per session (an unchanged source is not rebuilt)."""
    from fmus.build import build_fmus
    return build_fmus()


@pytest.fixture(scope="session")
def faulty_fmu(tmp_path_factory):
    """``tests/fmus/faulty.py`` built into an FMU that fails on request."""
    from pathlib import Path
    from fmus.build import build_script
    target = tmp_path_factory.mktemp("faulty") / "Faulty.fmu"
    return build_script(Path(__file__).parent / "fmus" / "faulty.py", target)


def assert_same_network(back, net, fmu_of=None):
    """Assert that the network ``back`` (read from a file) equals ``net`` field by field:
    name, experiment, blocks in order with their FMU and every parameter bit for bit,
    connections in order and direction, and the formation. ``fmu_of(block)`` gives the
    FMU reference ``back`` should hold (default: the same as ``net``'s)."""
    assert back.name == net.name
    for key in ("start", "stop", "step"):
        assert getattr(back.experiment, key) == getattr(net.experiment, key), key
    assert list(back.blocks) == list(net.blocks)
    for name, b in net.blocks.items():
        got = back.blocks[name]
        assert got.name == name
        assert got.fmu == (b.fmu if fmu_of is None else fmu_of(b)), name
        assert list(got.parameters.items()) == list(b.parameters.items()), name
    assert [(c.src, c.dst) for c in back.connections] == \
        [(c.src, c.dst) for c in net.connections]
    from orchestrator.formation.roles import formation_of
    if formation_of(net) is None:
        assert formation_of(back) is None
    else:
        assert formation_of(back) is not None, "the formation was lost"
        assert formation_of(back).reference == formation_of(net).reference
        assert formation_of(back).leader == formation_of(net).leader
        assert formation_of(back).followers == formation_of(net).followers


def wrap_units(monkeypatch, change):
    """Every unit the master makes goes through ``change(unit)`` first."""
    import orchestrator.running.master as master_mod
    real = master_mod.make_unit

    def make(*a, **k):
        unit = real(*a, **k)
        change(unit)
        return unit
    monkeypatch.setattr(master_mod, "make_unit", make)


def warn_on_every_call(unit):
    """``unit``'s calls do their work, then return fmi2Warning (1)."""
    def warning(fn):
        def call(*a):
            fn(*a)
            return 1
        return call

    def buffered(make):
        def wrapped(*x):
            call, buf = make(*x)
            return warning(call), buf
        return wrapped
    unit.reader, unit.writer = buffered(unit.reader), buffered(unit.writer)
    stepper = unit.stepper
    unit.stepper = lambda: warning(stepper())
    pusher = unit.pusher

    def push(*x):
        call = pusher(*x)
        return None if call is None else warning(call)
    unit.pusher = push


def largest_prime_factor(m: int) -> int:
    """The largest prime factor of ``m >= 1`` (1 for 1), by trial division."""
    f, p = 1, 2
    while p * p <= m:
        while m % p == 0:
            f, m = p, m // p
        p += 1
    return max(f, m)


def python_in_ascii_locale(code: str, *args, timeout: float = 120):
    """Run ``code`` (``python -c``, ASCII source) in a process whose locale is plain
    ASCII: LC_ALL=C without Python's UTF-8 mode or locale coercion, so a file opened
    without an encoding would be ASCII there. The package is imported from where this
    process has it (under mutmut: the mutated copy)."""
    import subprocess
    import sys
    from pathlib import Path
    import orchestrator
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LC_", "LANG"))}
    env.update(LC_ALL="C", PYTHONCOERCECLOCALE="0", PYTHONUTF8="0", PYTHONIOENCODING="utf-8",
               PYTHONPATH=str(Path(orchestrator.__file__).resolve().parents[1]))
    code = ("import locale\nassert locale.getpreferredencoding(False).lower() not in "
            "('utf-8', 'utf8')\n" + code)
    out = subprocess.run([sys.executable, "-X", "utf8=0", "-c", code, *map(str, args)],
                         env=env, capture_output=True, text=True, encoding="utf-8",
                         timeout=timeout)
    assert out.returncode == 0, out.stderr
    return out.stdout


def closed_loop(cls, T, h=0.005, rho=0.0, each=None, **params):
    """Reference -> leader (AFSBSMC) -> one follower ``cls`` at (1 m, 3 pi/4): the
    discrete-time semantics of docs/math.md section 6 (zero delay, exact plant steps),
    written out by hand with no master, ``rho`` [m/s] on both robots.

    Returns the follower's outputs as columns, with ``"t"``; with ``each``, the array
    of ``each(follower, outputs)`` per step instead (for quantities that need the
    controller's state at that step)."""
    import math
    import numpy as np
    from controllers import Afsbsmc, EightTrajectory, LEADER_GAINS
    from plant import WmrPlant
    leader_gains = {k: v for k, v in LEADER_GAINS.items() if not k.startswith("g")}
    ref = EightTrajectory()
    lead = WmrPlant(x0=0.0, y0=-0.2, theta0=0.3)
    lc = Afsbsmc(L_d=0.0, d_l=0.0, **leader_gains)
    fol = WmrPlant(x0=-1.2, y0=0.6, theta0=0.0)
    fc = cls(L_d=1.0, Psi_d=0.75 * math.pi, **params)
    blocks = (ref, lead, lc, fol, fc)
    for b in blocks:
        b.initialize(0.0)
    rows = []
    for k in range(int(round(T / h)) + 1):
        t = k * h
        ql = lead.outputs()
        lc.set_inputs(ref.outputs() + ql)
        ol = lc.outputs()
        fc.set_inputs(ql + ol[:2] + fol.outputs())
        o = fc.outputs()
        rows.append(each(fc, o) if each is not None else (t,) + tuple(o))
        lead.set_inputs((ol[0], ol[1], rho, 0.0, 0.0, 0.0))
        fol.set_inputs((o[0], o[1], rho, 0.0, 0.0, 0.0))
        for b in blocks:
            b.step(t, h)
    a = np.array(rows)
    if each is not None:
        return a
    return {n: a[:, k] for k, n in enumerate(["t"] + [o.name for o in cls.OUTPUTS])}

