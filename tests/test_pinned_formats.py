"""The network formats pinned: step counts, and round trips (TOML, SSP) that compare the
loaded network with the original field by field. The SSP files here are written by
hand, so the reader is checked against the standard's text, not against our writer;
they need no FMU (the reader leaves each FMU in the archive)."""
import math
import zipfile

import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Experiment, Network, load_toml, save_toml
from orchestrator.networks.ssp import SSD_NAME, load_ssp
from orchestrator.formation.roles import FORMATION, Formation, formation_of, set_formation

from conftest import assert_same_network


# -- step counts -----------------------------------------------------------------------
@pytest.mark.parametrize("start,stop,step,n", [
    (0.0, 0.3, 0.1, 3),          # 0.3 / 0.1 = 2.9999999999999996: rounded, not truncated
    (0.0, 0.7, 0.1, 7),          # 6.999999999999999
    (0.0, 160.0, 0.005, 32000),
    (1.0, 1.3, 0.1, 3),
    (0.0, 0.1, 0.1, 1),
    (-2.0, 2.0, 0.5, 8),
    (0.0, 1.0 + 1e-12, 0.25, 4),  # within the 1e-9 relative tolerance
])
def test_step_count_of_a_stop_that_is_a_multiple_of_the_step(start, stop, step, n):
    assert Experiment(start, stop, step).steps() == n


@pytest.mark.parametrize("start,stop,step", [
    (0.0, 0.35, 0.1), (0.0, 0.25, 0.1), (0.0, 1.0, 0.3), (0.0, 1.0 + 1e-6, 0.25),
    (0.0, 0.04, 0.1),            # rounds to zero steps
])
def test_step_count_of_a_stop_that_is_not_a_multiple_is_refused(start, stop, step):
    with pytest.raises(NetworkError, match=r"does not divide the interval"):
        Experiment(start, stop, step).steps()


@pytest.mark.parametrize("exp,message", [
    (Experiment(0.0, 1.0, 0.0), "step = 0.0 s must be > 0"),
    (Experiment(0.0, 1.0, -0.1), "step = -0.1 s must be > 0"),
    (Experiment(1.0, 1.0, 0.1), "stop = 1.0 s must be after start = 1.0 s"),
    (Experiment(0.0, math.inf, 0.1), "stop = inf must be a finite number"),
    (Experiment(math.nan, 1.0, 0.1), "start = nan must be a finite number"),
    (Experiment(0.0, 1.0, "0.1"), "step = '0.1' must be a finite number"),
])
def test_bad_experiments_are_refused_naming_the_key(exp, message):
    with pytest.raises(NetworkError, match="^experiment: " + message.replace(".", r"\.")
                       .replace("(", r"\(")):
        exp.steps()


# -- TOML ------------------------------------------------------------------------------
def a_network():
    net = Network(name="pinned")
    net.experiment = Experiment(0.5, 2.0, 0.25)
    net.add("reference", "EightTrajectory", amplitude=1.5, period=0.1 + 0.2)
    net.add("i", "WmrPlant", x0=1.0 / 3.0, y0=-0.0, theta0=math.pi)
    net.add("i_ctrl", "Afsbsmc", L_d=0.0, d_l=0.0, k1=1e-300)
    net.add("j", "WmrPlant")
    net.connect("reference.x", "i_ctrl.x_l")
    net.connect("i.x", "i_ctrl.x")
    net.connect("i_ctrl.v", "i.v")
    set_formation(net, Formation("reference", "i", {"j": "i"}))
    return net


@pytest.mark.parametrize("make", [a_network, lambda: preset("disturbed", "sbsmc")])
def test_toml_round_trip_gives_the_same_network_field_by_field(tmp_path, make):
    net = make()
    path = tmp_path / "net.toml"
    save_toml(net, path)
    back = load_toml(path)
    assert_same_network(back, net)
    text = path.read_text(encoding="utf-8")
    assert "[formation]" in text and "[experiment]" in text
    # and writing what was read gives the same file
    save_toml(back, tmp_path / "again.toml")
    assert (tmp_path / "again.toml").read_text(encoding="utf-8") == text


def test_toml_round_trip_of_a_network_without_formation(tmp_path):
    net = a_network()
    set_formation(net, None)
    save_toml(net, tmp_path / "n.toml")
    back = load_toml(tmp_path / "n.toml")
    assert_same_network(back, net)
    assert "formation" not in (tmp_path / "n.toml").read_text(encoding="utf-8")


def test_toml_defaults_for_what_a_file_leaves_out(tmp_path):
    path = tmp_path / "min.toml"
    path.write_text('[blocks.reference]\nfmu = "EightTrajectory"\n\n[blocks.i]\n'
                    'fmu = "WmrPlant"\n\n[blocks.p]\nfmu = "WmrPlant"\n\n'
                    '[formation]\nfollowers = { p = "i" }\n',
                    encoding="utf-8")
    back = load_toml(path)
    assert back.name == "network"
    assert (back.experiment.start, back.experiment.stop, back.experiment.step) == (0.0, 160.0, 0.005)
    assert back.blocks["p"].parameters == {}
    assert back.connections == []
    assert (formation_of(back).reference, formation_of(back).leader) == ("reference", "i")
    assert formation_of(back).followers == {"p": "i"}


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


# -- TOML refusals: one message naming the file and what is wrong ---------------------
GOOD = '''name = "n"
[experiment]
stop = 1.0
[blocks.p]
fmu = "WmrPlant"
[blocks.c]
fmu = "Sbsmc"
parameters = { k1 = 0.5 }
[[connections]]
from = "c.v"
to = "p.v"
'''


