"""Every zip and XML check, in one place: FMUs and SSP archives are zips from others.

* member names must stay inside the archive (no absolute path, no ``..``, no link);
* each member and the whole archive unpack within a limit, judged from the directory
  and again while reading (a header that lies about a size does not help a zip bomb);
* each member is read and parsed at most once per archive (``ArchiveReader``), and the
  bytes parsed from one archive are bounded in all (``MAX_PARSED_BYTES``);
* XML is parsed with defusedxml: no DTD, no entities, no external references.

``"net.ssp!resources/X.fmu"`` names a member of an archive (``split_member``).
"""
from __future__ import annotations

import contextlib
import shutil
import xml.etree.ElementTree as ET
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import Dict, Optional, Tuple

from ..errors import NetworkError

__all__ = ["MAX_MEMBER_BYTES", "MAX_TOTAL_BYTES", "MAX_XML_BYTES", "MAX_PARSED_BYTES",
           "SSP_MEMBER_SEP", "outside_archive", "check_members", "check_readable", "safe_extract",
           "open_archive", "read_member", "read_zip_member", "parse_xml", "split_member",
           "ArchiveReader"]

#: one member may unpack to at most this many bytes
MAX_MEMBER_BYTES = 512 * 1024 * 1024
#: a whole archive may unpack to at most this many bytes
MAX_TOTAL_BYTES = 2 * 1024 * 1024 * 1024
#: one XML document (modelDescription.xml, SystemStructure.ssd, an .ssv) at most
MAX_XML_BYTES = 16 * 1024 * 1024
#: all XML parsed from one archive at most (each member counts once)
MAX_PARSED_BYTES = 64 * 1024 * 1024
SSP_MEMBER_SEP = "!"


def outside_archive(name: str) -> bool:
    """A member name (or a reference to one) that points out of its archive: empty,
    absolute, with a ``..`` part (either kind of slash), a drive or a NUL."""
    p = PurePosixPath(name.replace("\\", "/"))
    if not name or not p.parts or "\0" in name:
        return True
    return (p.is_absolute() or ".." in p.parts or name.startswith(("/", "\\"))
            or ":" in p.parts[0])


#: the compression methods Python's zipfile unpacks (stored, deflate, bzip2, LZMA)
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
            zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "LZMA"}


def check_readable(info: zipfile.ZipInfo, source) -> None:
    """Refuse a member that zipfile could not unpack, judged from its directory entry
    before it is read: an encrypted one (zipfile's RuntimeError) or one compressed
    with another method (PPMd is 98: its NotImplementedError)."""
    if info.flag_bits & 0x1:
        raise NetworkError(f"{source}: member {info.filename!r} is encrypted; FMUs and "
                           "SSP archives are plain zips, so write it without a password")
    if info.compress_type not in _METHODS:
        raise NetworkError(f"{source}: member {info.filename!r} is compressed with method "
                           f"{info.compress_type}, which cannot be unpacked here; use "
                           f"{', '.join(_METHODS.values())}")


def check_members(z: zipfile.ZipFile, source, root: Optional[Path] = None) -> None:
    """Refuse an archive with a member outside ``root`` (absolute or ``..``), a
    symbolic link, a member over ``MAX_MEMBER_BYTES`` or more than ``MAX_TOTAL_BYTES``
    in all, judged from the archive's directory before anything is unpacked."""
    root = (root or Path("/nonexistent_root")).resolve()
    for info in z.infolist():
        name = info.filename
        dest = (root / name).resolve()
        if outside_archive(name) or not (dest == root or root in dest.parents):
            raise NetworkError(f"{source}: member {name!r} would be written outside the "
                               "extraction folder; refusing the archive")
        if (info.external_attr >> 16) & 0o170000 == 0o120000:
            raise NetworkError(f"{source}: member {name!r} is a symbolic link; refusing")
        check_readable(info, source)
        if info.file_size > MAX_MEMBER_BYTES:
            raise NetworkError(f"{source}: member {name!r} unpacks to {info.file_size} "
                               f"bytes, over the {MAX_MEMBER_BYTES} byte limit; refusing")
    total = sum(i.file_size for i in z.infolist())
    if total > MAX_TOTAL_BYTES:
        raise NetworkError(f"{source}: unpacks to {total} bytes in all, over the "
                           f"{MAX_TOTAL_BYTES} byte limit; refusing")


