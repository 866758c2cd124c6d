"""The test tiers (CONTRIBUTING.md): conftest's one hook marks slow what builds FMUs,
starts clusters or is named in its table, and pyproject.toml registers the marker."""
from pathlib import Path
from types import SimpleNamespace

import conftest

ROOT = Path(__file__).resolve().parents[1]


def item(name, fixtures=(), module="test_x.py"):
    return SimpleNamespace(name=name, originalname=name, fixturenames=list(fixtures),
                           fspath=ROOT / "tests" / module)


def test_a_test_that_builds_fmus_through_a_fixture_of_a_fixture_is_slow():
    assert conftest.slow_reason(item("test_a", ["tmp_path", "fmu_paths"])) != ""
    assert conftest.slow_reason(item("test_b", ["tmp_path"])) == ""


def test_a_cluster_module_and_a_test_in_the_table_are_slow_with_their_reason():
    assert "Dask" in conftest.slow_reason(item("test_c", module="test_study_cluster.py"))
    assert conftest.slow_reason(item("test_every_command_of_the_page_runs_as_written"))


def test_the_slow_marker_is_registered_in_pyproject():
    text = (ROOT / "pyproject.toml").read_text()
    assert '"slow: builds FMUs' in text and "pytest-xdist" in text
