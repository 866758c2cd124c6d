"""Shared fixtures and helpers: the FMUs built once, the CLI run the way a user runs it
(no traceback, no temporary folder left behind), wrappers of the units, closed loops,
and the support that several test files share (plain blocks for the master, the
declared interfaces' check, native hosts, a user block, hand-made metric columns, the
C FMU of every type and its pair, SSDs edited in their archive)."""
import atexit
import glob
import importlib.util
import os
import shutil
import sys
import tempfile
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.roles import Formation
from orchestrator.networks.network import Network
from orchestrator.networks.ssp import SSD_NAME, load_ssp
from thirdparty import compiler, typed_fmu

# A temporary folder of this test session alone (inherited by the runs it starts), so
# that the leak checks below see only our own folders, not those of other
# formation-cosim processes running on the same machine at the same time.
TMP = tempfile.mkdtemp(prefix="fcosim_tests_")
os.environ["TMPDIR"] = TMP
tempfile.tempdir = TMP
# the FMUs that runs build without --fmu-dir go to the user's cache (fmus/build.py):
# this session's own, inside its folder, so no test writes into the user's ~/.cache
os.environ["XDG_CACHE_HOME"] = os.path.join(TMP, "cache")
_OWNER = os.getpid()


@atexit.register
def _remove_session_tmp():
    if os.getpid() == _OWNER:          # not in a forked child (mutation testing forks)
        shutil.rmtree(TMP, ignore_errors=True)


_STATUS = {}


