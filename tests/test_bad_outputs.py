"""A user block whose ``outputs()`` returns the wrong number of values or a value that
is not a number (issue 23, case 9) ends the run in one line naming the instance, the
output, what was returned and what was expected: in process and through FMI 2.0 and
3.0 (the one check, ``fmus.adapter.output_problem``); the same one line is
``summary.json``'s reason, and an FMU's message there is one line."""
import json
import shutil
from pathlib import Path

import pytest

from conftest import run_cli
from fmus.adapter import output_problem
from fmus.build import build_block
from orchestrator.fmi.messages import FmuMessages
from orchestrator.fmi.model import Status

FAULTS = Path(__file__).parent / "fmus" / "faults.py"
NAMES = ("v, omega, L, Psi, e_L, e_Psi, e1, e2, e3, sigma1, sigma2, sigma_star1, "
         "sigma_star2, guard_hits")
PROBLEMS = {
    1: "returned 13 values (", 2: "returned 15 values (",
    3: "returned 'fast' for output omega; expected a number",
}
WHERE = {
    "inprocess": "instance 'j_ctrl' (faults.py:BadOutputs): outputs() at t = 0.5 s ",
    "2": "instance 'j_ctrl' (BadOutputs.fmu): fmi2GetReal returned fatal at "
         "t = 0.5 s: BlockError: j_ctrl: outputs() ",
    "3": "instance 'j_ctrl' (BadOutputs.fmu): fmi3GetFloat64 returned fatal at "
         "t = 0.5 s: BlockError: j_ctrl: outputs() ",
}


@pytest.fixture(scope="module")
def bad_fmus(tmp_path_factory, fmu_paths):
    """``tests/fmus/faults.py:BadOutputs`` as an FMI 2.0 and an FMI 3.0 FMU."""
    folder = tmp_path_factory.mktemp("bad")
    shutil.copy(FAULTS, folder / "faults.py")
    return {fmi: build_block(f"{folder / 'faults.py'}:BadOutputs", folder / f"fmi{fmi}",
                             fmi=fmi) for fmi in ("2", "3")}


@pytest.mark.parametrize("how", ["inprocess", "2", "3"])
@pytest.mark.parametrize("mode", [1, 2, 3])
def test_a_blocks_bad_outputs_are_one_line_naming_instance_output_and_expectation(
        capsys, tmp_path, monkeypatch, bad_fmus, how, mode):
    shutil.copy(FAULTS, tmp_path / "faults.py")
    monkeypatch.chdir(tmp_path)
    swap, backend = (("faults.py:BadOutputs", ["--backend", "inprocess"])
                     if how == "inprocess" else (bad_fmus[how], []))
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", "kinematic", "--stop", "1", "--swap",
                           f"j_ctrl={swap}", "--set", f"j_ctrl.mode={mode}",
                           *backend, "--out", out, "--quiet")
    assert code == 1
    last = err.splitlines()[-1]
    assert last.startswith(f"formation-cosim: error: {WHERE[how]}{PROBLEMS[mode]}"), err
    if mode != 3:
        assert last.endswith(f"; expected 14, one per output: {NAMES}"), last
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["rows"] == 100
    assert s["reason"] == last[len("formation-cosim: error: "):]


def test_output_problem_says_what_is_wrong_and_nothing_when_all_is_well():
    from controllers import Afsbsmc
    good = (0.0,) * 13 + (1,)
    assert output_problem(Afsbsmc, good) is None
    assert output_problem(Afsbsmc, 3.0) == ("returned 3.0; expected 14, one per output: "
                                            + NAMES)
    assert output_problem(Afsbsmc, good[:2]) == ("returned 2 values (0.0, 0.0); expected "
                                                 "14, one per output: " + NAMES)
    assert output_problem(Afsbsmc, good[:-1] + (True,)) == (
        "returned True for output guard_hits; expected a number")


@pytest.mark.parametrize("text, line", [
    ("Fatal py exception encountered: [getReal] PyObject_CallMethod\n"
     "'tuple index out of range'", "tuple index out of range"),
    ("Fatal py exception encountered: [doStep] PyObject_CallMethod\n"
     "RuntimeError('broke')", "RuntimeError: broke"),
    ("solver failed\n  at step 3\n\n  retry later", "solver failed; at step 3; retry later"),
])
def test_an_fmus_multi_line_message_is_quoted_in_one_line(text, line):
    messages = FmuMessages()
    messages.record(None, b"x", Status.ERROR, b"logStatusError", text.encode())
    assert messages.last_problem("x") == line
