"""The command line a new user meets: a fresh output folder per run (so the README's
commands work typed in order), --version, help on every option, a quiet end on a
broken pipe, progress as plain lines off a terminal, a limit that names the initial
offset, and run --plot."""
import argparse
import io
import json
import subprocess
import sys

import pytest

from orchestrator.cli import build_parser, main
from orchestrator.progress import Progress
from conftest import run_cli as cli


def test_runs_typed_in_order_each_get_their_own_folder(capsys, tmp_path, monkeypatch,
                                                      fmu_paths):
    monkeypatch.chdir(tmp_path)
    commands = [["run", "kinematic"], ["run", "kinematic"],
                ["run", "kinematic", "--swap", "j_ctrl=Sbsmc"],
                ["run", "kinematic", "--set", "j_ctrl.k1=0.05"],
                ["run", "kinematic", "--backend", "inprocess"],
                ["run", "kinematic", "--controller", "sbsmc"]]
    folders = []
    for argv in commands:
        code, out, _ = cli(capsys, *argv, "--stop", "0.5", "--quiet")
        assert code == 0, argv
        folders.append(out.split("-> ")[1].split()[0])
    assert len(set(folders)) == len(folders)
    assert all(f.startswith("results/") for f in folders)
    assert folders[0] == "results/kinematic-afsbsmc-" + folders[0].split("-")[-1]
    assert folders[1] == folders[0] + "-2"                  # the same command again
    assert folders[5].startswith("results/kinematic-sbsmc")
    for f in folders:
        assert json.loads((tmp_path / f / "summary.json").read_text())["status"] == "ok"
        assert (tmp_path / f / "formation.json").is_file()


def test_the_digest_names_what_changed(tmp_path, monkeypatch):
    from orchestrator.cli import default_out_dir
    from orchestrator.formation.builder import preset
    monkeypatch.chdir(tmp_path)
    ns = argparse.Namespace
    plain = default_out_dir(preset("kinematic"), ns(swap=None, set=None, stop=None))
    one = default_out_dir(preset("kinematic"), ns(swap=["j_ctrl=Sbsmc"], set=None, stop=None))
    two = default_out_dir(preset("kinematic"), ns(swap=["k_ctrl=Sbsmc"], set=None, stop=None))
    assert plain.name == "kinematic-afsbsmc"
    assert len({one.name, two.name, plain.name}) == 3
    assert one.name.startswith("kinematic-afsbsmc-j_ctrl-Sbsmc-")


def test_a_run_with_a_swapped_controller_is_named_after_the_controller_that_ran(
        tmp_path, monkeypatch):
    from orchestrator.cli import default_out_dir
    from orchestrator.formation.builder import preset
    monkeypatch.chdir(tmp_path)
    args = argparse.Namespace(swap=["j_ctrl=my.py:PdFollower"], set=None, stop=None)
    out = default_out_dir(preset("kinematic"), args)
    assert out.name.startswith("kinematic-afsbsmc-j_ctrl-PdFollower-")
    fmu = default_out_dir(preset("kinematic"), argparse.Namespace(swap=["j_ctrl=../x/Pd.fmu"]))
    assert fmu.name.startswith("kinematic-afsbsmc-j_ctrl-Pd-")


def test_a_hostile_network_name_stays_under_results(tmp_path, monkeypatch):
    from orchestrator.cli import default_out_dir
    from orchestrator.formation.builder import preset
    monkeypatch.chdir(tmp_path)
    net = preset("kinematic")
    net.name = "../../../x/../y"
    out = default_out_dir(net, argparse.Namespace())
    assert out.resolve().parent == (tmp_path / "results").resolve()


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("formation-cosim 0.")


def test_every_option_has_help():
    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in [("", parser)] + list(subs.choices.items()):
        for a in p._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not a.help:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert not missing, missing


def test_help_describes_the_presets_and_where_results_go(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for word in ("kinematic (the paper's wedge", "disturbed-as-printed", "results/NAME",
                 "docs/scenario.md"):
        assert word in text
    assert "MATH" ".md" not in text        # the design notes are not the users'


def test_a_broken_pipe_ends_quietly(fmu_paths):
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "info", "kinematic"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
    proc.stdout.read(10)
    proc.stdout.close()                        # like `| head -c 10`
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert proc.returncode in (0, 141)


def test_progress_off_a_terminal_is_plain_lines():
    stream = io.StringIO()
    bar = Progress(unit="step", desc="kinematic", stream=stream, delay=0.0, every=0.0)
    for k in range(0, 1001, 100):
        bar.update(k, 1000)
    bar.close()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0].startswith("kinematic:   0% (0/1000 steps)")
    assert lines[-1].startswith("kinematic: 100% (1000/1000 steps)")


def test_a_limit_below_the_initial_offset_says_so(capsys, tmp_path, fmu_paths):
    code, _, err = cli(capsys, "run", "kinematic", "--limit", "j_ctrl.e_L=0.2", "--stop", "1",
                       "--out", tmp_path / "o", "--quiet")
    assert code == 1
    assert "is the initial offset of the formation" in err
    assert "choose a bound above 0.29" in err
    assert err.strip().splitlines()[-1].startswith("formation-cosim: error: --limit j_ctrl.e_L=0.2")


def test_run_plot_draws_after_the_run(capsys, tmp_path, fmu_paths):
    code, out, _ = cli(capsys, "run", "kinematic", "--stop", "2", "--backend", "inprocess",
                       "--out", tmp_path / "o", "--quiet", "--plot")
    assert code == 0 and "figure:" in out
    assert {p.name for p in (tmp_path / "o").glob("*.png")} == {
        "formation.png", "errors.png", "velocities.png"}
