"""The one registry of blocks: FMU name -> block class and its role.

Every place that needs to know which blocks exist (the FMU builder, the in-process
backend, the CLI's choices, the formation's defaults, the plots' colours) asks this
module; the built-ins are listed here once, in ``BUILTIN``, as data (``"module:Class"``
strings imported when first asked for), so that ``blocks`` imports nothing of
``plant`` or ``controllers``.

A *role* says where a block sits in a formation: ``plant`` (a robot), ``controller``
(a formation controller with the shared controller interface), ``source`` (reference,
disturbance) or ``other``.

A block is named by a *block reference*, in any of these forms, wherever the project
takes a block (a network file's ``fmu``, ``--swap``, ``--controller``, ``build``,
``info``, both backends):

- a built-in name: ``"Sbsmc"``;
- a Python file and a class: ``"path/to/file.py:Class"``;
- a module and a class: ``"package.module:Class"`` (importable from ``sys.path``);
- the name of an entry point in the group ``formation_cosim.blocks`` of an installed
  package, whose value is ``"package.module:Class"``.

Every class resolved from a user reference is checked against the block protocol
(``blocks.checks``) before it is used. The classes are imported lazily, on first use,
so that ``blocks`` itself imports nothing of ``plant`` or ``controllers``.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from . import Block, BlockError
from .checks import check_block_class
from .names import did_you_mean

__all__ = ["ROLES", "BUILTIN", "ENTRY_POINT_GROUP", "PAPER_CONTROLLERS", "Entry",
           "BlockSource", "builtin_names", "is_builtin", "get", "entry", "names_with_role",
           "is_block_ref", "resolve", "declared_role", "fmu_name", "source_of",
           "controller_keys", "controller_ref"]

ROLES = ("plant", "controller", "source", "other")
ENTRY_POINT_GROUP = "formation_cosim.blocks"


@dataclass(frozen=True)
class Entry:
    """One registered block: its FMU name, ``module:Class`` and role."""

    name: str
    target: str          # "package.module:Class"
    role: str

    def load(self) -> type:
        module, _, cls = self.target.partition(":")
        return getattr(importlib.import_module(module), cls)


#: The built-in blocks, in the order the CLI and the docs list them. Adding a built-in
#: block is one line here.
BUILTIN: Dict[str, Entry] = {e.name: e for e in (
    Entry("WmrPlant", "plant.wmr:WmrPlant", "plant"),
    Entry("EightTrajectory", "controllers.reference:EightTrajectory", "source"),
    Entry("StepDisturbance", "controllers.disturbance:StepDisturbance", "source"),
    Entry("Sbsmc", "controllers.smc:Sbsmc", "controller"),
    Entry("Afsbsmc", "controllers.smc:Afsbsmc", "controller"),
    Entry("DesaiFl", "controllers.desai:DesaiFl", "controller"),
    Entry("SbsmcSat", "controllers.smc:SbsmcSat", "controller"),
    Entry("SuperTwisting", "controllers.smc:SuperTwisting", "controller"),
    Entry("WmrDynamicPlant", "plant.dynamic:WmrDynamicPlant", "plant"),
    Entry("VelocityTracker", "controllers.tracker:VelocityTracker", "other"),
    Entry("Link", "controllers.link:Link", "other"),
    Entry("InstantLink", "controllers.link:InstantLink", "other"),
    Entry("ObstacleAvoidance", "controllers.avoidance:ObstacleAvoidance", "other"),
)}

#: The two controllers of the paper itself (its Tables 2 and 3 compare these).
PAPER_CONTROLLERS = ("Sbsmc", "Afsbsmc")

_LOADED: Dict[str, type] = {}


def builtin_names() -> List[str]:
    return list(BUILTIN)


def is_builtin(name: str) -> bool:
    return name in BUILTIN


def entry(name: str) -> Optional[Entry]:
    return BUILTIN.get(name)


def get(name: str) -> type:
    """The block class of a built-in block name; ``KeyError`` for an unknown one."""
    if name not in _LOADED:
        _LOADED[name] = BUILTIN[name].load()
    return _LOADED[name]


def names_with_role(role: str) -> List[str]:
    return [n for n, e in BUILTIN.items() if e.role == role]


# -- user references -----------------------------------------------------------------

def _split(ref: str) -> Optional[Tuple[str, str, str]]:
    """``(kind, where, class)`` of a ``file.py:Class`` or ``module:Class`` reference,
    kind ``"file"`` or ``"module"``; None for anything else."""
    if not isinstance(ref, str) or ":" not in ref:
        return None
    left, _, cls = ref.rpartition(":")
    if not cls.isidentifier() or not left:
        return None
    if left.lower().endswith(".py"):
        return "file", left, cls
    if all(part.isidentifier() for part in left.split(".")):
        return "module", left, cls
    return None


def _entry_points() -> Dict[str, str]:
    from importlib.metadata import entry_points
    try:
        eps = entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # pragma: no cover - Python < 3.10 API
        eps = entry_points().get(ENTRY_POINT_GROUP, [])
    return {ep.name: ep.value for ep in eps}


def is_block_ref(ref: str) -> bool:
    """Whether ``ref`` names a block class rather than an FMU file: a built-in name,
    ``file.py:Class``, ``package.module:Class`` or an entry point's name."""
    if not isinstance(ref, str):
        return False
    if ref in BUILTIN or _split(ref) is not None:
        return True
    return ref.isidentifier() and ref in _entry_points()


