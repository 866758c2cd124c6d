"""Issue 23's cases of bad input: each one line and exit 2 (or the right error), never a
traceback, never a silent wrong value; leader trees checked in linear time."""
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import Robot
from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]


def chain(n):
    """A chain of ``n`` robots: r0 follows the reference, r{k} follows r{k-1}."""
    return [Robot("r0", (0.0, 0.0, 0.0))] + [
        Robot(f"r{k}", (-0.7 * k, 0.0, 0.0), f"r{k - 1}", 1.0, 1.0) for k in range(1, n)]


def chain_file(path, n):
    lines = ['[experiment]', 'stop = 1.0', '', '[[robots]]', 'name = "r0"',
             'pose = [0.0, 0.0, 0.0]']
    for k in range(1, n):
        lines += ['[[robots]]', f'name = "r{k}"', f'leader = "r{k - 1}"', 'L_d = 1.0',
                  'Psi_d = "0.75 pi"', f'pose = [{-0.7 * k}, 0.0, 0.0]']
    path.write_text("\n".join(lines) + "\n")
    return path


def cli(*argv, timeout=60, cwd=None):
    """``formation-cosim *argv`` in a process of its own, killed after ``timeout`` s."""
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})


# -- case 3: leader trees in linear time --------------------------------------------------
def test_a_chain_of_100000_robots_is_checked_in_linear_time():
    from orchestrator.formation.builder import check_tree
    # the walk per robot to the root was quadratic to cubic in the chain's length:
    # 15.7 s at 1,100 robots, hours at 100,000
    robots = chain(100_000)
    t = time.perf_counter()
    assert check_tree(robots).name == "r0"
    assert time.perf_counter() - t < 2.0


def test_a_cycle_at_the_end_of_a_long_chain_is_one_line_naming_it_fast():
    from orchestrator.formation.builder import check_tree
    robots = chain(100_000)
    robots[0] = Robot("r0", (0.0, 0.0, 0.0), "r99999", 1.0, 1.0)
    robots.append(Robot("root", (0.0, 0.0, 0.0)))
    t = time.perf_counter()
    with pytest.raises(NetworkError, match="follow each other in a cycle") as exc:
        check_tree(robots)
    assert time.perf_counter() - t < 2.0
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 1000


def test_a_2500_robot_chain_expands_in_seconds_not_minutes(tmp_path):
    # 113 s before (the tree walked from every robot); the process is killed at 60 s
    src = chain_file(tmp_path / "chain.toml", 2500)
    out = cli("expand", src, "--out", tmp_path / "net.toml", timeout=60)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "net.toml").stat().st_size > 0


# -- cases 4 and 8: every number checked, nesting bounded ---------------------------------
KINEMATIC = (ROOT / "orchestrator" / "formation" / "formations" / "kinematic.toml").read_text()
BIG = "9" * 400


def one_line_exit_2(capsys, *argv):
    """The error line of ``formation-cosim *argv``, which must exit 2 with one line."""
    code, out, err = run_cli(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err[-2000:])
    assert lines[0].startswith("formation-cosim: error: ")
    return lines[0]


@pytest.mark.parametrize("old,new,words", [
    ('Psi_d = "0.75 pi"', 'Psi_d = "1e400 pi"', "Psi_d = '1e400 pi' is not a finite angle"),
    ("pose = [0.0, -0.2, 0.3]", 'pose = [0.0, -0.2, "1e308 pi"]',
     "pose theta = '1e308 pi' is not a finite angle"),
    ("pose = [0.0, -0.2, 0.3]", f"pose = [{BIG}, -0.2, 0.3]", "is too large for a double"),
    ("pose = [0.0, -0.2, 0.3]", "pose = [nan, -0.2, 0.3]", "pose x = nan must be a finite"),
    ("stop = 160.0", f"stop = {BIG}", "experiment.stop = 999"),
    ("stop = 160.0", "stop = 1e400", "experiment.stop = inf must be a finite number"),
])
@pytest.mark.parametrize("command", ["validate", "info", "expand"])
def test_a_number_that_is_not_finite_is_one_line_naming_file_key_and_value(
        capsys, tmp_path, old, new, words, command):
    assert old in KINEMATIC
    path = tmp_path / "f.toml"
    path.write_text(KINEMATIC.replace(old, new, 1))
    extra = ["--out", tmp_path / "net.toml"] if command == "expand" else []
    line = one_line_exit_2(capsys, command, path, *extra)
    assert str(path) in line and words in line
    assert not (tmp_path / "net.toml").exists()


