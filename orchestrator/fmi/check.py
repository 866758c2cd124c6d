"""The one FMU check every command runs (``run``, ``validate``, ``export-ssp``,
``info``): a zip within the limits, a modelDescription of FMI 2.0 or 3.0 with
CoSimulation, a modelIdentifier that names a file inside the FMU, the binary for this
platform present (FMI 2.0: ``binaries/linux64``, FMI 3.0: ``binaries/x86_64-linux``,
fmpy's names) and a well-formed shared library, ``resources/`` where the FMU needs it.
The GUID (FMI 3.0: instantiation token) and the library's loading are checked when an
instance is made (``Fmi2Unit``, ``Fmi3Unit``), which ``validate`` does once per FMU file.

Of FMI 3.0 this master runs what FMI 2.0 co-simulation also has: scalar variables of
the types Float64, Int32, Int64, Boolean, String and Enumeration, stepped by
``fmi3DoStep`` without event mode. It refuses, each in one line naming the feature
and the variable: clocks (they need event mode), arrays (``<Dimension>``), the other
types (Float32, the small and unsigned integers, Binary) on the variables it connects,
and FMUs with model exchange or scheduled execution only.

Each refusal is one ``NetworkError`` naming the FMU as the user wrote it.
"""
from __future__ import annotations

import re
import struct
import sys
import zipfile
from pathlib import Path
from typing import BinaryIO, Optional

from ..errors import NetworkError
from .archive import MAX_XML_BYTES, check_members, open_archive, parse_xml, read_zip_member

__all__ = ["check_fmu", "library_member", "shared_library_problem", "PLATFORM",
           "PLATFORM3", "LIBRARY_SUFFIX", "needs_resources", "is_fmi3", "FMI3_TYPES"]

_MACHINE_64 = sys.maxsize > 2 ** 32
if sys.platform.startswith("linux"):
    PLATFORM, LIBRARY_SUFFIX = ("linux64" if _MACHINE_64 else "linux32"), ".so"
elif sys.platform == "darwin":
    PLATFORM, LIBRARY_SUFFIX = "darwin64", ".dylib"
else:
    PLATFORM, LIBRARY_SUFFIX = ("win64" if _MACHINE_64 else "win32"), ".dll"


def _platform_tuple() -> str:
    """FMI 3.0's name of this platform, computed as fmpy's ``platform_tuple`` (which
    FMU3Slave loads from): ``x86_64-linux``, ``aarch64-darwin``, ``x86_64-windows``..."""
    import platform
    machine = platform.machine().lower()
    if machine in ("aarch64", "arm64"):
        arch = "aarch64"
    else:
        arch = "x86_64" if _MACHINE_64 else "x86"
    system = ("linux" if sys.platform.startswith("linux") else
              "darwin" if sys.platform == "darwin" else "windows")
    return f"{arch}-{system}"


PLATFORM3 = _platform_tuple()

#: FMI 3.0 types this master connects and sets: the FMI 2.0 type it behaves as
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Int64": "Integer",
              "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration"}

_IDENTIFIER = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*")


def is_fmi3(md) -> bool:
    return str(md.fmiVersion or "").startswith("3.")


def library_member(model_identifier: str, shown, fmi3: bool = False) -> str:
    """``binaries/<platform>/<modelIdentifier><suffix>`` (``<platform>`` FMI 3.0's
    platform tuple when ``fmi3``), refusing an identifier that is not a plain file name
    (``../../outside/lib`` would load a library from outside the extracted FMU)."""
    if (not isinstance(model_identifier, str) or not _IDENTIFIER.fullmatch(model_identifier)
            or ".." in model_identifier):
        raise NetworkError(f"{shown}: modelIdentifier {model_identifier!r} is not a plain "
                           "file name (letters, digits, _ . + -); an FMU's library must be "
                           "inside the FMU; refusing it")
    return f"binaries/{PLATFORM3 if fmi3 else PLATFORM}/{model_identifier}{LIBRARY_SUFFIX}"


def needs_resources(md) -> bool:
    """pythonfmu FMUs load their Python code from ``resources/``; without it their
    library crashes the process."""
    return "pythonfmu" in (md.generationTool or "").lower()


