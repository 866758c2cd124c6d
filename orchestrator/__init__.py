"""The FMI side: networks as data, the zero-delay master on fmpy, results, the CLI."""
from .errors import NetworkError, OrchestratorError, SimulationError
from .network import Network, load_toml, save_toml

__all__ = ["Network", "NetworkError", "OrchestratorError", "SimulationError", "load_toml",
           "save_toml"]
