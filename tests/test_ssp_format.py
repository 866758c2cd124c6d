"""The SSP writer (orchestrator/networks/ssp.py) on the typed C FMU's pair: the SSD
pinned element by element (tests/fixtures/typed_pair.ssd), 15 malformed SSDs and their
whole lines, the archive's own form, refusals, member names, a formation."""
import zipfile

import pytest

from orchestrator.errors import NetworkError
from orchestrator.networks.network import Network
from orchestrator.networks.ssp import SSD_NAME, load_ssp
from orchestrator.formation.roles import FORMATION, Formation, set_formation
from conftest import (assert_refused_whole, assert_same_network, ssd_cut,
                      ssd_first_connection, ssd_replaced)


def test_the_ssd_of_a_typed_pair_is_the_one_pinned_and_reads_back_field_by_field(tmp_path):
    # every connector with its type (an Enumeration as Integer, the unwired String
    # outputs left out), one parameter set name for the system with values of their
    # own types, the connections, the step: tests/fixtures/typed_pair.ssd, one element a line. Read back, the same
    # network, field by field.
    import xml.dom.minidom
    from pathlib import Path
    from orchestrator.networks.ssp import export_ssp
    from conftest import pair
    from thirdparty import typed_fmu
    fmu = typed_fmu(tmp_path / "fmus")
    net = pair(fmu)
    ssp = export_ssp(net, tmp_path / "pair.ssp")
    with zipfile.ZipFile(ssp) as z:
        assert z.namelist() == ["SystemStructure.ssd", "resources/typed.fmu"]
        assert z.read("resources/typed.fmu") == fmu.read_bytes()
        text = z.read("SystemStructure.ssd").decode()
    pinned = (Path(__file__).parent / "fixtures" / "typed_pair.ssd").read_text()
    assert xml.dom.minidom.parseString(text).toprettyxml(indent="  ") == pinned
    back = load_ssp(ssp)
    for name in net.blocks:
        back.blocks[name].fmu = net.blocks[name].fmu
    back.base = net.base
    net.blocks["A"].parameters["level"] = 3    # an Enumeration is written by its value
    assert_same_network(back, net)


@pytest.fixture
def typed_ssp(tmp_path):
    from orchestrator.networks.ssp import export_ssp
    from conftest import pair
    from thirdparty import typed_fmu
    return export_ssp(pair(typed_fmu(tmp_path / "fmus")), tmp_path / "pair.ssp")


_COMPONENT = ": component 'A': "


BAD_SSDS = {
    "wrong-root": (lambda t: "<a/>", ": the root element is <a>, not an SSP 1.0 "
                                     "<ssd:SystemStructureDescription>"),
    "no-system": (lambda t: t[:t.index("<ssd:System ")] + "</ssd:SystemStructureDescription>",
                  ": no <ssd:System>"),
    "no-components": (ssd_cut("<ssd:Elements>", "</ssd:Elements>"),
                      ": the system has no components"),
    # nested systems are read (issue 25, case 4); one that binds a parameter to no
    # component inside it is refused
    "nested-system": (ssd_replaced("<ssd:Elements>", (
        '<ssd:Elements><ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding>'
        '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="zz.k"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
        '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
        '</ssd:ParameterBindings></ssd:System>')),
                      ": system 's': parameter 'zz.k' names no component inside the system "
                      "(it holds none)"),
    "not-an-fmu": (ssd_replaced('type="application/x-fmu-sharedlibrary"', 'type="application/x-ssp"'),
                   _COMPONENT + "type 'application/x-ssp' is not supported; only FMUs "
                                "(application/x-fmu-sharedlibrary)"),
    "source-outside": (ssd_replaced('source="resources/typed.fmu"', 'source="../typed.fmu"'),
                       _COMPONENT + "'../typed.fmu' is not a path inside the archive; an "
                                    "SSP refers to its FMUs as resources/NAME.fmu"),
    "source-missing": (ssd_replaced('source="resources/typed.fmu"', 'source="resources/nope.fmu"'),
                       _COMPONENT + "source 'resources/nope.fmu' is not in the archive"),
    "no-name": (ssd_replaced('<ssd:Component name="A" ', '<ssd:Component '),
                ": <Component> needs the attribute 'name'"),
    "real-text": (ssd_replaced('<ssv:Real value="0.5" />', '<ssv:Real value="half" />'),
                  _COMPONENT + "parameter 'gain': 'half' is not a number"),
    "integer-fraction": (ssd_replaced('<ssv:Integer value="3" />', '<ssv:Integer value="3.5" />'),
                         _COMPONENT + "parameter 'offset': '3.5' is not an integer"),
    "boolean-text": (ssd_replaced('<ssv:Boolean value="true" />', '<ssv:Boolean value="yes" />'),
                     _COMPONENT + "parameter 'flag': 'yes' is not a boolean"),
    "undeclared-connector": (ssd_first_connection(lambda c: c.replace('endConnector="u_r"',
                                                                   'endConnector="speed"')),
                             ": connection 1: component 'B' declares no connector 'speed'"),
    "unknown-component": (ssd_first_connection(lambda c: c.replace('endElement="B"',
                                                                'endElement="zz"')),
                          ": connection 1: unknown component 'zz'"),
    "system-connector": (ssd_first_connection(lambda c: c.replace(' endElement="B"', '')),
                         ": connection 1: connections to the system's own connectors are "
                         "not supported; connect components directly"),
    # a linear transformation is read (issue 25, case 4); the others are refused
    "transformation": (ssd_first_connection(lambda c: c[:-2] + '><ssc:IntegerMapping'
                                         'Transformation/></ssd:Connection>'),
                       ": connection 1 (A.x -> B.u_r): <ssc:IntegerMappingTransformation> on a "
                       "connection is not supported; only ssc:LinearTransformation on Real "
                       "connectors"),
}


