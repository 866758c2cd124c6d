"""Results on disk, safely: one run per output folder, rows streamed as they come.

``OutputFolder`` is the folder a run writes into:

- its path is checked before anything runs (a NUL byte, a name over 255 bytes, an
  existing file, a path under a file, a folder that cannot be written: one line each);
- a lock file ``.formation-cosim.lock`` names the run that holds it (process id, host,
  start time). It is created with ``O_CREAT | O_EXCL | O_NOFOLLOW``, so two runs never
  share a folder: the second one is refused in one line. A lock left by a process that
  no longer exists (SIGKILL) is taken over;
- every file is first written under a name of its own (``results.<pid>.<token>.partial.csv``),
  created exclusively without following symbolic links, and renamed into place when
  complete (``orchestrator.files.atomic``), so ``results.csv`` and ``summary.json``
  always come from one run. ``append`` hands each chunk of a file being written to the
  operating system in one call: after a SIGKILL the partial file holds every chunk
  written so far, whole (the recorder streams the rows so, ``running.recorder``).

``ColumnSpill`` keeps the columns that the metrics need in raw binary files of the
run's temporary folder and gives them back one at a time, so a run's memory does not
grow with its length.
"""
from __future__ import annotations

import errno
import json
import os
import secrets
import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Sequence

import numpy as np

from ..errors import OrchestratorError, OutputExistsError
from ..files import atomic

__all__ = ["OutputFolder", "OutputError", "ColumnSpill", "LOCK_NAME",
           "MAX_ROWS", "BYTES_PER_VALUE", "check_capacity",
           "remove_stale_temp_dirs", "pid_alive", "write_error"]

LOCK_NAME = ".formation-cosim.lock"
#: default bound on the rows of one run (``--max-rows``)
MAX_ROWS = 10_000_000
#: bytes of one value in the CSV, an upper estimate: ``%.17g`` gives at most 24
#: characters and a separator
BYTES_PER_VALUE = 25
_NAME_MAX = 255


class OutputError(OrchestratorError, OSError):
    """The output folder cannot be used: its path, its lock, the disk."""


def pid_alive(pid: int) -> bool:
    """Whether a process with id ``pid`` exists on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # exists, owned by another user
        return True
    return True


def check_path(path: Path, what: str = "--out") -> Path:
    """Refuse, in one line, a path no folder can have: a NUL byte, a part over 255
    bytes, an existing file, a part that is a file."""
    text = os.fspath(path)
    if "\0" in text:
        raise OutputError(f"{what} {text!r}: a path cannot hold a NUL byte; choose another")
    for part in Path(text).parts:
        if len(part.encode("utf-8", "surrogateescape")) > _NAME_MAX:
            raise OutputError(f"{what}: the name {part[:40]!r}... is longer than "
                              f"{_NAME_MAX} bytes; choose a shorter one")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{what} {text}: is a file, not a folder; choose a folder")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{what} {text}: {parent} is a file, so no folder can "
                                  "be made under it; choose another path")
            break
    return p


def check_capacity(folder: Path, rows: int, columns: int, max_rows: int = MAX_ROWS) -> int:
    """The estimated size in bytes of ``rows`` CSV rows of ``columns`` values (plus
    time); refuse a run over ``max_rows`` rows or larger than the disk's free space."""
    if rows > max_rows:
        shown = f"{rows}" if rows < 10**15 else f"{float(rows):.3g}"
        raise OutputError(f"the run would record {shown} rows, over the limit of "
                          f"{max_rows}; shorten --stop, lengthen --step, or raise "
                          "--max-rows")
    size = rows * (columns + 1) * BYTES_PER_VALUE
    probe = Path(folder)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if size > free:
        raise OutputError(f"{folder}: the run's results would take about "
                          f"{size / 2**20:.0f} MiB and the disk has {free / 2**20:.0f} MiB "
                          "free; free some space, shorten the run or choose another --out")
    return size


