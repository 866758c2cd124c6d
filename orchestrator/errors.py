"""The orchestrator's errors: one small hierarchy on the builtins.

Every message names what and where (file, instance, variable, time) and says what to
do. The CLI prints the message alone, without a traceback, and exits non-zero.
"""
from __future__ import annotations

__all__ = ["OrchestratorError", "NetworkError", "SimulationError", "OutputExistsError",
           "RunInterrupted",
           "fmt_time"]


def fmt_time(t: float) -> str:
    """A time for a message: ``t_0 + k h`` without the rounding noise (``0.3``, not
    ``0.30000000000000004``)."""
    return repr(round(float(t), 12))


class OrchestratorError(Exception):
    """Base of every error the orchestrator raises on purpose."""

    exit_code = 2


class NetworkError(OrchestratorError, ValueError):
    """The network (TOML, SSP or in memory) is malformed or inconsistent."""


class OutputExistsError(OrchestratorError, FileExistsError):
    """The output folder holds results already."""


class SimulationError(OrchestratorError, RuntimeError):
    """A run failed; ``result`` holds what was computed up to the failure."""

    exit_code = 1

    def __init__(self, message: str, result=None) -> None:
        super().__init__(message)
        self.result = result


class RunInterrupted(KeyboardInterrupt):
    """A run (or a study, a paper) stopped by Ctrl-C or a signal (SIGINT, SIGTERM,
    SIGHUP); ``result`` holds the rows up to that step, ``exit_code`` the shell's code
    for that signal (130 for SIGINT, 143 for SIGTERM).

    It is a ``KeyboardInterrupt``, not an ``Exception``: a host's ``except Exception``
    around ``simulate()`` does not swallow a stop the user asked for, as it does not
    swallow Ctrl-C. Catch it by name (``except RunInterrupted``) to keep the rows."""

    exit_code = 130

    def __init__(self, message: str, result=None) -> None:
        super().__init__(message)
        self.result = result
