"""Third-party-style FMUs (C, compiled here; see tests/thirdparty.py) through every
command: a broken FMU refused in one line by each, relative paths, info, a controller
without the formation outputs, the leak check, fmpy's logger."""
import json
import tempfile
import zipfile
from pathlib import Path

import pytest

from conftest import pair, run_cli, same_bits
from orchestrator.networks.network import Network, save_toml
from orchestrator.running.master import simulate
from orchestrator.formation.roles import set_formation
from thirdparty import library, typed_fmu


# 6 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("change,message", [
    (dict(platform=None), "no binaries/linux64/typed.so for this platform; it has no binaries"),
    (dict(platform="win64"), "it has binaries for win64 only"),
    (dict(md_identifier="other"), "no binaries/linux64/other.so"),
    (dict(binary=b"\x7fELF" + b"\0" * 100), "binaries/linux64/typed.so is not a well-formed ELF shared library"),
    (dict(binary=b"MZ this is a Windows DLL"), "is not an ELF shared library"),
    (dict(truncate=True), "is truncated"),
])
@pytest.mark.parametrize("command", ["run", "validate", "export-ssp"])
def test_6_an_fmu_without_a_usable_binary_is_one_line(tmp_path, capsys, change, message,
                                                      command):
    change = dict(change)
    if change.pop("truncate", False):
        data = library(tmp_path).read_bytes()
        change["binary"] = data[:len(data) // 2]
    ident = change.pop("md_identifier", None)
    fmu = typed_fmu(tmp_path, **change)
    if ident:
        with zipfile.ZipFile(fmu) as z:
            md = z.read("modelDescription.xml").replace(b'modelIdentifier="typed"',
                                                        f'modelIdentifier="{ident}"'.encode())
            lib = z.read("binaries/linux64/typed.so")
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("modelDescription.xml", md)
            z.writestr("binaries/linux64/typed.so", lib)
    net = Network(name="one")
    net.add("A", "typed.fmu")
    toml = tmp_path / "one.toml"
    save_toml(net, toml)
    args = {"run": ["run", toml, "--out", tmp_path / "o", "--quiet"],
            "validate": ["validate", toml],
            "export-ssp": ["export-ssp", toml, tmp_path / "x.ssp"]}[command]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert "typed.fmu" in err and not (tmp_path / "x.ssp").exists()


# 7 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a zip at all"],
                         ids=["empty", "truncated", "text"])
def test_7_validate_refuses_a_file_that_is_not_a_zip_in_one_line(tmp_path, capsys, content):
    (tmp_path / "bad.fmu").write_bytes(content)
    net = Network(name="one")
    net.add("A", "bad.fmu")
    save_toml(net, tmp_path / "one.toml")
    code, _, err = run_cli(capsys, "validate", tmp_path / "one.toml")
    assert code == 2 and "bad.fmu: not a zip archive" in err and err.count("\n") == 1, err


def test_7_a_truncated_fmu_is_refused(tmp_path, capsys, fmu):
    data = fmu.read_bytes()
    (tmp_path / "half.fmu").write_bytes(data[:len(data) // 2])
    net = Network(name="one")
    net.add("A", "half.fmu")
    save_toml(net, tmp_path / "one.toml")
    code, _, err = run_cli(capsys, "validate", tmp_path / "one.toml")
    assert code == 2 and "half.fmu: not a zip archive" in err, err


# 8 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("md,message,run_code", [
    (dict(fmi_version="1.0"), "FMI 1.0; this master runs FMI 2.0 and 3.0 co-simulation FMUs", 2),
    (dict(cosim=False), "a model-exchange FMU without co-simulation", 2),
    # refused input for the checks (exit 2); a run that starts it fails as a run (exit 1)
    (dict(guid="{not-the-guid}"), "fmi2Instantiate failed: fmi2Instantiate: wrong GUID", 1),
])
def test_8_validate_run_and_export_refuse_the_same_fmus_with_the_same_line(
        tmp_path, capsys, md, message, run_code):
    typed_fmu(tmp_path, **md)
    net = Network(name="one")
    net.add("A", "typed.fmu")
    toml = tmp_path / "one.toml"
    save_toml(net, toml)
    lines = []
    for args in (["validate", toml], ["export-ssp", toml, tmp_path / "x.ssp"],
                 ["run", toml, "--out", tmp_path / "o", "--quiet"]):
        got, _, err = run_cli(capsys, *args)
        assert got == (run_code if args[0] == "run" else 2) and message in err, err
        lines.append([x for x in err.splitlines() if x.startswith("formation-cosim: error")])
    assert lines[0] == lines[1] == lines[2] and len(lines[0]) == 1
    assert not (tmp_path / "x.ssp").exists()


