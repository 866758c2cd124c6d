"""The one registry of blocks: every form of block reference (files, modules, packages,
two files of one name) with its exact messages, every list of blocks derived from it
(adding a built-in block is one line in ``blocks.registry.BUILTIN``), roles judged
from the ports, and plot colours."""
import textwrap

import pytest

from blocks import BlockError, registry
from blocks.checks import ProtocolError
from controllers import SbsmcSat
from orchestrator.analysis.plots import controller_colors
from orchestrator.formation.roles import role_of

from conftest import GOOD, write_block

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


# -- references, roles, colours -----------------------------------------------------------
def test_a_missing_file_and_a_missing_class_are_one_line(tmp_path):
    ref = f"{tmp_path}/nope.py:Blk"
    with pytest.raises(BlockError) as e:
        registry.resolve(ref)
    assert str(e.value) == (f"{ref}: no such file {str(tmp_path / 'nope.py')!r}; give the "
                            "path to the .py file that defines the block class")
    f = write_block(tmp_path, GOOD + "\nclass Other(Blk):\n    pass\n", "two.py")
    with pytest.raises(BlockError) as e:
        registry.resolve(f"{f}:Nope")
    assert str(e.value) == f"{f}:Nope: two.py defines no class 'Nope'; its block classes are Blk, Other"
    f = write_block(tmp_path, "X = 1\n", "none.py")
    with pytest.raises(BlockError) as e:
        registry.resolve(f"{f}:Nope")
    assert str(e.value) == f"{f}:Nope: none.py defines no class 'Nope'"


def test_the_check_names_the_reference_and_resolve_lists_the_builtins(tmp_path):
    f = write_block(tmp_path, GOOD.replace("return (self.k * self.u, self.s)", "return (1.0,)"), "short.py")
    with pytest.raises(ProtocolError) as e:
        registry.resolve(f"{f}:Blk")
    assert str(e.value).startswith(f"{f}:Blk: _evaluate() after initialize returned 1 values")
    with pytest.raises(BlockError) as e:
        registry.resolve("nope!")
    assert str(e.value) == (
        "'nope!' is not a block reference: use a built-in block (" + ", ".join(registry.BUILTIN)
        + "), path/to/file.py:Class, package.module:Class or an entry point of "
          "formation_cosim.blocks")
    with pytest.raises(BlockError) as e:
        registry.controller_ref("nope!")
    assert str(e.value) == ("unknown controller 'nope!': use one of sbsmc, afsbsmc, desaifl, "
                            "sbsmcsat, supertwisting, path/to/file.py:Class, "
                            "package.module:Class or an .fmu file")
    assert registry.is_block_ref(3) is False and registry.is_block_ref(None) is False


def test_a_builtin_is_imported_on_first_use(monkeypatch):
    from controllers.link import Link
    monkeypatch.delitem(registry._LOADED, "Link", raising=False)
    assert registry.get("Link") is Link and registry._LOADED["Link"] is Link


def test_two_files_of_one_name_size_and_time_load_apart(tmp_path):
    import os
    import re
    import sys
    (tmp_path / "v1").mkdir()
    (tmp_path / "v2").mkdir()
    a = write_block(tmp_path / "v1", GOOD, "blk.py")
    b = write_block(tmp_path / "v2", GOOD.replace('"gain"', '"GAIN"'), "blk.py")
    stamp = 1_600_000_000_000_000_000
    for f in (a, b):
        os.utime(f, ns=(stamp, stamp))
    ca, cb = registry.resolve(f"{a}:Blk"), registry.resolve(f"{b}:Blk")
    assert ca is not cb and cb.PARAMETERS[0].description == "GAIN"
    assert ca.__module__ != cb.__module__
    for c in (ca, cb):
        assert re.fullmatch(r"_fcosim_user_blk_[0-9a-f]{8}", c.__module__)
        assert sys.modules[c.__module__].Blk is c


