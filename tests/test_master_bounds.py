"""Hostile names and sizes meet the master (issue 12, the cases in the master's files):
names that would break the CSV, a library outside its FMU, an FMU without its
resources, an SSP that names one large member a hundred times, a network of 2,202
blocks (no recursion that grows with it), summaries whose steps and rows agree after a
stop, and an FMU that logs at every step."""
import json
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from orchestrator.errors import NetworkError
from orchestrator.networks.network import Network, save_toml
from orchestrator.running.master import simulate
from thirdparty import typed_fmu


def one(fmu, **params) -> Network:
    net = Network(name="one")
    net.experiment.stop, net.experiment.step = 1.0, 0.1
    net.add("A", str(fmu), **params)
    return net


# 12.4 ----------------------------------------------------------------------------------
def test_a_block_name_with_a_trailing_newline_is_refused(tmp_path, capsys, fmu_paths):
    path = tmp_path / "nl.toml"
    path.write_text('[blocks."ex\\n"]\nfmu = "WmrPlant"\n')
    code, _, err = run_cli(capsys, "validate", path)
    assert code == 2 and "block name 'ex\\n': use letters, digits and _ only" in err, err
    with pytest.raises(NetworkError, match="is not of the form INSTANCE.VARIABLE"):
        from orchestrator.networks.network import split_ref
        split_ref("ex\n.v", "here")


def test_an_ssp_component_name_with_a_newline_is_refused(tmp_path, capsys):
    from orchestrator.networks.ssp import export_ssp
    fmu = typed_fmu(tmp_path / "f")
    ssp = export_ssp(one(fmu), tmp_path / "one.ssp")
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(bad, "w") as out:
        for info in z.infolist():
            data = z.read(info)
            if info.filename == "SystemStructure.ssd":
                data = data.replace(b'<ssd:Component name="A"', b'<ssd:Component name="A&#10;"')
            out.writestr(info, data)
    code, _, err = run_cli(capsys, "run", bad, "--out", tmp_path / "o", "--quiet")
    assert code == 2 and "block name 'A\\n'" in err, err
    assert not (tmp_path / "o").exists()


def test_an_output_name_with_a_comma_is_refused(tmp_path, capsys):
    fmu = typed_fmu(tmp_path / "f", names={"x": "y[1,2]"})
    save_toml(one(fmu), tmp_path / "one.toml")
    for args in (["validate", tmp_path / "one.toml"],
                 ["run", tmp_path / "one.toml", "--out", tmp_path / "o", "--quiet"]):
        code, _, err = run_cli(capsys, *args)
        assert code == 2 and "output 'y[1,2]' has a comma or a line break in its name" in err


def test_an_output_name_with_a_quote_reads_back_with_fmpy(tmp_path, capsys):
    from fmpy.util import read_csv
    from orchestrator.files.csv import read_csv as ours
    fmu = typed_fmu(tmp_path / "f", names={"x": 'q"x', "count": "y[1]"})
    save_toml(one(fmu), tmp_path / "one.toml")
    code, _, err = run_cli(capsys, "run", tmp_path / "one.toml", "--out", tmp_path / "o",
                           "--quiet")
    assert code == 0, err
    data = read_csv(str(tmp_path / "o" / "results.csv"))
    assert 'A.q"x' in data.dtype.names and "A.y[1]" in data.dtype.names
    assert list(data["A.y[1]"]) == list(range(11))
    header, rows = ours(tmp_path / "o" / "results.csv")
    assert header[:3] == ["time", 'A.q"x', "A.y_ft"] and rows.shape == (11, len(header))


# 12.5 ----------------------------------------------------------------------------------
# (a NaN given with --set is refused before the run now, tests/test_bad_input.py; a
# non-finite value that arises mid-run stops it as a bound does: test_numerical_failure)
@pytest.mark.parametrize("extra", [["--limit", "A.x=0.35"]], ids=["limit"])
def test_steps_and_rows_agree_after_a_stop(tmp_path, capsys, extra):
    fmu = typed_fmu(tmp_path / "f")
    net = one(fmu)
    net.experiment.stop = 100.0                     # 1,000 steps: past one chunk of rows
    net.connect("A.y_ft", "A.u_late")
    save_toml(net, tmp_path / "one.toml")
    code, _, err = run_cli(capsys, "run", tmp_path / "one.toml", "--out", tmp_path / "o",
                           "--quiet", *extra)
    assert code == 1, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "failed" and 0 < s["rows"] < 1001
    assert s["steps"] == s["rows"] - 1
    lines = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert len(lines) == s["rows"] + 1


