"""Process isolation: each FMU instance in a child process of its own.

An FMU is foreign native code: a segmentation fault, a bus error or an ``abort()`` in
it ends the process that loaded it. ``IsolatedUnit`` runs the unit (``Fmi2Unit``, or
``Fmi3Unit`` for an FMI 3.0 FMU: the same code as without isolation) in a child
process and is a ``Unit`` itself, each call a message over a pipe.
When the child dies, the call that was waiting for it raises ``FmiCallError`` naming the instance, the call, the signal and
the time, and the master keeps the rows computed until then, as for any failed call.

This is what libcosim's proxy-fmu and fmpy's remoting do for FMUs one does not trust.
The price is one round trip per FMI call (measured in ``docs/robustness.md``); use it
for third-party FMUs, not for the built-in blocks.

Every wait on a child has a deadline and can be stopped. A step, and each get or set
of values, waits at most ``step_timeout`` (``--step-timeout``; none by default);
loading the FMU, instantiating and initializing it at most ``START_TIMEOUT_S`` (60 s);
freeing it at most ``CLOSE_TIMEOUT_S`` (10 s). A child past its deadline is killed
and the call that waited for it raises ``FmiCallError``: one line naming the
instance, the call, the simulation time and the limit. The master waits in slices of
``POLL_S``, so a SIGINT, SIGTERM or SIGHUP reaches it during any wait: it stops as
for any unit, the rows kept, and kills a child that was still busy.

The children run in a session of their own (a terminal's Ctrl-C is not sent to them)
and ignore SIGINT, SIGTERM and SIGHUP: the master receives them, stops at a
step boundary and closes its children. A child dies with its master: a thread in it
watches a pipe whose other end only the master holds, and ends the child when the
pipe closes (when the master exits, however it ends, SIGKILL included), even while
the child's FMU is hung in a call.
"""
from __future__ import annotations

import ctypes
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

from ..errors import NetworkError, OrchestratorError, fmt_time
from .cache import FmuCache
from .check import is_fmi3
from .fmi2 import CTYPES
from .model import Status
from .unit import Call, FmiCallError, Unit, UnitTerminated
from .versions import fmu_unit

__all__ = ["IsolatedUnit", "START_TIMEOUT_S", "CLOSE_TIMEOUT_S"]

#: how long a child may take to load its FMU, to instantiate and to initialize it [s]
START_TIMEOUT_S = 60.0
#: how long a child may take to terminate and free its FMU [s]
CLOSE_TIMEOUT_S = 10.0
#: the slice of a wait on a child, between two looks at a stop request [s]
POLL_S = 0.1

#: the calls that START_TIMEOUT_S bounds (the others are bounded by step_timeout)
_STARTING = ("loading the FMU", "instantiate", "set_parameters", "enter_initialization",
             "exit_initialization", "reader", "writer", "stepper", "call_name", "fail")


