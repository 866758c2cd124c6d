"""How a formation-cosim process ends.

pythonfmu's FMU libraries now and then corrupt the heap while the process that loaded
them finalizes: glibc then aborts at exit ("corrupted double-linked list", exit code
-6), after every result was written, in our master's process and in libcosim's alike
(rarely on an idle machine, in one CI run of two under load). A process that loaded an
FMU's library therefore ends with ``os._exit`` once its output is flushed: nothing is
left to do by then (formation-cosim registers no exit hooks; each run removes its own
temporary folders before it returns). Any other process ends as usual.
"""
from __future__ import annotations

import logging
import os
import sys

__all__ = ["end", "native_code_loaded"]


def native_code_loaded() -> bool:
    """Whether this process loaded an FMU's shared library (``fmi.native``)."""
    native = sys.modules.get("orchestrator.fmi.native")
    return bool(native is not None and native.LIBRARY_LOADED[0])


def end(code: int, native: bool = None) -> None:
    """Exit with ``code``; skip the interpreter's finalization when ``native`` (by
    default: when an FMU's library was loaded here)."""
    if native is None:
        native = native_code_loaded()
    if not native:
        sys.exit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe: nothing more can be said
            pass
    logging.shutdown()
    os._exit(code)
