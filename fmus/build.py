"""Build FMUs of blocks with pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0); skip those
whose sources have not changed.

``build_block(ref, out_dir, fmi="2")`` builds the block ``ref`` (a built-in name such as
``"Sbsmc"``, ``path/to/file.py:Class``, ``package.module:Class`` or an entry point; see
``blocks.registry``) into ``out_dir/NAME.fmu``, ``NAME`` the class name. Its slave is
generated: a ``BlockSlave`` (FMI 2.0, ``fmus.base``) or ``BlockSlave3`` (FMI 3.0,
``fmus.base3``) subclass named ``NAME`` whose ``block_class`` is the block, so no slave
is written by hand and both versions come from the same block class.

Each FMU bundles, under ``resources/``, the slave, the packages ``blocks``, ``plant``,
``controllers`` and ``fmus`` (the slaves of its FMI version only), a user block's
module (its file, or the whole top-level package of a ``package.module`` reference),
and pythonfmu's (or pythonfmu3's) own Python part, so it runs in any FMI host that
provides a Python runtime. A digest of every bundled file, the exporter's version, the
FMI version and the FMU's name is written next to the FMU (``NAME.fmu.sha256``); a
build whose digest matches is skipped. FMI 3.0 FMUs go to folders of their own by
default (``fmi3/`` below the FMI 2.0 folder), as both versions of a block are named
``NAME.fmu``.

Nothing is written into the package: ``formation-cosim build`` writes into ``fmus/``
of the current folder (``work_out``; in the project's own clone, whose ``fmus/`` is
this package, into its git-ignored ``fmus/build/``), and a run that needs an FMU
builds it into the user's cache (``default_out``: ``$XDG_CACHE_HOME/formation-cosim``,
else ``~/.cache/formation-cosim``, one folder per copy of the package, so that two
clones of different sources never rebuild over each other's FMUs).

On Linux, where a C compiler exists (``$CC``, ``cc`` or ``gcc``), each FMU's binary
is the Python loader of ``fmus/loader`` (``docs/interop.md``, "A native host"),
compiled at build time with fmpy's FMI headers: it loads a CPython 3 shared library
when the host process has none, then pythonfmu's bridge, shipped beside it as
``libpythonfmu-export.so``, and forwards every FMI call to it. The interpreter that
builds the FMU is recorded in ``resources/formation_cosim_python.txt``. Without a
compiler the FMU is built as pythonfmu makes it, and the build says so in one line.

Builds are safe under concurrency: one build of an FMU at a time holds the file lock
``.NAME.fmu.lock`` in ``out_dir``; a second process (a concurrent first run) waits for
it, then finds the FMU up to date and uses it. The FMU and its digest are written
whole (``orchestrator.files.atomic``: a unique temporary name beside them, renamed into
place), so a reader never sees a half-written archive.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import os
import runpy
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Sequence, Tuple

import pythonfmu
from pythonfmu.builder import FmuBuilder

from blocks import BlockError, registry
from orchestrator.files.atomic import atomic_path, write_text

__all__ = ["PROJECT_ROOT", "DEFAULT_OUT", "FMI_VERSIONS", "build_fmus", "build_block",
           "build_script", "bundled_sources", "slave_source", "build_lock", "default_out",
           "work_out", "fmi_version_in", "build_network"]

log = logging.getLogger(__name__)

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def _cache_folder() -> Path:
    """The user's cache of built FMUs (XDG base directories): one folder per copy of
    the package, named after a digest of where it lives."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    key = hashlib.sha1(str(PROJECT_ROOT).encode()).hexdigest()[:10]
    return Path(base) / "formation-cosim" / f"fmus-{key}"


#: where a run builds the FMUs it needs when no folder is given
DEFAULT_OUT = _cache_folder()
_PACKAGES = ("blocks", "plant", "controllers", "fmus")
#: the FMI versions ``build_block`` exports
FMI_VERSIONS = ("2", "3")
# the files of fmus/ an FMU of each version does not need (the other version's slave)
# an exported network of either version holds every slave module of fmus/: a host
# that loads the FMI 3.0 one first (its fmus/ first on sys.path) still runs the other
_NETWORK_SLAVES = ("base.py", "base3.py", "network_slave.py", "network2.py", "network3.py")
_NOT_BUNDLED = {"2": {"build.py", "base3.py", "network_slave.py", "network2.py", "network3.py"},
                "3": {"build.py", "base.py", "network_slave.py", "network2.py", "network3.py"}}