@pytest.mark.parametrize("case", sorted(BAD_SSDS))
def test_each_malformed_ssd_is_refused_with_its_whole_line(typed_ssp, tmp_path, case):
    assert_refused_whole(typed_ssp, tmp_path / f"{case}.ssp", *BAD_SSDS[case])


# -- the writer: the archive's own form, refusals, member names, a formation ------------
@pytest.fixture(scope="module")
def typed_lib(tmp_path_factory):
    from thirdparty import library
    return library(tmp_path_factory.mktemp("typed_lib"))


def _typed_pair(folder, lib, **md):
    from conftest import pair
    from thirdparty import typed_fmu
    return pair(typed_fmu(folder, lib=lib, **md))


def test_the_archive_has_the_ssd_deflated_and_the_fmus_stored_in_order(tmp_path, typed_lib):
    from orchestrator.networks.ssp import export_ssp
    from thirdparty import typed_fmu
    # three files named alike in three folders, one of them twice under two spellings,
    # and one whose folder sorts first and name last
    for d in "abcz":
        typed_fmu(tmp_path / d, name="zz.fmu" if d == "a" else "typed.fmu", lib=typed_lib)
    net = _typed_pair(tmp_path / "b", typed_lib)
    b = net.blocks["B"].parameters
    net.blocks.pop("B")
    net.add("B", str(tmp_path / "c" / "typed.fmu"), **b)
    net.add("C", str(tmp_path / "z" / "typed.fmu"), **b)
    net.add("D", str(tmp_path / "b" / ".." / "b" / "typed.fmu"), **b)
    net.add("E", str(tmp_path / "a" / "zz.fmu"), **b)
    out = export_ssp(net, tmp_path / "new" / "deeper" / "five.ssp")
    with zipfile.ZipFile(out) as z:
        assert z.namelist() == ["SystemStructure.ssd", "resources/typed.fmu",
                                "resources/typed_2.fmu", "resources/typed_3.fmu",
                                "resources/zz.fmu"]
        infos = z.infolist()
        assert [i.compress_type for i in infos] == [zipfile.ZIP_DEFLATED] + \
            [zipfile.ZIP_STORED] * 4
        assert z.read(SSD_NAME).startswith(b"<?xml version='1.0' encoding='UTF-8'?>\n"
                                      b"<ssd:SystemStructureDescription ")
        back = load_ssp(out)
    sources = {n: b.fmu.split("!", 1)[1] for n, b in back.blocks.items()}
    assert sources == {"A": "resources/typed.fmu", "B": "resources/typed_2.fmu",
                       "C": "resources/typed_3.fmu", "D": "resources/typed.fmu",
                       "E": "resources/zz.fmu"}


