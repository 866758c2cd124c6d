"""SIGINT, SIGTERM and SIGHUP as a request to stop, not a kill.

While ``stop_signals()`` is active, each of the three signals is recorded instead of
ending the process. The master looks at the record once per step, stops at the step
boundary and keeps every row; the CLI then writes the results and ``summary.json``
with the reason and exits with ``128 + signal`` as a shell expects (130, 143, 129).

A signal that arrives while the units are stepping (``stepping`` set by the master) is
raised at once as ``KeyboardInterrupt`` inside whatever Python code runs (an FMU's
Python, a block's ``step``): a step that would take long does not keep the process
alive; that unit is then not asked for anything more. A native FMU's step runs to its
end first (no Python code runs inside it); ``--isolate`` makes it killable.

Nested use (the CLI around the master, the engine of many runs around a run it makes
in this process, ``orchestrator.batch``) shares one record. Outside the main thread
(a worker thread of a study), signals cannot be caught and nothing is installed. This
is the one signal handling of every command: ``paper``, ``compare`` and ``study`` stop
through it too.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator, List, Optional

__all__ = ["StopRequest", "stop_signals", "SIGNALS", "active", "signal_name"]

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class StopRequest:
    """The signals received; ``stepping`` tells the handler the units are stepping."""

    def __init__(self) -> None:
        self.received: List[int] = []
        self.stepping = False

    def __bool__(self) -> bool:
        return bool(self.received)

    @property
    def signum(self) -> Optional[int]:
        return self.received[0] if self.received else None

    @property
    def exit_code(self) -> int:
        return 128 + (self.signum or signal.SIGINT)

    def describe(self) -> str:
        s = self.signum
        return "interrupted by the user" if s in (None, signal.SIGINT) else (
            f"stopped by {signal_name(s)}")

    def request(self, signum: int) -> None:
        """Ask the run to stop at the next step boundary, as if ``signum`` had come
        (a worker told by its parent)."""
        self.received.append(signum)

    def _handler(self, signum, frame) -> None:
        self.received.append(signum)
        if self.stepping:
            self.stepping = False
            raise KeyboardInterrupt


_ACTIVE: List[StopRequest] = []


def active() -> Optional[StopRequest]:
    """The request of the innermost ``stop_signals()``, if any."""
    return _ACTIVE[-1] if _ACTIVE else None


@contextmanager
def stop_signals() -> Iterator[StopRequest]:
    """Record SIGINT, SIGTERM and SIGHUP while the block runs (see the module)."""
    if _ACTIVE:                      # nested: share the outer record
        yield _ACTIVE[-1]
        return
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    previous = {s: signal.signal(s, request._handler) for s in SIGNALS}
    _ACTIVE.append(request)
    try:
        yield request
    finally:
        _ACTIVE.pop()
        for s, h in previous.items():
            signal.signal(s, h)