# what an exported network (build_network) bundles of the orchestrator: the master on
# the in-process backend and the annotations a network may carry; not the CLI, the
# analysis, the studies or the engine of many runs
_NETWORK_PACKAGES = ("errors.py", "exit.py", "progress.py", "__init__.py", "fmi", "files",
                     "networks", "running", "formation")
_TAKEN = set(_PACKAGES) | {"pythonfmu", "pythonfmu3"}

# The Python loader (fmus/loader, docs/interop.md): its C sources per FMI version, the
# platform folder whose library it replaces, the name pythonfmu's bridge keeps beside
# it, and the resource that records the building interpreter (ask_python.py's answer)
LOADER_DIR = Path(__file__).resolve().parent / "loader"
_LOADER_SOURCES = {"2": ("loader.c", "fmi2.c"), "3": ("loader.c", "fmi3.c")}
_LOADER_PLATFORM = {"2": "binaries/linux64", "3": "binaries/x86_64-linux"}
LOADER_BRIDGE = "libpythonfmu-export.so"
LOADER_RECORD = "formation_cosim_python.txt"
_LOADER_TIMEOUT = 120    # [s] to compile it


def _fmi(fmi) -> str:
    fmi = str(fmi)
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi!r}: this builder exports FMI 2 and 3")
    return fmi


def default_out(fmi="2") -> Path:
    """The folder a run builds the built-in FMUs into when no folder is given: the
    user's cache (``DEFAULT_OUT``), FMI 3.0 in its ``fmi3/``."""
    return DEFAULT_OUT if _fmi(fmi) == "2" else DEFAULT_OUT / "fmi3"


def work_out(fmi="2", cwd: Optional[Path] = None) -> Path:
    """The folder ``formation-cosim build`` writes into without ``--out``: ``fmus/`` of
    the current folder (FMI 3.0: ``fmus/fmi3/``), where the user works. In the
    project's own clone, whose ``fmus/`` is this package, its git-ignored
    ``fmus/build/`` instead, so that no FMU lands beside the slaves' sources."""
    here = Path.cwd() if cwd is None else Path(cwd)
    out = here / "fmus"
    if out.resolve() == (PROJECT_ROOT / "fmus").resolve():
        out = out / "build"
    return out if _fmi(fmi) == "2" else out / "fmi3"


def bundled_sources(fmi="2") -> List[Path]:
    skip = _NOT_BUNDLED[_fmi(fmi)]
    files = []
    for pkg in _PACKAGES:
        for f in sorted((PROJECT_ROOT / pkg).glob("*.py")):
            if not (pkg == "fmus" and f.name in skip):
                files.append(f)
    return files


def slave_source(name: str, module: str, cls: str, fmi="2") -> str:
    """The text of the generated slave module of the FMU ``name``. pythonfmu3 finds the
    slave class by a regular expression on the script's lines: the FMI 3.0 class line
    names ``Fmi3Slave`` itself."""
    if _fmi(fmi) == "2":
        return (f'"""FMU slave {name}: the block {module}.{cls} behind FMI 2.0 '
                'co-simulation (generated by fmus.build)."""\n'
                "from fmus.base import BlockSlave, keep_module_alive\n"
                f"from {module} import {cls} as _Block\n\n\n"
                f"class {name}(BlockSlave):\n"
                "    block_class = _Block\n\n\n"
                "keep_module_alive(globals())\n")
    return (f'"""FMU slave {name}: the block {module}.{cls} behind FMI 3.0 co-simulation '
            '(generated by fmus.build)."""\n'
            "from pythonfmu3 import Fmi3Slave\n\n"
            "from fmus.base3 import BlockSlave3, keep_module_alive\n"
            f"from {module} import {cls} as _Block\n\n\n"
            f"class {name}(BlockSlave3, Fmi3Slave):\n"
            "    block_class = _Block\n\n\n"
            "keep_module_alive(globals())\n")


def _exporter(fmi: str) -> str:
    if fmi == "2":
        return f"pythonfmu {pythonfmu.__version__}"
    import pythonfmu3
    return f"FMI 3.0 pythonfmu3 {pythonfmu3.__version__}"


