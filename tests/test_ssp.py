"""SSP 1.0 export and import: a standard file, an exact round trip, and runs in the two
peers (libcosim, fmpy's simulate_ssp) whose differences to ours are the stepping alone."""
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.running.master import simulate
from orchestrator.running.peers import run_fmpy_ssp, run_in_child
from orchestrator.networks.ssp import NS, export_ssp, fmpy_parameter_set, load_ssp
from orchestrator.formation.roles import formation_of
from conftest import ssd_replaced as sub

STOP = 2.0


@pytest.fixture(scope="module")
def kinematic_ssp(tmp_path_factory, fmu_paths):
    net = preset("kinematic")
    net.experiment.stop = STOP
    path = tmp_path_factory.mktemp("ssp") / "kinematic.ssp"
    export_ssp(net, path)
    return net, path


def ssd_of(path):
    with zipfile.ZipFile(path) as z:
        return z.read("SystemStructure.ssd")


def test_exported_ssd_is_standard_and_has_what_libcosim_matches(kinematic_ssp):
    net, path = kinematic_ssp
    from fmpy.ssp.ssd import read_ssd
    read_ssd(str(path), validate=True)          # fmpy's copy of the SSP 1.0 schema
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    assert names[0] == "SystemStructure.ssd"
    assert sorted(names[1:]) == ["resources/Afsbsmc.fmu", "resources/EightTrajectory.fmu",
                                 "resources/StepDisturbance.fmu", "resources/WmrPlant.fmu"]
    raw = ssd_of(path).decode()
    for literal in ("<ssd:SystemStructureDescription", "<ssd:Component", "<ssc:Real",
                    "<ssv:ParameterSet", "<osp:FixedStepAlgorithm baseStepSize=\"0.005\""):
        assert literal in raw
    root = ET.fromstring(raw)
    wired = {(c.get("endElement"), c.get("endConnector"))
             for c in root.iterfind(".//ssd:Connection", NS)}
    for comp in root.iterfind(".//ssd:Component", NS):
        for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            assert len(c) == 1 and c[0].tag == f"{{{NS['ssc']}}}Real"   # typed
            if c.get("kind") == "input":                                   # fmpy's trap
                assert (comp.get("name"), c.get("name")) in wired
        for p in comp.iterfind(".//ssv:Parameter", NS):
            assert "." not in p.get("name")      # relative to the component (standard)
    assert len(wired) == len(net.connections)


def test_round_trip_gives_the_same_network_and_identical_results(kinematic_ssp, tmp_path):
    net, path = kinematic_ssp
    back = load_ssp(path)
    assert back.name == net.name and back.experiment == net.experiment
    assert formation_of(back) == formation_of(net)
    assert list(back.blocks) == list(net.blocks)
    for name, b in net.blocks.items():
        assert back.blocks[name].parameters == b.parameters          # every bit
        assert back.blocks[name].fmu.endswith(f"resources/{b.fmu}.fmu")
    assert back.connections == net.connections
    ours, theirs = simulate(net), simulate(back)
    assert ours.columns == theirs.columns
    assert np.array_equal(ours.rows, theirs.rows)
    again = export_ssp(back, tmp_path / "again.ssp")           # stable: same SSD bytes
    assert ssd_of(again) == ssd_of(path)


def test_libcosim_runs_the_ssp_and_differs_from_us_only_by_its_stepping(kinematic_ssp, tmp_path):
    net, path = kinematic_ssp
    report = run_in_child("libcosim", path, STOP, net.experiment.step, tmp_path / "lc.npz")
    data = np.load(tmp_path / "lc.npz")
    columns, rows = list(data["columns"]), data["rows"]
    assert report["rows"] == 400 and len(rows) == 400
    jacobi = simulate(net, stepping="jacobi")
    ours = simulate(net)
    # libcosim's result is our master's in Jacobi stepping, to rounding
    cols = ["time"] + ours.columns
    assert columns == cols
    np.testing.assert_allclose(rows, jacobi.rows[1:], rtol=0, atol=1e-10)
    # and differs from the zero-delay result by the delay: plants agree at t_1 (same
    # commands at t_0), controllers already differ there and everything after
    first = np.abs(rows[0] - ours.rows[1])
    assert first[cols.index("j.x")] == 0.0 and first[cols.index("j_ctrl.v")] > 1e-3


