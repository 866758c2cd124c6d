"""The block templates (blocks/templates.py): the default file of a class name, each
template a class that keeps the protocol, the refusals of render, where and when
write_template writes, a Greek name in UTF-8 under a plain ASCII locale."""
import pytest

from blocks import BlockError
from blocks.checks import check_block_class
from blocks.templates import KINDS, default_file, render, write_template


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
