"""Co-simulation units: one running instance of a block, through FMI or in-process.

``FmuUnit`` drives any FMI 2.0 co-simulation FMU with fmpy's raw ``fmi2*`` functions
(``FMU2Slave.dll.fmi2GetReal`` ...: the ctypes functions fmpy has given argument
types) on preallocated ctypes arrays; ``Fmu3Unit`` does the same for FMI 3.0
co-simulation FMUs on fmpy's ``FMU3Slave`` (``fmi3GetFloat64``, ``fmi3DoStep`` ...),
and ``FmuUnit(name, path, cache)`` is one when the model description says
``fmiVersion="3.0"``. ``InProcessUnit`` drives a plain-Python block with the same
calls. Both offer the same small interface, so the master cannot tell
them apart: ``reader(type, names, out)`` and ``writer(type, names)`` return a call
without arguments that returns the FMI status, plus the buffer it reads or fills;
``stepper()`` returns ``step(t, h, flag)``.
"""
from __future__ import annotations

import ast
import collections
import ctypes
import logging
import math
import operator
import os
import re
import tempfile
from functools import partial
from pathlib import Path
from typing import Callable, Deque, Dict, List, Optional, Sequence, Tuple

import numpy as np

from blocks import BlockError, registry

from ..errors import NetworkError, SimulationError, fmt_time
from . import archive
from .archive import open_archive, read_zip_member, safe_extract, split_member
from .check import check_fmu, is_fmi3, library_member
from .model import (Interface, Status, Variable, interface_from_block,
                    interface_from_model_description)

__all__ = ["Interface", "FmuUnit", "Fmu3Unit", "InProcessUnit", "BUILTIN_BLOCKS", "interface_of",
           "resolve_fmu", "FmuCache", "FmiCallError", "LOG_TAIL", "fmu_messages",
           "fmu_logger"]

log = logging.getLogger(__name__)


def _builtin_blocks():
    return {n: registry.get(n) for n in registry.builtin_names()}


BUILTIN_BLOCKS = _builtin_blocks()


def resolve_fmu(fmu: str, fmu_dir: Optional[Path], where: str,
                cache: Optional["FmuCache"] = None, base: Optional[Path] = None) -> Path:
    """The FMU file of a block reference: a block (``"Sbsmc"``, built into ``fmu_dir``
    when needed, in the FMI version of the block's FMU already there, else FMI 2.0), a
    path to an ``.fmu`` (relative to ``base``, the network file's folder), or an FMU
    inside an SSP archive (``"net.ssp!resources/Sbsmc.fmu"``, extracted into
    ``cache``)."""
    key = (fmu, None if fmu_dir is None else str(fmu_dir), None if base is None else str(base))
    if cache is not None and key in cache.resolved:
        return cache.resolved[key]
    path = _resolve(fmu, fmu_dir, where, cache, base)
    if cache is not None:
        cache.resolved[key] = path
    return path


def _resolve(fmu, fmu_dir, where, cache, base) -> Path:
    inside = split_member(fmu)
    if inside is not None:
        if cache is None:
            raise NetworkError(f"{where}: {fmu!r} is inside an SSP archive; it needs a "
                               "cache folder to be extracted into")
        return cache.member_file(*inside, where=where)
    if registry.is_block_ref(fmu):
        from fmus.build import build_block, fmi_version_in
        try:
            # a folder of FMI 3.0 FMUs (build --fmi 3 --out DIR) stays FMI 3.0
            return Path(build_block(fmu, fmu_dir, fmi=fmi_version_in(fmu_dir, fmu)))
        except BlockError as exc:
            raise NetworkError(f"{where}: {exc}") from None
    path = Path(fmu)
    if base is not None and not path.is_absolute():
        path = Path(base) / path
    if not path.is_file():
        resolved = "" if str(path) == fmu else f" (resolved as {path})"
        known = ", ".join(BUILTIN_BLOCKS)
        raise NetworkError(f"{where}: unknown FMU {fmu!r}: no such file{resolved}. Use a "
                           f"built-in block ({known}) or the path to an .fmu file (in a network "
                           "file: relative to its folder)")
    return path