@pytest.mark.parametrize("text,message", [
    ("x = 1\n" + GOOD, "unknown key 'x'; the keys are blocks, connections, experiment, "
                       "formation, name"),
    (GOOD.replace("stop = 1.0", "stop = 1.0\nhalt = 2.0"),
     "[experiment] takes start, stop and step only"),
    ('experiment = 3\n' + GOOD.replace("[experiment]\nstop = 1.0\n", ""),
     "[experiment] takes start, stop and step only"),
    (GOOD.replace("stop = 1.0", 'stop = "1"'), "experiment.stop = '1' is not a number"),
    (GOOD.replace("stop = 1.0", "stop = true"), "experiment.stop = True is not a number"),
    (GOOD.replace("stop = 1.0", "stop = " + "9" * 400),
     "experiment.stop = " + "9" * 400 + " is too large for a double"),
    ('name = "n"\n', "[blocks] must hold at least one block"),
    ('blocks = 1\n', "[blocks] must hold at least one block"),
    ("[blocks]\n", "[blocks] must hold at least one block"),
    (GOOD.replace('fmu = "WmrPlant"', "fmu = 3"), "block 'p' needs fmu = \"NAME_OR_PATH\""),
    (GOOD.replace('fmu = "WmrPlant"', 'file = "WmrPlant"'),
     "block 'p' needs fmu = \"NAME_OR_PATH\""),
    ('blocks = { p = 1 }\n', "block 'p' needs fmu = \"NAME_OR_PATH\""),
    (GOOD.replace('fmu = "WmrPlant"', 'fmu = "WmrPlant"\nsize = 2'),
     "block 'p' takes fmu and parameters only"),
    (GOOD.replace("parameters = { k1 = 0.5 }", "parameters = 0.5"),
     "blocks.c.parameters must be a table"),
    (GOOD.replace("k1 = 0.5", "k1 = [1, 2]"),
     'c.k1 = [1, 2]: give a number, true/false or "text"'),
    (GOOD.replace("k1 = 0.5", "k1 = { a = 1 }"),
     "c.k1 = {'a': 1}: give a number, true/false or \"text\""),
    ('connections = 1\n' + GOOD[:GOOD.index("[[connections]]")],
     "connections must be an array of tables"),
    (GOOD.replace('to = "p.v"', 'to = "p.v"\nvia = "x"'),
     "connection 1 needs exactly from and to"),
    (GOOD.replace('to = "p.v"', ''), "connection 1 needs exactly from and to"),
    ('connections = [1]\n' + GOOD[:GOOD.index("[[connections]]")],
     "connection 1 needs exactly from and to"),
    (GOOD + "[formation]\nleaders = 1\n", "[formation] takes reference, leader, followers"),
    ('formation = 1\n' + GOOD, "[formation] takes reference, leader, followers"),
    (GOOD + "[formation]\nfollowers = 1\n", "formation.followers maps follower to leader names"),
    (GOOD + "[formation]\nfollowers = { j = 1 }\n",
     "formation.followers maps follower to leader names"),
    (GOOD.replace('from = "c.v"', 'from = "cv"'),
     "connection 1 (cv -> p.v): 'cv' is not of the form INSTANCE.VARIABLE (for example "
     "\"i_ctrl.v\")"),
    (GOOD.replace('from = "c.v"', 'from = 3'),
     "connection 1 (3 -> p.v): 3 is not of the form INSTANCE.VARIABLE (for example"),
    (GOOD.replace('from = "c.v"', 'from = "1c.v"'),
     "connection 1 (1c.v -> p.v): '1c.v' is not of the form INSTANCE.VARIABLE"),
    (GOOD.replace('from = "c.v"', 'from = "c."'),
     "connection 1 (c. -> p.v): 'c.' is not of the form INSTANCE.VARIABLE"),
    (GOOD.replace('from = "c.v"', 'from = "q.v"'),
     "connection 1 (q.v -> p.v): unknown instance 'q'; the instances are p, c"),
    (GOOD + '[[connections]]\nfrom = "c.omega"\nto = "p.v"\n',
     "connection 2 (c.omega -> p.v): input p.v has two sources, c.v and c.omega; an input "
     "takes exactly one wire"),
    (GOOD.replace("[blocks.c]", "[blocks.2c]"),
     "block name '2c': use letters, digits and _ only"),
    (GOOD.replace("stop = 1.0", "stop = 1.05\nstep = 0.1"), "experiment: step = 0.1 s does not "
     "divide the interval [0.0, 1.05] s; choose a step such that (stop - start) / step is a "
     "whole number"),
])
def test_bad_network_file_is_refused_with_its_message(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(NetworkError) as e:
        load_toml(path)
    assert message in str(e.value)
    if not message.startswith(("connection ", "block name", "experiment: ")):
        assert str(e.value).startswith(f"{path}: ")     # the reader's own checks


def test_a_good_network_file_loads(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(GOOD, encoding="utf-8")
    net = load_toml(path)
    assert net.name == "n" and list(net.blocks) == ["p", "c"]
    assert net.blocks["c"].parameters == {"k1": 0.5}
    assert net.experiment.stop == 1.0 and formation_of(net) is None
    assert net.source == path


def test_parameter_text_and_booleans_are_kept_as_written(tmp_path):
    path = tmp_path / "typed.toml"
    path.write_text(GOOD.replace("k1 = 0.5", 'k1 = 0.5, mode = "fast", on = false, n = 3'),
                    encoding="utf-8")
    params = load_toml(path).blocks["c"].parameters
    assert params == {"k1": 0.5, "mode": "fast", "on": False, "n": 3}
    assert type(params["on"]) is bool and type(params["n"]) is int


@pytest.mark.parametrize("form,message", [
    ('reference = "r"', "[formation]: reference 'r' is not an instance of the network; "
                        "the instances are p, c"),
    ('reference = "c"\nleader = "l"', "[formation]: leader 'l' is not an instance"),
    ('reference = "c"\nleader = "p"\nfollowers = { q = "p" }',
     "[formation]: follower 'q' is not an instance"),
    ('reference = "c"\nleader = "p"\nfollowers = { p = "z" }',
     "[formation]: leader of p 'z' is not an instance"),
])
def test_a_formation_naming_no_instance_is_refused(tmp_path, form, message):
    path = tmp_path / "form.toml"
    path.write_text(GOOD + "[formation]\n" + form + "\n", encoding="utf-8")
    with pytest.raises(NetworkError) as e:
        load_toml(path)
    assert message in str(e.value)


def test_a_formation_of_existing_instances_loads(tmp_path):
    path = tmp_path / "form.toml"
    path.write_text(GOOD + '[formation]\nreference = "c"\nleader = "p"\n'
                    'followers = { c = "p" }\n', encoding="utf-8")
    f = formation_of(load_toml(path))
    assert (f.reference, f.leader, f.followers) == ("c", "p", {"c": "p"})


def test_unreadable_network_files(tmp_path):
    with pytest.raises(NetworkError, match=r"nope\.toml: cannot read the network file "
                                           r"\(No such file or directory\)"):
        load_toml(tmp_path / "nope.toml")
    (tmp_path / "latin.toml").write_bytes(b'name = "\xe9"\n')
    with pytest.raises(NetworkError, match=r"latin\.toml: not a UTF-8 text file$"):
        load_toml(tmp_path / "latin.toml")
    (tmp_path / "broken.toml").write_text("[blocks\n", encoding="utf-8")
    with pytest.raises(NetworkError, match=r"broken\.toml: malformed TOML: "):
        load_toml(tmp_path / "broken.toml")


def test_duplicate_block_names_and_copies():
    net = a_network()
    with pytest.raises(NetworkError) as e:
        net.add("i", "WmrPlant")
    assert str(e.value) == "duplicate block name 'i'; every instance needs its own name"
    twin = net.copy()
    assert_same_network(twin, net)
    twin.blocks["i"].parameters["x0"] = 5.0
    formation_of(twin).followers["z"] = "i"
    twin.experiment.stop = 9.0
    twin.connect("j.x", "i_ctrl.y")
    assert net.blocks["i"].parameters["x0"] == 1.0 / 3.0
    assert "z" not in formation_of(net).followers and net.experiment.stop == 2.0
    assert len(net.connections) == 3
    set_formation(net, None)
    assert formation_of(net.copy()) is None


# -- the schedule as `info` prints it, and the wiring refusals of a network ---------------
def leader_network():
    net = Network(name="n")
    net.add("reference", "EightTrajectory")
    net.add("i_ctrl", "Sbsmc", L_d=0, d_l=0.0)
    net.add("i", "WmrPlant")
    for v in ("x", "y", "theta", "v", "omega"):
        net.connect(f"reference.{v}", f"i_ctrl.{v}_l")
    for v in ("x", "y", "theta"):
        net.connect(f"i.{v}", f"i_ctrl.{v}")
    net.connect("i_ctrl.v", "i.v")
    net.connect("i_ctrl.omega", "i.omega")
    return net


def planned(net, **kw):
    from orchestrator.fmi.units import BUILTIN_BLOCKS, interface_from_block
    from orchestrator.running.schedule import plan
    itfs = {n: interface_from_block(BUILTIN_BLOCKS[b.fmu]) for n, b in net.blocks.items()}
    return plan(net, itfs, **kw)


def test_the_schedule_of_a_leader_loop_line_by_line():
    p = planned(leader_network())
    assert p.describe() == "i_ctrl"
    assert p.order_lines() == [
        "phase 0: reference: get x, y, theta, v, omega",
        "phase 0: i: get x, y, theta",
        "phase 1: i_ctrl: set x_l, y_l, theta_l, v_l, omega_l, x, y, theta; get v, omega, L, "
        "Psi, e_L, e_Psi, e1, e2, e3, sigma1, sigma2, sigma_star1, sigma_star2, guard_hits",
        "before the step: i: set v, omega"]
    assert p.unconnected == ["i.rho", "i.delta_x", "i.delta_y", "i.delta_theta"]
    assert p.late == {"reference": (), "i_ctrl": (), "i": ("v", "omega")}
    assert p.static_units == ["reference", "i"]
    assert p.connected_inputs("i") == ["v", "omega"]
    assert p.parameters["i_ctrl"] == {"L_d": 0.0, "d_l": 0.0}
    assert type(p.parameters["i_ctrl"]["L_d"]) is float
    assert p.columns[:3] == ["reference.x", "reference.y", "reference.theta"]
    assert p.string_columns == [] and p.loops == []
    assert p.outputs["i"] == ["x", "y", "theta"]


def test_describe_of_a_long_chain_and_of_no_chain():
    net = Network(name="chain")
    for k in range(14):
        net.add(f"l{k}", "InstantLink")
        if k:
            net.connect(f"l{k - 1}.x", f"l{k}.x_s")
    p = planned(net)
    assert p.describe() == ("l1 -> l2 -> l3 -> l4 -> l5 -> ... (3 more) -> l9 -> l10 -> l11 "
                            "-> l12 -> l13")
    assert len(p.phases) == 14
    alone = Network(name="alone")
    alone.add("p", "WmrPlant")
    assert planned(alone).describe() == "(no feed-through blocks)"
    assert planned(alone).order_lines() == ["phase 0: p: get x, y, theta"]


def test_an_algebraic_loop_is_named_by_its_wires_and_iterated_as_one_group():
    net = Network(name="loop")
    net.add("a", "InstantLink")
    net.add("b", "InstantLink")
    net.add("c", "InstantLink")
    net.connect("a.x", "b.x_s")
    net.connect("b.x", "a.x_s")
    net.connect("b.y", "c.y_s")
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value) == ("algebraic loop: a.x -> b.x_s, b.x -> a.x_s. Each output on it "
                            "depends on its unit's input at the same time point; break the "
                            "loop (a block with a delay) or pass --algebraic-loops iterate for "
                            "fixed-point iteration of these variables")
    p = planned(net, algebraic_loops="iterate")
    # the loop reads no output of another unit: it is swept in phase 0, before c
    assert p.describe() == "c" and len(p.loops) == 1
    assert p.loops[0].units == ["a", "b"] and p.loops[0].wires == "a.x -> b.x_s, b.x -> a.x_s"
    assert p.order_lines() == [
        "phase 0: a: set x_s; get x (algebraic loop, iterated)",
        "phase 0: b: set x_s; get x (algebraic loop, iterated)",
        "phase 0: a: get y, theta, v, omega, lost",
        "phase 0: b: get y, theta, v, omega, lost",
        "phase 1: c: set y_s; get x, y, theta, v, omega, lost"]


@pytest.mark.parametrize("src,dst,message", [
    ("i.v", "i_ctrl.x", "i.v is an input of WmrPlant; a wire starts at an output (outputs: x, y, theta)"),
    ("i.d", "i_ctrl.x", "i.d is a parameter of WmrPlant; a wire starts at an output"),
    ("i.q", "i_ctrl.x", "i.q is not a variable of WmrPlant; a wire starts at an output"),
    ("i.x", "reference.x", "reference.x is an output of EightTrajectory; a wire ends at an "
                           "input (inputs: none)"),
    ("i.x", "i_ctrl.k1", "i_ctrl.k1 is a parameter of Sbsmc; a wire ends at an input (inputs: "
                         "x_l, y_l, theta_l, v_l, omega_l, x, y, theta)"),
    ("i.x", "i_ctrl.q", "i_ctrl.q is not a variable of Sbsmc; a wire ends at an input"),
])
def test_a_wire_from_an_input_or_to_an_output_is_refused_naming_both(src, dst, message):
    net = Network(name="w")
    net.add("reference", "EightTrajectory")
    net.add("i_ctrl", "Sbsmc")
    net.add("i", "WmrPlant")
    net.connect(src, dst)
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value).startswith(f"connection 1 ({src} -> {dst}): {message}")


