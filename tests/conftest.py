import pytest


@pytest.fixture(scope="session")
def fmu_paths():
    """The five FMUs, built once per session (an unchanged source is not rebuilt)."""
    from fmus.build import build_fmus
    return build_fmus()
