"""The network and its TOML file (orchestrator/networks/network.py): step counts, bad
experiments, the TOML round trip compared field by field, every refusal of a network
file with its message, copies, a file named in Greek."""
import math

import pytest

from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Experiment, Network, load_toml, save_toml
from orchestrator.formation.roles import Formation, formation_of, set_formation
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
