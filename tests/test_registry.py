"""The one registry of blocks: every form of block reference, and every list of blocks
derived from it (adding a built-in block is one line in ``blocks.registry.BUILTIN``)."""
import textwrap

import pytest

from blocks import BlockError, registry
from controllers import SbsmcSat
from orchestrator.analysis.plots import controller_colors
from orchestrator.formation.roles import role_of

GAIN = textwrap.dedent('''
    from blocks import Block, Input, Output, Param

    class Gain(Block):
        PARAMETERS = (Param("k", 2.0, "1", "gain"),)
        INPUTS = (Input("u", 0.0, "1", "input"),)
        OUTPUTS = (Output("y", "1", "k u", ("u",)),)

        def _reset(self, start_time):
            pass

        def _evaluate(self):
            return (self.k * self.u,)

        def _advance(self, t, h):
            pass
''')


def test_a_file_reference_names_a_checked_block_class(tmp_path):
    f = tmp_path / "gain.py"
    f.write_text(GAIN)
    ref = f"{f}:Gain"
    assert registry.is_block_ref(ref)
    cls = registry.resolve(ref)
    assert cls.__name__ == "Gain" and registry.fmu_name(ref) == "Gain"
    assert role_of(ref) == "other"
    src = registry.source_of(ref)
    assert src.module.startswith("gain_") and src.files == ((f.resolve(), f"{src.module}.py"),)


def test_a_module_reference_and_an_entry_point_name_the_same_class(tmp_path, monkeypatch):
    pkg = tmp_path / "mypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "blocks_here.py").write_text(GAIN)
    # an installed distribution declaring the entry point, as pip would leave it
    dist = tmp_path / "mypkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mypkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        f"[{registry.ENTRY_POINT_GROUP}]\nMyGain = mypkg.blocks_here:Gain\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    by_module = registry.resolve("mypkg.blocks_here:Gain")
    assert registry.is_block_ref("MyGain")
    assert registry.resolve("MyGain") is by_module
    assert registry.fmu_name("MyGain") == "Gain"
    src = registry.source_of("MyGain")
    assert src.module == "mypkg.blocks_here"
    assert sorted(n for _, n in src.files) == ["mypkg/__init__.py", "mypkg/blocks_here.py"]


@pytest.mark.parametrize("ref", ["Sbsmc.fmu", "net.ssp!resources/Sbsmc.fmu", "NoSuchBlock",
                                 "dir/file.txt:Cls", "a b:Cls", "x.py:not-a-class", ""])
def test_what_is_not_a_block_reference(ref):
    assert not registry.is_block_ref(ref)


@pytest.mark.parametrize("ref, says", [
    ("missing_file.py:Cls", "no such file"),
    ("no_such_module_xyz:Cls", "cannot import module 'no_such_module_xyz'"),
    ("controllers.smc:NoSuchClass", "has no class 'NoSuchClass'"),
    ("Sbsmc.fmu", "is not a block reference"),
])
def test_bad_references_are_refused_in_one_line(ref, says):
    with pytest.raises(BlockError, match=says) as info:
        registry.resolve(ref)
    assert "\n" not in str(info.value)


def test_a_file_that_fails_to_import_is_one_line(tmp_path):
    f = tmp_path / "broken.py"
    f.write_text("import no_such_module_here\n")
    with pytest.raises(BlockError, match="importing broken.py failed: ModuleNotFoundError"):
        registry.resolve(f"{f}:X")
    f.write_text(GAIN)
    with pytest.raises(BlockError, match="defines no class 'X'; its block classes are Gain"):
        registry.resolve(f"{f}:X")


def test_every_list_of_blocks_derives_from_the_registry(monkeypatch):
    from orchestrator.analysis import paper, plots
    from orchestrator.cli import build_parser
    from orchestrator.formation.builder import CONTROLLERS
    controllers = registry.names_with_role("controller")
    assert controllers == ["Sbsmc", "Afsbsmc", "DesaiFl", "SbsmcSat", "SuperTwisting"]
    assert CONTROLLERS == {n.lower(): n for n in controllers}
    colors = plots.controller_colors(controllers)
    assert set(colors) == set(controllers) and len(set(colors.values())) == len(controllers)
    assert colors["Sbsmc"] == "black" and colors["Afsbsmc"] == "tab:red"
    assert paper.CONTROLLER_RUNS == ("sbsmc", "afsbsmc")
    help_text = build_parser().format_help()
    assert "compare" in help_text and "new" in help_text


def test_adding_a_builtin_block_is_one_line(monkeypatch, tmp_path):
    from fmpy.validation import validate_fmu
    from orchestrator.cli import build_parser
    from orchestrator.formation.builder import preset
    from orchestrator.running.master import simulate
    from fmus.build import build_block
    # the one line: a new controller (here SbsmcSat's class under another name)
    monkeypatch.setitem(registry.BUILTIN, "MyCtl",
                        registry.Entry("MyCtl", "controllers.smc:SbsmcSat", "controller"))
    assert registry.names_with_role("controller")[-1] == "MyCtl"
    assert registry.controller_keys()["myctl"] == "MyCtl"
    assert "MyCtl" in controller_colors()
    run = build_parser()._subparsers._group_actions[0].choices["run"]
    assert "myctl" in run.format_help()
    net = preset("kinematic", "myctl")
    assert net.blocks["j_ctrl"].fmu == "MyCtl" and net.blocks["j_ctrl"].parameters["g1"] == 0.01
    net.experiment.stop = 0.5
    assert simulate(net, backend="inprocess").status == "ok"
    fmu = build_block("MyCtl", tmp_path)
    assert fmu.name == "MyCtl.fmu" and validate_fmu(str(fmu)) == []
    assert registry.resolve("MyCtl") is SbsmcSat


def test_controller_ref_takes_keys_names_and_references():
    assert registry.controller_ref("supertwisting") == "SuperTwisting"
    assert registry.controller_ref("Sbsmc") == "Sbsmc"
    assert registry.controller_ref("x/y.py:C") == "x/y.py:C"
    assert registry.controller_ref("ctrl.fmu") == "ctrl.fmu"
    with pytest.raises(BlockError, match="unknown controller 'pid': use one of sbsmc"):
        registry.controller_ref("pid")


def test_the_declaration_tables_list_every_builtin_block_in_the_registry_order():
    # the plant's table and the controllers' (tests/test_declarations_*.py) together
    from test_declarations_controllers import DECLARED as CONTROLLERS
    from test_declarations_plant import DECLARED as PLANT
    names = registry.builtin_names()
    assert list(PLANT) == [n for n in names if n in PLANT]
    assert list(CONTROLLERS) == [n for n in names if n in CONTROLLERS]
    assert sorted([*PLANT, *CONTROLLERS]) == sorted(names)
