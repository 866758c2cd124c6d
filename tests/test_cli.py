"""Bad input through the CLI: one clear message naming what and where, a non-zero exit
code, no traceback, nothing leaked, rows computed before a failure kept."""
import json
from pathlib import Path

import pytest

from orchestrator.cli import main, parse_set, parse_swap
from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import save_toml

from conftest import leaked, run_cli


@pytest.fixture
def wedge_toml(tmp_path):
    net = preset("kinematic")
    net.experiment.stop = 1.0
    path = tmp_path / "wedge.toml"
    save_toml(net, path)
    return path


def edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


def test_run_preset_and_swap(capsys, tmp_path, fmu_paths):
    code, out, _ = run_cli(capsys, "run", "kinematic", "--stop", "2", "--out", str(tmp_path / "a"),
                           "--swap", "j_ctrl=Sbsmc", "--set", "k_ctrl.k1=0.05", "--quiet")
    assert code == 0 and "400 steps" in out
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["status"] == "ok" and s["rows"] == 401 and set(s["rms"]) == {"j", "k", "l"}
    header = (tmp_path / "a" / "results.csv").read_text().splitlines()[0]
    assert header.startswith('"time","reference.x"')


def test_round_trip_toml(capsys, tmp_path, wedge_toml, fmu_paths):
    # the file reads back as the network that was saved, field by field, and runs as it
    # would: the formation survived (the summary has the followers' metrics)
    from conftest import assert_same_network
    from orchestrator.networks.network import load_toml
    net = preset("kinematic")
    net.experiment.stop = 1.0
    assert_same_network(load_toml(wedge_toml), net)
    code, out, _ = run_cli(capsys, "run", str(wedge_toml), "--out", str(tmp_path / "o"), "--quiet",
                           "--backend", "inprocess")
    assert code == 0 and "200 steps" in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["rows"] == 201 and s["experiment"] == {"start": 0.0, "stop": 1.0, "step": 0.005}
    assert set(s["rms"]) == {"j", "k", "l"} and set(s["chattering"]) == {"i", "j", "k", "l"}


@pytest.mark.parametrize("old,new,message", [
    ('fmu = "Afsbsmc"', 'fmu = "NoSuchBlock"', "block 'i_ctrl': unknown FMU 'NoSuchBlock'"),
    ('fmu = "Afsbsmc"', 'fmu = "Afsbsmc.fmu"', "unknown FMU 'Afsbsmc.fmu': no such file"),
    ('from = "i_ctrl.v"', 'from = "nobody.v"', "unknown instance 'nobody'"),
    ('from = "i_ctrl.v"', 'from = "i_ctrl.speed"', "i_ctrl.speed is not a variable"),
    ('from = "i_ctrl.v"', 'from = "i.v"', "i.v is an input of WmrPlant; a wire starts at an output"),
    ('to = "i.v"', 'to = "i.x"', "i.x is an output of WmrPlant; a wire ends at an input"),
    ('to = "i.v"', 'to = "i.omega"', "input i.omega has two sources"),
    ("step = 0.005", "step = 0.0", "step = 0.0 s must be > 0"),
    ("step = 0.005", "step = 0.3", "does not divide the interval"),
    ("stop = 1.0", "stop = -1.0", "stop = -1.0 s must be after start = 0.0 s"),
    ("[experiment]", "[experiment\n", "malformed TOML"),
    ("x0 = 0.0", "x0 = \"zero\"", "block 'i': parameter 'x0': Real parameter, 'zero' is refused: give a number"),
    ("d = 0.25", "dd = 0.25", "unknown parameter 'dd'"),
])
def test_bad_network_is_refused_with_a_clear_message(capsys, tmp_path, wedge_toml, old, new, message):
    edit(wedge_toml, old, new)
    code, _, err = run_cli(capsys, "run", str(wedge_toml), "--out", str(tmp_path / "o"), "--quiet")
    assert code == 2
    assert message in err
    assert err.startswith("formation-cosim: error: ")


def test_duplicate_block_names_are_refused():
    net = preset("kinematic")
    with pytest.raises(NetworkError, match="duplicate block name 'i'"):
        net.add("i", "WmrPlant")


def test_unconnected_input_is_warned_by_validate(capsys, tmp_path, wedge_toml, fmu_paths):
    code, out, err = run_cli(capsys, "validate", str(wedge_toml))
    assert code == 0 and "valid" in out
    assert ("warning: 12 inputs are not connected (they keep their start values): "
            "i.delta_x, i.delta_y, i.delta_theta, j.delta_x") in err
    assert err.count("\n") == 1


def test_refused_parameter_fails_the_run_naming_it(capsys, tmp_path, fmu_paths):
    out = tmp_path / "bad"
    code, _, err = run_cli(capsys, "run", "kinematic", "--set", "j_ctrl.b_min=-1", "--stop", "1",
                           "--out", str(out), "--quiet")
    assert code == 1
    assert "instance 'j_ctrl'" in err and "b_min = -1.0" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "b_min = -1.0" in s["reason"]


@pytest.mark.parametrize("backend", ["fmu", "inprocess"])
def test_non_finite_output_stops_the_run_and_keeps_rows(capsys, tmp_path, fmu_paths, backend):
    out = tmp_path / backend
    code, _, err = run_cli(capsys, "run", "kinematic", "--set", "i.x0=1.7e308", "--set", "i.v_max=0",
                           "--stop", "5", "--out", str(out), "--quiet", "--backend", backend)
    assert code == 1
    assert " at t = " in err and ("is inf" in err or "is nan" in err)
    s = json.loads((out / "summary.json").read_text())
    rows = (out / "results.csv").read_text().splitlines()
    assert s["status"] == "failed" and len(rows) - 1 == s["rows"] >= 1