def _watch_parent(fd: int) -> None:
    """In the child: end it when the master's end of the pipe ``fd`` closes."""
    def watch():
        try:
            while os.read(fd, 1):
                pass
        except OSError:
            pass
        os._exit(1)
    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _serve(conn, name: str, path: str, shown: str) -> None:
    """The child: one FMU unit (``versions.fmu_unit``) driven by messages
    ``(op, args)``; each answer is ``("ok", value)`` or ``("error", kind, message,
    fatal)``."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    cache = FmuCache()
    unit = None
    calls: List = []          # id -> (fn, buf)
    step_fn = None
    try:
        try:
            cache.shown[Path(path).resolve()] = shown
            unit = fmu_unit(name, Path(path), cache)
            conn.send(("ok", None))
        except Exception as exc:  # noqa: BLE001 - reported to the master
            conn.send(_error(exc))
            return
        while True:
            try:
                op, args = conn.recv()
            except (EOFError, OSError):
                return                      # the master is gone
            try:
                if op == "get":
                    fn, buf = calls[args]
                    status = fn()
                    conn.send(("ok", (status, list(buf))))
                elif op == "set":
                    k, values = args
                    fn, buf = calls[k]
                    buf[:] = values
                    conn.send(("ok", fn()))
                elif op == "step":
                    conn.send(("ok", step_fn(*args)))
                elif op == "reader":
                    fn, buf = unit.reader(*args)
                    calls.append((fn, buf))
                    conn.send(("ok", len(calls) - 1))
                elif op == "writer":
                    fn, buf = unit.writer(*args)
                    calls.append((fn, buf))
                    conn.send(("ok", len(calls) - 1))
                elif op == "stepper":
                    step_fn = unit.stepper()
                    conn.send(("ok", None))
                elif op == "close":
                    unit.close()
                    conn.send(("ok", None))
                    return
                else:
                    conn.send(("ok", getattr(unit, op)(*args)))
            except Exception as exc:  # noqa: BLE001 - reported to the master
                conn.send(_error(exc))
    finally:
        cache.close()


def _error(exc: Exception):
    if isinstance(exc, UnitTerminated):       # no failure: the time it reached goes back
        return ("error", "terminated", str(exc), exc.last)
    kind = ("fmi" if isinstance(exc, FmiCallError) else
            "network" if isinstance(exc, NetworkError) else "other")
    message = str(exc) if isinstance(exc, OrchestratorError) else (
        f"{type(exc).__name__}: {exc}")
    return ("error", kind, message, bool(getattr(exc, "fatal", False)))


class IsolatedUnit(Unit):
    """An FMU instance in a child process. ``step_timeout`` bounds each step, get and
    set [s] (None: no bound); ``interrupted`` tells whether the master was asked to
    stop (``running.signals``), looked at between the slices of every wait."""

    def __init__(self, name: str, path: Path, cache: FmuCache, *,
                 step_timeout: Optional[float] = None,
                 interrupted: Optional[Callable[[], bool]] = None) -> None:
        self.name, self.path = name, Path(path)
        self.shown = cache.shown_as(path)
        self.interface = cache.interface(path)
        self.fatal = False
        self.step_timeout = step_timeout
        self._interrupted = interrupted or (lambda: False)
        self._t: Optional[float] = None
        self._pending: Optional[str] = None     # the call whose answer is awaited
        # in messages only
        self._prefix = "fmi3" if is_fmi3(cache.model_description(path)) else "fmi2"
        # a fresh interpreter (not a fork of this one, which holds FMUs and threads)
        # running this module, the project's own code first on its path
        ours, theirs = socket.socketpair()
        watched, self._lifeline = os.pipe()      # the child's end, the master's end
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "orchestrator.fmi.isolate", str(theirs.fileno()),
                 str(watched), name, str(self.path), self.shown],
                pass_fds=(theirs.fileno(), watched), env=env, stdin=subprocess.DEVNULL,
                start_new_session=True)     # a terminal's Ctrl-C reaches the master only
        except BaseException:
            os.close(self._lifeline)
            raise
        finally:
            theirs.close()
            os.close(watched)
        self._conn = Connection(ours.detach())
        # one poll object for every wait (a Connection.poll makes a selector per call)
        self._ready = select.poll()
        self._ready.register(self._conn.fileno(), select.POLLIN)
        try:
            self._answer("loading the FMU")
        except BaseException:
            self._conn.close()
            self._end_child()
            os.close(self._lifeline)
            raise

    # -- messages ------------------------------------------------------------------------
    def _ask(self, op: str, args):
        try:
            self._conn.send((op, args))
        except (BrokenPipeError, ConnectionResetError, OSError):
            raise self._died(op) from None
        return self._answer(op)

    def _receive(self, op: str, stoppable: bool = True):
        """The child's reply to ``op``, waited for in slices of ``POLL_S`` until the
        call's deadline; a stop request (``stoppable``) raises ``KeyboardInterrupt``."""
        limit = (START_TIMEOUT_S if op in _STARTING else CLOSE_TIMEOUT_S if op == "close"
                 else self.step_timeout)
        conn, ready, slice_ms = self._conn, self._ready.poll, POLL_S * 1000
        self._pending = op
        started = time.monotonic()
        try:
            while not ready(slice_ms):
                if stoppable and self._interrupted():
                    raise KeyboardInterrupt
                if limit is not None and time.monotonic() - started > limit:
                    raise self._hung(op, limit)
            reply = conn.recv()
        except (EOFError, ConnectionResetError, OSError):
            raise self._died(op) from None
        self._pending = None
        return reply

    def _answer(self, op: str, stoppable: bool = True):
        reply = self._receive(op, stoppable)
        if reply[0] == "ok":
            return reply[1]
        _, kind, message, fatal = reply
        if kind == "terminated":
            raise UnitTerminated(message, fatal)
        if kind == "network":
            raise NetworkError(message)
        if kind == "fmi":
            self.fatal = self.fatal or fatal
            raise FmiCallError(message, fatal=fatal)
        raise FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): {op} failed "
                           f"in its process: {message}", fatal=False)

    def _call(self, op: str) -> str:
        """``op`` in the FMI's words, for messages."""
        p = self._prefix
        return {"get": f"an {p}Get call", "set": f"an {p}Set call", "step": f"{p}DoStep",
                "instantiate": f"{p}Instantiate", "set_parameters": "setting its parameters",
                "enter_initialization": f"{p}EnterInitializationMode",
                "exit_initialization": f"{p}ExitInitializationMode",
                "close": f"{p}Terminate and {p}FreeInstance"}.get(op, op)

    def _hung(self, op: str, limit: float) -> FmiCallError:
        """The error of a child that did not answer ``op`` within ``limit`` s; the
        child is killed."""
        self.fatal = True
        self._end_child()
        when = "" if self._t is None else f" at t = {fmt_time(self._t)} s"
        what = ("the limit of" if op in _STARTING or op == "close" else
                "the per-step limit (--step-timeout) of")
        return FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): "
                            f"{self._call(op)}{when} took longer than {what} {limit:g} s; "
                            "its process was killed (run with --isolate, so only "
                            "that process ended)", fatal=True)

    def _died(self, op: str) -> FmiCallError:
        self.fatal = True
        try:
            code = self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        if code is None:
            how = "stopped answering"
        elif code < 0:
            try:
                how = f"was killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"was killed by signal {-code}"
        else:
            how = f"exited with code {code}"
        when = "" if self._t is None else f" at t = {fmt_time(self._t)} s"
        return FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): the FMU's "
                            f"process {how} during {self._call(op)}{when} (run with "
                            "--isolate, so only that process ended)", fatal=True)

    def _end_child(self) -> None:
        """Kill the child if it still runs, and wait for it."""
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()
        self._pending = None

    # -- the unit's interface --------------------------------------------------------------
    def instantiate(self, start: float, stop: float) -> None:
        self._t = start
        self._ask("instantiate", (start, stop))

    def set_parameters(self, values: Dict[str, object]) -> None:
        self._ask("set_parameters", (values,))

    def enter_initialization(self) -> None:
        self._ask("enter_initialization", ())

    def exit_initialization(self) -> None:
        self._ask("exit_initialization", ())

    def _exchange(self, op: str, args):
        """One call of the loop: its reply, a failure raised as the child's error."""
        try:
            self._conn.send((op, args))
        except (BrokenPipeError, ConnectionResetError, OSError):
            raise self._died(op) from None
        reply = self._receive(op)
        if reply[0] != "ok":
            _, kind, message, fatal = reply
            self.fatal = self.fatal or fatal
            raise FmiCallError(message, fatal=fatal)
        return reply[1]

    def reader(self, kind: str, names: Sequence[str], out=None):
        k = self._ask("reader", (kind, list(names)))
        buf = ((ctypes.c_double * len(names)).from_buffer(out) if out is not None
               else (CTYPES[kind] * len(names))())
        exchange = self._exchange

        def get():
            status, values = exchange("get", k)
            buf[:] = values
            return status
        return get, buf

    def writer(self, kind: str, names: Sequence[str], table=None):
        k = self._ask("writer", (kind, list(names), table))
        buf = (CTYPES[kind] * len(names))()
        exchange = self._exchange

        def set_():
            return exchange("set", (k, list(buf)))
        return set_, buf

    def stepper(self):
        self._ask("stepper", ())
        exchange = self._exchange

        def step(t, h, flag=1):
            self._t = t
            status = exchange("step", (t, h, flag))
            if status <= Status.WARNING:
                self._t = t + h
            return status
        return step

    def call_name(self, call: Call) -> str:
        if call == Call.DO_STEP:
            return f"{self._prefix}DoStep"
        return self._ask("call_name", (call,))

    def fail(self, call: Call, status: int, t: float) -> None:
        self._t = t
        self._ask("fail", (call, status, t))

    def close(self) -> None:
        """Free the FMU in its process and let it exit, within ``CLOSE_TIMEOUT_S``; a
        child that is dead, fatal or still busy with a call is killed instead."""
        try:
            if self._proc.poll() is None and not self.fatal and self._pending is None:
                try:
                    self._conn.send(("close", ()))
                    self._answer("close", stoppable=False)
                except (FmiCallError, NetworkError, OSError):
                    pass
        finally:
            self._conn.close()
            try:
                if self._pending is None:
                    self._proc.wait(timeout=CLOSE_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                pass
            finally:
                self._end_child()
                if self._lifeline is not None:
                    os.close(self._lifeline)
                    self._lifeline = None


def _main(argv) -> None:
    fd, lifeline, name, path, shown = argv
    _watch_parent(int(lifeline))
    _serve(Connection(int(fd)), name, path, shown)


if __name__ == "__main__":
    _main(sys.argv[1:])