class FmuCache:
    """Checked model descriptions and extracted folders, one per FMU file, in one
    temporary folder removed by ``close()``. Every FMU goes through ``check_fmu``."""

    def __init__(self) -> None:
        # the process id in the name: a later run removes the folders of a run that
        # was killed before it could (running.store.remove_stale_temp_dirs)
        self.root = Path(tempfile.mkdtemp(prefix=f"fcosim_fmus_{os.getpid()}_"))
        self._md: Dict[Path, object] = {}
        self._dir: Dict[Path, Path] = {}
        self._members: Dict[Tuple[Path, str], Path] = {}
        self.shown: Dict[Path, str] = {}
        #: block reference -> FMU file, resolved once per run
        self.resolved: Dict[tuple, Path] = {}

    def model_description(self, path: Path, shown=None):
        """The checked model description of the FMU ``path`` (``shown`` in messages:
        the path as the user wrote it)."""
        key = Path(path).resolve()
        if key not in self._md:
            from fmpy import read_model_description
            shown = self.shown.setdefault(key, str(shown if shown is not None else path))
            self._md[key] = check_fmu(
                key, shown, lambda p: read_model_description(str(p), validate=False))
        return self._md[key]

    def unzip_dir(self, path: Path) -> Path:
        key = Path(path).resolve()
        if key not in self._dir:
            target = safe_extract(key, self.root / f"{len(self._dir)}_{key.stem}",
                                  self.shown.get(key, str(path)))
            # FMI 2.0 does not require resources/; give fmi2Instantiate a folder that
            # exists (FMUs that need their resources are refused by check_fmu)
            (target / "resources").mkdir(exist_ok=True)
            self._dir[key] = target
        return self._dir[key]

    def library(self, path: Path) -> Tuple[Path, Path]:
        """``(unzip folder, shared library)``, the library proven inside the folder."""
        md = self.model_description(path)
        folder = self.unzip_dir(path)
        lib = (folder / library_member(md.coSimulation.modelIdentifier,
                                       self.shown.get(Path(path).resolve(), path),
                                       is_fmi3(md))).resolve()
        if folder not in lib.parents:
            raise NetworkError(f"{path}: the shared library {lib} is outside the FMU")
        return folder, lib

    def member_file(self, archive_path: Path, member: str, where: str) -> Path:
        """Extract one FMU of an SSP archive (once) and return its path."""
        key = (Path(archive_path).resolve(), member)
        if key not in self._members:
            with open_archive(Path(archive_path)) as z:
                data = read_zip_member(z, archive_path, member, archive.MAX_MEMBER_BYTES, where)
            target = self.root / f"ssp{len(self._members)}" / Path(member).name
            target.parent.mkdir(parents=True)
            target.write_bytes(data)
            self._members[key] = target
            self.shown[target.resolve()] = f"{archive_path}!{member}"
        return self._members[key]

    def close(self) -> None:
        import shutil
        shutil.rmtree(self.root, ignore_errors=True)


class FmiCallError(SimulationError):
    def __init__(self, message: str, fatal: bool) -> None:
        super().__init__(message)
        self.fatal = fatal


_PY_EXC = re.compile(r"^Fatal py exception encountered: \[[^\]]*\][^\n]*\n(\w+)\((.*)\)$", re.S)
#: messages kept per instance (the newest); older ones are only logged
LOG_TAIL = 200