def test_an_unknown_parameter_is_refused_naming_the_file_and_the_block():
    net = Network(name="p")
    net.add("i", "WmrPlant", q=1.0)
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value) == ("block 'i' (WmrPlant): unknown parameter 'q'; its parameters are d, "
                            "x0, y0, theta0, v_max, omega_max")
    net.source = "net.toml"
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value).startswith("net.toml: block 'i' (WmrPlant): unknown parameter 'q'")
    src = Network(name="s")
    src.add("r", "EightTrajectory", zz=1)
    with pytest.raises(NetworkError, match=r"its parameters are amplitude, period, x_center, "
                                           r"y_center$"):
        planned(src)


@pytest.mark.parametrize("succ,comps", [
    ([[1], [2], []], [[0], [1], [2]]),
    ([[1], [0], [1]], [[2], [0, 1]]),
    ([[0], []], [[0], [1]]),
    ([[1], [2], [0], [2, 4], []], [[3], [0, 1, 2], [4]]),
    ([[2], [0], [1, 3], [4], [3]], [[0, 1, 2], [3, 4]]),
    ([], []),
])
def test_strongly_connected_components_in_topological_order(succ, comps):
    from orchestrator.running.schedule import strongly_connected
    got = strongly_connected(len(succ), succ)
    assert sorted(map(tuple, got)) == sorted(map(tuple, comps))
    # a component comes before every component it reaches
    where = {v: k for k, comp in enumerate(got) for v in comp}
    for v, edges in enumerate(succ):
        for w in edges:
            assert where[v] <= where[w]