def safe_extract(path: Path, target: Path, source) -> Path:
    """Extract the zip ``path`` into ``target`` after ``check_members``; a corrupt
    archive (a CRC error, a member shorter than declared) removes ``target`` and is
    refused naming ``source``."""
    target.mkdir(parents=True, exist_ok=True)
    root = target.resolve()
    try:
        with open_archive(path, "FMU", source) as z:
            check_members(z, source, root)
            z.extractall(root)
    except (zipfile.BadZipFile, EOFError, zlib.error) as exc:
        shutil.rmtree(target, ignore_errors=True)
        raise NetworkError(f"{source}: corrupt archive ({exc}); refusing it") from None
    except NetworkError:
        shutil.rmtree(target, ignore_errors=True)
        raise
    return root


@contextlib.contextmanager
def open_archive(path: Path, kind: str = "SSP file", source=None):
    """``zipfile.ZipFile(path)``, its failures as one NetworkError naming ``source``
    (the path as the user wrote it; default ``path``)."""
    source = path if source is None else source
    try:
        z = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, ValueError):
        raise NetworkError(f"{source}: not a zip archive (empty, truncated or another "
                           f"kind of file), so not an {kind}") from None
    except OSError as exc:
        raise NetworkError(f"{source}: cannot read the {kind} ({exc.strerror or exc})") from None
    with z:
        yield z


def read_member(archive: Path, member: str, limit: int, where: str,
                kind: str = "SSP file") -> bytes:
    """One member of the zip ``archive`` (an ``kind``), within ``limit`` bytes."""
    with open_archive(archive, kind) as z:
        return read_zip_member(z, archive, member, limit, where)


def read_zip_member(z: zipfile.ZipFile, archive, member: str, limit: int,
                    where: str) -> bytes:
    """One member of an open zip, refusing a member that unpacks beyond ``limit`` bytes
    (it is read in chunks, so a lying header does not help a zip bomb)."""
    try:
        info = z.getinfo(member)
    except KeyError:
        raise NetworkError(f"{where}: {archive} has no member {member!r}") from None
    check_readable(info, f"{where}: {archive}")
    if info.file_size > limit:
        raise NetworkError(f"{where}: {archive}!{member} unpacks to {info.file_size} "
                           f"bytes, over the {limit} byte limit; refusing it")
    chunks, total = [], 0
    try:
        with z.open(info) as fh:
            while True:
                chunk = fh.read(1 << 20)
                if not chunk:
                    break
                total += len(chunk)
                if total > limit:
                    raise NetworkError(f"{where}: {archive}!{member} unpacks to more "
                                       f"than {limit} bytes; refusing it")
                chunks.append(chunk)
    except (zipfile.BadZipFile, EOFError, zlib.error) as exc:
        # zipfile stops at the declared size and then fails the CRC check: a
        # member whose header lies about its size ends here
        raise NetworkError(f"{where}: {archive}!{member} is corrupt ({exc}); "
                           "refusing it") from None
    return b"".join(chunks)


def parse_xml(data: bytes, where: str) -> ET.Element:
    """Parse untrusted XML: no DTD, no entities, no external references."""
    import defusedxml
    import defusedxml.ElementTree as DET
    try:
        return DET.fromstring(data, forbid_dtd=True)
    except defusedxml.DefusedXmlException as exc:
        raise NetworkError(f"{where}: refusing XML with a DTD or entities "
                           f"({type(exc).__name__}); SSP and FMI files need neither") from None
    except ET.ParseError as exc:
        raise NetworkError(f"{where}: malformed XML: {exc}") from None


def split_member(ref: str) -> Optional[Tuple[Path, str]]:
    """``"net.ssp!resources/X.fmu"`` -> ``(Path("net.ssp"), "resources/X.fmu")``."""
    if SSP_MEMBER_SEP not in ref:
        return None
    archive, member = ref.rsplit(SSP_MEMBER_SEP, 1)
    if not archive.lower().endswith(".ssp"):
        return None
    return Path(archive), member


class ArchiveReader:
    """An open archive whose members are each read once and whose XML is each parsed
    once; the XML parsed in all is bounded by ``MAX_PARSED_BYTES``, so a hundred
    references to one large member cost one read."""

    def __init__(self, z: zipfile.ZipFile, path, budget: Optional[int] = None) -> None:
        self.z, self.path = z, path
        self.limit = MAX_PARSED_BYTES if budget is None else budget
        self.budget = self.limit
        self._xml: Dict[str, ET.Element] = {}

    def xml(self, member: str, where: str) -> ET.Element:
        if member not in self._xml:
            data = read_zip_member(self.z, self.path, member, MAX_XML_BYTES, where)
            if len(data) > self.budget:
                raise NetworkError(f"{where}: {self.path} holds more XML than the "
                                   f"{self.limit} bytes read from one archive at most; "
                                   "refusing it")
            self.budget -= len(data)
            self._xml[member] = parse_xml(data, f"{self.path}!{member}")
        return self._xml[member]