def _digest(name: str, files: Iterable[Tuple[str, bytes]], fmi: str = "2") -> str:
    h = hashlib.sha256()
    h.update(f"{name}\0{_exporter(fmi)}\0".encode())
    for arcname, data in files:
        h.update(arcname.encode() + b"\0" + data + b"\0")
    return h.hexdigest()


@contextlib.contextmanager
def build_lock(out_dir: Path, name: str) -> Iterator[None]:
    """Hold the exclusive lock of ``out_dir/NAME.fmu`` (waits for another holder)."""
    path = Path(out_dir) / f".{name}.fmu.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            fcntl = None
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)     # closing the descriptor releases the lock


def _plan(ref: str) -> Tuple[str, str, str, Tuple[Tuple[Path, str], ...], str]:
    """``(fmu name, module, class, user files, slave module)`` of the block ``ref``."""
    if registry.is_builtin(ref):
        module, _, cls = registry.entry(ref).target.partition(":")
        return ref, module, cls, (), f"fcosim_slave_{ref}"
    cls = registry.resolve(ref)              # refuses a class that breaks the protocol
    src = registry.source_of(ref)
    top = src.module.split(".")[0]
    if top in _TAKEN:
        raise BlockError(f"{ref}: the module name {top!r} is taken by this project inside "
                         "the FMU; rename the file or package")
    # the slave's module name is unique per block source, so that two user blocks of
    # the same class name stay apart in one process
    key = hashlib.sha1(f"{src.module}:{src.cls}:{[str(p) for p, _ in src.files]}".encode())
    return cls.__name__, src.module, src.cls, src.files, \
        f"fcosim_slave_{cls.__name__}_{key.hexdigest()[:8]}"


def _user_dir(ref: str, fmi: str = "2") -> Path:
    """The default folder of a user block's FMU: one per reference, so two classes of
    the same name in different files do not overwrite each other."""
    key = hashlib.sha1(str(Path(ref.rpartition(":")[0]).expanduser().resolve()
                           if ref.rpartition(":")[0].lower().endswith(".py") else ref)
                       .encode()).hexdigest()[:12]
    return default_out(fmi) / "user" / key


def _source_text(ref: str) -> str:
    """Where the block ``ref`` comes from, for a message: the built-in's name, the
    user block's file (resolved) or module, and its class."""
    if registry.is_builtin(ref):
        return f"the built-in block {ref}"
    src = registry.source_of(ref)
    if ref.rpartition(":")[0].lower().endswith(".py"):
        return f"{src.files[0][0]}:{src.cls}"
    return f"{src.module}:{src.cls}"


def _claim_name(out_dir: Path, name: str, ref: str, fmi: str) -> str:
    """Refuse, naming both sources, to build the block ``ref`` into ``out_dir/NAME.fmu``
    when that name belongs to another source: a built-in block (a user class named
    ``Sbsmc`` would replace it in every folder the built-ins are built into, and a run
    would build the built-in back over it), or another user block already built there
    (three files defining ``PFollower`` would overwrite one FMU in turn). The source
    of each FMU is kept beside it (``NAME.fmu.source``); returns this one's."""
    mine = _source_text(ref)
    target = out_dir / f"{name}.fmu"
    if (not registry.is_builtin(ref) and registry.is_builtin(name)
            and out_dir.resolve() != _user_dir(ref, fmi).resolve()):
        raise BlockError(f"{ref}: its FMU {target} would take the name of {_source_text(name)} "
                         f"({registry.entry(name).target}); rename the class, or build it "
                         "into a folder of its own (--out)")
    record = out_dir / f"{name}.fmu.source"
    if target.is_file() and record.is_file():
        theirs = record.read_text(encoding="utf-8").strip()
        if theirs != mine:
            raise BlockError(f"{ref}: {target} is the FMU of {theirs}, not of {mine}; two "
                             "blocks of one name cannot share a folder: rename the class, "
                             f"choose another --out or remove {target} first")
    return mine