def test_a_variable_name_may_hold_dots():
    from orchestrator.networks.network import split_ref
    assert split_ref("i.a.b", "here") == ("i", "a.b")
    assert split_ref("i.der(x)", "here") == ("i", "der(x)")


@pytest.mark.parametrize("stop,step,n", [(1.0, 1.0 + 0.9e-9, 1), (100.0, 1.0 + 5e-10, 100),
                                         (1.0, 0.1, 10)])
def test_a_step_within_the_relative_tolerance_divides(stop, step, n):
    assert Experiment(0.0, stop, step).steps() == n


@pytest.mark.parametrize("stop,step", [(1.0, 1.0 + 1.5e-9), (100.0, 1.0 + 1.5e-9)])
def test_a_step_beyond_the_relative_tolerance_is_refused(stop, step):
    with pytest.raises(NetworkError, match="does not divide the interval"):
        Experiment(0.0, stop, step).steps()


def test_every_follower_of_a_formation_is_checked_not_only_the_last():
    net = Network(name="f")
    net.add("p", "WmrPlant")
    net.add("c", "Sbsmc")
    set_formation(net, Formation("zz", "p", {"q": "p", "c": "p"}))
    with pytest.raises(NetworkError, match="reference 'zz' is not an instance"):
        net.check_annotations()
    set_formation(net, Formation("c", "p", {"q": "p", "c": "p"}))
    with pytest.raises(NetworkError, match="follower 'q' is not an instance"):
        net.check_annotations()