def test_8_export_refuses_an_algebraic_loop(fmu, tmp_path, capsys):
    save_toml(pair(fmu, loop=True), tmp_path / "loop.toml")
    code, _, err = run_cli(capsys, "export-ssp", tmp_path / "loop.toml", tmp_path / "x.ssp")
    assert code == 2 and "algebraic loop: A.y_ft -> B.u_r" in err
    assert not (tmp_path / "x.ssp").exists()


def test_8_a_failure_inside_an_ssp_names_the_archive_member(fmu, tmp_path, capsys):
    from orchestrator.networks.ssp import export_ssp
    ssp = export_ssp(pair(fmu), tmp_path / "pair.ssp")
    code, _, err = run_cli(capsys, "run", ssp, "--set", "B.mode=3", "--set", "A.label=x",
                           "--out", tmp_path / "o", "--quiet")
    assert code == 2 and "pair.ssp!resources/typed.fmu): unknown parameter 'mode'" in err, err
    assert tempfile.gettempdir() not in err.replace(str(tmp_path), "")


# 9 ------------------------------------------------------------------------------------
def test_9_the_ssd_of_fmus_of_every_type_is_valid_ssp_1_0(fmu, tmp_path):
    from fmpy.ssp.ssd import read_ssd
    from orchestrator.networks.ssp import NS, export_ssp, load_ssp
    ssp = export_ssp(pair(fmu), tmp_path / "pair.ssp")
    read_ssd(str(ssp), validate=True)
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    # an Enumeration as Integer, which libcosim and fmpy read (issue 25, case 5)
    assert "ssc:Enumeration" not in ssd and "ssv:Enumeration" not in ssd
    assert '<ssv:Integer value="3"' in ssd and '<ssv:String value="A"' in ssd
    back = load_ssp(ssp)
    assert back.blocks["A"].parameters == {"gain": 0.5, "offset": 3, "flag": True,
                                           "label": "A", "level": 3}
    assert same_bits(simulate(back).rows, simulate(pair(fmu)).rows)


# 10 -----------------------------------------------------------------------------------
def test_10_a_relative_fmu_path_is_relative_to_the_network_file(fmu, tmp_path, capsys,
                                                                monkeypatch):
    net = Network(name="one")
    net.add("A", "fmus/typed.fmu")
    (tmp_path / "net").mkdir()
    moved = tmp_path / "net" / "fmus"
    fmu.parent.rename(moved)
    save_toml(net, tmp_path / "net" / "one.toml")
    monkeypatch.chdir(tmp_path)                      # not the file's folder
    code, _, err = run_cli(capsys, "run", "net/one.toml", "--out", tmp_path / "o", "--quiet")
    assert code == 0, err
    net.blocks["A"].fmu = "fmus/missing.fmu"
    save_toml(net, tmp_path / "net" / "two.toml")
    code, _, err = run_cli(capsys, "validate", "net/two.toml")
    assert code == 2 and "unknown FMU 'fmus/missing.fmu': no such file (resolved as " \
        f"{tmp_path / 'net' / 'fmus' / 'missing.fmu'})" in err, err


# 11 -----------------------------------------------------------------------------------
def test_11_info_shows_each_variable_like_fmpy(fmu, capsys):
    code, out, _ = run_cli(capsys, "info", fmu)
    assert code == 0
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.startswith("  ") and len(line.split()) >= 4}
    assert rows["gain"][:5] == ["gain", "Real", "parameter", "fixed", "1.0"]
    assert rows["mode"][:5] == ["mode", "Enumeration", "(Mode)", "input", "discrete"]
    assert rows["flag"][:5] == ["flag", "Boolean", "parameter", "fixed", "false"]
    assert "y_ft  <- u_r" in out and "x  <- (no feed-through)" in out
    assert "Off = 1, Slow = 2, Fast = 3" in out


def test_11_info_of_a_network_shows_wire_types_and_the_schedule(fmu, tmp_path, capsys):
    save_toml(pair(fmu), tmp_path / "pair.toml")
    code, out, _ = run_cli(capsys, "info", tmp_path / "pair.toml")
    assert code == 0
    assert "A.count -> B.n_i  (Integer)" in out and "A.mode_out -> B.mode  (Enumeration)" in out
    assert "phase 0: A: get x, count, n_out, b_out, tick, s_out, s_echo, mode_out" in out
    assert "phase 2: A: set u_r; get y_ft" in out
    assert "before the step: A: set u_late" in out
    assert "String outputs (in strings.csv, not results.csv)" in out


