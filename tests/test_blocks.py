"""Bring your own block: the protocol check, `new`, `build` of user blocks, swaps that
check the slot, the worked example end to end, and builds safe under concurrency."""
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from blocks.templates import render
from conftest import GOOD, run_cli, write_block

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "p_follower.py"
EXAMPLE_REF = f"{EXAMPLE}:PFollower"


@pytest.mark.parametrize("change, says", [
    (('OUTPUTS = (Output("y", "m", "k u", ("u",)), Output("z", "m/s", "state"))', "OUTPUTS = ()"),
     "declares no OUTPUTS"),
    (('("u",)), Output', '("v",)), Output'), "output 'y' depends on 'v', which is not an input"),
    (("return (self.k * self.u, self.s)", "return (self.k * self.u,)"),
     "_evaluate() after initialize returned 1 values for 2 outputs"),
    (("return (self.k * self.u, self.s)", "return (self.k * self.u, self.s + self.w)"),
     "output 'z' changes with input 'w' at once but its depends does not list it"),
    (('"m/s", "state"', '"furlong", "state"'), "z: unknown unit 'furlong'"),
    (("    def _advance(self, t, h):\n        self.s += h * self.w\n", ""),
     "does not implement _advance()"),
    (("class Blk(Block):", "class Blk:"), "is not a subclass of blocks.Block"),
    (('Param("k", 2.0, "1", "gain"),', '"k",'), "PARAMETERS holds 'k', not a blocks.Param"),
    (('Input("w", 0.0, "m/s", "other input")', 'Input("u", 0.0, "m/s", "other input")'),
     "the name 'u' is declared twice"),
    (("self.s = 0.0", "self.s = float('nan')"), "output 'z' is nan after initialize"),
])
def test_a_class_that_breaks_the_protocol_is_refused_in_one_line(capsys, tmp_path, change, says):
    old, new = change
    text = textwrap.dedent(GOOD)
    assert old in text
    f = write_block(tmp_path, text.replace(old, new))
    code, out, err = run_cli(capsys, "build", f"{f}:Blk", "--out", tmp_path / "fmus")
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err
    assert not list((tmp_path / "fmus").glob("*.fmu")) if (tmp_path / "fmus").exists() else True


def test_a_user_block_builds_into_a_valid_fmu_with_its_declarations(capsys, tmp_path):
    f = write_block(tmp_path, GOOD)
    code, out, _ = run_cli(capsys, "build", f"{f}:Blk", "--out", tmp_path / "out")
    fmu = Path(out.strip())
    assert code == 0 and fmu == tmp_path / "out" / "Blk.fmu"
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        md = ET.fromstring(z.read("modelDescription.xml"))
    assert any(n.startswith("resources/blk_") for n in names)
    assert "resources/controllers/interface.py" in names
    index = {sv.get("name"): str(k) for k, sv in enumerate(md.find("ModelVariables"), 1)}
    units = {sv.get("name"): sv.find("Real").get("unit") for sv in md.find("ModelVariables")}
    assert units == {"y": "m", "z": "m/s", "u": "m", "w": "m/s", "k": "1"}
    deps = {u.get("index"): u.get("dependencies")
            for u in md.find("ModelStructure").find("Outputs")}
    assert deps == {index["y"]: index["u"], index["z"]: ""}
    # unchanged: skipped; changed: rebuilt
    mtime = fmu.stat().st_mtime_ns
    run_cli(capsys, "build", f"{f}:Blk", "--out", tmp_path / "out")
    assert fmu.stat().st_mtime_ns == mtime
    f.write_text(f.read_text().replace('2.0, "1", "gain"', '3.0, "1", "gain"'))
    run_cli(capsys, "build", f"{f}:Blk", "--out", tmp_path / "out")
    assert fmu.stat().st_mtime_ns != mtime


CONST = """
from blocks import Block, Output, Param

class Const(Block):
    PARAMETERS = (Param("k", K, "1", "value"),)
    OUTPUTS = (Output("y", "1", "k"),)

    def _reset(self, start_time):
        pass

    def _evaluate(self):
        return (self.k,)

    def _advance(self, t, h):
        pass
"""