def test_a_copy_keeps_the_folder_and_a_loaded_file_knows_its_folder(tmp_path):
    path = tmp_path / "sub" / "net.toml"
    path.parent.mkdir()
    path.write_text(GOOD, encoding="utf-8")
    net = load_toml(path)
    assert net.base == path.resolve().parent
    assert net.copy().base == path.resolve().parent


def test_from_dict_names_the_network_when_no_file_is_given():
    with pytest.raises(NetworkError) as e:
        Network.from_dict([1])
    assert str(e.value) == "network: expected a table at the top level"
    with pytest.raises(NetworkError) as e:
        Network.from_dict({})
    assert str(e.value) == "network: [blocks] must hold at least one block"


def test_a_loop_fed_from_outside_is_shown_in_braces_and_logged(caplog):
    import logging
    net = Network(name="loop2")
    net.add("src", "WmrPlant")
    for n in ("a", "b", "c"):
        net.add(n, "InstantLink")
    net.connect("src.x", "a.y_s")          # every output of a link reflects every input
    net.connect("a.x", "b.x_s")
    net.connect("b.x", "a.x_s")
    net.connect("b.y", "c.y_s")
    with caplog.at_level(logging.INFO, logger="orchestrator.running.schedule"):
        p = planned(net, algebraic_loops="iterate")
    # the loop's x in phase 1, then the links' other outputs, which reflect the loop's x_s
    assert p.describe() == "{a, b} -> a -> b -> c"
    assert [r.getMessage() for r in caplog.records] == [
        "algebraic loop a.x -> b.x_s, b.x -> a.x_s: solved by fixed-point iteration"]


def test_a_unit_wired_to_itself_is_a_loop():
    net = Network(name="self")
    net.add("a", "InstantLink")
    net.connect("a.x", "a.x_s")
    with pytest.raises(NetworkError, match=r"^algebraic loop: a\.x -> a\.x_s\. "):
        planned(net)


def test_a_chain_of_twelve_is_shown_whole():
    net = Network(name="chain")
    for k in range(13):
        net.add(f"l{k}", "InstantLink")
        if k:
            net.connect(f"l{k - 1}.x", f"l{k}.x_s")
    assert planned(net).describe() == " -> ".join(f"l{k}" for k in range(1, 13))


def test_a_parameter_of_the_wrong_type_is_refused_naming_the_block():
    net = Network(name="p")
    net.add("i", "WmrPlant", d="fast")
    with pytest.raises(NetworkError, match=r"block 'i': parameter 'd'"):
        planned(net)


def test_the_ssd_of_a_typed_pair_is_the_one_pinned_and_reads_back_field_by_field(tmp_path):
    # every connector with its type (an Enumeration as Integer, the unwired String
    # outputs left out), one parameter set name for the system with values of their
    # own types, the connections, the step: tests/fixtures/typed_pair.ssd, one element a line. Read back, the same
    # network, field by field.
    import xml.dom.minidom
    from pathlib import Path
    from orchestrator.networks.ssp import export_ssp
    from test_third_party import pair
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
    from test_third_party import pair
    from thirdparty import typed_fmu
    return export_ssp(pair(typed_fmu(tmp_path / "fmus")), tmp_path / "pair.ssp")


def _ssd_edited(good, bad, edit):
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd":
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return bad


def _sub(old, new):
    def edit(text):
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


def _first_connection(edit):
    def whole(text):
        i = text.index("<ssd:Connection ")
        conn = text[i:text.index("/>", i) + 2]
        return text.replace(conn, edit(conn), 1)
    return whole


def _cut(start, end):
    def edit(text):
        return text[:text.index(start) + len(start)] + text[text.index(end):]
    return edit