# 12.8 ----------------------------------------------------------------------------------
def test_a_model_identifier_that_leaves_the_fmu_is_refused(tmp_path, capsys):
    fmu = typed_fmu(tmp_path / "f")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "lib.so").write_bytes((tmp_path / "f" / "typed.so").read_bytes())
    with zipfile.ZipFile(fmu) as z:
        md = z.read("modelDescription.xml").replace(
            b'modelIdentifier="typed"', b'modelIdentifier="../../../../outside/lib"')
        lib = z.read("binaries/linux64/typed.so")
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", md)
        z.writestr("binaries/linux64/typed.so", lib)
    save_toml(one(fmu), tmp_path / "one.toml")
    for args in (["validate", tmp_path / "one.toml"],
                 ["run", tmp_path / "one.toml", "--out", tmp_path / "o", "--quiet"]):
        code, _, err = run_cli(capsys, *args)
        assert code == 2 and "modelIdentifier '../../../../outside/lib' is not a plain file" \
            in err, err


# 12.9 ----------------------------------------------------------------------------------
def test_a_pythonfmu_fmu_without_resources_is_refused_not_a_crash(tmp_path, capsys, fmu_paths):
    bare = tmp_path / "Bare.fmu"
    with zipfile.ZipFile(fmu_paths["WmrPlant"]) as z, zipfile.ZipFile(bare, "w") as out:
        for info in z.infolist():
            if not info.filename.startswith("resources/"):
                out.writestr(info, z.read(info))
    net = Network(name="bare")
    net.add("i", "Bare.fmu")
    save_toml(net, tmp_path / "bare.toml")
    for args in (["validate", tmp_path / "bare.toml"],
                 ["run", tmp_path / "bare.toml", "--out", tmp_path / "o", "--quiet"]):
        code, _, err = run_cli(capsys, *args)
        assert code == 2 and "Bare.fmu: no resources/ folder, which this PythonFMU" in err, err


def test_a_c_fmu_without_resources_runs(tmp_path):
    r = simulate(one(typed_fmu(tmp_path / "f")))
    assert r.status == "ok" and len(r.rows) == 11


# 12.10 ---------------------------------------------------------------------------------
def _ssp_with_bindings(tmp_path, members, bindings):
    """The one-block SSP, its component bound ``bindings`` times to parameter sets
    spread over ``members`` .ssv members of about 200 kB each."""
    from orchestrator.networks.ssp import export_ssp
    fmu = typed_fmu(tmp_path / "f")
    ssp = export_ssp(one(fmu), tmp_path / "one.ssp")
    pad = "<!--" + "x" * 200_000 + "-->"
    ssv = ('<?xml version="1.0"?><ssv:ParameterSet version="1.0" name="p" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
           f'{pad}<ssv:Parameters><ssv:Parameter name="gain"><ssv:Real value="0.25"/>'
           '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    binds = "".join(f'<ssd:ParameterBinding source="resources/p{k % members}.ssv"/>'
                    for k in range(bindings))
    out = tmp_path / "many.ssp"
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as o:
        for info in z.infolist():
            data = z.read(info)
            if info.filename == "SystemStructure.ssd":
                data = re.sub(rb'(<ssd:Component name="A"[^>]*>)',
                              rb"\1<ssd:ParameterBindings>" + binds.encode()
                              + rb"</ssd:ParameterBindings>", data)
            o.writestr(info, data)
        for k in range(members):
            o.writestr(f"resources/p{k}.ssv", ssv)
    return out


def test_a_hundred_bindings_to_one_member_read_and_parse_it_once(tmp_path, monkeypatch):
    import orchestrator.fmi.archive as archive
    from orchestrator.networks.ssp import load_ssp
    parsed = []
    real = archive.parse_xml
    monkeypatch.setattr(archive, "parse_xml", lambda data, where: parsed.append(where)
                        or real(data, where))
    net = load_ssp(_ssp_with_bindings(tmp_path, 1, 100))
    assert net.blocks["A"].parameters["gain"] == 0.25
    assert sorted(p.split("!")[-1] for p in parsed) == ["SystemStructure.ssd",
                                                        "resources/p0.ssv"]


def test_the_xml_parsed_from_one_ssp_is_bounded(tmp_path, monkeypatch):
    import orchestrator.fmi.archive as archive
    from orchestrator.networks.ssp import load_ssp
    monkeypatch.setattr(archive, "MAX_PARSED_BYTES", 500_000)
    with pytest.raises(NetworkError, match=r"holds more XML than the 500000 bytes read "
                                           r"from one archive at most"):
        load_ssp(_ssp_with_bindings(tmp_path, 4, 4))