class OutputFolder:
    """The folder of one run: checked, locked, and written through temporary names.

    >>> with OutputFolder(tmp, force=False) as out:         # doctest: +SKIP
    ...     out.write_text("summary.json", "{}")
    """

    def __init__(self, path: Path, force: bool = False, what: str = "--out") -> None:
        self.path = check_path(Path(path), what)
        self.force = force
        self.token = f"{os.getpid()}.{secrets.token_hex(4)}"
        self._locked = False

    # -- the lock ------------------------------------------------------------------
    def __enter__(self) -> "OutputFolder":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> "OutputFolder":
        self.created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot make the output folder "
                              f"({exc.strerror}); choose another --out") from None
        if not os.access(self.path, os.W_OK | os.X_OK):
            raise OutputError(f"{self.path}: the output folder is not writable; choose "
                              "another --out")
        self._lock()
        try:
            busy = [p.name for p in self.path.iterdir() if p.name != LOCK_NAME]
            if busy and not self.force:
                raise OutputExistsError(
                    f"{self.path}: the output folder is not empty; pass --force to "
                    "overwrite it or choose another --out")
        except BaseException:
            self.close()
            raise
        return self

    def _lock(self) -> None:
        lock = self.path / LOCK_NAME
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        for _ in range(3):
            try:
                fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                             0o644)
            except FileExistsError:
                holder = _read_lock(lock)
                if (holder is not None and holder.get("host") == me["host"]
                        and not pid_alive(int(holder.get("pid", -1)))):
                    try:                      # left by a process that is gone
                        lock.unlink()
                    except FileNotFoundError:
                        pass
                    continue
                who = ("another run" if holder is None else
                       f"another run (process {holder.get('pid')} on {holder.get('host')}, "
                       f"started {holder.get('started')})")
                raise OutputError(f"{self.path}: {who} is writing into this folder; wait "
                                  "for it to finish or choose another --out") from None
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot lock the output folder "
                                  f"({exc.strerror})") from None
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(me, fh)
            self._locked = True
            return
        raise OutputError(f"{self.path}: cannot take the lock {LOCK_NAME}; remove it if no "
                          "run is writing here")

    def discard(self) -> None:
        """Let go of the folder and remove it if this run made it and left it empty
        (a run refused before its first row leaves nothing behind)."""
        self.close()
        if getattr(self, "created", False):
            try:
                self.path.rmdir()
            except OSError:
                pass

    def close(self) -> None:
        if self._locked:
            try:
                (self.path / LOCK_NAME).unlink()
            except FileNotFoundError:
                pass
            self._locked = False

    # -- files ---------------------------------------------------------------------
    def temp_name(self, final: str) -> Path:
        stem, dot, ext = final.rpartition(".")
        stem, ext = (stem, ext) if dot else (final, "")
        return self.path / f"{stem}.{self.token}.partial{'.' + ext if ext else ''}"

    def create(self, final: str):
        """A new temporary file for ``final``, opened for binary writing, created
        exclusively and without following a link: ``(path, fd)``."""
        tmp = self.temp_name(final)
        try:
            fd = atomic.create(tmp)
        except OSError as exc:
            raise OutputError(f"{tmp}: cannot create ({exc.strerror})") from None
        return tmp, fd

    def append(self, fd: int, data: bytes) -> None:
        """``data`` into a file of ``create``, whole, in one call; a full disk is one
        line."""
        _write_all(fd, data)

    def commit(self, tmp: Path, final: str) -> Path:
        """Rename ``tmp`` to ``final``: a link planted at ``final`` is replaced, not
        followed. Not flushed to disk first: every chunk is with the operating system
        already, which is what a killed run needs, and a run's end does not wait for
        the disk."""
        return atomic.commit(tmp, self.path / final, fsync=False)

    def write_bytes(self, final: str, data: bytes) -> Path:
        tmp, fd = self.create(final)
        with atomic.committing(tmp, self.path / final, fsync=False):
            try:
                _write_all(fd, data)
            finally:
                os.close(fd)
        return self.path / final

    def write_text(self, final: str, text: str) -> Path:
        return self.write_bytes(final, text.encode("utf-8"))

    def write_json(self, final: str, data) -> Path:
        return self.write_text(final, json.dumps(data, indent=2))


