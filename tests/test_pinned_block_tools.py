"""The protocol check, the user-block references and the templates pinned with their
exact messages, in process (test_blocks.py runs the same through the CLI and the FMU
builder, too slow for the mutation loop): blocks/checks.py, blocks/registry.py,
blocks/templates.py."""
import textwrap

import pytest

from blocks import Block, BlockError, Input, Output, Param, registry
from blocks.checks import ProtocolError, check_block_class
from blocks.templates import KINDS, default_file, render, write_template
from orchestrator.analysis.plots import controller_colors
from orchestrator.formation.roles import role_of

from test_blocks import GOOD   # the same well-formed user block as the block tests



def make(old="", new=""):
    text = textwrap.dedent(GOOD)
    assert old in text
    ns = {}
    exec(compile(text.replace(old, new) if old else text, "blk.py", "exec"), ns)
    return ns["Blk"]


def refusal(cls):
    with pytest.raises(ProtocolError) as e:
        check_block_class(cls, "blk.py:Blk")
    return str(e.value)


def test_a_good_class_passes():
    check_block_class(make(), "blk.py:Blk")


@pytest.mark.parametrize("old,new,says", [
    ('OUTPUTS = (Output("y", "m", "k u", ("u",)), Output("z", "m/s", "state"))', "OUTPUTS = ()",
     "declares no OUTPUTS; a block needs at least one Output"),
    ('PARAMETERS = (Param("k", 2.0, "1", "gain"),)', "PARAMETERS = None",
     "PARAMETERS must be a tuple of blocks.Param, got NoneType"),
    ('INPUTS = (Input', 'INPUTS = 3\n    X = (Input',
     "INPUTS must be a tuple of blocks.Input, got int"),
    ('Param("k", 2.0, "1", "gain"),', '"k",',
     "PARAMETERS holds 'k', not a blocks.Param; declare each entry as Param(name, ...)"),
    ('Output("z", "m/s", "state")', 'Input("z", 0.0, "m/s", "state")',
     "OUTPUTS holds Input(name='z', start=0.0, unit='m/s', description='state'), not a "
     "blocks.Output; declare each entry as Output(name, ...)"),
    ('Param("k"', 'Param("time"', "PARAMETERS: name 'time' must be a Python identifier other than 'time'"),
    ('Input("w"', 'Input("2w"', "INPUTS: name '2w' must be a Python identifier other than 'time'"),
    ('Output("z"', 'Output(7', "OUTPUTS: name 7 must be a Python identifier other than 'time'"),
    ('Input("w", 0.0, "m/s", "other input")', 'Input("u", 0.0, "m/s", "other input")',
     "the name 'u' is declared twice; parameters, inputs and outputs need distinct names"),
    ('Output("z"', 'Output("k"',
     "the name 'k' is declared twice; parameters, inputs and outputs need distinct names"),
    ('"m/s", "state"', '"furlong", "state"',
     "z: unknown unit 'furlong'; use one of " + ", ".join(__import__("blocks").UNITS)
     + " or declare it in UNIT_DEFINITIONS = {'furlong': {'m': '1', 's': '-2'}} (SI base-unit "
       "exponents)"),
    ('Param("k", 2.0, "1"', 'Param("k", 2.0, "parsec"', "k: unknown unit 'parsec'"),
    ('Input("u", 0.0, "m"', 'Input("u", 0.0, "mile"', "u: unknown unit 'mile'"),
    ('("u",)), Output', '("v", "u", "q")), Output',
     "output 'y' depends on 'v', 'q', which is not an input; the inputs are u, w"),
    ("class Blk(Block):", "class Blk:",
     "<class 'Blk'> is not a subclass of blocks.Block; write 'class NAME(Block):' (see docs/blocks.md)"),
    ("    def _advance(self, t, h):\n        self.s += h * self.w\n", "",
     "Blk does not implement _advance(); every block defines _reset(start_time), _evaluate() "
     "and _advance(t, h)"),
    ("    def _reset(self, start_time):\n        self.s = 0.0\n", "    s = 0.0\n",
     "Blk does not implement _reset()"),
    ("    def _evaluate(self):\n        return (self.k * self.u, self.s)\n", "",
     "Blk does not implement _evaluate()"),
    ("self.s = 0.0", "self.s = 1 / 0",
     "does not initialize with its default parameters: ZeroDivisionError: division by zero"),
    ('Param("k", 2.0, "1", "gain")', 'Param("k", -2.0, "1", "gain", lambda v: "no" if v < 0 else None)',
     "does not initialize with its default parameters: ParameterError: Blk: parameter k = -2.0 "
     "is refused"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u,)",
     "_evaluate() after initialize returned 1 values for 2 outputs (y, z); return one value "
     "per output, in OUTPUTS order"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u, self.s, 0.0)",
     "_evaluate() after initialize returned 3 values for 2 outputs"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u, 'x')",
     "_evaluate() after initialize returned (0.0, 'x'); return a tuple of numbers, one per "
     "output, in OUTPUTS order"),
    ("return (self.k * self.u, self.s)", "return None",
     "_evaluate() after initialize returned None; return a tuple of numbers"),
    ("self.s = 0.0", "self.s = float('nan')",
     "output 'z' is nan after initialize with the default parameters; it must be a finite number"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u, self.s + self.w)",
     "output 'z' changes with input 'w' at once but its depends does not list it; add 'w' to "
     "Output('z', ..., depends=(...))"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u, 1 / (self.w - 0.37))",
     "fails with its default parameters: ZeroDivisionError: float division by zero"),
    ("return (self.k * self.u, self.s)", "return (self.k * self.u, 1e300 * self.u * 1e300)",
     "output 'z' is inf with input u changed with the default parameters"),
    ("self.s += h * self.w", "self.s = float('inf')",
     "output 'z' is inf after one step with the default parameters"),
])
def test_a_class_that_breaks_the_protocol_is_refused_with_its_message(old, new, says):
    msg = refusal(make(old, new))
    assert msg.startswith("blk.py:Blk: ") and says in msg, msg
    assert "\n" not in msg