def shared_library_problem(fh: BinaryIO, size: int) -> Optional[str]:
    """What is wrong with a shared library, judged from its header (ELF on Linux): not
    a library of this platform, or shorter than its headers say (a truncated file
    would crash the process when loaded). None when it looks sound."""
    if not sys.platform.startswith("linux"):
        return None
    head = fh.read(64)
    if len(head) < 64 or head[:4] != b"\x7fELF":
        return "not an ELF shared library"
    if head[4] not in (1, 2) or head[5] not in (1, 2):
        return "not a well-formed ELF shared library"
    if head[4] != (2 if _MACHINE_64 else 1):
        return f"a {'32' if head[4] == 1 else '64'}-bit library on a " \
               f"{'64' if _MACHINE_64 else '32'}-bit Python"
    order = "<" if head[5] == 1 else ">"
    if head[4] == 2:
        e_type, = struct.unpack_from(order + "H", head, 16)
        phoff, shoff = struct.unpack_from(order + "QQ", head, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", head, 54)
        ph_fmt, ph_off, ph_size = order + "IIQQQQQQ", (1, 4, 5), 56
    else:
        e_type, = struct.unpack_from(order + "H", head, 16)
        phoff, shoff = struct.unpack_from(order + "II", head, 28)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", head, 42)
        ph_fmt, ph_off, ph_size = order + "IIIIIIII", (1, 1, 4), 32
    if e_type != 3:
        return "not a shared library (ELF type %d)" % e_type
    end = max(phoff + phentsize * phnum, shoff + shentsize * shnum)
    if phnum and phentsize >= ph_size:
        fh.seek(phoff)
        table = fh.read(phentsize * phnum)
        if len(table) < phentsize * phnum:
            return f"truncated: {size} bytes, its headers need more"
        for k in range(phnum):
            fields = struct.unpack_from(ph_fmt, table, k * phentsize)
            p_type = fields[0]
            if head[4] == 2:
                offset, filesz = fields[2], fields[5]
            else:
                offset, filesz = fields[1], fields[4]
            if p_type == 1:                         # PT_LOAD
                end = max(end, offset + filesz)
    if end > size:
        return f"truncated: {size} bytes, its headers say at least {end}"
    return None


def check_fmu(path: Path, shown, read_md):
    """Check the FMU file ``path`` (shown to the user as ``shown``); return fmpy's
    ``ModelDescription``. ``read_md(path)`` reads it (fmpy's reader, cached)."""
    with open_archive(path, "FMU", shown) as z:
        check_members(z, shown)
        names = set(z.namelist())
        if "modelDescription.xml" not in names:
            raise NetworkError(f"{shown}: no modelDescription.xml, so not an FMU")
        # fmpy parses with lxml, which expands entities: refuse a DTD first
        root = parse_xml(read_zip_member(z, shown, "modelDescription.xml", MAX_XML_BYTES,
                                         str(shown)), f"{shown}!modelDescription.xml")
        version = root.get("fmiVersion")
        if version not in ("2.0", "3.0"):
            raise NetworkError(f"{shown}: FMI {version}; this master runs FMI 2.0 and 3.0 "
                               "co-simulation FMUs")
        try:
            md = read_md(path)
        except NetworkError:
            raise
        except Exception as exc:   # fmpy raises several types for bad descriptions
            # a KeyError's text is only the key: name the error
            text = f"{type(exc).__name__} {exc}" if isinstance(exc, KeyError) else str(exc)
            raise NetworkError(f"{shown}: not a readable FMI {version} FMU: {text}") from None
        if md.fmiVersion not in ("2.0", "3.0"):
            raise NetworkError(f"{shown}: FMI {md.fmiVersion}; this master runs FMI 2.0 "
                               "and 3.0 co-simulation FMUs")
        if md.coSimulation is None:
            kind = ("scheduled-execution" if getattr(md, "scheduledExecution", None)
                    is not None else "model-exchange")
            raise NetworkError(f"{shown}: a {kind} FMU without co-simulation; this "
                               f"master runs FMI {md.fmiVersion} co-simulation FMUs (export "
                               "it for co-simulation)")
        if is_fmi3(md):
            problem = fmi3_problem(md)
            if problem:
                raise NetworkError(f"{shown}: {problem}")
        member = library_member(md.coSimulation.modelIdentifier, shown, is_fmi3(md))
        if member not in names:
            platforms = sorted({n.split("/")[1] for n in names
                                if n.startswith("binaries/") and n.count("/") >= 2
                                and n.split("/")[2]})
            there = (f"it has binaries for {', '.join(platforms)} only" if platforms
                     else "it has no binaries (a source-only FMU?)")
            raise NetworkError(f"{shown}: no {member} for this platform; {there}")
        info = z.getinfo(member)
        try:
            with z.open(info) as fh:
                problem = shared_library_problem(fh, info.file_size)
        except (zipfile.BadZipFile, EOFError, OSError) as exc:
            problem = f"unreadable ({exc})"
        if problem:
            raise NetworkError(f"{shown}: {member} is {problem}; refusing to load it")
        if needs_resources(md) and not any(n.startswith("resources/") for n in names):
            raise NetworkError(f"{shown}: no resources/ folder, which this "
                               f"{md.generationTool} FMU needs; rebuild the FMU")
    return md


def fmi3_problem(md) -> Optional[str]:
    """What of an FMI 3.0 co-simulation FMU this master does not run, in one sentence
    naming the feature (and the first variable that uses it); None when it runs it."""
    connected = ("input", "output", "parameter", "structuralParameter")
    for sv in md.modelVariables:
        if sv.type == "Clock" or sv.clocks:
            what = "a Clock" if sv.type == "Clock" else "clocked by another variable"
            return (f"FMI 3.0 clocks: variable {sv.name!r} is {what}; clocks need event "
                    "mode, which this master does not provide (it steps with fmi3DoStep "
                    "only); export the FMU without clocks")
        if sv.dimensions or sv.dimensionValueReferences:
            return (f"FMI 3.0 arrays: variable {sv.name!r} has <Dimension> elements; this "
                    "master connects scalar variables only")
        if sv.causality in connected and sv.type not in FMI3_TYPES:
            return (f"FMI 3.0 type {sv.type}: {sv.causality} {sv.name!r}; this master "
                    f"connects {', '.join(FMI3_TYPES)} variables")
    return None