def test_fmpy_simulate_ssp_runs_the_ssp_with_our_parameter_set(kinematic_ssp):
    net, path = kinematic_ssp
    columns, rows, _ = run_fmpy_ssp(path, STOP, net.experiment.step)
    assert len(rows) == 400
    zero_start = simulate(net, stepping="jacobi-zero-start")
    cols = ["time"] + zero_start.columns
    assert columns == cols
    np.testing.assert_allclose(rows, zero_start.rows[1:], rtol=0, atol=1e-10)


def test_fmpy_alone_needs_the_prefixed_set_and_a_dot_boundary(kinematic_ssp):
    # The two fmpy 0.3.32 traps our fmpy_parameter_set works around.
    net, path = kinematic_ssp
    from fmpy.ssp.simulation import simulate_ssp
    ignored = simulate_ssp(str(path), stop_time=0.01, step_size=0.005)   # bindings unread
    assert ignored["j.x"][0] != pytest.approx(-1.2, abs=0.01)
    plain = fmpy_parameter_set(net)
    for p in plain.parameters:
        p.name = str(p.name)                 # "i_ctrl.k1" then matches component "i"
    with pytest.raises(KeyError, match="ctrl"):
        simulate_ssp(str(path), stop_time=0.01, step_size=0.005, parameter_set=plain)


def test_export_refuses_an_existing_file_and_a_wrong_suffix(kinematic_ssp, tmp_path):
    net, path = kinematic_ssp
    with pytest.raises(FileExistsError, match="--force"):
        export_ssp(net, path)
    with pytest.raises(NetworkError, match=r"must end in \.ssp"):
        export_ssp(net, tmp_path / "x.zip")
    assert not list(tmp_path.iterdir())


def test_export_refuses_a_network_that_would_not_run(tmp_path, fmu_paths):
    net = preset("kinematic")
    net.connect("j.x", "i.y")                # a second source on i.y? no: i.y is an output
    with pytest.raises(NetworkError, match=r"connection \d+ \(j\.x -> i\.y\): i\.y is an "
                                           r"output of WmrPlant; a wire ends at an input"):
        export_ssp(net, tmp_path / "bad.ssp")
    assert not list(tmp_path.iterdir())


