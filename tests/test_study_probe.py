"""The probe of ``study`` (as tests/test_probe.py is of the commands that read a
network): malformed study TOML, huge and non-finite numbers, deep nesting, odd names,
bad ``--scheduler`` addresses, a ``runs.csv`` that cannot be read and an ``--out`` that
is a file. Each is one line ``formation-cosim: error: ...`` and exit 2, no traceback
(``run_cli`` checks that), and no output folder made; none starts a cluster."""
import time

import pytest

from conftest import run_cli
from orchestrator.studies import spec as S

BIG = "9" * 400
HEAD = '[study]\nname = "p"\nbase = "kinematic"\n'
STUDY_FILES = [
    ("linspace to inf", HEAD + '[factors]\n"j_ctrl.k1" = { linspace = [0.0, 1.0, inf] }\n'),
    ("linspace of nan", HEAD + '[factors]\n"j_ctrl.k1" = { linspace = [nan, 1.0, 3] }\n'),
    ("a 400-digit value", HEAD + f'[factors]\n"j_ctrl.k1" = [{BIG}]\n'),
    ("a 400-digit stop", HEAD + f'stop = {BIG}\n[factors]\n"j_ctrl.k1" = [0.1]\n'),
    ("stop = inf", HEAD + 'stop = inf\n[factors]\n"j_ctrl.k1" = [0.1]\n'),
    ("normal(0, 1e400)", HEAD + '[factors]\n"j.dx0" = { normal = [0.0, 1e400] }\n'),
    ("a 400-digit seed", HEAD + f'seed = {BIG}\n[factors]\n"j.dx0" = {{ normal = [0.0, 0.1] }}\n'),
    ("unclosed array", HEAD + '[factors]\n"j_ctrl.k1" = [0.1, 0.2\n'),
    ("NUL byte", HEAD + '\0\n'),
    ("arrays 100000 deep", HEAD + '[factors]\na = ' + "[" * 100_000 + "]" * 100_000 + "\n"),
    ("tables 100000 deep", HEAD + '[factors]\na = ' + "{b = " * 100_000 + "1"
     + "}" * 100_000 + "\n"),
    ("a factor name with a NUL", HEAD + '[factors]\n"j_ctrl.k1\\u0000" = [0.1]\n'),
    ("a study name with a NUL", '[study]\nname = "p\\u0000q"\nbase = "kinematic"\n'
     '[factors]\n"j_ctrl.k1" = [0.1]\n'),
    ("two factors on one parameter", HEAD + '[factors]\n"followers.k" = [0.1]\n'
     '"j_ctrl.k1" = [0.5]\n'),
]


def _refused(capsys, tmp_path, *argv, made=("o",)):
    t = time.perf_counter()
    code, _, err = run_cli(capsys, "study", *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err[-3000:])
    assert lines[0].startswith("formation-cosim: error: ") and len(lines[0]) < 2000
    for name in made:
        assert not (tmp_path / name).exists(), f"{name} was made"
    assert time.perf_counter() - t < 20
    return lines[0]


@pytest.mark.parametrize("label,text", STUDY_FILES, ids=[c[0] for c in STUDY_FILES])
def test_a_bad_study_file_is_one_line_and_exit_2(capsys, tmp_path, label, text):
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    _refused(capsys, tmp_path, path, "--out", tmp_path / "o")


@pytest.mark.parametrize("argv", [
    ["--grid", f"j_ctrl.k1={BIG}"], ["--grid", "j_ctrl.k1=inf"],
    ["--linspace", "j_ctrl.k1=0:1e400:3"], ["--stop", "inf"], ["--stop", "nan"],
    ["--name", "a\0b"], ["--grid", "j_ctrl.k1\0=1"],
    ["--grid", "followers.k=0.1", "--grid", "j_ctrl.k1=0.5"],
    ["--grid", "j_ctrl.k1=0.1", "--workers", "0"],
    ["--grid", "j_ctrl.k1=0.1", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"],
], ids=lambda a: " ".join(a)[:30])
def test_a_bad_command_line_is_one_line_and_exit_2(capsys, tmp_path, argv):
    _refused(capsys, tmp_path, "kinematic", *argv, "--out", tmp_path / "o")


@pytest.mark.parametrize("address", ["notanaddress", "http://127.0.0.1:8786", "tcp://[::1",
                                     "tcp://127.0.0.1:99999"])
def test_a_bad_scheduler_address_is_one_line_and_no_folder(capsys, tmp_path, address):
    line = _refused(capsys, tmp_path, "kinematic", "--grid", "j_ctrl.k1=0.1",
                    "--scheduler", address, "--out", tmp_path / "o")
    assert "--scheduler" in line


def _kept(out):
    out.mkdir()
    S.Study("kinematic", [S.Factor("j_ctrl.k1", (0.1,))], stop=0.5).save(out / "study.toml")


def test_resume_of_a_journal_with_a_bad_byte_is_one_line(capsys, tmp_path):
    out = tmp_path / "r"
    _kept(out)
    (out / "runs.csv").write_bytes(b"run,hash\n0,\xff\n")
    line = _refused(capsys, tmp_path, "--resume", "--out", out, made=())
    assert "runs.csv" in line


def test_resume_of_a_journal_that_is_a_folder_is_one_line(capsys, tmp_path):
    out = tmp_path / "r"
    _kept(out)
    (out / "runs.csv").mkdir()
    line = _refused(capsys, tmp_path, "--resume", "--out", out, made=())
    assert "runs.csv" in line


def test_out_an_existing_file_is_one_line(capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    line = _refused(capsys, tmp_path, "kinematic", "--grid", "j_ctrl.k1=0.1", "--out",
                    tmp_path / "f", made=())
    assert (tmp_path / "f").read_text() == "x" and "f" in line