# 12 -----------------------------------------------------------------------------------
def test_12_a_controller_without_the_formation_outputs_costs_no_summary(fmu, tmp_path,
                                                                        capsys, fmu_paths):
    from orchestrator.formation.roles import Formation
    net = Network(name="own")
    net.experiment.stop, net.experiment.step = 1.0, 0.1
    net.add("reference", "EightTrajectory")
    net.add("i", "WmrPlant")
    net.add("i_ctrl", str(fmu))
    net.connect("i_ctrl.x", "i.v")
    net.connect("i.x", "i_ctrl.u_r")
    set_formation(net, Formation("reference", "i", {}))
    save_toml(net, tmp_path / "own.toml")
    code, out, err = run_cli(capsys, "run", tmp_path / "own.toml", "--out", tmp_path / "o",
                             "--quiet")
    assert code == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "ok" and "rms" not in s
    assert "no column 'i_ctrl.v'" in s["metrics_missing"]


def test_12_a_formation_naming_a_missing_robot_is_refused_by_validate(tmp_path, capsys):
    from orchestrator.formation.builder import preset
    net = preset("kinematic")
    path = tmp_path / "w.toml"
    save_toml(net, path)
    path.write_text(path.read_text().replace('l = "k"', 'm = "k"'))
    code, _, err = run_cli(capsys, "validate", path)
    assert code == 2 and "[formation]: follower 'm' is not an instance" in err, err


# 13 -----------------------------------------------------------------------------------
def test_13_the_leak_check_sees_only_the_commands_own_folder(fmu, tmp_path, capsys,
                                                             monkeypatch):
    import orchestrator.cli as cli
    system_tmp = Path(tempfile.gettempdir())
    foreign = system_tmp / "fcosim_fmus_another_process_test13"
    real = cli.load_network

    def load_while_another_run_starts(*a, **k):
        foreign.mkdir(exist_ok=True)              # another formation-cosim process
        return real(*a, **k)
    monkeypatch.setattr(cli, "load_network", load_while_another_run_starts)
    save_toml(pair(fmu), tmp_path / "pair.toml")
    try:
        code, _, err = run_cli(capsys, "run", tmp_path / "pair.toml", "--out",
                               tmp_path / "o", "--quiet")
        assert code == 0, err
    finally:
        foreign.rmdir()


def test_an_fmu_logs_safely_after_fmpy_simulated_another_in_the_same_process(tmp_path, capsys):
    # fmpy's logger proxy keeps the Python logger it forwards to in one process-wide
    # slot; simulate_fmu fills it with its own logger and frees that when it returns.
    # An FMU of ours logging afterwards (here: the wrong-GUID message) crashed the
    # process with SIGILL or SIGSEGV until the master re-armed the proxy per instance.
    from fmpy import simulate_fmu
    from orchestrator.fmi.native import fmi2_callbacks
    fmi2_callbacks()                  # the master's logger is armed before fmpy's run
    good = typed_fmu(tmp_path / "good")
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE
    simulate_fmu(str(good), stop_time=0.1, step_size=0.05, debug_logging=True,
                 logger=lambda *a: None)
    # new closures of the same type take the freed one's place: without the fix one of
    # them receives the FMU's message instead of the master (deterministically)
    spied = []
    spies = [fmi2CallbackLoggerTYPE(lambda *a: spied.append(a)) for _ in range(200)]
    typed_fmu(tmp_path, guid="{not-the-guid}")
    net = Network(name="one")
    net.add("A", "typed.fmu")
    toml = tmp_path / "one.toml"
    save_toml(net, toml)
    code, _, err = run_cli(capsys, "validate", toml)
    assert code == 2 and "wrong GUID" in err, err
    assert spied == [] and len(spies) == 200


def test_a_network_whose_every_output_is_a_string_runs(tmp_path):
    # the FMU with its numeric outputs left out of its modelDescription: no numeric
    # column at all, the table is the time alone and every String change is kept
    from thirdparty import VARIABLES
    numeric = [v[0] for v in VARIABLES if v[3] == "output" and v[1] != "String"]
    fmu = typed_fmu(tmp_path / "fmus", drop=numeric)
    net = Network(name="strings")
    net.experiment.stop, net.experiment.step = 0.3, 0.1
    net.add("A", str(fmu), label="A")
    net.add("B", str(fmu))
    net.connect("A.s_out", "B.s_in")
    r = simulate(net)
    assert r.columns == [] and r.rows.shape == (4, 1)
    assert list(r.column("time")) == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert [(t, v) for t, n, v in r.strings if n == "A.s_out"] == [
        (0.0, "A#0"), (pytest.approx(0.1), "A#1"), (pytest.approx(0.2), "A#2"),
        (pytest.approx(0.3), "A#3")]
    assert [v for _, n, v in r.strings if n == "B.s_echo"] == ["A#0", "A#1", "A#2", "A#3"]
