"""The SSP reader (orchestrator/networks/ssp.py) on SSP files written by hand, so it is
checked against the standard's text, not against our writer; they need no FMU (the
reader leaves each FMU in the archive): every field, connections written from input to
output, parameter files, every refusal with its whole line."""
import zipfile

import pytest

from orchestrator.errors import NetworkError
from orchestrator.networks.network import Experiment, Network
from orchestrator.networks.ssp import load_ssp
from orchestrator.formation.roles import Formation, formation_of, set_formation
from conftest import (assert_refused_whole, assert_same_network, ssd_cut, ssd_edited,
                      ssd_first_connection, ssd_replaced)


# -- SSP, written by hand ----------------------------------------------------------------
SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
            'SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/'
            'SystemStructureCommon" xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" xmlns:osp="http://opensimulationplatform.com/'
            'SSP/OSPAnnotations" xmlns:fc="urn:formation-cosim:ssp:1" name="{name}" '
            'version="1.0">\n')


def component(name, source, inputs=(), outputs=(), params=None):
    conns = "".join(f'<ssd:Connector name="{c}" kind="input"><ssc:Real/></ssd:Connector>'
                    for c in inputs)
    conns += "".join(f'<ssd:Connector name="{c}" kind="output"><ssc:Real/></ssd:Connector>'
                     for c in outputs)
    binds = ""
    if params:
        ps = "".join(f'<ssv:Parameter name="{k}">{v}</ssv:Parameter>' for k, v in params.items())
        binds = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                 f'<ssv:ParameterSet version="1.0" name="{name}_p"><ssv:Parameters>{ps}'
                 '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
                 '</ssd:ParameterBinding></ssd:ParameterBindings>')
    return (f'<ssd:Component name="{name}" type="application/x-fmu-sharedlibrary" '
            f'source="{source}"><ssd:Connectors>{conns}</ssd:Connectors>{binds}'
            '</ssd:Component>')


def connection(a, b):
    (ae, ac), (be, bc) = a.split("."), b.split(".")
    return (f'<ssd:Connection startElement="{ae}" startConnector="{ac}" endElement="{be}" '
            f'endConnector="{bc}"/>')


