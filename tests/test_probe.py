"""A probe of every command that reads a network: ``validate``, ``info``, ``expand`` and
``run`` fed malformed TOML, huge and non-finite numbers, deep nesting and odd names.
Each bad input is one line ``formation-cosim: error: ...`` and exit 2, never a
traceback (``run_cli`` checks that too) and never a run; a hypothesis suite mutates
one value of a formation file at a time and sees either a network or that one line."""
import re
import time
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
KINEMATIC = (ROOT / "orchestrator" / "formation" / "formations" / "kinematic.toml").read_text()
BIG = "9" * 400
COMMANDS = ("validate", "info", "expand", "run")

#: where a number sits in the kinematic formation file: (text to find, how to replace)
SLOTS = {
    "experiment.stop": ("stop = 160.0", "stop = {}"),
    "experiment.step": ("step = 0.005", "step = {}"),
    "pose x": ("pose = [0.0, -0.2, 0.3]", "pose = [{}, -0.2, 0.3]"),
    "pose theta": ("pose = [0.0, -0.2, 0.3]", "pose = [0.0, -0.2, {}]"),
    "L_d": ("L_d = 1.0", "L_d = {}"),
    "Psi_d": ('Psi_d = "0.75 pi"', "Psi_d = {}"),
    "link.delay": ('Psi_d = "0.75 pi"', 'Psi_d = "0.75 pi"\nlink = {{ delay = {} }}'),
}
#: values no number slot may take
BAD_NUMBERS = ["inf", "-inf", "nan", "1e400", BIG, f"-{BIG}", '"1e400 pi"', '"1e308 pi"',
               '"ten"', "true", "[1.0]", "{ a = 1 }"]


def _with(slot, value):
    old, new = SLOTS[slot]
    assert old in KINEMATIC, slot
    return KINEMATIC.replace(old, new.format(value), 1)


NUMBER_CASES = [(f"{slot} = {value[:12]}", _with(slot, value))
                for slot in SLOTS for value in BAD_NUMBERS
                # an angle may be written "<number> pi"; the others refuse any text
                if not (slot not in ("Psi_d", "pose theta") and value.startswith('"1e'))]
MALFORMED = [
    ("unclosed array", "a = [1, 2\n"),
    ("unclosed table header", "[[robots]\nname = 'i'\n"),
    ("number without digits", "[experiment]\nstop = 1e\n"),
    ("key without value", "[experiment]\nstop =\n"),
    ("duplicate key", KINEMATIC.replace("stop = 160.0", "stop = 160.0\nstop = 1.0", 1)),
    ("NUL byte", "name = 'a'\0\n"),
    ("control character", "name = \"a\x01\"\n"),
    ("empty file", ""),
    ("not a table of robots", "robots = 3\n"),
    ("robots of strings", "robots = ['i', 'j']\n"),
]
DEEP = [
    ("arrays 100000 deep", "a = " + "[" * 100_000 + "]" * 100_000 + "\n"),
    ("tables 100000 deep", "a = " + "{b = " * 100_000 + "1" + "}" * 100_000 + "\n"),
    ("arrays 400 deep in a pose",
     KINEMATIC.replace("pose = [0.0, -0.2, 0.3]", "pose = " + "[" * 400 + "]" * 400, 1)),
    ("dotted key 5000 deep", "a" + ".a" * 5000 + " = 1\n"),
]
NAMES = [
    ("robot named with a space", KINEMATIC.replace('name = "j"', 'name = "j k"', 1)),
    ("robot named with a dot", KINEMATIC.replace('name = "j"', 'name = "j.x"', 1)),
    ("robot named with a NUL", KINEMATIC.replace('name = "j"', 'name = "j\\u0000"', 1)),
    ("robot with an empty name", KINEMATIC.replace('name = "j"', 'name = ""', 1)),
    ("robot named as a number", KINEMATIC.replace('name = "j"', "name = 3", 1)),
    ("leader named None", KINEMATIC.replace('leader = "i"', 'leader = "None"', 1)),
    ("unknown controller", KINEMATIC.replace('follower = "Afsbsmc"', 'follower = "class"', 1)
     if 'follower = "Afsbsmc"' in KINEMATIC else KINEMATIC + '\n[controllers]\nfollower = "class"\n'),
    ("unknown top-level key", "wheels = 3\n" + KINEMATIC),
]
CASES = NUMBER_CASES + MALFORMED + DEEP + NAMES


def _argv(command, path, tmp_path):
    return {"validate": ["validate", path], "info": ["info", path],
            "expand": ["expand", path, "--out", tmp_path / "net.toml"],
            "run": ["run", path, "--backend", "inprocess", "--quiet", "--stop", "0.1",
                    "--out", tmp_path / "o"]}[command]


def _refused(capsys, tmp_path, command, text):
    path = tmp_path / "probe.toml"
    path.write_text(text, encoding="utf-8")
    t = time.perf_counter()
    code, out, err = run_cli(capsys, *_argv(command, path, tmp_path))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err[-3000:])
    assert lines[0].startswith("formation-cosim: error: ") and len(lines[0]) < 2000
    assert not (tmp_path / "net.toml").exists() and not (tmp_path / "o").exists()
    assert time.perf_counter() - t < 20
    return lines[0]


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("label,text", CASES, ids=[c[0] for c in CASES])
def test_every_bad_input_is_one_line_and_exit_2(capsys, tmp_path, command, label, text):
    _refused(capsys, tmp_path, command, text)


# -- mutations: a network or one line, nothing else ---------------------------------------
LEAVES = [m.start() for m in re.finditer(r"(?<== )[-\d.\"\[][^\n]*", KINEMATIC)]
odd = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "1e400", "-1e400", BIG, "0", "-1", "1e-320",
                     '"1e400 pi"', '"pi"', '"-0 pi"', '""', "[]", "{}", "true"]),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: tomli_w.dumps({"v": x})[4:-1]),
    st.integers().map(str),
    st.text(max_size=8).map(lambda s: tomli_w.dumps({"v": s})[4:-1]))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(at=st.sampled_from(LEAVES), value=odd)
def test_a_formation_file_with_one_odd_value_validates_or_is_one_line(capsys, tmp_path, at,
                                                                      value):
    end = KINEMATIC.index("\n", at)
    text = KINEMATIC[:at] + value + KINEMATIC[end:]
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    code, out, err = run_cli(capsys, "validate", path)
    if code != 0:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, (value, err[-3000:])