def build_block(ref: str, out_dir: Optional[Path] = None, force: bool = False,
                fmi="2") -> Path:
    """The FMU of the block ``ref``, built into ``out_dir`` unless it is up to date.

    ``fmi`` is ``"2"`` (FMI 2.0, pythonfmu) or ``"3"`` (FMI 3.0, pythonfmu3).
    ``out_dir`` defaults to the user's cache (``default_out``) for a built-in, and to
    a folder of its own under ``user/`` there for a user block. A user
    class that breaks the block protocol is refused with ``BlockError`` (one line
    saying what to fix)."""
    fmi = _fmi(fmi)
    name, module, cls, user_files, slave_module = _plan(ref)
    if fmi == "3":
        # both versions' slaves of a block are imported by name in one process when a
        # network mixes them: their module names differ
        slave_module = slave_module.replace("fcosim_slave_", "fcosim_slave3_", 1)
    if out_dir is None:
        out_dir = default_out(fmi) if registry.is_builtin(ref) else _user_dir(ref, fmi)
    out_dir = Path(out_dir)
    source = _claim_name(out_dir, name, ref, fmi)      # before any folder is made
    out_dir.mkdir(parents=True, exist_ok=True)
    script = f"{slave_module}.py"
    text = slave_source(name, module, cls, fmi)
    sources = bundled_sources(fmi)
    contents = [(str(f.relative_to(PROJECT_ROOT)), f.read_bytes()) for f in sources]
    contents += [(arc, p.read_bytes()) for p, arc in user_files]
    contents.append((script, text.encode()))
    loader = _loader_key(fmi)
    if loader is not None:
        contents.append(("fmus/loader", loader))
    digest = _digest(name, contents, fmi)
    target = out_dir / f"{name}.fmu"
    stamp = out_dir / f"{name}.fmu.sha256"
    with build_lock(out_dir, name):
        if (not force and target.is_file() and stamp.is_file()
                and stamp.read_text().strip() == digest):
            log.info("%s is up to date", target)
            return target
        with tempfile.TemporaryDirectory(prefix="fcosim_slave_") as tmp:
            slave = Path(tmp) / script
            slave.write_text(text, encoding="utf-8")
            build_script(slave, target, sources, user_files, fmi=fmi)
        write_text(stamp, digest + "\n")
        write_text(out_dir / f"{name}.fmu.source", source + "\n")
    log.info("built %s", target)
    return target


def fmi_version_in(out_dir: Optional[Path], ref: str) -> str:
    """The FMI version (``"2"`` or ``"3"``) of the FMU of the block ``ref`` already in
    ``out_dir``, so that a folder built with ``--fmi 3`` stays FMI 3.0 when a run
    rebuilds into it; ``"2"`` when there is none (or no folder)."""
    import re
    import zipfile
    if out_dir is None:
        return "2"
    target = Path(out_dir) / f"{_plan(ref)[0]}.fmu"
    try:
        with zipfile.ZipFile(target) as z:
            head = z.read("modelDescription.xml")[:4096].decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return "2"
    m = re.search(r'fmiVersion\s*=\s*"3\.', head)
    return "3" if m else "2"


def build_fmus(out_dir: Optional[Path] = None, names: Optional[Iterable[str]] = None,
               force: bool = False, fmi="2") -> Dict[str, Path]:
    """Build the built-in FMUs named in ``names`` (default: every built-in block) into
    ``out_dir``, of FMI version ``fmi``. Returns ``{name: path}``. Unchanged ones are
    not rebuilt unless ``force``."""
    names = list(names) if names is not None else registry.builtin_names()
    unknown = [n for n in names if not registry.is_builtin(n)]
    if unknown:
        raise ValueError(f"unknown FMU {unknown[0]!r}; the built-in FMUs are "
                         f"{', '.join(registry.builtin_names())}")
    return {n: build_block(n, out_dir, force, fmi) for n in names}


