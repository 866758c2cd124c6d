"""What a block reference names: its FMU file, its checked interface, or its class.

A block reference is a block (``"Sbsmc"``, ``"file.py:Class"``,
``"package.module:Class"``), a path to an ``.fmu`` file, or an FMU inside an SSP
archive (``"net.ssp!resources/Sbsmc.fmu"``). The options of a resolution pass by
name: ``where`` (what a message names: ``"block 'j_ctrl'"``), ``fmu_dir`` (where
blocks are built), ``base`` (the network file's folder, for relative paths),
``cache`` (the run's ``FmuCache``) and ``backend``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from blocks import BlockError, registry
from blocks.names import did_you_mean

from ..errors import NetworkError
from .archive import split_member
from .cache import FmuCache
from .model import Interface, interface_from_block, interface_from_model_description

__all__ = ["BUILTIN_BLOCKS", "resolve_fmu", "interface_of", "block_class"]


def _builtin_blocks():
    return {n: registry.get(n) for n in registry.builtin_names()}


BUILTIN_BLOCKS = _builtin_blocks()


def resolve_fmu(ref: str, *, where: str, fmu_dir: Optional[Path] = None,
                cache: Optional[FmuCache] = None, base: Optional[Path] = None) -> Path:
    """The FMU file of the block reference ``ref``: a block (built into ``fmu_dir``
    when needed, in the FMI version of the block's FMU already there, else FMI 2.0),
    a path to an ``.fmu`` (relative to ``base``), or an FMU inside an SSP archive
    (extracted into ``cache``)."""
    key = (ref, None if fmu_dir is None else str(fmu_dir), None if base is None else str(base))
    if cache is not None and key in cache.resolved:
        return cache.resolved[key]
    path = _resolve(ref, fmu_dir, where, cache, base)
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
                           f"file: relative to its folder){did_you_mean(fmu, BUILTIN_BLOCKS)}")
    return path


def block_class(ref: str, *, where: str) -> type:
    """The block class of a block reference, for in-process runs."""
    if not registry.is_block_ref(ref):
        raise NetworkError(f"{where}: the in-process backend runs blocks ({', '.join(BUILTIN_BLOCKS)}, "
                           f"file.py:Class or package.module:Class), not the FMU file {ref!r}; "
                           "use --backend fmu")
    try:
        return registry.resolve(ref)
    except BlockError as exc:
        raise NetworkError(f"{where}: {exc}") from None


def interface_of(ref: str, *, where: str, cache: FmuCache, fmu_dir: Optional[Path] = None,
                 base: Optional[Path] = None, backend: str = "fmu") -> Interface:
    """The interface of the block reference ``ref``, checked (``check_fmu``); with the
    in-process backend, a block's is read from its class."""
    if backend == "inprocess" and registry.is_block_ref(ref):
        return interface_from_block(block_class(ref, where=where))
    path = resolve_fmu(ref, where=where, fmu_dir=fmu_dir, cache=cache, base=base)
    shown = ref if split_member(ref) is None else None
    return interface_from_model_description(cache.model_description(path, shown))