_COMPONENT = ": component 'A': "
BAD_SSDS = {
    "wrong-root": (lambda t: "<a/>", ": the root element is <a>, not an SSP 1.0 "
                                     "<ssd:SystemStructureDescription>"),
    "no-system": (lambda t: t[:t.index("<ssd:System ")] + "</ssd:SystemStructureDescription>",
                  ": no <ssd:System>"),
    "no-components": (_cut("<ssd:Elements>", "</ssd:Elements>"),
                      ": the system has no components"),
    # nested systems are read (issue 25, case 4); one that binds a parameter to no
    # component inside it is refused
    "nested-system": (_sub("<ssd:Elements>", (
        '<ssd:Elements><ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding>'
        '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="zz.k"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
        '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
        '</ssd:ParameterBindings></ssd:System>')),
                      ": system 's': parameter 'zz.k' names no component inside the system "
                      "(it holds none)"),
    "not-an-fmu": (_sub('type="application/x-fmu-sharedlibrary"', 'type="application/x-ssp"'),
                   _COMPONENT + "type 'application/x-ssp' is not supported; only FMUs "
                                "(application/x-fmu-sharedlibrary)"),
    "source-outside": (_sub('source="resources/typed.fmu"', 'source="../typed.fmu"'),
                       _COMPONENT + "'../typed.fmu' is not a path inside the archive; an "
                                    "SSP refers to its FMUs as resources/NAME.fmu"),
    "source-missing": (_sub('source="resources/typed.fmu"', 'source="resources/nope.fmu"'),
                       _COMPONENT + "source 'resources/nope.fmu' is not in the archive"),
    "no-name": (_sub('<ssd:Component name="A" ', '<ssd:Component '),
                ": <Component> needs the attribute 'name'"),
    "real-text": (_sub('<ssv:Real value="0.5" />', '<ssv:Real value="half" />'),
                  _COMPONENT + "parameter 'gain': 'half' is not a number"),
    "integer-fraction": (_sub('<ssv:Integer value="3" />', '<ssv:Integer value="3.5" />'),
                         _COMPONENT + "parameter 'offset': '3.5' is not an integer"),
    "boolean-text": (_sub('<ssv:Boolean value="true" />', '<ssv:Boolean value="yes" />'),
                     _COMPONENT + "parameter 'flag': 'yes' is not a boolean"),
    "undeclared-connector": (_first_connection(lambda c: c.replace('endConnector="u_r"',
                                                                   'endConnector="speed"')),
                             ": connection 1: component 'B' declares no connector 'speed'"),
    "unknown-component": (_first_connection(lambda c: c.replace('endElement="B"',
                                                                'endElement="zz"')),
                          ": connection 1: unknown component 'zz'"),
    "system-connector": (_first_connection(lambda c: c.replace(' endElement="B"', '')),
                         ": connection 1: connections to the system's own connectors are "
                         "not supported; connect components directly"),
    # a linear transformation is read (issue 25, case 4); the others are refused
    "transformation": (_first_connection(lambda c: c[:-2] + '><ssc:IntegerMapping'
                                         'Transformation/></ssd:Connection>'),
                       ": connection 1 (A.x -> B.u_r): <ssc:IntegerMappingTransformation> on a "
                       "connection is not supported; only ssc:LinearTransformation on Real "
                       "connectors"),
}


@pytest.mark.parametrize("case", sorted(BAD_SSDS))
def test_each_malformed_ssd_is_refused_with_its_whole_line(typed_ssp, tmp_path, case):
    assert_refused_whole(typed_ssp, tmp_path / f"{case}.ssp", *BAD_SSDS[case])


def assert_refused_whole(good, bad, edit, message):
    """``good`` with its SSD edited, written to ``bad``, is refused with exactly
    ``message`` after the SSD's name."""
    _ssd_edited(good, bad, edit)
    with pytest.raises(NetworkError) as e:
        load_ssp(bad)
    assert str(e.value) == f"{bad}!{SSD_NAME}{message}"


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
    "source-with-colon": (_sub('source="resources/Plant.fmu"', 'source="resources/a:b.fmu"'),
                          _P + "'resources/a:b.fmu' is not a path inside the archive; an SSP "
                               "refers to its FMUs as resources/NAME.fmu"),
    "no-source": (_sub(' source="resources/Ctrl.fmu"', ''),
                  _C + "<Component> needs the attribute 'source'"),
    "blank-source": (_sub('source="resources/Ctrl.fmu"', 'source="  "'),
                     _C + "<Component> needs the attribute 'source'"),
    "no-end-connector": (_first_connection(lambda c: c.replace(' endConnector="x"', '')),
                         ": connection 1: <Connection> needs the attribute 'endConnector'"),
    "ssd-transformation": (_first_connection(lambda c: c[:-2] + '><ssd:LinearTransformation '
                                             'factor="2"/></ssd:Connection>'),
                           ": connection 1 (p.x -> c.x): <ssd:LinearTransformation> on a "
                           "connection is not supported; only ssc:LinearTransformation on "
                           "Real connectors"),
    "parameter-without-name": (_sub('<ssv:Parameter name="d">', '<ssv:Parameter>'),
                               _P + "<Parameter> needs the attribute 'name'"),
    "real-without-value": (_sub('<ssv:Real value="0.1"/>', '<ssv:Real/>'),
                           _P + "parameter 'd': <Real> needs the attribute 'value'"),
    "string-without-value": (_sub('<ssv:Real value="0.1"/>', '<ssv:String/>'),
                             _P + "parameter 'd': <ssv:String> needs the attribute 'value'"),
    "no-value": (_sub('<ssv:Real value="0.1"/>', ''),
                 _P + "parameter 'd': no value (ssv:Real, ssv:Integer, ssv:Boolean, "
                      "ssv:String or ssv:Enumeration)"),
    "boolean-in-capitals": (_sub('<ssv:Boolean value="true"/>', '<ssv:Boolean value="TRUE"/>'),
                            _P + "parameter 'flag': 'TRUE' is not a boolean"),
    "parameter-file-outside": (_p_params(lambda t: t), None),   # replaced below
    "follower-without-leader": (_sub('<fc:Follower name="q" leader="p"/>',
                                     '<fc:Follower name="q"/>'),
                                ": <Follower> needs the attribute 'leader'"),
    "follower-without-name": (_sub('<fc:Follower name="q" leader="p"/>',
                                   '<fc:Follower leader="p"/>'),
                              ": <Follower> needs the attribute 'name'"),
    "formation-without-reference": (_sub('<fc:Formation reference="c" leader="p">',
                                         '<fc:Formation leader="p">'),
                                    ": <Formation> needs the attribute 'reference'"),
    "formation-without-leader": (_sub('<fc:Formation reference="c" leader="p">',
                                      '<fc:Formation reference="c">'),
                                 ": <Formation> needs the attribute 'leader'"),
    "annotation-without-formation": (_cut('<ssc:Annotation type="org.formation-cosim">',
                                          '</ssc:Annotation></ssd:Annotations></ssd:System>'),
                                     ": annotation org.formation-cosim without <fc:Formation>"),
    "start-not-a-number": (_sub('startTime="0.5"', 'startTime="soon"'),
                           ": startTime: 'soon' is not a number"),
    "stop-not-a-number": (_sub('stopTime="2.0"', 'stopTime="later"'),
                          ": stopTime: 'later' is not a number"),
    "step-not-a-number": (_sub('baseStepSize="0.25"', 'baseStepSize="tiny"'),
                          ": baseStepSize: 'tiny' is not a number"),
    "no-step-size": (_sub(' baseStepSize="0.25"', ''),
                     ": <FixedStepAlgorithm> needs the attribute 'baseStepSize'"),
}
#: parameters in a file of their own (ssd:ParameterBinding source=...), each way wrong
_BOUND = '<ssd:ParameterBinding source="{}"/>'
BAD_HAND["parameter-file-outside"] = (
    _sub("<ssd:ParameterBindings>", "<ssd:ParameterBindings>" + _BOUND.format("../p.ssv")),
    _P + "'../p.ssv' is not a path inside the archive; an SSP refers to its FMUs as "
         "resources/NAME.fmu")