def build_network(name: str, spec: str, target: Path, fmi="2") -> Path:
    """Build the FMU ``target`` of a whole network, FMI 2.0 (``fmi="2"``) or 3.0: the
    slave ``name``, a ``fmus.network2.NetworkSlave`` (``network3.NetworkSlave3``)
    holding ``spec`` (the JSON text of
    ``orchestrator.running.export_fmu.export_plan``), with the packages of a block's
    FMU and the part of the orchestrator that runs a network (``_NETWORK_PACKAGES``)."""
    fmi = _fmi(fmi)
    base, module = (("NetworkSlave", "network2") if fmi == "2"
                    else ("NetworkSlave3, Fmi3Slave", "network3"))
    text = (f'"""FMU slave {name}: a network as one FMI {fmi}.0 co-simulation FMU '
            '(generated by fmus.build.build_network)."""\n'
            "import json\n\n"
            + ("from pythonfmu3 import Fmi3Slave\n\n" if fmi == "3" else "")
            + f"from fmus.{module} import {base.split(',')[0]}, keep_module_alive\n"
            "from orchestrator.running.export_fmu import NetworkSession\n\n\n"
            f"class {name}({base}):\n"
            f"    spec = json.loads({spec!r})\n"
            "    session = NetworkSession\n\n\n"
            "keep_module_alive(globals())\n")
    root = PROJECT_ROOT / "orchestrator"
    extra = []
    for part in _NETWORK_PACKAGES:
        files = [root / part] if part.endswith(".py") else sorted((root / part).rglob("*.py"))
        extra += [(f, str(f.relative_to(PROJECT_ROOT))) for f in files]
    sources = [*bundled_sources(fmi), *(PROJECT_ROOT / "fmus" / f for f in _NETWORK_SLAVES
                                         if f not in {p.name for p in bundled_sources(fmi)})]
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="fcosim_network_") as tmp:
        slave = Path(tmp) / f"fcosim_network{fmi}_{name}.py"
        slave.write_text(text, encoding="utf-8")
        running = sys.modules.get("orchestrator")     # build_script forgets the tops
        try:
            return build_script(slave, Path(target), sources, extra, fmi=fmi)
        finally:
            if running is not None:
                sys.modules["orchestrator"] = running


def build_script(script: Path, target: Path, sources: Optional[List[Path]] = None,
                 extra: Sequence[Tuple[Path, str]] = (), fmi="2") -> Path:
    """Build the slave module ``script`` into the FMU ``target``, bundling the project's
    packages (``blocks``, ``plant``, ``controllers``, ``fmus``) and the ``extra`` files
    (path, name inside ``resources/``), with pythonfmu (``fmi="2"``) or pythonfmu3
    (``fmi="3"``). The tests build their faulty FMUs with it."""
    fmi = _fmi(fmi)
    script, target = Path(script), Path(target)
    module = script.stem
    sources = bundled_sources(fmi) if sources is None else sources
    with tempfile.TemporaryDirectory(prefix="fcosim_build_") as tmp:
        stage = Path(tmp)
        for f in sources:
            dest = stage / f.relative_to(PROJECT_ROOT)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
        tops = set()
        for f, arcname in extra:
            dest = stage / arcname
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
            tops.add(Path(arcname).parts[0])
        staged = stage / script.name
        shutil.copy2(script, staged)
        project = [stage / p for p in (*_PACKAGES, *sorted(tops))]
        try:
            # built in the stage, then written whole onto the target (orchestrator.files)
            built = _build(fmi, staged, stage / "fmu_out", project)
            with atomic_path(target) as tmp:
                shutil.copyfile(built, tmp)
        finally:
            # pythonfmu imports the script as a top-level module; forget it (and the
            # user's module) so a later build in this process sees the new stage.
            for mod in [module, *(Path(t).stem for t in tops)]:
                sys.modules.pop(mod, None)
            if str(stage) in sys.path:
                sys.path.remove(str(stage))
    return target


def _build(fmi: str, staged: Path, out: Path, project: List[Path]) -> Path:
    """Build the slave module ``staged`` with pythonfmu (``fmi="2"``) or pythonfmu3
    into the fresh folder ``out``; the FMU's path (each names it after its model)."""
    out.mkdir()
    if fmi == "2":
        built = Path(FmuBuilder.build_FMU(staged, dest=out, project_files=project))
    else:
        from pythonfmu3.builder import FmuBuilder as Fmu3Builder
        built = Path(Fmu3Builder.build_FMU(staged, dest=out, project_files=project))
    cc, record, why = _loader_plan(fmi)
    if cc is None:
        _say_no_loader(fmi, why)
    else:
        _install_loader(built, fmi, _compiled_loader(fmi, cc), record)
    return built


def _compiler() -> Optional[str]:
    cc = os.environ.get("CC")
    return shutil.which(cc) if cc else (shutil.which("cc") or shutil.which("gcc"))


