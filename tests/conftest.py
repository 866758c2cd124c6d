"""Shared fixtures and helpers: the FMUs built once, and the CLI run the way a user
runs it (no traceback, no temporary folder left behind)."""
import glob
import tempfile

import pytest

TMP = tempfile.gettempdir()


def leaked():
    return sorted(glob.glob(f"{TMP}/fcosim_fmus_*"))


def run_cli(capsys, *argv):
    """``(exit code, stdout, stderr)`` of ``formation-cosim *argv``, asserting that no
    traceback was printed and no temporary FMU folder was left behind."""
    from orchestrator.cli import main
    before = leaked()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert leaked() == before, "temporary FMU folders left behind"
    return code, out, err


@pytest.fixture(scope="session")
def fmu_paths():
    """The five FMUs, built once per session (an unchanged source is not rebuilt)."""
    from fmus.build import build_fmus
    return build_fmus()


@pytest.fixture(scope="session")
def faulty_fmu(tmp_path_factory):
    """``tests/fmus/faulty.py`` built into an FMU that fails on request."""
    from pathlib import Path
    from fmus.build import build_script
    target = tmp_path_factory.mktemp("faulty") / "Faulty.fmu"
    return build_script(Path(__file__).parent / "fmus" / "faulty.py", target)