def test_whole_messages_of_no_outputs_and_no_inputs():
    no_outputs = make('OUTPUTS = (Output("y", "m", "k u", ("u",)), Output("z", "m/s", "state"))',
                      "OUTPUTS = ()")
    assert refusal(no_outputs) == ("blk.py:Blk: declares no OUTPUTS; a block needs at least "
                                   "one Output")
    no_inputs = make('INPUTS = (Input("u", 0.0, "m", "input"), Input("w", 0.0, "m/s", "other input"))',
                     "INPUTS = ()")
    assert refusal(no_inputs) == ("blk.py:Blk: output 'y' depends on 'u', which is not an "
                                  "input; the inputs are none")


def test_the_check_starts_at_zero_and_takes_one_step_of_a_millisecond():
    seen = []
    cls = make()

    def reset(self, start_time):
        self.s = 0.0
        seen.append(("reset", start_time))
    cls._reset = reset
    cls._advance = lambda self, t, h: seen.append(("step", t, h))
    check_block_class(cls, "x")
    assert seen == [("reset", 0.0), ("step", 0.0, 1e-3)]
    assert type(seen[1][1]) is float


def test_every_input_is_probed_and_restored():
    # z reads w only: probing u must not show it, probing w must (and w is restored
    # before the step, so the state stays 0)
    cls = make("return (self.k * self.u, self.s)", "return (self.k * self.u, self.s * self.w)")
    check_block_class(cls, "x")
    leaky = make("return (self.k * self.u, self.s)",
                 "return (self.k * self.u + self.w, self.s)")
    assert "output 'y' changes with input 'w'" in refusal(leaky)


def test_units_of_the_class_own_are_known():
    cls = make('"m/s", "state"', '"furlong", "state"')
    cls.UNIT_DEFINITIONS = {"furlong": {"m": "1"}}
    check_block_class(cls, "x")


# -- references, roles, colours -----------------------------------------------------------
def write(tmp_path, text, name="blk.py"):
    f = tmp_path / name
    f.write_text(textwrap.dedent(text), encoding="utf-8")
    return f


def test_a_missing_file_and_a_missing_class_are_one_line(tmp_path):
    ref = f"{tmp_path}/nope.py:Blk"
    with pytest.raises(BlockError) as e:
        registry.resolve(ref)
    assert str(e.value) == (f"{ref}: no such file {str(tmp_path / 'nope.py')!r}; give the "
                            "path to the .py file that defines the block class")
    f = write(tmp_path, GOOD + "\nclass Other(Blk):\n    pass\n", "two.py")
    with pytest.raises(BlockError) as e:
        registry.resolve(f"{f}:Nope")
    assert str(e.value) == f"{f}:Nope: two.py defines no class 'Nope'; its block classes are Blk, Other"
    f = write(tmp_path, "X = 1\n", "none.py")
    with pytest.raises(BlockError) as e:
        registry.resolve(f"{f}:Nope")
    assert str(e.value) == f"{f}:Nope: none.py defines no class 'Nope'"


def test_the_check_names_the_reference_and_resolve_lists_the_builtins(tmp_path):
    f = write(tmp_path, GOOD.replace("return (self.k * self.u, self.s)", "return (1.0,)"), "short.py")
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
    a = write(tmp_path / "v1", GOOD, "blk.py")
    b = write(tmp_path / "v2", GOOD.replace('"gain"', '"GAIN"'), "blk.py")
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
    f = write(tmp_path, "raise ValueError('bad')\n", "broken_blk.py")
    with pytest.raises(BlockError, match=r"importing broken_blk.py failed: ValueError: bad$"):
        registry.resolve(f"{f}:Blk")
    assert not [m for m in sys.modules if m.startswith("_fcosim_user_broken_blk_")]