@functools.lru_cache(maxsize=None)
def _loader_plan(fmi: str) -> Tuple[Optional[str], str, str]:
    """How FMUs of FMI version ``fmi`` get their Python loader: ``(compiler, record,
    why)``. ``record`` is ``ask_python.py``'s answer for this interpreter; ``compiler``
    is None, and ``why`` says why, where the loader is not built."""
    if not sys.platform.startswith("linux"):
        return None, "", f"the loader is built on Linux only, not {sys.platform}"
    cc = _compiler()
    if cc is None:
        return None, "", "no C compiler ($CC, cc or gcc)"
    ask = runpy.run_path(str(LOADER_DIR / "ask_python.py"), run_name="ask_python")
    return cc, ask["answer"](), ""


def _loader_key(fmi: str) -> Optional[bytes]:
    """What the FMU's loader is made of, for the build's digest (None: no loader)."""
    cc, record, _ = _loader_plan(fmi)
    if cc is None:
        return None
    files = ("ask_python.py", "loader.h", *_LOADER_SOURCES[fmi])
    return b"\0".join([cc.encode(), record.encode(),
                       *((LOADER_DIR / f).read_bytes() for f in files)])


@functools.lru_cache(maxsize=None)
def _compiled_loader(fmi: str, cc: str) -> bytes:
    """The loader for FMI version ``fmi``, compiled by ``cc`` with fmpy's FMI headers;
    a compiler that fails is refused in one line (``CC=none`` builds without it)."""
    import fmpy
    ask = (LOADER_DIR / "ask_python.py").read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="fcosim_loader_") as tmp:
        lib = Path(tmp) / "loader.so"
        command = [cc, "-std=c99", "-O2", "-Wall", "-shared", "-fPIC", "-fvisibility=hidden",
                   f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                   f"-DFCOSIM_RECORD={json.dumps(LOADER_RECORD)}",
                   f"-DFCOSIM_BRIDGE={json.dumps(LOADER_BRIDGE)}",
                   f"-DFCOSIM_ASK_PYTHON={json.dumps(ask)}",
                   *(str(LOADER_DIR / f) for f in _LOADER_SOURCES[fmi]),
                   "-o", str(lib), "-ldl", "-lpthread"]
        try:
            done = subprocess.run(command, capture_output=True, text=True,
                                  timeout=_LOADER_TIMEOUT)
            problem = None if done.returncode == 0 else \
                (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[0]
        except (OSError, subprocess.SubprocessError) as exc:
            problem = str(exc)
        if problem is not None:
            raise BlockError(f"{cc} cannot compile the FMUs' Python loader (fmus/loader): "
                             f"{problem}; fix the compiler, or build without the loader "
                             "with CC=none")
        return lib.read_bytes()


@functools.lru_cache(maxsize=None)
def _say_no_loader(fmi: str, why: str) -> None:
    log.warning("FMI %s FMUs are built without their Python loader (%s): a native host "
                "must preload libpython, see docs/interop.md",
                "3.0" if fmi == "3" else "2.0", why)


def _install_loader(fmu: Path, fmi: str, library: bytes, record: str) -> None:
    """Make the loader the binary of the FMU ``fmu`` (rewritten in place): pythonfmu's
    bridge moves beside it as ``LOADER_BRIDGE`` and the record goes to ``resources/``."""
    folder = _LOADER_PLATFORM[fmi]
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    binaries = [info.filename for info, _ in members
                if info.filename.startswith(folder + "/") and info.filename.endswith(".so")]
    if len(binaries) != 1:
        raise RuntimeError(f"{fmu.name}: expected one library in {folder}/, found "
                           f"{binaries}; pythonfmu's layout changed")
    rebuilt = fmu.with_name(fmu.name + ".loader")
    with zipfile.ZipFile(rebuilt, "w") as z:
        for info, data in members:
            if info.filename == binaries[0]:
                z.writestr(info, library)
                bridge = zipfile.ZipInfo(f"{folder}/{LOADER_BRIDGE}", info.date_time)
                bridge.compress_type, bridge.external_attr = (info.compress_type,
                                                              info.external_attr)
                z.writestr(bridge, data)
            else:
                z.writestr(info, data)
        z.writestr(f"resources/{LOADER_RECORD}", record)
    os.replace(rebuilt, fmu)
