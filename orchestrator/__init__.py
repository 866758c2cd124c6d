"""The FMI side: networks as data (TOML, SSP), the zero-delay master on fmpy, results,
the CLI.

The names below are loaded when first used (PEP 562), so that importing one module of
the package (``orchestrator.files.atomic`` from the FMU builder, the CLI's start-up)
does not import the networks and the FMI layer with it."""
import importlib

__all__ = ["Network", "NetworkError", "OrchestratorError", "RunInterrupted",
           "SimulationError", "export_ssp", "load_ssp", "load_toml", "save_toml"]

_WHERE = {"Network": ".networks.network", "load_toml": ".networks.network",
          "save_toml": ".networks.network", "export_ssp": ".networks.ssp",
          "load_ssp": ".networks.ssp", "NetworkError": ".errors",
          "OrchestratorError": ".errors", "RunInterrupted": ".errors",
          "SimulationError": ".errors"}


def __getattr__(name):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