def test_a_file_is_loaded_once_until_it_changes(tmp_path):
    f = write(tmp_path, GOOD, "once.py")
    a = registry.resolve(f"{f}:Blk")
    assert registry.resolve(f"{f}:Blk") is a
    f.write_text(textwrap.dedent(GOOD).replace('"gain"', '"the gain"') + "\n", encoding="utf-8")
    b = registry.resolve(f"{f}:Blk")
    assert b is not a and b.PARAMETERS[0].description == "the gain"
    assert b.__module__.startswith("_fcosim_user_once_")


def test_a_module_without_the_class_and_a_module_that_fails(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    write(tmp_path, GOOD, "pinmod_a.py")
    write(tmp_path, "raise RuntimeError('boom')\n", "pinmod_b.py")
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
    f = write(tmp_path, GOOD, "my_blk.py")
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
    g = write(tmp_path, GOOD, "my-blk.py")
    with pytest.raises(BlockError) as e:
        registry.source_of(f"{g}:Blk")
    assert str(e.value) == (f"{g}:Blk: the file name 'my-blk.py' is not a Python module name; "
                            "rename it (letters, digits, underscores)")


def test_the_source_of_a_package_block_is_every_file_of_the_package(tmp_path, monkeypatch):
    pkg = tmp_path / "pinpkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "sub" / "__init__.py").write_text("", encoding="utf-8")
    write(pkg / "sub", GOOD, "blk.py")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "junk.py").write_text("", encoding="utf-8")
    write(tmp_path, GOOD, "pinsingle.py")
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


# -- templates ---------------------------------------------------------------------------
@pytest.mark.parametrize("name,file", [("PFollower", "p_follower.py"), ("Mine", "mine.py"),
                                       ("ABC", "a_b_c.py"), ("x", "x.py"),
                                       ("MyDCMotor2", "my_d_c_motor2.py")])
def test_default_file_of_a_class_name(name, file):
    assert default_file(name) == type(default_file(name))(file)


@pytest.mark.parametrize("kind", list(KINDS))
def test_each_template_renders_a_class_that_keeps_the_protocol(kind):
    text = render(kind, "Mine", "some/mine.py")
    assert text.startswith(f'"""Mine: a {kind} block, written by `formation-cosim new {kind} Mine`.')
    assert "    formation-cosim build some/mine.py:Mine            # a standalone FMI 2.0 FMU\n" in text
    assert "some/mine.py:Mine" in text.split("# a standalone FMI 2.0 FMU\n", 1)[1]
    ns = {}
    exec(compile(text, "mine.py", "exec"), ns)
    check_block_class(ns["Mine"], "mine.py:Mine")


def test_render_refuses_an_unknown_kind_and_a_bad_name():
    with pytest.raises(BlockError) as e:
        render("robot", "Mine", "mine.py")
    assert str(e.value) == "new 'robot': the kinds are controller, plant, block"
    for bad in ("_Mine", "2Mine", "my-block"):
        with pytest.raises(BlockError) as e:
            render("plant", bad, "mine.py")
        assert str(e.value) == (f"new plant {bad!r}: the name must be a Python class name "
                                "(letters, digits, underscores, not starting with one), e.g. "
                                "PFollower")


def test_write_template_where_and_when(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = write_template("block", "MyGain")
    assert out == type(out)("my_gain.py") and (tmp_path / "my_gain.py").read_text(
        encoding="utf-8") == render("block", "MyGain", "my_gain.py")
    with pytest.raises(BlockError) as e:
        write_template("block", "MyGain")
    assert str(e.value) == ("new block MyGain: my_gain.py exists; pass --force to overwrite it "
                            "or choose another --out")
    (tmp_path / "my_gain.py").write_text("old", encoding="utf-8")
    write_template("block", "MyGain", force=True)
    assert (tmp_path / "my_gain.py").read_text(encoding="utf-8") != "old"
    (tmp_path / "a" / "b").mkdir(parents=True)       # new makes no folder (issue 23)
    deep = write_template("plant", "Bot", tmp_path / "a" / "b" / "bot.py")
    assert deep.read_text(encoding="utf-8") == render("plant", "Bot", deep.as_posix())
    for bad in ("bot.txt", "my-bot.py"):
        with pytest.raises(BlockError) as e:
            write_template("plant", "Bot", tmp_path / bad)
        assert str(e.value) == (f"new plant Bot --out {tmp_path / bad}: the file must be a .py "
                                "file with a Python module name (letters, digits, underscores)")


def test_a_template_named_in_greek_is_utf8_on_a_machine_whose_locale_is_not(tmp_path):
    # a Python class name may be any identifier; its template is UTF-8 whatever the
    # machine's default (here a process whose locale is plain ASCII)
    from conftest import python_in_ascii_locale
    here = write_template("controller", "Θeta", tmp_path / "here.py")   # in this process too
    assert "class Θeta(" in here.read_text(encoding="utf-8")
    python_in_ascii_locale("import sys\nfrom pathlib import Path\n"
                           "from blocks.templates import write_template\n"
                           "write_template('controller', '\\u0398eta', "
                           "Path(sys.argv[1]) / 'theta.py')\n", tmp_path)
    assert (tmp_path / "theta.py").read_bytes() == here.read_bytes().replace(
        b"here.py", b"theta.py")