def hand_made_ssp(path, reverse=(), formation=True, step="0.25"):
    """An SSP of a plant ``p`` and a controller ``c`` wired both ways; the wires in
    ``reverse`` are written from the input to the output, as SSP allows."""
    wires = [("p.x", "c.x"), ("p.theta", "c.theta"), ("c.v", "p.v"), ("c.omega", "p.omega")]
    body = SSD_HEAD.format(name="hand") + '<ssd:System name="sys"><ssd:Elements>'
    body += component("p", "resources/Plant.fmu", inputs=("v", "omega"),
                      outputs=("x", "y", "theta"),
                      params={"x0": '<ssv:Real value="-1.25"/>',
                              "d": '<ssv:Real value="0.1"/>',
                              "flag": '<ssv:Boolean value="true"/>',
                              "count": '<ssv:Integer value="3"/>'})
    body += component("c", "resources/Ctrl.fmu", inputs=("x", "theta"),
                      outputs=("v", "omega"), params={"k1": '<ssv:Real value="1e-300"/>'})
    body += component("q", "resources/Plant.fmu", inputs=("v", "omega"),
                      outputs=("x", "y", "theta"))
    body += "</ssd:Elements><ssd:Connections>"
    for n, (a, b) in enumerate(wires):
        body += connection(b, a) if n in reverse else connection(a, b)
    body += "</ssd:Connections>"
    if formation:
        body += ('<ssd:Annotations><ssc:Annotation type="org.formation-cosim">'
                 '<fc:Formation reference="c" leader="p"><fc:Follower name="q" leader="p"/>'
                 '</fc:Formation></ssc:Annotation></ssd:Annotations>')
    body += ('</ssd:System><ssd:DefaultExperiment startTime="0.5" stopTime="2.0">'
             '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
             f'<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step}"/></osp:Algorithm>'
             '</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>'
             '</ssd:SystemStructureDescription>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", body)
        z.writestr("resources/Plant.fmu", b"not opened by the reader")
        z.writestr("resources/Ctrl.fmu", b"not opened by the reader")
    return path


def expected_hand_network(path):
    net = Network(name="hand")
    net.experiment = Experiment(0.5, 2.0, 0.25)
    net.add("p", f"{path}!resources/Plant.fmu", x0=-1.25, d=0.1, flag=1.0, count=3.0)
    net.add("c", f"{path}!resources/Ctrl.fmu", k1=1e-300)
    net.add("q", f"{path}!resources/Plant.fmu")
    for a, b in [("p.x", "c.x"), ("p.theta", "c.theta"), ("c.v", "p.v"), ("c.omega", "p.omega")]:
        net.connect(a, b)
    set_formation(net, Formation("c", "p", {"q": "p"}))
    return net


def test_ssp_import_reads_every_field(tmp_path):
    path = hand_made_ssp(tmp_path / "hand.ssp")
    assert_same_network(load_ssp(path), expected_hand_network(path))


@pytest.mark.parametrize("reverse", [(0,), (2,), (0, 1, 2, 3)])
def test_ssp_import_turns_a_connection_written_from_input_to_output(tmp_path, reverse):
    path = hand_made_ssp(tmp_path / "rev.ssp", reverse=reverse)
    back = load_ssp(path)
    assert_same_network(back, expected_hand_network(path))


def test_ssp_import_without_formation_or_step(tmp_path, caplog):
    path = hand_made_ssp(tmp_path / "bare.ssp", formation=False)
    assert formation_of(load_ssp(path)) is None
    text = (tmp_path / "bare.ssp")
    with zipfile.ZipFile(text) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    cut = ssd[:ssd.index("<ssd:Annotations><ssc:Annotation type=\"com.")] + \
        "</ssd:DefaultExperiment></ssd:SystemStructureDescription>"
    with zipfile.ZipFile(tmp_path / "nostep.ssp", "w") as z:
        z.writestr("SystemStructure.ssd", cut)
        z.writestr("resources/Plant.fmu", b"x")
        z.writestr("resources/Ctrl.fmu", b"x")
    with caplog.at_level("WARNING"):
        back = load_ssp(tmp_path / "nostep.ssp")
    assert back.experiment.step == Experiment().step
    assert (back.experiment.start, back.experiment.stop) == (0.5, 2.0)
    assert "no osp:FixedStepAlgorithm step" in caplog.text


# -- more of the reader on the hand-made SSP: every refusal with its whole line ----------
def _p_params(edit):
    """``edit`` applied to component p's parameter list only."""
    def whole(text):
        i = text.index('<ssd:Component name="p"')
        j = text.index("</ssv:Parameters>", i)
        return text[:i] + edit(text[i:j]) + text[j:]
    return whole


_P, _C = ": component 'p': ", ": component 'c': "


BAD_HAND = {
    "source-with-colon": (ssd_replaced('source="resources/Plant.fmu"', 'source="resources/a:b.fmu"'),
                          _P + "'resources/a:b.fmu' is not a path inside the archive; an SSP "
                               "refers to its FMUs as resources/NAME.fmu"),
    "no-source": (ssd_replaced(' source="resources/Ctrl.fmu"', ''),
                  _C + "<Component> needs the attribute 'source'"),
    "blank-source": (ssd_replaced('source="resources/Ctrl.fmu"', 'source="  "'),
                     _C + "<Component> needs the attribute 'source'"),
    "no-end-connector": (ssd_first_connection(lambda c: c.replace(' endConnector="x"', '')),
                         ": connection 1: <Connection> needs the attribute 'endConnector'"),
    "ssd-transformation": (ssd_first_connection(lambda c: c[:-2] + '><ssd:LinearTransformation '
                                             'factor="2"/></ssd:Connection>'),
                           ": connection 1 (p.x -> c.x): <ssd:LinearTransformation> on a "
                           "connection is not supported; only ssc:LinearTransformation on "
                           "Real connectors"),
    "parameter-without-name": (ssd_replaced('<ssv:Parameter name="d">', '<ssv:Parameter>'),
                               _P + "<Parameter> needs the attribute 'name'"),
    "real-without-value": (ssd_replaced('<ssv:Real value="0.1"/>', '<ssv:Real/>'),
                           _P + "parameter 'd': <Real> needs the attribute 'value'"),
    "string-without-value": (ssd_replaced('<ssv:Real value="0.1"/>', '<ssv:String/>'),
                             _P + "parameter 'd': <ssv:String> needs the attribute 'value'"),
    "no-value": (ssd_replaced('<ssv:Real value="0.1"/>', ''),
                 _P + "parameter 'd': no value (ssv:Real, ssv:Integer, ssv:Boolean, "
                      "ssv:String or ssv:Enumeration)"),
    "boolean-in-capitals": (ssd_replaced('<ssv:Boolean value="true"/>', '<ssv:Boolean value="TRUE"/>'),
                            _P + "parameter 'flag': 'TRUE' is not a boolean"),
    "parameter-file-outside": (_p_params(lambda t: t), None),   # replaced below
    "follower-without-leader": (ssd_replaced('<fc:Follower name="q" leader="p"/>',
                                     '<fc:Follower name="q"/>'),
                                ": <Follower> needs the attribute 'leader'"),
    "follower-without-name": (ssd_replaced('<fc:Follower name="q" leader="p"/>',
                                   '<fc:Follower leader="p"/>'),
                              ": <Follower> needs the attribute 'name'"),
    "formation-without-reference": (ssd_replaced('<fc:Formation reference="c" leader="p">',
                                         '<fc:Formation leader="p">'),
                                    ": <Formation> needs the attribute 'reference'"),
    "formation-without-leader": (ssd_replaced('<fc:Formation reference="c" leader="p">',
                                      '<fc:Formation reference="c">'),
                                 ": <Formation> needs the attribute 'leader'"),
    "annotation-without-formation": (ssd_cut('<ssc:Annotation type="org.formation-cosim">',
                                          '</ssc:Annotation></ssd:Annotations></ssd:System>'),
                                     ": annotation org.formation-cosim without <fc:Formation>"),
    "start-not-a-number": (ssd_replaced('startTime="0.5"', 'startTime="soon"'),
                           ": startTime: 'soon' is not a number"),
    "stop-not-a-number": (ssd_replaced('stopTime="2.0"', 'stopTime="later"'),
                          ": stopTime: 'later' is not a number"),
    "step-not-a-number": (ssd_replaced('baseStepSize="0.25"', 'baseStepSize="tiny"'),
                          ": baseStepSize: 'tiny' is not a number"),
    "no-step-size": (ssd_replaced(' baseStepSize="0.25"', ''),
                     ": <FixedStepAlgorithm> needs the attribute 'baseStepSize'"),
}


#: parameters in a file of their own (ssd:ParameterBinding source=...), each way wrong
_BOUND = '<ssd:ParameterBinding source="{}"/>'


BAD_HAND["parameter-file-outside"] = (
    ssd_replaced("<ssd:ParameterBindings>", "<ssd:ParameterBindings>" + _BOUND.format("../p.ssv")),
    _P + "'../p.ssv' is not a path inside the archive; an SSP refers to its FMUs as "
         "resources/NAME.fmu")


@pytest.mark.parametrize("case", sorted(BAD_HAND))
def test_each_malformed_hand_made_ssd_is_refused_with_its_whole_line(tmp_path, case):
    assert_refused_whole(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / f"{case}.ssp",
                         *BAD_HAND[case])


def _with_members(src, dst, edit=None, extra=()):
    """``src`` copied to ``dst``, its SSD edited and ``extra`` (name, bytes) added."""
    ssd_edited(src, dst, edit or (lambda t: t))
    with zipfile.ZipFile(dst, "a") as z:
        for name, data in extra:
            z.writestr(name, data)
    return dst


def test_a_parameter_file_that_is_missing_or_no_parameter_set_is_refused(tmp_path):
    good = hand_made_ssp(tmp_path / "hand.ssp")
    bind = ssd_replaced("<ssd:ParameterBindings>",
                "<ssd:ParameterBindings>" + _BOUND.format("resources/p.ssv"))
    missing = _with_members(good, tmp_path / "missing.ssp", bind)
    with pytest.raises(NetworkError) as e:
        load_ssp(missing)
    assert str(e.value) == (f"{missing}!SystemStructure.ssd{_P}{missing} has no member "
                            "'resources/p.ssv'")
    wrong = _with_members(good, tmp_path / "wrong.ssp", bind,
                          [("resources/p.ssv", '<ssv:Parameters xmlns:ssv="'
                            + "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                            + '"/>')])
    with pytest.raises(NetworkError) as e:
        load_ssp(wrong)
    assert str(e.value) == f"{wrong}!resources/p.ssv: not an ssv:ParameterSet"


def test_archive_level_refusals_name_the_file(tmp_path):
    missing = tmp_path / "none.ssp"
    with pytest.raises(NetworkError) as e:
        load_ssp(missing)
    assert str(e.value) == f"{missing}: no such SSP file"
    good = hand_made_ssp(tmp_path / "hand.ssp")
    no_ssd = tmp_path / "no-ssd.ssp"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(no_ssd, "w") as zout:
        for info in zin.infolist():
            if info.filename != "SystemStructure.ssd":
                zout.writestr(info, zin.read(info))
    with pytest.raises(NetworkError) as e:
        load_ssp(no_ssd)
    assert str(e.value) == f"{no_ssd}: {no_ssd} has no member 'SystemStructure.ssd'"
    outside = _with_members(good, tmp_path / "outside.ssp", extra=[("../evil.txt", b"x")])
    with pytest.raises(NetworkError) as e:
        load_ssp(outside)
    assert str(e.value).startswith(f"{outside}: member '../evil.txt' would be written "
                                   "outside the extraction")
    broken = ssd_edited(good, tmp_path / "broken.ssp", lambda t: t[:300])
    with pytest.raises(NetworkError) as e:
        load_ssp(broken)
    assert str(e.value).startswith(f"{broken}!SystemStructure.ssd: malformed XML: ")


def test_the_warning_of_an_experiment_without_a_step_names_the_file_and_the_step(tmp_path,
                                                                                  caplog):
    good = hand_made_ssp(tmp_path / "hand.ssp")
    bare = ssd_edited(good, tmp_path / "bare.ssp",
                       ssd_cut('stopTime="2.0">', "</ssd:DefaultExperiment>"))
    with caplog.at_level("WARNING", logger="orchestrator.networks.ssp"):
        back = load_ssp(bare)
    assert back.experiment.step == Experiment().step
    assert [r.getMessage() for r in caplog.records] == [
        f"{bare}!SystemStructure.ssd: no osp:FixedStepAlgorithm step; using "
        f"{Experiment().step} s (change it with --step)"]


def test_ssp_import_reads_parameter_files_prefixes_booleans_and_the_fmpy_form(tmp_path):
    # component p: its parameters written as fmpy writes them ("p.d"), booleans in
    # each of the four forms, an empty String; component c: a second binding from a
    # file of its own whose names get the binding's prefix ("c.ctrl_" + "k2", then
    # fmpy's form taken off: "ctrl_k2")
    ns = 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
    pset = (f'<ssv:ParameterSet {ns} version="1.0" name="more"><ssv:Parameters>'
            '<ssv:Parameter name="k2"><ssv:Real value="2.5"/></ssv:Parameter>'
            '<ssv:Parameter name="k3"><ssv:Integer value="-4"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet>')
    extra = "".join(f'<ssv:Parameter name="{k}"><ssv:{t} value="{v}"/></ssv:Parameter>'
                    for k, t, v in [("b1", "Boolean", "1"), ("b0", "Boolean", "0"),
                                    ("bf", "Boolean", "false"), ("s", "String", ""),
                                    ("e", "Enumeration", "Fast")])

    def edit(text):
        text = _p_params(lambda t: t.replace('<ssv:Parameter name="d">',
                                             '<ssv:Parameter name="p.d">') + extra)(text)
        i = text.index('<ssd:Component name="c"')
        j = text.index("</ssd:ParameterBindings>", i)
        return (text[:j] + '<ssd:ParameterBinding source="resources/c.ssv" prefix="c.ctrl_"/>'
                + text[j:])
    path = _with_members(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / "more.ssp", edit,
                         [("resources/c.ssv", pset)])
    back = load_ssp(path)
    assert list(back.blocks["p"].parameters.items()) == [
        ("x0", -1.25), ("d", 0.1), ("flag", True), ("count", 3), ("b1", True),
        ("b0", False), ("bf", False), ("s", ""), ("e", "Fast")]
    assert [type(v) for v in back.blocks["p"].parameters.values()] == [
        float, float, bool, int, bool, bool, bool, str, str]
    assert list(back.blocks["c"].parameters.items()) == [("k1", 1e-300), ("ctrl_k2", 2.5),
                                                         ("ctrl_k3", -4)]


def test_ssp_import_names_defaults_and_where_it_came_from(tmp_path):
    good = hand_made_ssp(tmp_path / "hand.ssp")
    back = load_ssp(good)
    assert back.name == "hand"
    assert back.source == good and back.base == good.resolve().parent
    unnamed = ssd_edited(good, tmp_path / "unnamed.ssp", ssd_replaced(' name="hand"', ''))
    assert load_ssp(unnamed).name == "sys"
    nameless = ssd_edited(unnamed, tmp_path / "nameless.ssp", ssd_replaced(' name="sys"', ''))
    assert load_ssp(nameless).name == "nameless"
    # a component without a type is an FMU (the standard's default), and a source
    # written with Windows' separator is the same member
    typeless = ssd_edited(good, tmp_path / "typeless.ssp", lambda t: t.replace(
        ' type="application/x-fmu-sharedlibrary"', '').replace(
        'source="resources/Ctrl.fmu"', 'source="resources\\Ctrl.fmu"'))
    assert_same_network(load_ssp(typeless), expected_hand_network(typeless))


def test_ssp_import_keeps_dotted_connector_names_and_turns_their_wires(tmp_path):
    # a connector name with dots ("out.x"), its wire written from the input: the
    # component is the part before the first dot, the wire turned around
    def edit(text):
        text = text.replace('<ssd:Connector name="x" kind="output">',
                            '<ssd:Connector name="out.x" kind="output">')
        text = text.replace('<ssd:Connector name="x" kind="input">',
                            '<ssd:Connector name="in.x" kind="input">')
        return text.replace(connection("p.x", "c.x"),
                            '<ssd:Connection startElement="c" startConnector="in.x" '
                            'endElement="p" endConnector="out.x"/>')
    path = ssd_edited(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / "dots.ssp", edit)
    back = load_ssp(path)
    assert [(c.src, c.dst) for c in back.connections][0] == ("p.out.x", "c.in.x")


def test_the_formation_annotation_is_found_after_annotations_of_other_tools(tmp_path):
    other = '<ssc:Annotation type="com.example.layout"><x/></ssc:Annotation>'
    path = ssd_edited(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / "others.ssp",
                       ssd_replaced('<ssd:Annotations><ssc:Annotation type="org.formation-cosim">',
                            f'<ssd:Annotations>{other}<ssc:Annotation '
                            'type="org.formation-cosim">'))
    f = formation_of(load_ssp(path))
    assert (f.reference, f.leader, f.followers) == ("c", "p", {"q": "p"})