@pytest.mark.parametrize("case", sorted(BAD_HAND))
def test_each_malformed_hand_made_ssd_is_refused_with_its_whole_line(tmp_path, case):
    assert_refused_whole(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / f"{case}.ssp",
                         *BAD_HAND[case])


def _with_members(src, dst, edit=None, extra=()):
    """``src`` copied to ``dst``, its SSD edited and ``extra`` (name, bytes) added."""
    _ssd_edited(src, dst, edit or (lambda t: t))
    with zipfile.ZipFile(dst, "a") as z:
        for name, data in extra:
            z.writestr(name, data)
    return dst


def test_a_parameter_file_that_is_missing_or_no_parameter_set_is_refused(tmp_path):
    good = hand_made_ssp(tmp_path / "hand.ssp")
    bind = _sub("<ssd:ParameterBindings>",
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
    broken = _ssd_edited(good, tmp_path / "broken.ssp", lambda t: t[:300])
    with pytest.raises(NetworkError) as e:
        load_ssp(broken)
    assert str(e.value).startswith(f"{broken}!SystemStructure.ssd: malformed XML: ")


def test_the_warning_of_an_experiment_without_a_step_names_the_file_and_the_step(tmp_path,
                                                                                  caplog):
    good = hand_made_ssp(tmp_path / "hand.ssp")
    bare = _ssd_edited(good, tmp_path / "bare.ssp",
                       _cut('stopTime="2.0">', "</ssd:DefaultExperiment>"))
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
    unnamed = _ssd_edited(good, tmp_path / "unnamed.ssp", _sub(' name="hand"', ''))
    assert load_ssp(unnamed).name == "sys"
    nameless = _ssd_edited(unnamed, tmp_path / "nameless.ssp", _sub(' name="sys"', ''))
    assert load_ssp(nameless).name == "nameless"
    # a component without a type is an FMU (the standard's default), and a source
    # written with Windows' separator is the same member
    typeless = _ssd_edited(good, tmp_path / "typeless.ssp", lambda t: t.replace(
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
    path = _ssd_edited(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / "dots.ssp", edit)
    back = load_ssp(path)
    assert [(c.src, c.dst) for c in back.connections][0] == ("p.out.x", "c.in.x")


def test_the_formation_annotation_is_found_after_annotations_of_other_tools(tmp_path):
    other = '<ssc:Annotation type="com.example.layout"><x/></ssc:Annotation>'
    path = _ssd_edited(hand_made_ssp(tmp_path / "hand.ssp"), tmp_path / "others.ssp",
                       _sub('<ssd:Annotations><ssc:Annotation type="org.formation-cosim">',
                            f'<ssd:Annotations>{other}<ssc:Annotation '
                            'type="org.formation-cosim">'))
    f = formation_of(load_ssp(path))
    assert (f.reference, f.leader, f.followers) == ("c", "p", {"q": "p"})


# -- the writer: the archive's own form, refusals, member names, a formation ------------
@pytest.fixture(scope="module")
def typed_lib(tmp_path_factory):
    from thirdparty import library
    return library(tmp_path_factory.mktemp("typed_lib"))


def _typed_pair(folder, lib, **md):
    from test_third_party import pair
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


# -- the schedule on interfaces written by hand ----------------------------------------
def _itf(inputs=(), outputs=(), params=(), depends=None, types=None):
    """An interface: Real variables unless ``types`` says otherwise; ``depends``:
    output -> the inputs it reflects at once."""
    from orchestrator.fmi.model import Interface, Variable
    types, depends = types or {}, depends or {}
    itf = Interface()
    for k, n in enumerate(params):
        itf.parameters[n] = Variable(n, k, types.get(n, "Real"), "parameter", "fixed", "0")
    for k, n in enumerate(inputs):
        itf.inputs[n] = Variable(n, 100 + k, types.get(n, "Real"), "input", "continuous", "0")
    for k, n in enumerate(outputs):
        itf.outputs[n] = Variable(n, 200 + k, types.get(n, "Real"), "output", "continuous")
    for n in [*depends, *outputs]:            # the order of ``depends`` first
        itf.depends.setdefault(n, tuple(depends.get(n, ())))
    return itf


def _plan_by_hand(blocks, wires=(), params=None, **kw):
    from orchestrator.running.schedule import plan
    net = Network(name="h")
    for name, (fmu, _) in blocks.items():
        net.add(name, fmu, **(params or {}).get(name, {}))
    for a, b in wires:
        net.connect(a, b)
    return plan(net, {n: itf for n, (_, itf) in blocks.items()}, **kw)


def test_the_schedule_refusals_say_none_and_name_the_types_whole():
    sink = ("sink.fmu", _itf(inputs=("u",)))
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"s": sink, "t": sink}, [("s.u", "t.u")])
    assert str(e.value) == ("connection 1 (s.u -> t.u): s.u is an input of sink.fmu; a wire "
                            "starts at an output (outputs: none)")
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"s": sink}, params={"s": {"k": 1.0}})
    assert str(e.value) == ("block 's' (sink.fmu): unknown parameter 'k'; its parameters are "
                            "none")
    counter = ("count.fmu", _itf(inputs=("n",), types={"n": "Integer"}))
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"r": ("real.fmu", _itf(outputs=("y",))), "c": counter}, [("r.y", "c.n")])
    assert str(e.value) == ("connection 1 (r.y -> c.n): r.y is Real and c.n is Integer; a wire "
                            "joins variables of one type (Enumeration and Integer also join); "
                            "convert in a block between them")


