"""Issue 23's cases of bad input: each one line and exit 2 (or the right error), never a
traceback, never a silent wrong value; leader trees checked in linear time."""
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import Robot, check_tree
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
    # the walk per robot to the root was quadratic to cubic in the chain's length:
    # 15.7 s at 1,100 robots, hours at 100,000
    robots = chain(100_000)
    t = time.perf_counter()
    assert check_tree(robots).name == "r0"
    assert time.perf_counter() - t < 2.0


def test_a_cycle_at_the_end_of_a_long_chain_is_one_line_naming_it_fast():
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