@dataclass(frozen=True)
class BlockSource:
    """Where a block's code lives, for bundling it into an FMU: the module to import,
    the files to copy (path -> name inside the FMU) and the class name."""

    module: str
    files: Tuple[Tuple[Path, str], ...]
    cls: str


_USER: Dict[tuple, type] = {}


def _load_file(path_text: str, cls_name: str, ref: str) -> type:
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise BlockError(f"{ref}: no such file {str(path)!r}; give the path to the .py file "
                         "that defines the block class")
    path = path.resolve()
    stat = path.stat()
    key = ("file", str(path), stat.st_mtime_ns, stat.st_size, cls_name)
    if key in _USER:
        return _USER[key]
    module_name = f"_fcosim_user_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's code: one line
        sys.modules.pop(module_name, None)
        raise BlockError(f"{ref}: importing {path.name} failed: {type(exc).__name__}: "
                         f"{exc}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(n for n, v in vars(module).items()
                       if isinstance(v, type) and issubclass(v, Block) and v is not Block
                       and v.__module__ == module_name)
        raise BlockError(f"{ref}: {path.name} defines no class {cls_name!r}"
                         + (f"; its block classes are {', '.join(found)}" if found else ""))
    _USER[key] = cls
    return cls


def _load_module(module_name: str, cls_name: str, ref: str) -> type:
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - the user's code: one line
        raise BlockError(f"{ref}: cannot import module {module_name!r}: "
                         f"{type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise BlockError(f"{ref}: module {module_name!r} has no class {cls_name!r}")
    return cls


def _target(ref: str) -> Optional[Tuple[str, str, str]]:
    """``(kind, where, class)`` of any non-built-in reference, entry points resolved."""
    split = _split(ref)
    if split is None and isinstance(ref, str) and ref.isidentifier():
        value = _entry_points().get(ref)
        if value is not None:
            split = _split(value)
            if split is None:
                raise BlockError(f"entry point {ref!r} of group {ENTRY_POINT_GROUP} is "
                                 f"{value!r}; it must be 'package.module:Class'")
    return split


def resolve(ref: str) -> type:
    """The block class ``ref`` names (see ``is_block_ref``), checked against the block
    protocol; ``BlockError`` (one line) otherwise."""
    if ref in BUILTIN:
        return get(ref)
    split = _target(ref)
    if split is None:
        raise BlockError(f"{ref!r} is not a block reference: use a built-in block "
                         f"({', '.join(BUILTIN)}), path/to/file.py:Class, "
                         f"package.module:Class or an entry point of {ENTRY_POINT_GROUP}")
    kind, where, cls_name = split
    cls = (_load_file if kind == "file" else _load_module)(where, cls_name, ref)
    check_block_class(cls, ref)
    return cls


def fmu_name(ref: str) -> str:
    """The FMU (model identifier) name of a block reference: the class name."""
    if ref in BUILTIN:
        return ref
    split = _target(ref)
    if split is None:
        raise BlockError(f"{ref!r} is not a block reference")
    return split[2]


def source_of(ref: str) -> BlockSource:
    """What an FMU of the user block ``ref`` bundles besides the project's packages:
    the file itself (``file.py:Class``), or the whole top-level package of
    ``package.module:Class``."""
    split = _target(ref)
    if split is None or ref in BUILTIN:
        raise BlockError(f"{ref!r} is not a user block reference")
    kind, where, cls_name = split
    if kind == "file":
        path = Path(where).expanduser().resolve()
        if not path.stem.isidentifier():
            raise BlockError(f"{ref}: the file name {path.name!r} is not a Python module "
                             "name; rename it (letters, digits, underscores)")
        # one module name per file, so that two files of the same name (v1/ctrl.py,
        # v2/ctrl.py) stay apart in one process
        module = f"{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        return BlockSource(module, ((path, f"{module}.py"),), cls_name)
    module = importlib.import_module(where)
    top = where.split(".")[0]
    top_mod = importlib.import_module(top)
    if getattr(top_mod, "__path__", None):          # a package: every .py file in it
        root = Path(list(top_mod.__path__)[0])
        files = tuple((f, str(Path(top) / f.relative_to(root)))
                      for f in sorted(root.rglob("*.py")) if "__pycache__" not in f.parts)
    else:
        f = Path(module.__file__)
        files = ((f, f.name),)
    return BlockSource(where, files, cls_name)


# -- roles and what derives from them ------------------------------------------------

def declared_role(ref: str) -> Optional[str]:
    """The role a block declares: the registry's for a built-in, else the class's
    ``ROLE`` attribute if it is one of ``ROLES``; None when it declares none (the
    formation layer then judges it from its ports, ``orchestrator.formation.roles``)."""
    if ref in BUILTIN:
        return BUILTIN[ref].role
    role = getattr(resolve(ref), "ROLE", None)
    return role if role in ROLES else None


def controller_keys() -> Dict[str, str]:
    """Lower-case key -> built-in controller name, as the CLI's ``--controller`` takes
    them (``"sbsmc" -> "Sbsmc"``)."""
    return {n.lower(): n for n in names_with_role("controller")}


def controller_ref(text: str) -> str:
    """A controller as the user names it: a key of ``controller_keys``, a built-in
    name, or any block reference; ``BlockError`` otherwise."""
    keys = controller_keys()
    if text in keys:
        return keys[text]
    if text in BUILTIN or is_block_ref(text) or str(text).lower().endswith(".fmu"):
        return text
    raise BlockError(f"unknown controller {text!r}: use one of {', '.join(keys)}, "
                     "path/to/file.py:Class, package.module:Class or an .fmu file"
                     f"{did_you_mean(text, [*BUILTIN, *keys])}")