class _Logger:
    """One fmi2CallbackFunctions for every FMU instance; keeps the newest ``LOG_TAIL``
    messages per instance (an FMU that logs at every step does not fill the memory)."""

    def __init__(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        self.messages: Dict[str, Deque[Tuple[int, str]]] = {}
        #: where every message also goes (``running.job``: the output folder's log)
        self.sink: Optional[Callable[[str], None]] = None
        self.callbacks = fmi2CallbackFunctions()
        self._log_fn = fmi2CallbackLoggerTYPE(self.record)
        self.callbacks.logger = self._log_fn
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy
        self._add_proxy = addLoggerProxy
        self.arm()

    def arm(self) -> None:
        """Route fmpy's message-formatting proxy to this logger. The proxy keeps the
        Python logger it calls in one process-wide slot, which every other fmpy user
        (``simulate_fmu``, ``FMU2Slave`` with its own callbacks) overwrites and then
        frees: an FMU logging after that would call freed memory. Re-armed before
        every fmi2Instantiate (``FmuUnit.instantiate``)."""
        self.callbacks.logger = self._log_fn
        self._add_proxy(ctypes.byref(self.callbacks))

    def record(self, env, name, status, category, message) -> None:
        """Keep one message (fmpy's proxy calls this with the message formatted)."""
        inst = name.decode("utf-8", "replace") if name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        tail = self.messages.get(inst)
        if tail is None:
            tail = self.messages[inst] = collections.deque(maxlen=LOG_TAIL)
        tail.append((status, text))
        if self.sink is not None:
            self.sink(f"[{Status.label(status)}] {inst}: {text}\n")
        # discard and worse become the error the master raises: log them quietly
        level = logging.WARNING if status == Status.WARNING else logging.DEBUG
        log.log(level, "[%s] %s: %s", Status.label(status), inst, text)

    def forget(self, inst: str) -> None:
        self.messages.pop(inst, None)

    def last_problem(self, inst: str) -> str:
        """The newest discard/error/fatal message of ``inst``, without pythonfmu's
        wrapping (``Fatal py exception encountered: [call] ...\nError('text')``)."""
        for status, text in reversed(self.messages.get(inst, ())):
            if status >= Status.DISCARD:
                m = _PY_EXC.match(text.strip())
                if m:
                    try:
                        return f"{m.group(1)}: {ast.literal_eval(m.group(2))}"
                    except (ValueError, SyntaxError):
                        return text.strip()
                return text.strip()
        return ""


_LOGGER: Optional[_Logger] = None


def fmu_messages(instance: str) -> List[Tuple[int, str]]:
    """The newest messages (at most ``LOG_TAIL``) an FMU instance logged: (status, text)."""
    return list(_logger().messages.get(instance, ()))


def fmu_logger() -> "_Logger":
    """The one logger every FMU instance logs through."""
    return _logger()


def _logger() -> _Logger:
    global _LOGGER
    if _LOGGER is None:
        _LOGGER = _Logger()
    return _LOGGER


#: the ctypes type of each FMI 2.0 variable type (Enumeration goes as Integer)
CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
          "String": ctypes.c_char_p}


#: ``[True]`` once an FMU's shared library was loaded into this process
#: (``orchestrator.exit`` ends such a process without finalization)
LIBRARY_LOADED = [False]


def _load_slave(md, folder: Path, lib: Path, name: str, shown):
    """fmpy's FMU2Slave (FMU3Slave for FMI 3.0) on the checked library path; its
    failures as one line. fmpy changes the working folder while loading and does not
    restore it on a failure: restore it here."""
    if is_fmi3(md):
        from fmpy.fmi3 import FMU3Slave as Slave     # loads binaries/<platform tuple>/
    else:
        from fmpy.fmi2 import FMU2Slave as Slave
    cwd = os.getcwd()
    LIBRARY_LOADED[0] = True
    try:
        return Slave(guid=md.guid, unzipDirectory=str(folder),
                     modelIdentifier=md.coSimulation.modelIdentifier,
                     instanceName=name, libraryPath=str(lib))
    except Exception as exc:  # noqa: BLE001 - dlopen and missing symbols alike
        text = str(exc).replace(str(folder), "<fmu>")
        raise NetworkError(f"{shown}: cannot load its shared library ({text})") from None
    finally:
        os.chdir(cwd)