# 12.11 ---------------------------------------------------------------------------------
def test_a_chain_of_1100_robots_fits_in_info_validate_and_run(tmp_path, capsys, fmu_paths):
    from orchestrator.formation.builder import FormationSpec, Robot, build_network
    robots = [Robot("r0", (0.0, 0.0, 0.0))] + [
        Robot(f"r{k}", (-1.0 * k, 0.0, 0.0), leader=f"r{k - 1}", L_d=1.0, Psi_d=math.pi)
        for k in range(1, 1100)]
    net = build_network(FormationSpec(robots), name="chain")
    net.experiment.stop = 0.01
    save_toml(net, tmp_path / "chain.toml")
    code, out, err = run_cli(capsys, "info", tmp_path / "chain.toml")
    assert code == 0 and "r0_ctrl -> r1_ctrl" in out and "(1090 more)" in out, err
    code, out, err = run_cli(capsys, "validate", tmp_path / "chain.toml")
    assert code == 0 and "valid (2202 blocks" in out, err
    code, out, err = run_cli(capsys, "run", tmp_path / "chain.toml", "--backend",
                             "inprocess", "--out", tmp_path / "o", "--quiet")
    assert "Recursion" not in err and code in (0, 1), err
    assert (tmp_path / "o" / "summary.json").exists()


def test_the_schedule_walk_is_iterative():
    from orchestrator.running.schedule import strongly_connected
    n = 200_000                                     # far beyond any recursion limit
    succ = [[k + 1] for k in range(n - 1)] + [[0]]  # one cycle through every node
    comps = strongly_connected(n, succ)
    assert len(comps) == 1 and len(comps[0]) == n
    chain = strongly_connected(5, [[1], [2], [3], [4], []])
    assert chain == [[0], [1], [2], [3], [4]]       # topological order


# 12.17 ---------------------------------------------------------------------------------
def test_the_fmu_logger_keeps_a_bounded_tail():
    from orchestrator.fmi.units import LOG_TAIL, fmu_logger, fmu_messages
    logger = fmu_logger()
    for k in range(LOG_TAIL * 5):
        # (not through callbacks.logger: that is fmpy's variadic C proxy, which ctypes
        # cannot call safely without the FMU's arguments)
        logger.record(None, b"chatty", 0, b"info", f"message {k}".encode())
    kept = fmu_messages("chatty")
    assert len(kept) == LOG_TAIL and kept[-1] == (0, f"message {LOG_TAIL * 5 - 1}")


def test_every_fmu_message_goes_to_the_run_folder_log_while_memory_keeps_a_tail(
        tmp_path, faulty_fmu):
    # (the tail kept in memory is bounded: test_the_fmu_logger_keeps_a_bounded_tail)
    from orchestrator.running.job import LOG_FILE, run_into
    net = Network(name="chatty")
    net.experiment.stop, net.experiment.step = 3.0, 0.01       # 300 steps of 10 kB each
    net.add("chatty", str(faulty_fmu), mode=9.0, delay=1.0)
    _, s, error = run_into(net, tmp_path / "o")
    assert error is None
    lines = (tmp_path / "o" / LOG_FILE).read_text().splitlines()
    steps = [x for x in lines if "chatty: step at t = " in x]
    # (fmpy's proxy formats a message into 2,048 bytes: longer ones arrive cut there)
    assert len(steps) == 300 and all(len(x) > 2_000 for x in steps)
    assert s["fmu_messages"] == {"count": len(lines), "file": LOG_FILE}
    # a run whose FMUs say nothing leaves no log behind
    quiet = Network(name="quiet")
    quiet.experiment.stop, quiet.experiment.step = 0.1, 0.01
    quiet.add("q", str(faulty_fmu))
    _, s, _ = run_into(quiet, tmp_path / "q")
    assert not (tmp_path / "q" / LOG_FILE).exists() and "fmu_messages" not in s


# 12.12 (the option's check) --------------------------------------------------------------
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_step_timeout_that_is_not_a_positive_number_is_refused(tmp_path, capsys, value):
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "0.1", "--step-timeout",
                           value, "--out", tmp_path / "o", "--quiet")
    assert code == 2 and "--step-timeout" in err and "positive number of seconds" in err
    assert not (tmp_path / "o").exists()


# the recorder is an observer: chunks of rows, no reservation of all rows -----------------
def test_a_streaming_observer_gets_every_row_in_chunks_and_nothing_is_reserved(tmp_path):
    from orchestrator.running.master import RunOptions
    from orchestrator.running.observers import CHUNK_ROWS, Observer

    class Stream(Observer):
        def __init__(self):
            self.chunks = []

        def record(self, rows, first):
            self.chunks.append((first, rows.copy()))

    net = one(typed_fmu(tmp_path / "f"))
    net.experiment.stop = 150.0                       # 1,501 rows: three chunks
    stream = Stream()
    r = simulate(net, options=RunOptions(observers=[stream], keep_rows=False))
    assert len(r.rows) == 0 and r.steps == 1500
    firsts = [f for f, _ in stream.chunks]
    assert firsts == [0, CHUNK_ROWS, 2 * CHUNK_ROWS]
    assert all(len(c) <= CHUNK_ROWS for _, c in stream.chunks)
    rows = np.concatenate([c for _, c in stream.chunks])
    assert np.array_equal(rows, simulate(net).rows)