def test_two_user_blocks_of_the_same_file_and_class_name_stay_apart(tmp_path):
    # v2/blk.py and v3/blk.py, both class Const with another default, one after the
    # other in one process (as a compare worker runs them): each gives its own value
    from orchestrator.networks.network import Experiment, Network
    from orchestrator.running.master import simulate
    got = []
    for k in ("2.0", "3.0"):
        d = tmp_path / f"v{k[0]}"
        d.mkdir()
        f = write_block(d, CONST.replace("K", k))
        for backend in ("fmu", "inprocess"):
            net = Network(name="one", experiment=Experiment(stop=0.01, step=0.005))
            net.add("c", f"{f}:Const")
            got.append(simulate(net, backend=backend).column("c.y")[0])
    assert got == [2.0, 2.0, 3.0, 3.0]


def test_the_worked_example_is_what_new_controller_writes(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert EXAMPLE.read_text() == render("controller", "PFollower", "examples/p_follower.py")
    code, out, _ = run_cli(capsys, "new", "controller", "PFollower", "--out",
                           tmp_path / "p_follower.py")
    assert code == 0 and "formation-cosim build" in out
    code, _, err = run_cli(capsys, "new", "controller", "PFollower", "--out",
                           tmp_path / "p_follower.py")
    assert code == 2 and "exists; pass --force" in err


@pytest.mark.parametrize("kind, slot", [("controller", "j_ctrl"), ("plant", "j"),
                                        ("block", None)])
def test_each_template_builds_validates_and_runs_as_written(capsys, tmp_path, kind, slot):
    f = tmp_path / f"my_{kind}.py"
    assert run_cli(capsys, "new", kind, "Mine", "--out", f)[0] == 0
    code, out, err = run_cli(capsys, "build", f"{f}:Mine", "--out", tmp_path / "fmus")
    assert code == 0, err
    assert validate_fmu(out.strip()) == []
    if slot:
        code, out, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--swap",
                                 f"{slot}={f}:Mine", "--out", tmp_path / "run", "--quiet")
        assert code == 0 and "200 steps" in out, err
    else:
        code, out, _ = run_cli(capsys, "info", f"{f}:Mine")
        assert code == 0 and "y  <- (no feed-through)" in out


def run_example(capsys, tmp_path, backend):
    out = tmp_path / backend
    code, stdout, err = run_cli(capsys, "run", "kinematic", "--stop", "4", "--swap",
                                f"j_ctrl={EXAMPLE_REF}", "--backend", backend,
                                "--out", out, "--quiet", "--record", "all")
    assert code == 0, err
    return np.loadtxt(out / "results.csv", delimiter=",", skiprows=1), err


def test_the_worked_example_runs_in_the_wedge_on_both_backends_with_equal_results(
        capsys, tmp_path):
    fmu, err = run_example(capsys, tmp_path, "fmu")
    inproc, _ = run_example(capsys, tmp_path, "inprocess")
    assert fmu.shape == (801, inproc.shape[1])
    np.testing.assert_array_equal(fmu, inproc)
    assert err.strip().splitlines() == [
        f"swap j_ctrl: Afsbsmc -> {EXAMPLE_REF}; carried L_d, Psi_d, d_l, d; dropped "
        "Lambda1, Lambda2, Lambda3, k1, k2"]


def test_a_plain_fmu_with_the_same_ports_swaps_in_with_its_own_defaults(capsys, tmp_path):
    from fmus.build import build_block
    fmu = build_block(EXAMPLE_REF, tmp_path / "fmus")
    code, out, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--swap",
                             f"j_ctrl={fmu}", "--out", tmp_path / "run", "--quiet")
    assert code == 0, err
    assert "carried L_d, Psi_d, d_l, d; dropped Lambda1" in err


