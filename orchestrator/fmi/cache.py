"""The FMU files of one run: checked model descriptions and extracted folders.

One ``FmuCache`` per run (or per command) holds them in one temporary folder, which
``close()`` removes; every FMU goes through ``check.check_fmu`` once, and every
archive member is extracted through ``archive`` (size limits, no path outside).

fmpy is imported inside the functions that use it: a run of plain blocks in process
never loads it (about 0.1 s of start-up).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Dict, Tuple

from ..errors import NetworkError
from . import archive
from .archive import open_archive, read_zip_member, safe_extract
from .check import check_fmu, is_fmi3, library_member
from .model import Interface, interface_from_model_description

__all__ = ["FmuCache"]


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

    def shown_as(self, path: Path) -> str:
        """The FMU ``path`` as messages show it (as the user wrote it, when known)."""
        return self.shown.get(Path(path).resolve(), str(path))

    def interface(self, path: Path) -> Interface:
        """The interface of the FMU ``path``, from its checked model description."""
        return interface_from_model_description(self.model_description(path))

    def unzip_dir(self, path: Path) -> Path:
        key = Path(path).resolve()
        if key not in self._dir:
            target = safe_extract(key, self.root / f"{len(self._dir)}_{key.stem}",
                                  self.shown_as(path))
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
                                       self.shown_as(path),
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
        shutil.rmtree(self.root, ignore_errors=True)