# -- malformed and hostile SSP files: one message, exit code 2, nothing written -------
def rewrite(src, dst, edit=None, extra=(), drop=()):
    """Copy the SSP ``src`` to ``dst`` with the SSD text edited and members added."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd" and edit is not None:
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
        for name, data in extra:
            if isinstance(name, str):
                zout.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
            else:
                zout.writestr(name, data)
    return dst


def _link(name):
    import stat
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


LAUGHS = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
          '<!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>\n'
          '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
          'SystemStructureDescription" name="&lol2;" version="1.0"/>')
XXE = ('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
       '<x>&e;</x>')

BAD_SSPS = {
    "not-a-zip": (None, "not a zip archive"),
    "no-ssd": (dict(drop=["SystemStructure.ssd"]), "has no member 'SystemStructure.ssd'"),
    "malformed-xml": (dict(edit=lambda t: t[:200]), "malformed XML"),
    "entity-expansion": (dict(edit=lambda t: LAUGHS), "refusing XML with a DTD or entities"),
    "external-entity": (dict(edit=lambda t: XXE), "refusing XML with a DTD or entities"),
    "wrong-root": (dict(edit=lambda t: "<a/>"), "not an SSP 1.0"),
    "source-outside": (dict(edit=sub('source="resources/WmrPlant.fmu"',
                                     'source="../WmrPlant.fmu"')),
                       "'../WmrPlant.fmu' is not a path inside the archive"),
    "source-absolute": (dict(edit=sub('source="resources/WmrPlant.fmu"',
                                      'source="/etc/passwd"')),
                        "'/etc/passwd' is not a path inside the archive"),
    "source-missing": (dict(edit=sub('source="resources/WmrPlant.fmu"',
                                     'source="resources/Nope.fmu"')),
                       "source 'resources/Nope.fmu' is not in the archive"),
    "undeclared-connector": (dict(edit=sub('endConnector="v"', 'endConnector="speed"')),
                             "declares no connector 'speed'"),
    "unknown-component": (dict(edit=sub('endElement="i"', 'endElement="zz"')),
                          "unknown component 'zz'"),
    "string-parameter": (dict(edit=sub('<ssv:Real value="2.0"', '<ssv:String value="2.0"')),
                         "parameter 'amplitude': Real parameter, '2.0' is refused: give a number"),
    "not-a-number": (dict(edit=sub('<ssv:Real value="2.0"', '<ssv:Real value="two"')),
                     "'two' is not a number"),
    "nested-system-parameter": (dict(edit=sub('<ssd:Elements>', (
        '<ssd:Elements><ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding>'
        '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="zz.k"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
        '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
        '</ssd:ParameterBindings></ssd:System>'))),
        "system 's': parameter 'zz.k' names no component inside the system"),
    "member-outside": (dict(extra=[("../evil.txt", b"x")]),
                       "member '../evil.txt' would be written outside the extraction"),
    "member-absolute": (dict(extra=[("/tmp/evil_abs.txt", b"x")]),
                        "would be written outside the extraction folder"),
    "member-symlink": (dict(extra=[(_link("resources/link"), b"/etc/passwd")]),
                       "member 'resources/link' is a symbolic link"),
    "transformation": (dict(edit=sub('endConnector="v" />', 'endConnector="v"><ssc:Boolean'
                                     'MappingTransformation/></ssd:Connection>')),
                       "<ssc:BooleanMappingTransformation> on a connection is not supported"),
}


@pytest.mark.parametrize("case", sorted(BAD_SSPS))
def test_bad_ssp_is_refused_with_a_clear_message(case, kinematic_ssp, tmp_path, capsys):
    from conftest import run_cli
    net, good = kinematic_ssp
    how, message = BAD_SSPS[case]
    bad = tmp_path / "in" / f"{case}.ssp"
    bad.parent.mkdir()
    if how is None:
        bad.write_bytes(b"PK\x03\x04 this is not really a zip")
    else:
        rewrite(good, bad, **how)
    before = sorted(p for p in tmp_path.rglob("*"))
    code, out, err = run_cli(capsys, "run", bad, "--out", tmp_path / "out", "--quiet")
    assert code == 2, err
    assert message in err and str(bad) in err, err
    assert err.count("\n") == 1                        # one line
    assert sorted(p for p in tmp_path.rglob("*")) == before   # nothing written anywhere
    assert not (tmp_path / "WmrPlant.fmu").exists()


def test_a_member_beyond_the_size_limit_is_refused_before_unpacking(kinematic_ssp, tmp_path,
                                                                     monkeypatch):
    # A zip bomb declares a small compressed size and a huge one unpacked; the limit is
    # on the unpacked size and is enforced while reading, not only from the header.
    import orchestrator.fmi.archive as ssp
    units = ssp
    net, good = kinematic_ssp
    bomb = rewrite(good, tmp_path / "bomb.ssp",
                   extra=[("resources/zeros.bin", b"\0" * (1 << 20))])
    monkeypatch.setattr(ssp, "MAX_XML_BYTES", 1000)
    with pytest.raises(NetworkError, match=r"SystemStructure.ssd unpacks to \d+ bytes, over "
                                           r"the 1000 byte limit"):
        load_ssp(bomb)
    monkeypatch.undo()
    loaded = load_ssp(bomb)
    monkeypatch.setattr(units, "MAX_MEMBER_BYTES", 100_000)
    with pytest.raises(NetworkError, match=r"EightTrajectory.fmu unpacks to \d+ bytes, over the "
                                           r"100000 byte limit"):
        simulate(loaded)
    with zipfile.ZipFile(bomb) as z:
        assert z.getinfo("resources/zeros.bin").compress_size < 10_000
    # the directory says 10 bytes; the stream inflates to 1 MiB
    import shutil
    from conftest import lie_about_size
    lying = lie_about_size(shutil.copy(bomb, tmp_path / "lying.ssp"), "resources/zeros.bin", 10)
    with pytest.raises(NetworkError, match=r"zeros.bin is corrupt \(Bad CRC-32"):
        ssp.read_member(lying, "resources/zeros.bin", 1000, "test")


def test_export_and_run_through_the_cli(capsys, tmp_path, fmu_paths):
    from conftest import run_cli
    out = tmp_path / "wedge.ssp"
    code, text, _ = run_cli(capsys, "export-ssp", "disturbed", out, "--controller", "sbsmc",
                            "--stop", "1")
    assert code == 0 and "10 components, 44 connections" in text
    code, _, err = run_cli(capsys, "export-ssp", "disturbed", out)
    assert code == 2 and "--force" in err
    code, text, _ = run_cli(capsys, "run", out, "--out", tmp_path / "r", "--quiet")
    assert code == 0 and "200 steps" in text
    code, text, _ = run_cli(capsys, "info", out)
    assert code == 0 and "j_ctrl: " in text and "wedge.ssp!resources/Sbsmc.fmu" in text