@pytest.mark.parametrize("swap, says", [
    ("j_ctrl=WmrPlant", "its ports do not fit this slot: it lacks the inputs omega_l, "
                        "theta, theta_l, v_l, x, x_l, y, y_l; outputs omega, v wired at 'j_ctrl'"),
    ("j=Sbsmc", "it lacks the inputs omega, rho, v; outputs theta, x, y wired at 'j'"),
    ("j_ctrl=nowhere.py:X", "no such file 'nowhere.py'"),
])
def test_a_swap_that_does_not_fit_the_slot_is_refused_naming_what_is_missing(
        capsys, tmp_path, swap, says):
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--swap", swap,
                           "--out", tmp_path, "--quiet")
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err


def test_a_swap_between_controllers_carries_the_role_gains_the_new_block_declares():
    from orchestrator.formation.builder import preset, swap
    net = preset("kinematic", "afsbsmc")
    rep = swap(net, "j_ctrl", "Sbsmc")
    assert net.blocks["j_ctrl"].parameters["g1"] == 0.01 and "g1" in rep.carried
    rep = swap(net, "i_ctrl", "SuperTwisting")     # the leader: the leader's gains
    assert net.blocks["i_ctrl"].parameters["Lambda2"] == 6.0
    assert "C1" not in net.blocks["i_ctrl"].parameters       # starts from its default
    rep = swap(net, "j_ctrl", "DesaiFl")
    assert rep.dropped == ["Lambda1", "Lambda2", "Lambda3", "k1", "k2", "g1", "g2"]
    assert sorted(net.blocks["j_ctrl"].parameters) == ["L_d", "Psi_d", "d", "d_l"]


def test_concurrent_first_runs_wait_for_one_build(tmp_path):
    # Three first runs at once into an empty FMU folder: before the lock, two of three
    # failed reading a half-written FMU. Now one builds each FMU, the others wait.
    fmu_dir = tmp_path / "fmus"
    # as the formation-cosim command ends (orchestrator.exit: no finalization after an
    # FMU's library was loaded)
    code = ("import sys; from orchestrator.cli import main; from orchestrator.exit import end; "
            "end(main(sys.argv[1:]))")
    procs = [subprocess.Popen(
        [sys.executable, "-c", code, "-v", "run", "kinematic", "--stop", "0.05",
         "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / f"run{k}"), "--quiet"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for k in range(3)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [e[-400:] for _, e in outs]
    built = [line for _, err in outs for line in err.splitlines() if "fmus.build: built" in line]
    assert sorted(Path(b.split()[-1]).name for b in built) == sorted(
        ["Afsbsmc.fmu", "EightTrajectory.fmu", "StepDisturbance.fmu", "WmrPlant.fmu"])
    assert all(validate_fmu(str(f)) == [] for f in fmu_dir.glob("*.fmu"))


# -- where build writes (issue 26, item 4) -----------------------------------------------
def test_build_without_out_writes_into_fmus_of_the_current_folder(capsys, tmp_path, monkeypatch):
    import fmus.build
    work = tmp_path / "work"
    work.mkdir()
    f = write_block(tmp_path, GOOD)
    monkeypatch.chdir(work)
    before = set((ROOT / "fmus").rglob("*.fmu"))
    code, out, _ = run_cli(capsys, "build", f"{f}:Blk")
    assert code == 0 and Path(out.strip()).resolve() == (work / "fmus" / "Blk.fmu").resolve()
    assert set((ROOT / "fmus").rglob("*.fmu")) == before       # nothing in the package
    assert fmus.build.work_out("3") == Path.cwd() / "fmus" / "fmi3"


def test_build_in_the_clone_keeps_fmus_out_of_the_package_sources():
    import fmus.build
    assert fmus.build.work_out(cwd=ROOT) == ROOT / "fmus" / "build"


def test_runs_build_their_fmus_into_the_users_cache_not_the_package(monkeypatch, tmp_path):
    import fmus.build
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = fmus.build._cache_folder()
    assert folder.parent == tmp_path / "cache" / "formation-cosim"
    assert ROOT not in fmus.build.DEFAULT_OUT.parents