class FmuUnit:
    """One FMU instance on fmpy's FMU2Slave; calls through the raw ctypes functions.
    ``FmuUnit(name, path, cache)`` of an FMI 3.0 FMU is an ``Fmu3Unit``."""

    def __new__(cls, name: str, path: Path, cache: FmuCache):
        if cls is FmuUnit and is_fmi3(cache.model_description(path)):
            cls = Fmu3Unit
        return super().__new__(cls)

    def __init__(self, name: str, path: Path, cache: FmuCache) -> None:
        self.name = name
        self.path = Path(path)
        md = cache.model_description(path)
        self.shown = cache.shown.get(self.path.resolve(), str(path))
        self.interface = interface_from_model_description(md)
        self._logger = _logger()
        folder, lib = cache.library(path)
        self.fmu = _load_slave(md, folder, lib, name, self.shown)
        self._dll = self.fmu.dll
        # the same library again, its functions called with the GIL held: a call
        # through fmpy's CDLL lets the GIL go and takes it back, which costs a thread
        # switch whenever another Python thread waits for it (a Dask worker's own
        # threads: 1.4 us a call, a third of a study's FMU run)
        self._held = ctypes.PyDLL(str(lib))
        self._comp = None
        self.instantiated = self.initialized = self.fatal = False

    def _fn(self, name: str):
        """The raw ctypes function (fmpy set its argument and result types)."""
        return getattr(self._dll, name)

    def _hot(self, name: str):
        """``_fn(name)`` for the stepping loop: the same function, the GIL kept."""
        f, g = getattr(self._dll, name), getattr(self._held, name)
        g.argtypes, g.restype = f.argtypes, f.restype
        return g

    def _check(self, call: str, status: int, t: Optional[float] = None) -> None:
        if status <= Status.WARNING:
            return
        if status == Status.FATAL:
            self.fatal = True
        reason = self._logger.last_problem(self.name)
        when = "" if t is None else f" at t = {fmt_time(t)} s"
        raise FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): {call} "
                           f"returned {Status.label(status)}{when}"
                           + (f": {reason}" if reason else ""),
                           fatal=status == Status.FATAL)

    def instantiate(self, start: float, stop: float) -> None:
        from fmpy.fmi2 import fmi2CoSimulation, fmi2True
        uri = Path(self.fmu.unzipDirectory, "resources").as_uri()
        self._logger.arm()
        comp = self._fn("fmi2Instantiate")(
            self.name.encode(), fmi2CoSimulation, self.fmu.guid.encode(), uri.encode(),
            ctypes.byref(self._logger.callbacks), 0, fmi2True)
        if not comp:
            reason = self._logger.last_problem(self.name)
            raise FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): "
                               "fmi2Instantiate failed" + (
                                   f": {reason}" if reason else
                                   " (a GUID that does not match its library, or the FMU "
                                   "refused to start without saying why)"), fatal=False)
        self.fmu.component = self._comp = comp
        self.instantiated = True
        self._check("fmi2SetupExperiment", self._fn("fmi2SetupExperiment")(
            comp, 0, 0.0, start, 1, stop))

    def set_parameters(self, values: Dict[str, object]) -> None:
        """Typed values (already checked by ``coerce_value``)."""
        for pname, value in values.items():
            var = self.interface.parameters[pname]
            call, buf = self.writer(var.call_type, [pname], self.interface.parameters)
            buf[0] = value.encode("utf-8") if var.type == "String" else value
            self._check(f"{self._set_name(var)}({pname} = {value!r})", call())

    def _set_name(self, var: Variable) -> str:
        return f"fmi2Set{var.call_type}"

    def enter_initialization(self) -> None:
        self._check("fmi2EnterInitializationMode",
                    self._fn("fmi2EnterInitializationMode")(self._comp))

    def exit_initialization(self) -> None:
        self._check("fmi2ExitInitializationMode",
                    self._fn("fmi2ExitInitializationMode")(self._comp))
        self.initialized = True

    # -- the hot calls ---------------------------------------------------------------
    def _vrs(self, names: Sequence[str], table: Dict[str, Variable]):
        from fmpy.fmi2 import fmi2ValueReference
        return (fmi2ValueReference * len(names))(*[table[n].vr for n in names])

    def reader(self, call_type: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        """``(get, buf)``: ``get()`` reads the outputs ``names`` (all of ``call_type``)
        into ``buf`` and returns the status. A Real ``out`` (a contiguous float64
        view) is read into directly."""
        if out is not None:
            buf = (ctypes.c_double * len(names)).from_buffer(out)
        else:
            buf = (CTYPES[call_type] * len(names))()
        fn = self._hot(f"fmi2Get{call_type}")
        return partial(fn, self._comp, self._vrs(names, self.interface.outputs),
                       len(names), buf), buf

    def writer(self, call_type: str, names: Sequence[str],
               table: Optional[Dict[str, Variable]] = None):
        """``(set, buf)``: ``set()`` sets the inputs ``names`` from ``buf``."""
        buf = (CTYPES[call_type] * len(names))()
        fn = self._hot(f"fmi2Set{call_type}")
        return partial(fn, self._comp, self._vrs(names, table or self.interface.inputs),
                       len(names), buf), buf

    def stepper(self):
        """``step(t, h, flag)`` returning the status."""
        return partial(self._hot("fmi2DoStep"), self._comp)

    def fail(self, call: str, status: int, t: float) -> None:
        self._check(call, status, t)

    def close(self) -> None:
        """Terminate and free; skipped after fmi2Fatal, when FMI 2.0 allows no call."""
        try:
            if not self.instantiated:
                return
            if self.fatal:
                log.warning("instance %r reported fmi2Fatal: not calling fmi2Terminate or "
                            "fmi2FreeInstance on it (FMI 2.0 allows no further call)",
                            self.name)
                self.instantiated = False
                return
            try:
                if self.initialized:
                    self._fn("fmi2Terminate")(self._comp)
                self._fn("fmi2FreeInstance")(self._comp)
            finally:
                self.instantiated = False
        finally:
            if not self.fatal and self.fmu is not None:
                self.fmu.freeLibrary()
                self.fmu = None
            self._logger.forget(self.name)


#: FMI 3.0 type -> the type of its fmi3Get/Set call (Enumeration travels as Int64)
_FMI3_CALL = {"Float64": "Float64", "Int32": "Int32", "Int64": "Int64",
              "Enumeration": "Int64", "Boolean": "Boolean", "String": "String"}
#: the ctypes type of the values of each fmi3Get/Set call
_CTYPE3 = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Int64": ctypes.c_int64,
           "Boolean": ctypes.c_bool, "String": ctypes.c_char_p}