@pytest.mark.parametrize("name,problem", [("a,b", "a comma or a line break"),
                                          ('q"', "a quote at its start or end")])
def test_an_output_whose_name_would_not_read_back_from_the_csv_is_refused(name, problem):
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"p": ("odd.fmu", _itf(outputs=("ok", name)))})
    assert str(e.value) == (f"block 'p' (odd.fmu): output {name!r} has {problem} in its name, "
                            "which would not read back from results.csv (fmpy's read_csv "
                            "splits the header at commas); refusing it")


def test_a_network_without_outputs_has_one_phase_and_no_columns():
    p = _plan_by_hand({"s": ("sink.fmu", _itf(inputs=("u",))),
                       "t": ("sink.fmu", _itf(inputs=("u",)))})
    assert len(p.phases) == 1 and p.columns == [] and p.string_columns == []
    assert p.order_lines() == []


def test_a_loop_is_named_by_the_cycle_its_walk_from_the_first_output_closes():
    # two cycles through a.u: a.y1 -> o.u and a.y2 -> o.w, both back by o.y -> a.u.
    # The walk starts at a's first output (y1) and leaves a.u by its first dependant
    # (y2, listed first in depends): the cycle it closes is o.y -> a.u, a.y2 -> o.w,
    # without the lead-in a.y1 -> o.u. Instance "o" makes a key's name look like a kind.
    blocks = {"a": ("a.fmu", _itf(inputs=("u",), outputs=("y1", "y2"),
                                  depends={"y2": ("u",), "y1": ("u",)})),
              "o": ("o.fmu", _itf(inputs=("u", "w"), outputs=("y",),
                                  depends={"y": ("u", "w")}))}
    wires = [("a.y1", "o.u"), ("o.y", "a.u"), ("a.y2", "o.w")]
    with pytest.raises(NetworkError) as e:
        _plan_by_hand(blocks, wires)
    assert str(e.value).startswith("algebraic loop: o.y -> a.u, a.y2 -> o.w. ")
    # one cycle, told from a's output, whatever the other instance is called
    for other in ("o", "i", "b"):
        blocks = {"a": ("a.fmu", _itf(inputs=("u",), outputs=("y",), depends={"y": ("u",)})),
                  other: ("o.fmu", _itf(inputs=("w",), outputs=("z",),
                                        depends={"z": ("w",)}))}
        with pytest.raises(NetworkError) as e:
            _plan_by_hand(blocks, [(f"{other}.z", "a.u"), ("a.y", f"{other}.w")])
        assert str(e.value).startswith(f"algebraic loop: a.y -> {other}.w, {other}.z -> a.u. ")


def test_a_network_file_named_in_greek_is_utf8_on_a_machine_whose_locale_is_not(tmp_path):
    from conftest import python_in_ascii_locale
    net = Network(name="θ-wedge")
    net.add("p", "WmrPlant", d=0.25)
    save_toml(net, tmp_path / "here.toml")               # the same calls in this process
    assert load_toml(tmp_path / "here.toml").name == "θ-wedge"
    out = python_in_ascii_locale(
        "import sys\nfrom orchestrator.networks.network import Network, load_toml, "
        "save_toml\nnet = Network(name='\\u03b8-wedge')\nnet.add('p', 'WmrPlant', d=0.25)\n"
        "save_toml(net, sys.argv[1] + '/n.toml')\n"
        "print(ascii(load_toml(sys.argv[1] + '/here.toml').name))\n", tmp_path)
    assert out.strip() == r"'\u03b8-wedge'"
    assert (tmp_path / "n.toml").read_bytes() == (tmp_path / "here.toml").read_bytes()
    assert "θ-wedge".encode() in (tmp_path / "n.toml").read_bytes()