def pytest_sessionfinish(session, exitstatus):
    _STATUS["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the test process as formation-cosim's own processes end
    (``orchestrator.exit``): one that loaded an FMU's library skips the interpreter's
    finalization, during which pythonfmu's libraries now and then corrupt the heap
    (glibc's "corrupted double-linked list" abort, which would turn a green run into
    exit 134). Everything is reported by now; the session's folder is removed first.
    Not in an xdist worker, whose end its controller waits for."""
    from orchestrator.exit import end, native_code_loaded
    if (hasattr(config, "workerinput") or os.getpid() != _OWNER
            or not native_code_loaded() or "code" not in _STATUS):
        return
    _remove_session_tmp()
    end(_STATUS["code"], native=True)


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
    # FMU builds that take under 2 s but are builds all the same
    "test_a_user_block_builds_into_a_valid_fmu_with_its_declarations": "builds an FMU",
    "test_fmi3_build_of_a_user_block_from_the_cli": "builds an FMI 3.0 FMU",
    "test_osp_quarter_truck_runs_equal_to_libcosim": "runs OSP's FMUs through libcosim",
    # over 2 s each (call and setup, all its cases) with the 2 cores shared by others
    "test_animate_reads_a_parquet_or_npz_run_folder": "draws an animation",  # test_animate.py
    "test_default_output_is_animation_gif_in_the_run_folder": "draws an animation",  # test_animate.py
    "test_gif_of_a_run_moves": "draws an animation",  # test_animate.py
    "test_other_suffixes_are_refused": "draws an animation",  # test_animate.py
    "test_two_runs_side_by_side_share_the_clock": "draws an animation",  # test_animate.py
    "test_a_2500_robot_chain_expands_in_seconds_not_minutes": "a network of thousands of robots",  # test_bad_input.py
    "test_a_chain_of_100000_robots_is_checked_in_linear_time": "a network of thousands of robots",  # test_bad_input.py
    "test_a_cycle_at_the_end_of_a_long_chain_is_one_line_naming_it_fast": "a network of thousands of robots",  # test_bad_input.py
    "test_a_run_whose_chattering_window_is_empty_says_so_once": "a closed-loop run of many seconds",  # test_bad_input.py
    "test_a_sigterm_in_a_cli_run_still_keeps_its_rows_and_exits_143": "signals a running process",  # test_bad_input.py
    "test_a_sigterm_inside_simulate_is_not_swallowed_by_except_exception": "signals a running process",  # test_bad_input.py
    "test_build_refuses_a_second_user_block_of_one_name_in_one_folder": "builds or runs FMUs",  # test_bad_input.py
    "test_a_plain_fmu_with_the_same_ports_swaps_in_with_its_own_defaults": "builds or runs FMUs",  # test_blocks.py
    "test_concurrent_first_runs_wait_for_one_build": "builds or runs FMUs",  # test_blocks.py
    "test_each_template_builds_validates_and_runs_as_written": "builds or runs FMUs",  # test_blocks.py
    "test_the_worked_example_runs_in_the_wedge_on_both_backends_with_equal_results": "builds or runs FMUs",  # test_blocks.py
    "test_build_writes_every_builtin_fmu_and_skips_unchanged_ones": "builds or runs FMUs",  # test_cli.py
    "test_compare_runs_a_user_block_beside_the_builtins_in_both_scenarios": "builds or runs FMUs",  # test_compare.py
    "test_boundary_layer_trades_chattering_for_steady_error": "a closed-loop run of many seconds",  # test_controllers_literature.py
    "test_super_twisting_reaches_sigma_star_zero_in_finite_time": "a closed-loop run of many seconds",  # test_controllers_literature.py
    "test_super_twisting_rejects_the_disturbed_preset_without_sbsmc_chattering": "a closed-loop run of many seconds",  # test_controllers_literature.py
    "test_a_very_fast_tracker_approaches_the_kinematic_run_within_the_stated_bound": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_energy_balance_of_the_plant_holds_over_a_run": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_step_operators_match_a_fine_integration": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_torque_saturation_is_never_exceeded": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_torque_work_recomputed_from_the_rows_alone": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_voltage_saturation_is_never_exceeded": "a closed-loop run of many seconds",  # test_dynamic.py
    "test_format_17g_is_savetxt_byte_for_byte_on_every_kind_of_double": "a property over many points or runs",  # test_files.py
    "test_format_17g_matches_python_on_random_doubles": "a property over many points or runs",  # test_files.py
    "test_a_run_on_a_folder_built_with_fmi3_stays_fmi3": "builds or runs FMUs",  # test_fmi3.py
    "test_fmi3_build_is_skipped_when_unchanged_and_kept_apart_from_fmi2": "builds or runs FMUs",  # test_fmi3.py
    "test_fmi3_int32_int64_boolean_string_float64_wired_from_an_fmi2_c_fmu": "builds or runs FMUs",  # test_fmi3.py
    "test_fast_equals_direct_everywhere_with_adapted_consequents": "a property over many points or runs",  # test_fuzzy.py
    "test_no_private_names_of_another_module_or_package": "reads every module of the project",  # test_layers.py
    "test_the_core_builds_no_formation_name": "reads every module of the project",  # test_layers.py
    "test_measured_dropout_rate_is_p_within_its_binomial_bound": "a property over many points or runs",  # test_link.py
    "test_a_long_linspace_expands_in_linear_time": "expands or runs a study",  # test_many_runs.py
    "test_a_second_study_into_a_busy_folder_is_refused": "expands or runs a study",  # test_many_runs.py
    "test_a_study_name_stays_under_results": "expands or runs a study",  # test_many_runs.py
    "test_an_oversize_study_is_refused_before_anything_grows": "expands or runs a study",  # test_many_runs.py
    "test_at_a_coarse_step_zero_delay_holds_the_formation_where_jacobi_diverges": "a closed-loop run of many seconds",  # test_master.py
    "test_steps_and_rows_agree_after_a_stop": "a closed-loop run of many seconds",  # test_master_bounds.py
    "test_the_schedule_walk_is_iterative": "a network of thousands of robots",  # test_master_bounds.py
    "test_libcosim_in_a_bare_native_process_runs_the_wedge_ssp_equal_to_libcosimpy": "builds or runs FMUs",  # test_native_host.py
    "test_flag_instead_of_stop_runs_to_the_end_and_records_it": "a closed-loop run of many seconds",  # test_numerical_failure.py
    "test_the_default_divergence_bound_does_not_fire_on_the_paper_runs": "a closed-loop run of many seconds",  # test_numerical_failure.py
    "test_no_robot_enters_an_obstacle": "a closed-loop run of many seconds",  # test_obstacles.py
    "test_osp_groups_flatten_and_initial_values_of_every_type_equal_libcosim": "builds or runs FMUs",  # test_osp.py
    "test_what_is_not_run_here_is_refused_in_one_line": "builds or runs FMUs",  # test_osp.py
    "test_metrics_read_in_pieces_equal_those_of_whole_columns": "a property over many points or runs",  # test_pinned_metrics.py
    "test_a_figure_of_every_10th_row_says_so_and_its_zoom_says_what_it_cannot_show": "draws figures of a run",  # test_plots.py
    "test_plot_draws_formation_errors_and_velocities": "draws figures of a run",  # test_plots.py
    "test_run_with_parquet_or_npz_and_plot_draws_the_figures": "draws figures of a run",  # test_plots.py
    "test_a_formation_file_with_one_odd_value_validates_or_is_one_line": "a property over many points or runs",  # test_probe.py
    "test_every_bad_input_is_one_line_and_exit_2": "a property over many points or runs",  # test_probe.py
    "test_sbsmc_V_grows_only_inside_its_chattering_band": "a closed-loop run of many seconds",  # test_smc.py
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


@pytest.fixture(scope="session")
def fmu3_paths(tmp_path_factory):
    """The five FMUs built for FMI 3.0, once per session."""
    from fmus.build import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmi3"), fmi=3)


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


def failing(unit, call, status, when):
    """``unit``'s ``call`` (get, set, step) returns ``status`` from ``when`` s on (get
    and set: an in-process unit, by its block's clock; step: any unit)."""
    block = getattr(unit, "block", None)
    if call == "get":
        reader = unit.reader

        def read(*x):
            get, buf = reader(*x)

            def get_():
                done = get()
                return status if block.now >= when - 1e-12 else done
            return get_, buf
        unit.reader = read
    elif call == "set":
        pusher = unit.pusher

        def push(*x):
            set_ = pusher(*x)

            def set__():
                done = set_()
                return status if block.u >= when - 1e-12 else done
            return set__
        unit.pusher = push
    else:
        stepper = unit.stepper

        def steps():
            step = stepper()

            def step_(t, h, flag):
                done = step(t, h, flag)
                return status if t >= when - 1e-12 else done
            return step_
        unit.stepper = steps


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


# -- plain blocks for the master's tests, run in process (test_master*, test_observers,
# test_stepping, test_run_options): tests/fixtures/plain_blocks.py
@pytest.fixture
def blocks(tmp_path):
    """tests/fixtures/plain_blocks.py, copied into the test's own folder."""
    path = tmp_path / "pinned_blocks.py"
    path.write_text((Path(__file__).parent / "fixtures" / "plain_blocks.py").read_text())
    return path


def clock_net(blocks, stop=1.0, step=0.1, start=0.0, follower_first=False, **params):
    """A clock ``c`` and a follower ``f`` of its ``y``, on ``[start, stop]`` by ``step``."""
    net = Network(name="clock")
    net.experiment.start, net.experiment.stop, net.experiment.step = start, stop, step
    if follower_first:
        net.add("f", f"{blocks}:Follow")
    net.add("c", f"{blocks}:Clock", **params)
    if not follower_first:
        net.add("f", f"{blocks}:Follow")
    net.connect("c.y", "f.u")
    return net


def loop_net(blocks, bad_at=1e9, gain=2.0):
    """Two echoes ``a`` and ``b``, each the other's input: an algebraic loop."""
    net = Network(name="loop")
    net.experiment.stop, net.experiment.step = 0.5, 0.1
    net.add("a", f"{blocks}:Echo", bad_at=bad_at, gain=gain)
    net.add("b", f"{blocks}:Echo", bad_at=bad_at, gain=gain)
    net.connect("a.y", "b.u")
    net.connect("b.y", "a.u")
    return net


# -- the declared interfaces of the built-in blocks (test_declarations_*) ---------------
#: the values every parameter check is asked about, in this order
PROBES = (-1.0, 0.0, 0.5, 1.0, 1.5, 2.0)

#: ``.`` = accepted; a letter = refused with this message
CHECKS = {
    'a': 'must be finite and >= 0',
    'b': 'must be finite and > 0',
    'c': 'must be 0 (torque inputs) or 1 (DC motors, voltage inputs)',
    'd': 'must be a whole number >= 1',
    'e': 'must be in [0, 1)',
    'f': 'must be a whole number >= 0',
    'g': 'must be a whole number from 1 to 1e+06',
}


def verdicts(check):
    return "".join("." if check(x) is None else
                   next(k for k, m in CHECKS.items() if m == check(x)) for x in PROBES)


def assert_declared(cls, declared, fresh=False):
    """``cls`` declares ``declared`` = (description, parameters (name, default, unit,
    description, verdicts on PROBES), inputs (name, start, unit, description), outputs
    (name, unit, description, depends), units of its own); a ``fresh`` class (below)
    only its parameters, inputs and outputs."""
    description, params, inputs, outputs, units = declared
    if not fresh:
        assert cls.DESCRIPTION == description
    assert [(p.name, p.default, p.unit, p.description, verdicts(p.check))
            for p in cls.PARAMETERS] == params
    assert [(i.name, i.start, i.unit, i.description) for i in cls.INPUTS] == inputs
    assert [(o.name, o.unit, o.description, tuple(o.depends)) for o in cls.OUTPUTS] == outputs
    if not fresh:
        assert dict(cls.UNIT_DEFINITIONS) == units


def fresh_class(cls):
    """``cls`` from a fresh run of its module's code, under the module's own name but
    kept out of ``sys.modules``: the declarations are made again by the helpers that
    build them (``_slots()``, ``_outputs()`` ...), not taken from the import at startup
    (mutation testing imports every module once, before it activates a mutant)."""
    module = sys.modules[cls.__module__]
    spec = importlib.util.spec_from_file_location(module.__name__, module.__file__)
    copy = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(copy)
    return getattr(copy, cls.__name__)


# -- native hosts (test_native_*): a C program with no Python, and its compiler --------
BARE = {"PATH": "/usr/bin:/bin"}     # all the environment a native host gets here
TIMEOUT = 120                        # [s] for any process a test starts


def c_compiler():
    """The C compiler (thirdparty.compiler), or the test is skipped."""
    cc = compiler()
    if cc is None:
        pytest.skip("needs a C compiler")
    return cc


def outputs(c):
    """A block's outputs by name."""
    return dict(zip([o.name for o in type(c).OUTPUTS], c.outputs()))


# -- user blocks (test_blocks, test_block_checks, test_registry) -------------------------
#: a well-formed user block: a gain on ``u`` and a state driven by ``w``
GOOD = '''
from blocks import Block, Input, Output, Param

class Blk(Block):
    PARAMETERS = (Param("k", 2.0, "1", "gain"),)
    INPUTS = (Input("u", 0.0, "m", "input"), Input("w", 0.0, "m/s", "other input"))
    OUTPUTS = (Output("y", "m", "k u", ("u",)), Output("z", "m/s", "state"))

    def _reset(self, start_time):
        self.s = 0.0

    def _evaluate(self):
        return (self.k * self.u, self.s)

    def _advance(self, t, h):
        self.s += h * self.w
'''


def write_block(folder, text, name="blk.py"):
    """``text`` (dedented) as the file ``folder / name``, in UTF-8."""
    f = folder / name
    f.write_text(textwrap.dedent(text), encoding="utf-8")
    return f


# -- hand-made columns for the metrics (test_metrics, test_metrics_spectrum) -----------
def grid(n, dt):
    """The times ``k dt`` of ``n`` rows."""
    return np.arange(n) * dt


def one_follower(n, v, dt=0.005):
    """The columns of a leader i and one follower j, zero but for j's v and the time."""
    from orchestrator.formation.metrics import metric_columns
    formation = Formation("reference", "i", {"j": "i"})
    cols = {c: np.zeros(n) for c in metric_columns(formation)}
    cols["time"] = np.arange(n) * dt
    cols["j_ctrl.v"] = v
    return formation, cols


# -- the C FMU of every type and its pair (test_third_party_*, test_ssp_*) -----------
STEP, STOP = 0.1, 3.0
A_PARAMS = {"gain": 0.5, "offset": 3, "flag": True, "label": "A", "level": "Fast"}


@pytest.fixture
def fmu(tmp_path):
    """The C FMU of every FMI type (tests/thirdparty.py), compiled for this test."""
    return typed_fmu(tmp_path / "fmus")


def pair(fmu, loop=False) -> Network:
    """A and B, two instances of the C FMU, wired with every type. A.x (no
    feed-through) -> B.u_r and B.y_ft -> A.u_r make a loop of units that is no loop of
    variables; B.x -> A.u_late gives A inputs that feed through and one that does not."""
    net = Network(name="pair")
    net.experiment.stop, net.experiment.step = STOP, STEP
    net.add("A", str(fmu), **A_PARAMS)
    net.add("B", str(fmu), offset=-1, label="B")
    for src, dst in [("A.x", "B.u_r"), ("A.count", "B.n_i"), ("A.tick", "B.b_in"),
                     ("A.s_out", "B.s_in"), ("A.mode_out", "B.mode"),
                     ("B.y_ft", "A.u_r"), ("B.x", "A.u_late")]:
        net.connect(src, dst)
    if loop:
        net.connections = [c for c in net.connections if c.src != "A.x"]
        net.connect("A.y_ft", "B.u_r")
    return net


def same_bits(a, b):
    """Whether ``a`` and ``b`` hold the same doubles bit for bit."""
    return np.array_equal(np.asarray(a, dtype=np.float64).view(np.int64),
                          np.asarray(b, dtype=np.float64).view(np.int64))


# -- SSDs edited in their archive (test_ssp_import, test_ssp_format) -----------------
def ssd_edited(good, bad, edit):
    """The archive ``good`` copied to ``bad`` with ``edit`` applied to its SSD's text."""
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd":
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return bad


def ssd_replaced(old, new):
    """An edit replacing the first ``old`` (which must be there) by ``new``."""
    def edit(text):
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


def ssd_first_connection(edit):
    """``edit`` applied to the SSD's first ``<ssd:Connection .../>`` only."""
    def whole(text):
        i = text.index("<ssd:Connection ")
        conn = text[i:text.index("/>", i) + 2]
        return text.replace(conn, edit(conn), 1)
    return whole


def ssd_cut(start, end):
    """An edit cutting the text between ``start`` and ``end`` (both kept)."""
    def edit(text):
        return text[:text.index(start) + len(start)] + text[text.index(end):]
    return edit


def assert_refused_whole(good, bad, edit, message):
    """``good`` with its SSD edited, written to ``bad``, is refused with exactly
    ``message`` after the SSD's name."""
    ssd_edited(good, bad, edit)
    with pytest.raises(NetworkError) as e:
        load_ssp(bad)
    assert str(e.value) == f"{bad}!{SSD_NAME}{message}"
