"""Writing a file whole: the one way every result, table, archive and FMU is written.

``atomic_path(target)`` gives a temporary path beside ``target``, created exclusively
and without following a link (``O_CREAT | O_EXCL | O_NOFOLLOW``), with the mode the
user's umask gives (as ``open`` would); when the block ends without an error the file
is flushed to disk and renamed onto ``target`` (a link planted at ``target`` is
replaced, not followed), otherwise it is removed. Two writers never share a
temporary file, and a reader sees the old file or the new one, never half of one.

The steps are here one by one for a writer that keeps its file open while a run goes
on (``running.store.OutputFolder``): ``create`` the temporary file, ``write_all`` into
it, ``commit`` it onto its name, and ``committing`` for a block that does both or, on
an error, removes the temporary file.
"""
from __future__ import annotations

import contextlib
import json
import os
import secrets
from pathlib import Path
from typing import Callable, Iterator, Union

__all__ = ["atomic_path", "atomic_write", "write_text", "write_bytes", "write_json",
           "temp_name", "create", "commit", "committing", "write_all"]

PathLike = Union[str, "os.PathLike[str]"]


def temp_name(target: Path) -> Path:
    """A fresh name beside ``target``: ``.NAME.<pid>.<token>.partial`` (hidden, and
    ending in ``.partial`` so a clean-up can tell it from a result)."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")


def create(path: PathLike) -> int:
    """A new file at ``path``, open for writing: created exclusively, without following
    a link, with the umask's mode. Returns its descriptor; ``OSError`` if ``path``
    exists (a file, or a link planted there)."""
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)


def commit(tmp: PathLike, target: PathLike, fsync: bool = True) -> Path:
    """Rename the finished ``tmp`` onto ``target`` (flushed to disk first with
    ``fsync``); a link planted at ``target`` is replaced, not followed."""
    if fsync:
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
    os.replace(tmp, target)
    return Path(target)


@contextlib.contextmanager
def committing(tmp: PathLike, target: PathLike, fsync: bool = True) -> Iterator[Path]:
    """``commit`` ``tmp`` onto ``target`` when the block ends without an error; remove
    ``tmp`` when it raises."""
    try:
        yield Path(tmp)
        commit(tmp, target, fsync)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_all(fd: int, data: bytes) -> None:
    """Every byte of ``data`` into ``fd`` (``os.write`` may write fewer), one call for
    a regular file: a process killed at any moment leaves whole chunks."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


@contextlib.contextmanager
def atomic_path(target: PathLike, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path to write ``target`` through (see the module's text).

    The temporary file exists (empty) when the block starts, so a writer that opens
    the path by name (``zipfile``, ``pyarrow``, a builder) writes into the file made
    here; one that replaces it is fine too."""
    target = Path(target)
    tmp = temp_name(target)
    os.close(create(tmp))
    with committing(tmp, target, fsync):
        yield tmp


def atomic_write(target: PathLike, write: Callable, binary: bool = False,
                 fsync: bool = True) -> Path:
    """Write ``target`` whole with ``write(fh)``: text in UTF-8 with ``\\n`` line ends,
    or bytes with ``binary=True``."""
    target = Path(target)
    with atomic_path(target, fsync=fsync) as tmp:
        if binary:
            with open(tmp, "wb") as fh:
                write(fh)
        else:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                write(fh)
    return target


def write_bytes(target: PathLike, data: bytes, fsync: bool = True) -> Path:
    return atomic_write(target, lambda fh: fh.write(data), binary=True, fsync=fsync)


def write_text(target: PathLike, text: str, fsync: bool = True) -> Path:
    return atomic_write(target, lambda fh: fh.write(text), fsync=fsync)


def write_json(target: PathLike, data, fsync: bool = True) -> Path:
    """``data`` as JSON indented by two spaces (what ``summary.json`` is)."""
    return write_text(target, json.dumps(data, indent=2), fsync=fsync)