def test_a_file_that_fails_to_import_leaves_no_module_behind(tmp_path):
    import sys
    f = write_block(tmp_path, "raise ValueError('bad')\n", "broken_blk.py")
    with pytest.raises(BlockError, match=r"importing broken_blk.py failed: ValueError: bad$"):
        registry.resolve(f"{f}:Blk")
    assert not [m for m in sys.modules if m.startswith("_fcosim_user_broken_blk_")]


def test_a_file_is_loaded_once_until_it_changes(tmp_path):
    f = write_block(tmp_path, GOOD, "once.py")
    a = registry.resolve(f"{f}:Blk")
    assert registry.resolve(f"{f}:Blk") is a
    f.write_text(textwrap.dedent(GOOD).replace('"gain"', '"the gain"') + "\n", encoding="utf-8")
    b = registry.resolve(f"{f}:Blk")
    assert b is not a and b.PARAMETERS[0].description == "the gain"
    assert b.__module__.startswith("_fcosim_user_once_")


def test_a_module_without_the_class_and_a_module_that_fails(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    write_block(tmp_path, GOOD, "pinmod_a.py")
    write_block(tmp_path, "raise RuntimeError('boom')\n", "pinmod_b.py")
    with pytest.raises(BlockError) as e:
        registry.resolve("pinmod_a:Nope")
    assert str(e.value) == "pinmod_a:Nope: module 'pinmod_a' has no class 'Nope'"
    with pytest.raises(BlockError) as e:
        registry.resolve("pinmod_b:Blk")
    assert str(e.value) == "pinmod_b:Blk: cannot import module 'pinmod_b': RuntimeError: boom"
    assert registry.resolve("pinmod_a:Blk").__name__ == "Blk"


@pytest.mark.parametrize("ref,split", [
    ("a/b.py:Cls", ("file", "a/b.py", "Cls")), ("a/B.PY:Cls", ("file", "a/B.PY", "Cls")),
    ("pkg.mod:Cls", ("module", "pkg.mod", "Cls")), ("x:y:Cls", None), (":Cls", None),
    ("pkg.mod:", None), ("pkg.mod:1x", None), ("pkg-x.mod:Cls", None), ("Cls", None), (3, None),
])
def test_how_a_reference_splits(ref, split):
    assert registry._split(ref) == split


def test_fmu_names_and_sources_of_references(tmp_path):
    f = write_block(tmp_path, GOOD, "my_blk.py")
    assert registry.fmu_name("Sbsmc") == "Sbsmc"
    assert registry.fmu_name(f"{f}:Blk") == "Blk"
    with pytest.raises(BlockError, match=r"^'nope!' is not a block reference$"):
        registry.fmu_name("nope!")
    src = registry.source_of(f"{f}:Blk")
    assert src.cls == "Blk" and src.module.startswith("my_blk_") and len(src.module) == 15
    assert src.files == ((f.resolve(), f"{src.module}.py"),)
    for bad in ("Sbsmc", "nope!"):
        with pytest.raises(BlockError) as e:
            registry.source_of(bad)
        assert str(e.value) == f"{bad!r} is not a user block reference"
    g = write_block(tmp_path, GOOD, "my-blk.py")
    with pytest.raises(BlockError) as e:
        registry.source_of(f"{g}:Blk")
    assert str(e.value) == (f"{g}:Blk: the file name 'my-blk.py' is not a Python module name; "
                            "rename it (letters, digits, underscores)")


def test_the_source_of_a_package_block_is_every_file_of_the_package(tmp_path, monkeypatch):
    pkg = tmp_path / "pinpkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "sub" / "__init__.py").write_text("", encoding="utf-8")
    write_block(pkg / "sub", GOOD, "blk.py")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "junk.py").write_text("", encoding="utf-8")
    write_block(tmp_path, GOOD, "pinsingle.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    src = registry.source_of("pinpkg.sub.blk:Blk")
    assert src.module == "pinpkg.sub.blk" and src.cls == "Blk"
    assert sorted(name for _, name in src.files) == [
        "pinpkg/__init__.py", "pinpkg/sub/__init__.py", "pinpkg/sub/blk.py"]
    src = registry.source_of("pinsingle:Blk")
    assert src.files == ((tmp_path / "pinsingle.py", "pinsingle.py"),)


def role_class(tmp_path, name, inputs, outputs, role=None):
    ins = ", ".join(f'Input("{i}", 0.0, "1", "{i}")' for i in inputs)
    outs = ", ".join(f'Output("{o}", "1", "{o}")' for o in outputs)
    text = (f"from blocks import Block, Input, Output\n\nclass {name}(Block):\n"
            f"    INPUTS = ({ins}{',' if inputs else ''})\n"
            f"    OUTPUTS = ({outs},)\n"
            + (f"    ROLE = {role!r}\n" if role is not None else "")
            + "    def _reset(self, t):\n        pass\n"
              "    def _evaluate(self):\n        return (0.0,) * len(self.OUTPUTS)\n"
              "    def _advance(self, t, h):\n        pass\n")
    f = tmp_path / f"{name.lower()}.py"
    f.write_text(text, encoding="utf-8")
    return f"{f}:{name}"


def test_the_role_of_a_user_block_from_its_attribute_or_its_ports(tmp_path):
    from controllers.interface import CONTROLLER_INPUT_NAMES, CONTROLLER_OUTPUT_NAMES
    assert role_of("WmrDynamicPlant") == "plant"
    assert role_of("Link") == "other"
    ctl = role_class(tmp_path, "Ctl", CONTROLLER_INPUT_NAMES, CONTROLLER_OUTPUT_NAMES)
    assert role_of(ctl) == "controller"
    half = role_class(tmp_path, "Half", CONTROLLER_INPUT_NAMES, ("v", "omega"))
    assert role_of(half) == "other"
    fewer = role_class(tmp_path, "Fewer", CONTROLLER_INPUT_NAMES[1:], CONTROLLER_OUTPUT_NAMES)
    assert role_of(fewer) == "other"
    robot = role_class(tmp_path, "Robot", ("v", "omega", "rho"), ("x", "y", "theta"))
    assert role_of(robot) == "plant"
    bare = role_class(tmp_path, "Bare", ("v", "omega"), ("x", "y", "theta"))
    assert role_of(bare) == "plant"
    arm = role_class(tmp_path, "Arm", ("v",), ("x", "y", "theta"))
    assert role_of(arm) == "other"
    blind = role_class(tmp_path, "Blind", ("v", "omega"), ("x", "y"))
    assert role_of(blind) == "other"
    src = role_class(tmp_path, "Src", (), ("s",))
    assert role_of(src) == "source"
    declared = role_class(tmp_path, "Decl", (), ("s",), role="plant")
    assert role_of(declared) == "plant"
    unknown = role_class(tmp_path, "Unk", (), ("s",), role="robot")
    assert role_of(unknown) == "source"


def test_colours_paper_two_then_the_palette_in_registry_order_then_the_users():
    assert controller_colors() == {"Sbsmc": "black", "Afsbsmc": "tab:red", "DesaiFl": "navy",
                                 "SbsmcSat": "magenta", "SuperTwisting": "gold"}
    assert controller_colors(["mine.py:A", "Afsbsmc", "SuperTwisting", "mine.py:B"]) == {
        "mine.py:A": "lime", "Afsbsmc": "tab:red", "SuperTwisting": "gold",
        "mine.py:B": "darkviolet"}
    many = [f"u{k}.py:C" for k in range(7)]
    got = controller_colors(many)
    assert [got[n] for n in many] == ["lime", "darkviolet", "maroon", "navy", "magenta",
                                      "gold", "lime"]   # wraps round
