"""``info`` shows, the master decides (issue 25, case 8): every FMU fmpy reads and
every network, with what ``run`` would refuse marked in ``run``'s own words."""
import zipfile

import pytest

from conftest import run_cli
from orchestrator.networks.network import Network, save_toml
from reference_fmus import reference_fmu


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference_fmus")
    return {name: reference_fmu(name, folder) for name in ("Dahlquist", "Feedthrough")}


def model_exchange_only(src, dst):
    """``src`` without its <CoSimulation> element: an FMU fmpy reads and we do not run."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                a = text.index("<CoSimulation")
                b = text.index("</CoSimulation>") + len("</CoSimulation>")
                data = (text[:a] + text[b:]).encode()
            zout.writestr(info, data)
    return dst


def test_info_shows_every_variable_of_an_fmu_run_refuses_and_says_why(ref, tmp_path, capsys):
    from fmpy import read_model_description
    me = model_exchange_only(ref["Dahlquist"], tmp_path / "ME.fmu")
    code, out, err = run_cli(capsys, "info", me)
    assert code == 0, err
    assert "run refuses it: " in out and "without co-simulation" in out
    for v in read_model_description(str(me)).modelVariables:
        assert f"  {v.name} " in out
    code, _, err = run_cli(capsys, "run", me, "--quiet", "--out", tmp_path / "o")
    assert code == 2 and "without co-simulation" in err


def test_info_of_an_fmu_the_master_runs_says_so(ref, capsys):
    code, out, _ = run_cli(capsys, "info", ref["Feedthrough"])
    assert code == 0 and "run               runs it" in out and "String_output" in out


def test_info_shows_a_feed_through_loop_and_what_run_will_say(ref, tmp_path, capsys):
    net = Network(name="ring")
    net.experiment.stop, net.experiment.step = 1.0, 0.1
    for name in ("a", "b"):
        net.add(name, str(ref["Feedthrough"]))
    net.connect("a.Float64_continuous_output", "b.Float64_continuous_input")
    net.connect("b.Float64_continuous_output", "a.Float64_continuous_input")
    save_toml(net, tmp_path / "ring.toml")
    code, out, err = run_cli(capsys, "info", tmp_path / "ring.toml")
    assert code == 0, err
    assert "algebraic loop of a, b: " in out
    assert "run refuses it: algebraic loop" in out and "--algebraic-loops iterate" in out
    code, out, err = run_cli(capsys, "info", tmp_path / "ring.toml", "--algebraic-loops",
                             "iterate")
    assert code == 0 and "algebraic loop of a, b: " in out
    assert "run iterates each loop" in out
    # the loop is the feed-through order, not "(no feed-through blocks)"
    assert "feed-through order: {a, b}" in out
    code, _, err = run_cli(capsys, "run", tmp_path / "ring.toml", "--quiet", "--out",
                           tmp_path / "o")
    assert code == 2 and "algebraic loop" in err