def test_a_huge_link_delay_is_one_line(capsys, tmp_path):
    path = tmp_path / "f.toml"
    path.write_text(KINEMATIC.replace('Psi_d = "0.75 pi"',
                                      f'Psi_d = "0.75 pi"\nlink = {{ delay = {BIG} }}', 1))
    line = one_line_exit_2(capsys, "validate", path)
    assert "link.delay" in line and "too large for a double" in line


def test_a_network_parameter_of_inf_is_one_line(capsys, tmp_path):
    path = tmp_path / "n.toml"
    path.write_text('[experiment]\nstop = 1.0\nstep = 0.1\n[blocks.g]\nfmu = "Gain"\n'
                    'parameters = { k = inf }\n')
    assert "g.k = inf must be a finite number" in one_line_exit_2(capsys, "validate", path)


@pytest.mark.parametrize("option,words", [
    (["--set", "j_ctrl.k1=1e400"], "--set j_ctrl.k1 = inf must be a finite number"),
    (["--set", "j_ctrl.k1=nan"], "--set j_ctrl.k1 = nan must be a finite number"),
    (["--limit", f"j_ctrl.e_L={BIG}"], "--limit j_ctrl.e_L = inf must be a finite number"),
    (["--stop", "1e400"], "stop = inf must be a finite number"),
    (["--output-interval", "0"], "--output-interval 0: use a whole number >= 1"),
])
def test_a_bad_number_on_the_command_line_is_one_line_before_the_run(
        capsys, tmp_path, option, words):
    line = one_line_exit_2(capsys, "run", "kinematic", "--backend", "inprocess", "--quiet",
                           "--stop", "0.1", *option, "--out", tmp_path / "o")
    assert words in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("nest", ["[" * 100_000 + "]" * 100_000,
                                  "{b = " * 100_000 + "1" + "}" * 100_000])
@pytest.mark.parametrize("command", ["validate", "info", "expand", "run"])
def test_a_value_nested_100000_deep_is_one_line_not_a_recursion_error(
        capsys, tmp_path, nest, command):
    path = tmp_path / "deep.toml"
    path.write_text(f"a = {nest}\n")
    extra = {"expand": ["--out", tmp_path / "net.toml"],
             "run": ["--out", tmp_path / "o", "--quiet"]}.get(command, [])
    t = time.perf_counter()
    line = one_line_exit_2(capsys, command, path, *extra)
    assert "nested too deep" in line and str(path) in line
    assert time.perf_counter() - t < 20


# -- case 4: archives zipfile cannot unpack -----------------------------------------------
def _zip_with(path, member, data, *, encrypted=False, method=None):
    """A zip of one stored ``member`` whose headers (local and directory) say it is
    encrypted or compressed with ``method``, as another tool would have written it."""
    import struct
    import zipfile
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(member, data)
    raw = bytearray(path.read_bytes())
    cd = raw.find(b"PK\x01\x02")
    if encrypted:
        raw[6] |= 0x1
        raw[cd + 8] |= 0x1
    if method is not None:
        raw[8:10] = struct.pack("<H", method)
        raw[cd + 10:cd + 12] = struct.pack("<H", method)
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.parametrize("kind", ["encrypted", "method 98"])
def test_an_ssp_whose_member_zipfile_cannot_unpack_is_one_line(capsys, tmp_path, kind):
    ssp = _zip_with(tmp_path / "net.ssp", "SystemStructure.ssd", b"<x/>",
                    encrypted=kind == "encrypted", method=98 if kind != "encrypted" else None)
    line = one_line_exit_2(capsys, "validate", ssp)
    assert "SystemStructure.ssd" in line
    assert ("is encrypted" if kind == "encrypted" else "compressed with method 98") in line