def test_existing_output_is_not_overwritten_without_force(capsys, tmp_path, fmu_paths):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--out", str(out), "--quiet")
    assert code == 2 and "pass --force" in err
    assert (out / "keep.txt").read_text() == "x"


@pytest.mark.parametrize("text", ["j_ctrl.k1", "k1=0.1", "j_ctrl.k1=", ".k1=1", "j_ctrl.=1"])
def test_bad_set_is_refused(text):
    with pytest.raises(NetworkError, match="--set"):
        parse_set(text)


@pytest.mark.parametrize("text", ["j_ctrl", "=Sbsmc", "j_ctrl=", "a=b=c"])
def test_bad_swap_is_refused(text):
    with pytest.raises(NetworkError, match="--swap"):
        parse_swap(text)


def test_info_shows_the_feed_through_order(capsys, fmu_paths):
    code, out, _ = run_cli(capsys, "info", "kinematic")
    assert code == 0 and "feed-through order: i_ctrl -> j_ctrl -> k_ctrl -> l_ctrl" in out
    code, out, _ = run_cli(capsys, "info", "WmrPlant")
    assert code == 0 and "x  <- (no feed-through)" in out


def test_build_writes_every_builtin_fmu_and_skips_unchanged_ones(capsys, tmp_path):
    from blocks import registry
    code, out, _ = run_cli(capsys, "build", "--out", str(tmp_path))
    names = sorted(p.name for p in tmp_path.glob("*.fmu"))
    assert code == 0 and names == sorted(f"{n}.fmu" for n in registry.builtin_names())
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.fmu")}
    code, _, _ = run_cli(capsys, "build", "--out", str(tmp_path))
    assert code == 0 and {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.fmu")} == stamps


@pytest.mark.parametrize("native", [True, False])
def test_a_process_ends_with_its_code_and_its_output_flushed(native, tmp_path):
    # orchestrator.exit: after an FMU's library was loaded, the process ends without
    # finalization (pythonfmu's libraries can corrupt the heap there); its output and
    # exit code are the same either way
    import subprocess
    import sys
    script = ("import logging, sys\n"
              "from orchestrator.exit import end\n"
              "logging.basicConfig(filename=sys.argv[1])\n"
              "logging.getLogger('t').warning('logged')\n"
              "print('out', end='')\n"
              "print('err', end='', file=sys.stderr)\n"
              f"end(3, native={native})\n")
    log = tmp_path / "log.txt"
    p = subprocess.run([sys.executable, "-c", script, str(log)], capture_output=True,
                       text=True, timeout=60)
    assert (p.returncode, p.stdout, p.stderr) == (3, "out", "err")
    assert log.read_text() == "WARNING:t:logged\n"


# -- did you mean (issue 26, item 5) ------------------------------------------------------
@pytest.mark.parametrize("argv,hint", [
    (["rn", "kinematic"], "did you mean 'run'?"),
    (["run", "kinematc", "--stop", "0.1"], "did you mean 'kinematic'?"),
    (["run", "kinematic", "--stpo", "0.1"], "did you mean '--stop'?"),
    (["run", "kinematic", "--controller", "sbmsc", "--stop", "0.1"], "did you mean 'sbsmc'?"),
    (["run", "kinematic", "--backend", "inproces"], "did you mean 'inprocess'?"),
    (["run", "kinematic", "--swap", "j_ctrl=Sbmsc", "--stop", "0.1"], "did you mean 'Sbsmc'?"),
    (["run", "kinematic", "--swap", "jctrl=Sbsmc", "--stop", "0.1"], "did you mean 'j_ctrl'?"),
    (["run", "kinematic", "--set", "jctrl.k1=1", "--stop", "0.1"], "did you mean 'j_ctrl'?"),
    (["expand", "kinematc", "--out", "x.toml"], "did you mean 'kinematic'?"),
    (["compare", "--scenarios", "kinematc"], "did you mean 'kinematic'?"),
])
def test_a_mistyped_name_is_refused_with_the_closest_known_one(capsys, tmp_path, monkeypatch,
                                                               argv, hint):
    monkeypatch.chdir(tmp_path)
    try:
        code, _, err = run_cli(capsys, *argv)
    except SystemExit as exc:                 # argparse's refusals end the process
        code, err = exc.code, capsys.readouterr().err
    assert code == 2 and hint in err.strip().splitlines()[-1], err
    assert not (tmp_path / "results").exists()


def test_a_name_far_from_every_known_one_gets_no_guess(capsys):
    with pytest.raises(SystemExit):
        main(["zzzzzz"])
    assert "did you mean" not in capsys.readouterr().err


def test_every_refusal_of_a_name_uses_the_one_helper():
    from blocks.names import did_you_mean
    assert did_you_mean("sbmsc", ["sbsmc", "afsbsmc"]) == "; did you mean 'sbsmc'?"
    assert did_you_mean("RUN", ["run"]) == "; did you mean 'run'?"
    assert did_you_mean("run", ["run"]) == ""


# -- expand --controller takes what run --controller takes --------------------------------
@pytest.mark.parametrize("controller,block", [
    ("desaifl", "DesaiFl"), ("supertwisting", "SuperTwisting"),
    ("examples/p_follower.py:PFollower", "p_follower.py:PFollower")])
def test_expand_takes_every_controller_run_takes(capsys, tmp_path, controller, block):
    root = Path(__file__).resolve().parent.parent
    if ":" in controller:
        controller = f"{root / controller.split(':')[0]}:{controller.split(':')[1]}"
    out = tmp_path / "net.toml"
    code, _, err = run_cli(capsys, "expand", "kinematic", "--out", out, "--controller",
                           controller)
    assert code == 0, err
    text = out.read_text()
    assert text.count(block) >= 3                     # the followers j, k, l