def _read_lock(lock: Path) -> Optional[dict]:
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    with os.fdopen(fd, encoding="utf-8", errors="replace") as fh:
        try:
            data = json.loads(fh.read(4096))
        except ValueError:
            return None
    return data if isinstance(data, dict) else None


def write_error(exc: OSError) -> "OutputError":
    """The one line of a failed write of the results, whatever the format's writer
    (the disk full, a file-size limit such as ``ulimit -f``, an I/O error)."""
    if exc.errno == errno.ENOSPC:
        return OutputError("the disk is full: the results written so far are kept; "
                           "free some space and run again")
    return OutputError(f"cannot write the results ({exc.strerror or exc})")


def _write_all(fd: int, data: bytes) -> None:
    try:
        atomic.write_all(fd, data)
    except OSError as exc:
        raise write_error(exc) from None


class ColumnSpill:
    """Chosen columns kept in raw float64 files, one per column, read back one at a
    time by ``column(name)``; the folder goes with ``close()``."""

    PREFIX = "fcosim_cols_"

    def __init__(self, columns: Sequence[str], keep: Iterable[str]) -> None:
        self.index = {c: k for k, c in enumerate(["time", *columns])}
        self.keep = [c for c in dict.fromkeys(keep) if c in self.index]
        self.root = Path(tempfile.mkdtemp(prefix=f"{self.PREFIX}{os.getpid()}_"))
        self._fh: Dict[str, object] = {c: open(self.root / f"{k}.f64", "wb")
                                       for k, c in enumerate(self.keep)}
        self._cols = [self.index[c] for c in self.keep]

    def write(self, rows: np.ndarray) -> None:
        for c, k in zip(self.keep, self._cols):
            np.ascontiguousarray(rows[:, k], dtype=np.float64).tofile(self._fh[c])

    def column(self, name: str) -> np.ndarray:
        if name not in self._fh:
            raise KeyError(name)
        fh = self._fh[name]
        fh.flush()
        return np.fromfile(self.root / f"{self.keep.index(name)}.f64", dtype=np.float64)

    def chunks(self, name: str, rows: int = 1 << 14) -> Iterator[np.ndarray]:
        """The column ``name`` in consecutive pieces of ``rows`` rows."""
        if name not in self._fh:
            raise KeyError(name)
        self._fh[name].flush()
        return self._pieces(self.root / f"{self.keep.index(name)}.f64", rows)

    @staticmethod
    def _pieces(path: Path, rows: int) -> Iterator[np.ndarray]:
        with open(path, "rb") as fh:
            while True:
                piece = np.fromfile(fh, dtype=np.float64, count=rows)
                if not len(piece):
                    return
                yield piece

    def close(self) -> None:
        for fh in self._fh.values():
            fh.close()
        shutil.rmtree(self.root, ignore_errors=True)


def remove_stale_temp_dirs(prefixes: Sequence[str] = ("fcosim_fmus_", ColumnSpill.PREFIX),
                           tmp: Optional[Path] = None) -> List[Path]:
    """Remove temporary folders ``PREFIX<pid>_*`` whose process no longer exists (a run
    killed with SIGKILL could not remove its own); return what was removed."""
    tmp = Path(tmp or tempfile.gettempdir())
    removed = []
    for prefix in prefixes:
        for d in tmp.glob(f"{prefix}*"):
            pid_text = d.name[len(prefix):].split("_", 1)[0]
            if not pid_text.isdigit() or not d.is_dir() or d.is_symlink():
                continue
            if not pid_alive(int(pid_text)):
                shutil.rmtree(d, ignore_errors=True)
                removed.append(d)
    return removed