@pytest.mark.parametrize("kind", ["encrypted", "method 98"])
def test_an_fmu_whose_member_zipfile_cannot_unpack_is_one_line(capsys, tmp_path, kind):
    fmu = _zip_with(tmp_path / "G.fmu", "modelDescription.xml", b"<x/>",
                    encrypted=kind == "encrypted", method=98 if kind != "encrypted" else None)
    net = tmp_path / "n.toml"
    net.write_text(f'[experiment]\nstop = 1.0\nstep = 0.1\n[blocks.g]\nfmu = "{fmu}"\n')
    line = one_line_exit_2(capsys, "validate", net)
    assert "modelDescription.xml" in line
    assert ("is encrypted" if kind == "encrypted" else "compressed with method 98") in line


# -- case 12: a stop is not an ordinary error ---------------------------------------------
HOST = r"""
import os, signal
from orchestrator.errors import RunInterrupted
from orchestrator.formation.builder import preset
from orchestrator.running.master import simulate
net = preset("kinematic")
def progress(k, n):
    if k >= 1000:
        os.kill(os.getpid(), signal.SIGTERM)
try:
    try:
        simulate(net, backend="inprocess", progress=progress)
    except Exception as exc:            # what a host writes around a call
        print("swallowed", type(exc).__name__)
except RunInterrupted as exc:
    print("stopped", exc.exit_code, len(exc.result.rows) > 0)
"""


def test_a_sigterm_inside_simulate_is_not_swallowed_by_except_exception(tmp_path):
    out = subprocess.run([sys.executable, "-c", HOST], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, env={**__import__("os").environ,
                                                         "PYTHONPATH": str(ROOT)})
    assert out.stdout.split() == ["stopped", "143", "True"], out.stdout + out.stderr[-2000:]


def test_run_interrupted_is_a_keyboard_interrupt_and_no_exception():
    from orchestrator.errors import OrchestratorError, RunInterrupted
    assert issubclass(RunInterrupted, KeyboardInterrupt)
    assert not issubclass(RunInterrupted, Exception)
    assert not issubclass(RunInterrupted, OrchestratorError)


