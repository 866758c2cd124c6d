"""The FMUs' Python loader at build time (fmus/build.py): with no C compiler an FMU is
built as pythonfmu makes it (one warning); a compiler that fails is refused in one
line. Linux only, as the loader."""
import shutil
import sys
import zipfile
from pathlib import Path

import pytest
import pythonfmu

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the native host and the loader are for Linux")


@pytest.fixture
def fresh_loader_plan():
    """fmus.build decides on the loader once per process: decide again, and again after."""
    from fmus import build
    build._loader_plan.cache_clear()
    build._say_no_loader.cache_clear()
    yield build
    build._loader_plan.cache_clear()
    build._say_no_loader.cache_clear()


def test_without_a_compiler_the_fmu_is_built_as_pythonfmu_makes_it(
        tmp_path, monkeypatch, caplog, fresh_loader_plan):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with caplog.at_level("WARNING", logger="fmus.build"):
        fmu = fresh_loader_plan.build_block("WmrPlant", tmp_path / "out", force=True)
        fresh_loader_plan.build_block("EightTrajectory", tmp_path / "out", force=True)
    lines = [r.getMessage() for r in caplog.records if r.name == "fmus.build"]
    assert lines == ["FMI 2.0 FMUs are built without their Python loader (no C compiler "
                     "($CC, cc or gcc)): a native host must preload libpython, see "
                     "docs/interop.md"]
    bridge = Path(pythonfmu.__file__).parent / "resources" / "binaries" \
        / "linux64" / "libpythonfmu-export.so"
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        assert z.read("binaries/linux64/WmrPlant.so") == bridge.read_bytes()
    assert "binaries/linux64/libpythonfmu-export.so" not in names
    assert "resources/formation_cosim_python.txt" not in names


def test_a_compiler_that_fails_is_refused_in_one_line(tmp_path, monkeypatch,
                                                      fresh_loader_plan):
    from blocks import BlockError
    false = shutil.which("false")
    monkeypatch.setenv("CC", false)
    with pytest.raises(BlockError) as exc:
        fresh_loader_plan.build_block("WmrPlant", tmp_path / "out", force=True)
    assert str(exc.value) == (f"{false} cannot compile the FMUs' Python loader "
                              "(fmus/loader): exit status 1; fix the compiler, or build "
                              "without the loader with CC=none")
    assert not (tmp_path / "out" / "WmrPlant.fmu").exists()
