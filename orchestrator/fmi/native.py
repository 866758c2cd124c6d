"""The one module that binds an FMU's shared library beyond fmpy's public API.

fmpy loads the library (``FMU2Slave``, ``FMU3Slave``), gives its FMI functions their
argument and result types (``slave.dll.fmi2GetReal``: a ctypes function, called on
preallocated arrays with no wrapper of ours or of fmpy's around it) and frees it
(``freeLibrary``). Two things the master needs it does not offer; they are done here
and nowhere else:

1. **Calls that keep the GIL.** fmpy's library is a ``ctypes.CDLL``: every call lets
   the GIL go and takes it back, which costs a thread switch whenever another Python
   thread waits for it (a Dask worker's own threads: 1.4 us a call, a third of a
   study's FMU run). fmpy's wrappers (``getReal(vr)``; its method ``fmi2GetReal``)
   build a list, or check and log every call, which the hot loop cannot afford
   either. ``Library.hot(name)`` is fmpy's typed function through a
   ``ctypes.PyDLL`` handle of the same file, which keeps the GIL. dlopen counts its
   handles, so this one keeps the library loaded after fmpy's ``freeLibrary``, for
   the life of the process: a pythonfmu library is never unloaded under a running
   interpreter (pythonfmu3 0.3.4's, unloaded after use, corrupts the heap:
   "corrupted double-linked list" at exit), and ``orchestrator.exit`` ends such a
   process without finalization (``LIBRARY_LOADED``).

2. **FMI 2.0's logger.** FMI 2.0 logs through a variadic C function, whose arguments
   a ctypes callback cannot read: fmpy formats the message in a native proxy
   (``fmpy.logging.addLoggerProxy``), which keeps the Python logger it forwards to in
   ONE process-wide slot. Every other fmpy user of the process (``simulate_fmu``, an
   ``FMU2Slave`` instantiated with its own callbacks) overwrites that slot and then
   frees what it put there: an FMU of ours logging after that would call freed
   memory. ``fmi2_callbacks()`` puts our logger back into the slot and is called
   before every ``fmi2Instantiate``. FMI 3.0 logs a formatted message through one
   callback per instance (``fmi3_log_callback``): no proxy.

Every message reaches the one ``messages.FmuMessages`` of the process.

fmpy is imported inside the functions that use it: a run of plain blocks in process
never loads it (about 0.1 s of start-up).
"""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

from ..errors import NetworkError
from .check import is_fmi3
from .messages import fmu_logger

__all__ = ["Library", "LIBRARY_LOADED", "fmi2_callbacks", "fmi3_log_callback"]

#: ``[True]`` once an FMU's shared library was loaded into this process
#: (``orchestrator.exit`` ends such a process without finalization)
LIBRARY_LOADED = [False]


class Library:
    """The shared library of one FMU instance: fmpy's ``slave`` (``FMU2Slave``, or
    ``FMU3Slave`` for FMI 3.0) on the checked library path, and a handle of the same
    file whose calls keep the GIL. A failure to load is one line naming the FMU."""

    def __init__(self, md, folder: Path, lib: Path, name: str, shown) -> None:
        if is_fmi3(md):
            from fmpy.fmi3 import FMU3Slave as Slave     # loads binaries/<platform tuple>/
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        # fmpy changes the working folder while loading and does not restore it on a
        # failure: restore it here
        cwd = os.getcwd()
        LIBRARY_LOADED[0] = True
        try:
            self.slave = Slave(guid=md.guid, unzipDirectory=str(folder),
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=name, libraryPath=str(lib))
        except Exception as exc:  # noqa: BLE001 - dlopen and missing symbols alike
            text = str(exc).replace(str(folder), "<fmu>")
            raise NetworkError(f"{shown}: cannot load its shared library ({text})") from None
        finally:
            os.chdir(cwd)
        self._held = ctypes.PyDLL(str(lib))

    def fn(self, name: str):
        """fmpy's typed ctypes function ``name`` (``fmi2Instantiate`` ...)."""
        return getattr(self.slave.dll, name)

    def hot(self, name: str):
        """``fn(name)`` for the stepping loop: the same function, the GIL kept."""
        f, g = getattr(self.slave.dll, name), getattr(self._held, name)
        g.argtypes, g.restype = f.argtypes, f.restype
        return g

    def free(self) -> None:
        """Drop fmpy's handle (the library stays loaded: see the module)."""
        self.slave.freeLibrary()


class _Fmi2Callbacks:
    """One ``fmi2CallbackFunctions`` for every FMI 2.0 instance of the process."""

    def __init__(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy
        self.callbacks = fmi2CallbackFunctions()
        self.log_fn = fmi2CallbackLoggerTYPE(fmu_logger().record)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.add_proxy = addLoggerProxy

    def arm(self):
        """Route fmpy's proxy to our logger; return the pointer fmi2Instantiate takes."""
        self.callbacks.logger = self.log_fn
        self.add_proxy(ctypes.byref(self.callbacks))
        return ctypes.byref(self.callbacks)


_FMI2 = []


def fmi2_callbacks():
    """The callbacks to pass to ``fmi2Instantiate``, fmpy's proxy re-armed to our
    logger (see the module: call it right before each instantiation)."""
    if not _FMI2:
        _FMI2.append(_Fmi2Callbacks())
    return _FMI2[0].arm()


def fmi3_log_callback(instance: str):
    """The ``fmi3LogMessageCallback`` of the FMI 3.0 instance ``instance``: FMI 3.0
    does not pass the instance's name to its logger, so it is bound here. Keep it
    referenced for the instance's lifetime."""
    from fmpy.fmi3 import fmi3LogMessageCallback
    inst, record = instance.encode(), fmu_logger().record
    return fmi3LogMessageCallback(
        lambda env, status, category, message: record(env, inst, status, category, message))