def test_export_refuses_a_wrong_suffix_a_folder_and_an_existing_file(tmp_path, typed_lib):
    from orchestrator.errors import OutputExistsError
    from orchestrator.networks.ssp import export_ssp
    net = _typed_pair(tmp_path / "f", typed_lib)
    with pytest.raises(NetworkError) as e:
        export_ssp(net, tmp_path / "pair.zip")
    assert str(e.value) == f"{tmp_path / 'pair.zip'}: an SSP file must end in .ssp"
    (tmp_path / "dir.ssp").mkdir()
    with pytest.raises(NetworkError) as e:
        export_ssp(net, tmp_path / "dir.ssp")
    assert str(e.value) == (f"{tmp_path / 'dir.ssp'}: is a folder; give the path of the .ssp "
                            "file to write")
    out = tmp_path / "pair.ssp"
    out.write_bytes(b"kept")
    with pytest.raises(OutputExistsError) as e:
        export_ssp(net, out)
    assert str(e.value) == f"{out}: the file exists; pass --force to overwrite it"
    assert out.read_bytes() == b"kept"
    assert export_ssp(net, out, force=True) == out
    assert zipfile.is_zipfile(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.ssp", "f", "pair.ssp"]


def test_export_builds_the_blocks_of_a_network_into_the_folder_given(tmp_path, monkeypatch,
                                                                     typed_lib):
    # a block reference ("WmrPlant") is built into --fmu-dir: the folder reaches the
    # build (here a stand-in that hands back the C FMU and records where it was asked)
    import fmus.build
    from orchestrator.networks.ssp import export_ssp
    from thirdparty import typed_fmu
    fmu = typed_fmu(tmp_path / "c", lib=typed_lib)
    asked = []

    def build(name, fmu_dir, fmi=None):
        asked.append((name, fmu_dir))
        return fmu
    monkeypatch.setattr(fmus.build, "build_block", build)
    net = _typed_pair(tmp_path / "c", typed_lib)
    net.blocks["B"].fmu = "WmrPlant"
    export_ssp(net, tmp_path / "pair.ssp", fmu_dir=tmp_path / "built")
    assert asked and {a for a in asked} == {("WmrPlant", tmp_path / "built")}


def test_the_ssd_of_a_formation_with_dotted_names_reads_back_field_by_field(tmp_path,
                                                                          typed_lib):
    # connector names with dots split at the first dot only, and the formation as
    # the annotation other tools skip: pinned element by element and read back
    import xml.etree.ElementTree as ET
    from orchestrator.networks.ssp import NS, export_ssp
    FC = FORMATION.ssp_namespace[1]
    net = _typed_pair(tmp_path / "f", typed_lib, names={"x": "pos.x", "u_r": "cmd.u.r"})
    renamed = {"x": "pos.x", "u_r": "cmd.u.r"}
    wires = [(c.src, c.dst) for c in net.connections]
    net.connections = []
    for ends in wires:
        net.connect(*(f"{i}.{renamed.get(v, v)}" for i, v in (e.split(".") for e in ends)))
    set_formation(net, Formation("A", "A", {"B": "A"}))
    net.blocks["B"].parameters["flag"] = False            # a Boolean written false
    out = export_ssp(net, tmp_path / "f.ssp")
    with zipfile.ZipFile(out) as z:
        root = ET.fromstring(z.read(SSD_NAME))
    wires = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
              c.get("endConnector")) for c in root.iterfind(
        "ssd:System/ssd:Connections/ssd:Connection", NS)]
    assert [w for w in wires if "." in w[1] + w[3]] == [
        ("A", "pos.x", "B", "cmd.u.r"), ("B", "y_ft", "A", "cmd.u.r"),
        ("B", "pos.x", "A", "u_late")]
    anns = root.findall("ssd:System/ssd:Annotations/ssc:Annotation", NS)
    assert [a.attrib for a in anns] == [{"type": "org.formation-cosim"}]
    f = anns[0].findall("*")
    assert [(e.tag, e.attrib) for e in f] == [
        (f"{{{FC}}}Formation", {"reference": "A", "leader": "A"})]
    assert [(e.tag, e.attrib) for e in f[0]] == [
        (f"{{{FC}}}Follower", {"name": "B", "leader": "A"})]
    back = load_ssp(out)
    for name in net.blocks:
        back.blocks[name].fmu = net.blocks[name].fmu
    net.blocks["A"].parameters["level"] = 3    # an Enumeration is written by its value
    assert_same_network(back, net)


# -- fmpy's parameter set ----------------------------------------------------------------
def test_fmpys_parameter_set_names_each_parameter_by_its_component_at_a_dot():
    from orchestrator.networks.ssp import fmpy_parameter_set
    net = Network(name="n")
    net.add("i", "x.fmu", d=0.1, flag=True, n=3, s="text")
    net.add("i_ctrl", "y.fmu", k1=0.5)
    pset = fmpy_parameter_set(net)
    assert pset.name == "formation-cosim"
    got = [(p.name, p.type, p.value) for p in pset.parameters]
    # String parameters are left out: fmpy 0.3.32 sets no String (issue 25, case 5)
    assert got == [("i.d", "Real", 0.1), ("i.flag", "Boolean", True), ("i.n", "Integer", 3),
                   ("i_ctrl.k1", "Real", 0.5)]
    assert [type(p.value) for p in pset.parameters] == [float, bool, int, float]
    names = [p.name for p in pset.parameters]
    # what fmpy asks: does the name start with the component's name?
    assert [n.startswith("i") for n in names] == [True, True, True, False]
    assert [n.startswith("i_ctrl") for n in names] == [False] * 3 + [True]
    assert [n.startswith("i.") for n in names] == [False] * 4   # "i.." is asked
    # the rest of str.startswith as str has it: a start index, a tuple of prefixes
    assert names[0].startswith("d", 2) and not names[0].startswith("i", 1)
    assert names[3].startswith(("x", "i_")) and not names[3].startswith(("x", "y"))
    assert names[0].startswith("i.", 0, 2) and not names[0].startswith("i.d", 0, 2)
    assert str(names[3]) == "i_ctrl.k1"