def _number(text) -> Optional[float]:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) and value > 0 else None


class Fmu3Unit(FmuUnit):
    """One FMI 3.0 co-simulation instance on fmpy's FMU3Slave, behind the interface of
    ``FmuUnit``; calls through the raw ctypes functions (``fmi3GetFloat64`` ...).

    It instantiates without event mode and without early return, passes the start
    and stop time to ``fmi3EnterInitializationMode`` with the tolerance of the FMU's
    ``DefaultExperiment`` when it has one (the master has none of its own), and steps with ``fmi3DoStep``; a step that
    asks for event handling, for early return or to terminate the simulation fails the
    run with a line naming what it asked. The master's calls are named by their FMI
    2.0 kind (``fmi2GetReal``); messages name the FMI 3.0 call that failed."""

    def __init__(self, name: str, path: Path, cache: FmuCache) -> None:
        super().__init__(name, path, cache)
        from fmpy.fmi3 import fmi3LogMessageCallback
        inst, record = name.encode(), self._logger.record
        # FMI 3.0 logs through one callback per instance, the instance's name not in
        # its arguments: bind it here (kept referenced for the instance's lifetime)
        self._log_cb = fmi3LogMessageCallback(
            lambda env, status, category, message: record(env, inst, status, category,
                                                          message))
        self._start = self._stop = 0.0
        self._names: Dict[str, str] = {}     # the master's call name -> the FMI 3.0 one
        self._step_problem = ""
        # pythonfmu3 0.3.4's library, unloaded after use, corrupts the heap: about one
        # process in two that ran such FMUs then aborted at exit ("corrupted
        # double-linked list"). Its libraries stay loaded (one per extracted FMU file).
        md = cache.model_description(path)
        self._keep_loaded = (md.generationTool or "").lower().startswith("pythonfmu3")
        # the tolerance of the FMU's DefaultExperiment, when it gives one
        de = md.defaultExperiment
        self._tolerance = _number(de.tolerance) if de is not None else None

    def instantiate(self, start: float, stop: float) -> None:
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3ValueReference
        resources = str(Path(self.fmu.unzipDirectory, "resources")) + os.sep
        comp = self._fn("fmi3InstantiateCoSimulation")(
            self.name.encode(), self.fmu.guid.encode(), resources.encode(),
            False, True, False, False, (fmi3ValueReference * 0)(), 0, None,
            self._log_cb, fmi3IntermediateUpdateCallback())
        if not comp:
            reason = self._logger.last_problem(self.name)
            raise FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): "
                               "fmi3InstantiateCoSimulation failed" + (
                                   f": {reason}" if reason else
                                   " (an instantiation token that does not match its "
                                   "library, or the FMU refused to start without saying "
                                   "why)"), fatal=False)
        self.fmu.component = self._comp = comp
        self.instantiated = True
        self._start, self._stop = float(start), float(stop)

    def _set_name(self, var: Variable) -> str:
        return f"fmi3Set{_FMI3_CALL[var.fmi_type]}"

    def enter_initialization(self) -> None:
        tol = self._tolerance
        self._check("fmi3EnterInitializationMode",
                    self._fn("fmi3EnterInitializationMode")(
                        self._comp, tol is not None, tol or 0.0, self._start, True,
                        self._stop))

    def exit_initialization(self) -> None:
        self._check("fmi3ExitInitializationMode",
                    self._fn("fmi3ExitInitializationMode")(self._comp))
        self.initialized = True

    # -- the hot calls ---------------------------------------------------------------
    def _calls(self, verb: str, call_type: str, names: Sequence[str],
               table: Dict[str, Variable], out: Optional[np.ndarray]):
        """``(call, buf)`` for ``fmi3{verb}<T>`` on ``names``: one raw call when they
        share one FMI 3.0 type (always so for Real: Float64), else one per type through
        a buffer of their common kind (Int32 and Int64 behind one Integer)."""
        from fmpy.fmi3 import fmi3ValueReference
        groups: Dict[str, List[int]] = {}
        for k, n in enumerate(names):
            groups.setdefault(_FMI3_CALL[table[n].fmi_type], []).append(k)
        self._names[f"fmi2{verb}{call_type}"] = "/".join(f"fmi3{verb}{t}" for t in groups)
        comp = self._comp
        parts = []
        for typ, ks in groups.items():
            vrs = (fmi3ValueReference * len(ks))(*[table[names[k]].vr for k in ks])
            if len(groups) == 1 and out is not None:
                buf = (ctypes.c_double * len(ks)).from_buffer(out)
            else:
                buf = (_CTYPE3[typ] * len(ks))()
            parts.append((partial(self._hot(f"fmi3{verb}{typ}"), comp, vrs, len(ks), buf,
                                  len(ks)), buf, ks))
        if len(parts) == 1:
            return parts[0][0], parts[0][1]
        whole = (ctypes.c_int64 * len(names))()
        if verb == "Get":
            def call():
                worst = 0
                for fn, buf, ks in parts:
                    status = fn()
                    worst = max(worst, status)
                    for j, k in enumerate(ks):
                        whole[k] = buf[j]
                return worst
        else:
            def call():
                worst = 0
                for fn, buf, ks in parts:
                    buf[:] = [whole[k] for k in ks]
                    worst = max(worst, fn())
                return worst
        return call, whole

    def reader(self, call_type: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        """``(get, buf)`` as ``FmuUnit.reader``, through ``fmi3Get<T>``."""
        return self._calls("Get", call_type, names, self.interface.outputs, out)

    def writer(self, call_type: str, names: Sequence[str],
               table: Optional[Dict[str, Variable]] = None):
        """``(set, buf)`` as ``FmuUnit.writer``, through ``fmi3Set<T>``."""
        return self._calls("Set", call_type, names, table or self.interface.inputs, None)

    def stepper(self):
        """``step(t, h, flag)`` returning the status of ``fmi3DoStep``; a step that
        returns OK but asks for what this master does not do returns ``ERROR`` (and
        ``fail`` says what it asked)."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        fn, comp = self._hot("fmi3DoStep"), self._comp
        event, terminate, early = fmi3Boolean(), fmi3Boolean(), fmi3Boolean()
        last = fmi3Float64()
        r_event, r_terminate, r_early, r_last = (ctypes.byref(event), ctypes.byref(terminate),
                                                 ctypes.byref(early), ctypes.byref(last))

        def step(t, h, flag=1):
            status = fn(comp, t, h, flag, r_event, r_terminate, r_early, r_last)
            if status <= 1 and (event.value or terminate.value or early.value):
                self._step_problem = (
                    "it asked to terminate the simulation (terminateSimulation = true)"
                    if terminate.value else
                    "it asked for event mode (eventHandlingNeeded = true), which this "
                    "master does not provide" if event.value else
                    f"it returned early at t = {fmt_time(last.value)} s, which this master "
                    "did not allow (earlyReturnAllowed = false)")
                return Status.ERROR
            return status
        return step

    def fail(self, call: str, status: int, t: float) -> None:
        name = self._names.get(call, call.replace("fmi2", "fmi3", 1))
        if name == "fmi3DoStep" and self._step_problem:
            problem, self._step_problem = self._step_problem, ""
            raise FmiCallError(f"instance {self.name!r} ({Path(self.shown).name}): "
                               f"fmi3DoStep at t = {fmt_time(t)} s: {problem}", fatal=False)
        self._check(name, status, t)

    def close(self) -> None:
        """Terminate and free; skipped after fmi3Fatal (no further call is allowed).
        The library is unloaded, but for pythonfmu3's (see ``__init__``)."""
        try:
            if not self.instantiated:
                return
            if self.fatal:
                log.warning("instance %r reported fmi3Fatal: not calling fmi3Terminate or "
                            "fmi3FreeInstance on it", self.name)
                self.instantiated = False
                return
            try:
                if self.initialized:
                    self._fn("fmi3Terminate")(self._comp)
                self._fn("fmi3FreeInstance")(self._comp)
            finally:
                self.instantiated = False
        finally:
            if not self.fatal and self.fmu is not None:
                if not self._keep_loaded:
                    self.fmu.freeLibrary()
                self.fmu = None
            self._logger.forget(self.name)


class InProcessUnit:
    """A plain-Python block behind the same interface, no FMI (every variable Real)."""

    def __init__(self, name: str, ref: str) -> None:
        self.name = name
        self.shown = ref
        self.cls = _block_class(f"instance {name!r}", ref)
        self.interface = interface_from_block(self.cls)
        self.block = self.cls(name=name)
        self.fatal = False
        self._index = {o.name: k for k, o in enumerate(self.cls.OUTPUTS)}

    def instantiate(self, start: float, stop: float) -> None:
        self._start = start

    def set_parameters(self, values: Dict[str, float]) -> None:
        for k, v in values.items():
            self.block.set_parameter(k, v)

    def enter_initialization(self) -> None:
        try:
            self.block.initialize(self._start)
        except Exception as exc:
            raise FmiCallError(f"instance {self.name!r}: initialization failed: {exc}",
                               fatal=False) from None

    def exit_initialization(self) -> None:
        pass

    def reader(self, call_type: str, names: Sequence[str], out: Optional[np.ndarray] = None):
        buf = ((ctypes.c_double * len(names)).from_buffer(out) if out is not None
               else (ctypes.c_double * len(names))())
        idx = [self._index[n] for n in names]
        block = self.block
        if idx == list(range(len(self.cls.OUTPUTS))):
            def get():
                buf[:] = block.outputs()
                return 0
        else:
            def get():
                out_ = block.outputs()
                buf[:] = [out_[k] for k in idx]
                return 0
        return get, buf

    def writer(self, call_type: str, names: Sequence[str], table=None):
        """``(set, buf)``: ``set()`` sets the inputs ``names`` from ``buf``."""
        buf = (ctypes.c_double * len(names))()
        return self.pusher(names, buf, range(len(names))), buf

    def pusher(self, names: Sequence[str], values, cols: Sequence[int]):
        """A call that sets the inputs ``names`` to ``values[cols]`` (the master's
        array of outputs) straight away: no buffer between, and no check whether they
        changed, since setting a plain block's inputs costs less than comparing them
        (a block's outputs are a function of its state and inputs, so setting a value
        again only makes it evaluate them again)."""
        block = self.block
        names = list(names)
        cols = list(cols)
        pick = operator.itemgetter(*cols)
        if names == [i.name for i in self.cls.INPUTS]:
            set_inputs = block.set_inputs          # every input, in order: one call
            if len(cols) == 1:
                c = cols[0]

                def push():
                    set_inputs((values[c],))
                    return 0
            else:
                def push():
                    set_inputs(pick(values))
                    return 0
            return push
        invalidate = block.invalidate
        if len(cols) == 1:
            name, c = names[0], cols[0]

            def push():
                setattr(block, name, values[c])
                invalidate()
                return 0
            return push

        def push():
            for name, value in zip(names, pick(values)):
                setattr(block, name, value)
            invalidate()
            return 0
        return push

    def stepper(self):
        block, name = self.block, self.name

        def step(t, h, _flag=1):
            try:
                block.step(t, h)
            except Exception as exc:
                raise FmiCallError(f"instance {name!r}: step at t = {fmt_time(t)} s "
                                   f"failed: {exc!r}", fatal=False) from None
            return 0
        return step

    def fail(self, call: str, status: int, t: float) -> None:
        """A plain block raises rather than returning a status; a status above warning
        here came from a wrapper of its calls, and is said as an FMU's is."""
        raise FmiCallError(f"instance {self.name!r}: {call} returned "
                           f"{Status.label(status)} at t = {fmt_time(t)} s", fatal=False)

    def close(self) -> None:
        pass


def _block_class(where: str, ref: str) -> type:
    """The block class of a block reference, for in-process runs."""
    if not registry.is_block_ref(ref):
        raise NetworkError(f"{where}: the in-process backend runs blocks ({', '.join(BUILTIN_BLOCKS)}, "
                           f"file.py:Class or package.module:Class), not the FMU file {ref!r}; "
                           "use --backend fmu")
    try:
        return registry.resolve(ref)
    except BlockError as exc:
        raise NetworkError(f"{where}: {exc}") from None


def interface_of(fmu: str, fmu_dir: Optional[Path], cache: FmuCache, where: str,
                 backend: str, base: Optional[Path] = None) -> Interface:
    """The interface of the block reference ``fmu``, checked (``check_fmu``)."""
    if backend == "inprocess" and registry.is_block_ref(fmu):
        return interface_from_block(_block_class(where, fmu))
    path = resolve_fmu(fmu, fmu_dir, where, cache, base)
    shown = fmu if split_member(fmu) is None else None
    return interface_from_model_description(cache.model_description(path, shown))