def test_a_sigterm_in_a_cli_run_still_keeps_its_rows_and_exits_143(tmp_path):
    import os
    import signal
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "kinematic",
                             "--backend", "inprocess", "--quiet", "--out", tmp_path / "o"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.time() + 60
    while not list((tmp_path / "o").glob("*")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "SIGTERM" in err
    assert (tmp_path / "o" / "summary.json").exists()


# -- case 10: new writes a class of its own, into a folder that exists ---------------------
@pytest.mark.parametrize("name,what", [("class", "a Python keyword"),
                                       ("None", "a Python keyword"),
                                       ("float", "a Python built-in"),
                                       ("Block", "a name the template imports"),
                                       ("my-ctrl", "must be a Python class name")])
def test_new_refuses_a_name_that_is_no_class_name_of_its_own(capsys, tmp_path, name, what):
    out = tmp_path / "c.py"
    line = one_line_exit_2(capsys, "new", "controller", name, "--out", out)
    assert what in line and repr(name) in line
    assert not out.exists()


def test_new_never_creates_the_folders_above_its_file(capsys, tmp_path):
    out = tmp_path / "nonexistent" / "d" / "x.py"
    line = one_line_exit_2(capsys, "new", "controller", "Mine", "--out", out)
    assert f"the folder {out.parent} does not exist" in line
    assert not (tmp_path / "nonexistent").exists()


# -- case 11: build gives each FMU name in a folder one source -----------------------------
def _user_block(path, cls):
    path.write_text(f"from controllers import Sbsmc as _S\n\n\nclass {cls}(_S):\n"
                    '    """A copy of the built-in under a name of its choosing."""\n')
    return path


def test_build_refuses_a_user_block_named_like_a_built_in(capsys, tmp_path):
    src = _user_block(tmp_path / "clash.py", "Sbsmc")
    line = one_line_exit_2(capsys, "build", f"{src}:Sbsmc", "--out", tmp_path / "cl")
    assert f"{src}:Sbsmc" in line and "the built-in block Sbsmc" in line
    assert not (tmp_path / "cl").exists()


def test_build_refuses_a_second_user_block_of_one_name_in_one_folder(capsys, tmp_path):
    # building is slow (pythonfmu): one FMU is built, the second file is refused
    # before its build starts
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    one = _user_block(tmp_path / "a" / "pf.py", "PFollower")
    two = _user_block(tmp_path / "b" / "pf.py", "PFollower")
    t = time.perf_counter()
    code, out, err = run_cli(capsys, "build", f"{one}:PFollower", "--out", tmp_path / "f")
    assert code == 0, err
    first = (tmp_path / "f" / "PFollower.fmu").read_bytes()
    line = one_line_exit_2(capsys, "build", f"{two}:PFollower", "--out", tmp_path / "f")
    assert f"{one}:PFollower" in line and f"{two}:PFollower" in line
    assert (tmp_path / "f" / "PFollower.fmu").read_bytes() == first
    # the same source again is a rebuild, not a clash
    assert run_cli(capsys, "build", f"{one}:PFollower", "--out", tmp_path / "f")[0] == 0
    assert time.perf_counter() - t < 120


# -- case 13: an empty chattering window is said once --------------------------------------
@pytest.mark.parametrize("stop,empty", [(10.0, True), (20.0, True), (21.0, False)])
def test_a_run_whose_chattering_window_is_empty_says_so_once(capsys, tmp_path, stop, empty):
    import json
    t = time.perf_counter()
    code, out, err = run_cli(capsys, "run", "kinematic", "--backend", "inprocess", "--quiet",
                             "--stop", stop, "--out", tmp_path / "o")
    assert code == 0, err
    flags = json.loads((tmp_path / "o" / "summary.json").read_text())["flags"]
    said = [f for f in flags if "chattering window" in f]
    assert len(said) == (1 if empty else 0)
    assert out.count("chattering window") == (1 if empty else 0)
    if empty:
        assert "t_settle = 20.0 s is empty" in said[0] and f"t = {stop} s" in said[0]
    assert time.perf_counter() - t < 60


def test_a_step_so_small_that_the_steps_are_not_finite_is_one_line(capsys, tmp_path):
    """Found by the probe's hypothesis suite: ``step = 1e-320`` made ``span / step``
    infinite and ``round`` raise OverflowError (a traceback)."""
    from conftest import run_cli
    code, _, err = run_cli(capsys, "run", "kinematic", "--backend", "inprocess",
                           "--step", "1e-320", "--out", tmp_path / "o", "--quiet")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "step = 1e-320 s is too small" in err


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz"])
def test_a_file_size_limit_met_while_writing_is_one_line_in_every_format(tmp_path, fmt):
    """``ulimit -f 200``: Parquet's and NPZ's writers raised OSError out of the
    recorder (a traceback) where CSV gave one line; now every format gives it."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200 * 1024, 200 * 1024))
    r = subprocess.run([sys.executable, "-m", "orchestrator", "run", "kinematic",
                        "--backend", "inprocess", "--stop", "40", "--record", "all",
                        "--format", fmt, "--out", str(tmp_path / "o"), "--quiet"],
                       preexec_fn=limit, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        "formation-cosim: error: cannot write the results (File too large)")
