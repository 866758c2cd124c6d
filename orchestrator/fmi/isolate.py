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

The children ignore SIGINT, SIGTERM and SIGHUP: the master receives them, stops at a
step boundary and closes its children. A child whose master dies sees its pipe close
and exits.
"""
from __future__ import annotations

import ctypes
import os
import signal
import socket
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from ..errors import NetworkError, OrchestratorError, fmt_time
from .cache import FmuCache
from .check import is_fmi3
from .fmi2 import CTYPES
from .model import Status
from .unit import Call, FmiCallError, Unit, UnitTerminated
from .versions import fmu_unit

__all__ = ["IsolatedUnit", "START_TIMEOUT_S"]

#: how long a child may take to load its FMU [s]
START_TIMEOUT_S = 60.0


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
    if kind == "other":
        message += "\n" + traceback.format_exc(limit=3)
    return ("error", kind, message, bool(getattr(exc, "fatal", False)))


class IsolatedUnit(Unit):
    """An FMU instance in a child process."""

    def __init__(self, name: str, path: Path, cache: FmuCache) -> None:
        self.name, self.path = name, Path(path)
        self.shown = cache.shown_as(path)
        self.interface = cache.interface(path)
        self.fatal = False
        self._t: Optional[float] = None
        # in messages only
        self._prefix = "fmi3" if is_fmi3(cache.model_description(path)) else "fmi2"
        # a fresh interpreter (not a fork of this one, which holds FMUs and threads)
        # running this module, the project's own code first on its path
        ours, theirs = socket.socketpair()
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "orchestrator.fmi.isolate", str(theirs.fileno()), name,
             str(self.path), self.shown], pass_fds=(theirs.fileno(),), env=env,
            stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        if not self._conn.poll(START_TIMEOUT_S):
            self._proc.kill()
            raise FmiCallError(f"instance {name!r} ({Path(self.shown).name}): its process "
                               f"did not load the FMU within {START_TIMEOUT_S:g} s",
                               fatal=True)
        self._answer("loading the FMU")

    # -- messages ------------------------------------------------------------------------
    def _ask(self, op: str, args):
        try:
            self._conn.send((op, args))
        except (BrokenPipeError, ConnectionResetError, OSError):
            raise self._died(op) from None
        return self._answer(op)

    def _answer(self, op: str):
        try:
            reply = self._conn.recv()
        except (EOFError, ConnectionResetError, OSError):
            raise self._died(op) from None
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
        p = self._prefix
        call = {"get": f"an {p}Get call", "set": f"an {p}Set call",
                "step": f"{p}DoStep"}.get(op, op)
        return FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): the FMU's "
                            f"process {how} during {call}{when} (run with --isolate, so "
                            "only that process ended)", fatal=True)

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

    def reader(self, kind: str, names: Sequence[str], out=None):
        k = self._ask("reader", (kind, list(names)))
        buf = ((ctypes.c_double * len(names)).from_buffer(out) if out is not None
               else (CTYPES[kind] * len(names))())
        send, recv = self._conn.send, self._conn.recv

        def get():
            try:
                send(("get", k))
                reply = recv()
            except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
                raise self._died("get") from None
            if reply[0] != "ok":
                self._raise(reply, "get")
            status, values = reply[1]
            buf[:] = values
            return status
        return get, buf

    def writer(self, kind: str, names: Sequence[str], table=None):
        k = self._ask("writer", (kind, list(names), table))
        buf = (CTYPES[kind] * len(names))()
        send, recv = self._conn.send, self._conn.recv

        def set_():
            try:
                send(("set", (k, list(buf))))
                reply = recv()
            except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
                raise self._died("set") from None
            if reply[0] != "ok":
                self._raise(reply, "set")
            return reply[1]
        return set_, buf

    def stepper(self):
        self._ask("stepper", ())
        send, recv = self._conn.send, self._conn.recv

        def step(t, h, flag=1):
            self._t = t
            try:
                send(("step", (t, h, flag)))
                reply = recv()
            except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
                raise self._died("step") from None
            if reply[0] != "ok":
                self._raise(reply, "step")
            if reply[1] <= Status.WARNING:
                self._t = t + h
            return reply[1]
        return step

    def _raise(self, reply, op):
        _, kind, message, fatal = reply
        self.fatal = self.fatal or fatal
        raise FmiCallError(message, fatal=fatal)

    def call_name(self, call: Call) -> str:
        if call == Call.DO_STEP:
            return f"{self._prefix}DoStep"
        return self._ask("call_name", (call,))

    def fail(self, call: Call, status: int, t: float) -> None:
        self._t = t
        self._ask("fail", (call, status, t))

    def close(self) -> None:
        try:
            if self._proc.poll() is None and not self.fatal:
                try:
                    self._ask("close", ())
                except (FmiCallError, NetworkError):
                    pass
        finally:
            self._conn.close()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=5)


def _main(argv) -> None:
    fd, name, path, shown = argv
    _serve(Connection(int(fd)), name, path, shown)


if __name__ == "__main__":
    _main(sys.argv[1:])
