"""The protocol check of a block class (blocks/checks.py) pinned with its exact
messages, in process (test_blocks.py runs the same through the CLI and the FMU
builder, too slow for the mutation loop): every refusal, the check's start at t = 0
and its one step of 1 ms, every input probed and restored."""
import textwrap

import pytest

from blocks.checks import ProtocolError, check_block_class

from conftest import GOOD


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
