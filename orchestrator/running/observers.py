"""Observers of a run: they receive the recorded rows in chunks, as they are computed.

A chunk is a 2-D float64 array (column 0 = time, then the numeric output columns),
at most ``CHUNK_ROWS`` rows, ``first`` the index of its first row in the run. The
master calls every observer's ``check`` on a chunk first; the earliest ``Stop`` cuts
the chunk after its row and ends the run there. Then every observer's ``record``
gets the (cut) chunk. So checks never see a row twice and recorders never see a row
a check refused.

* ``MemoryRecorder``: the rows in memory (``RunResult.rows``);
* ``FiniteCheck``: a NaN or an infinite value stops the run at its row;
* ``Limits``: an output past its bound, or a counter that rises, stops the run (or is
  flagged, ``stop=False``);
* ``Progress``: a callback ``progress(k, n_steps)``.

A streaming recorder (results written to disk in chunks) is one more observer.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import NetworkError, fmt_time
from .store import MAX_ROWS

__all__ = ["CHUNK_ROWS", "Stop", "RunInfo", "Observer", "MemoryRecorder", "FiniteCheck",
           "Bound", "Counter", "Limits", "Progress"]

log = logging.getLogger(__name__)

#: rows the master hands to its observers at a time
CHUNK_ROWS = 512


@dataclass(frozen=True)
class Stop:
    """End the run after row ``row`` (an index in the run), for ``message``."""

    row: int
    message: str
    non_finite: bool = False


@dataclass(frozen=True)
class RunInfo:
    columns: List[str]            # numeric output columns, without "time"
    n_steps: int                  # rows at most: n_steps + 1
    start: float
    step: float


class Observer:
    """Base: every hook optional."""

    def start(self, info: RunInfo) -> None:
        pass

    def check(self, rows: np.ndarray, first: int) -> Optional[Stop]:
        return None

    def record(self, rows: np.ndarray, first: int) -> None:
        pass

    def finish(self, rows_recorded: int) -> None:
        pass


class MemoryRecorder(Observer):
    """All rows in one array (reserved for the whole run at the start)."""

    def start(self, info: RunInfo) -> None:
        if info.n_steps + 1 > MAX_ROWS:
            raise NetworkError(
                f"the run would keep {info.n_steps + 1} rows in memory, over the limit of "
                f"{MAX_ROWS}; shorten it, or record it to disk (formation-cosim run, "
                "orchestrator.running.job.run_into)")
        self._rows = np.empty((info.n_steps + 1, len(info.columns) + 1))
        self.count = 0

    def record(self, rows, first) -> None:
        self._rows[first:first + len(rows)] = rows
        self.count = first + len(rows)

    @property
    def rows(self) -> np.ndarray:
        return self._rows[:self.count]


class FiniteCheck(Observer):
    """A NaN or infinite value stops the run at its row. Of the columns that are not
    finite there, the one computed first (``rank``: the schedule's order) is named,
    as the others follow from it."""

    def __init__(self, rank: Optional[Dict[int, int]] = None) -> None:
        self.rank = rank or {}

    def start(self, info: RunInfo) -> None:
        self.columns = info.columns

    def check(self, rows, first) -> Optional[Stop]:
        block = rows[:, 1:]
        ok = np.isfinite(block)
        if ok.all():
            return None
        r = int(np.flatnonzero(~ok.all(axis=1))[0])
        bad = np.flatnonzero(~ok[r]).tolist()
        col = min(bad, key=lambda c: (self.rank.get(c, len(self.columns)), c))
        k = first + r
        return Stop(k, f"{self.columns[col]} is {float(rows[r, 1 + col])!r} at "
                       f"t = {fmt_time(rows[r, 0])} s (step k = {k}): the run was stopped "
                       "there", non_finite=True)


@dataclass(frozen=True)
class Bound:
    """``|column| <= bound``; ``meaning``: what passing it means (for the message);
    ``initial``: what a value already past it at the first row is."""

    column: str
    bound: float
    meaning: str = ""
    initial: str = "its initial value"


@dataclass(frozen=True)
class Counter:
    """A column that must not rise; ``message`` a template with ``{name}``, ``{t}``
    and ``{k}``."""

    column: str
    message: str


class Limits(Observer):
    """Bounds on ``|column|`` and counters that must not rise. The earliest event
    stops the run (``stop``) or each watch's first event is flagged in ``flags``."""

    def __init__(self, bounds: Sequence[Bound] = (), counters: Sequence[Counter] = (),
                 stop: bool = True) -> None:
        self.bounds = list(bounds)
        self.counters = list(counters)
        self.stop = stop
        self.flags: List[str] = []
        self._flagged: set = set()

    def start(self, info: RunInfo) -> None:
        index = {c: k for k, c in enumerate(info.columns)}
        self._b = [(index[b.column], b) for b in self.bounds]
        self._c = [(index[c.column], c.column, c.message) for c in self.counters]
        self._last = {k: 0.0 for k, _, _ in self._c}

    def check(self, rows, first) -> Optional[Stop]:
        events = []
        for col, b in self._b:
            bound, name, meaning = b.bound, b.column, b.meaning
            over = np.flatnonzero(np.abs(rows[:, 1 + col]) > bound)
            if len(over):
                r = int(over[0])
                v = rows[r, 1 + col]
                if first + r == 0:         # already at the start: not a divergence
                    events.append((0, name, f"--limit {name}={bound:g}: {name} = {v:.4g} at "
                                   f"t = {fmt_time(rows[r, 0])} s is {b.initial}, already past "
                                   f"the bound; choose a bound above {abs(v):.4g} (the "
                                   "limit watches for divergence)"))
                    continue
                events.append((first + r, name,
                               f"{name} = {v:.6g} is past its bound {bound:g} "
                               f"at t = {fmt_time(rows[r, 0])} s (step k = {first + r})"
                               + (f": {meaning}" if meaning else "")))
        for col, name, meaning in self._c:
            seg = rows[:, 1 + col]
            up = np.flatnonzero(np.diff(np.concatenate(([self._last[col]], seg))) > 0)
            if len(seg):
                self._last[col] = seg[-1]
            if len(up):
                r = int(up[0])
                events.append((first + r, name, meaning.format(
                    name=name, t=fmt_time(rows[r, 0]), k=first + r)))
        if not events:
            return None
        events.sort()
        if self.stop:
            k, _, message = events[0]
            return Stop(k, f"{message}; the run was stopped there (pass --on-limit flag "
                           "to continue)")
        for k, name, message in events:
            if name not in self._flagged:
                self._flagged.add(name)
                self.flags.append(message)
                log.warning("%s", message)
        return None


class Progress(Observer):
    """``progress(k, n_steps)`` after each chunk."""

    def __init__(self, callback: Callable[[int, int], None]) -> None:
        self.callback = callback

    def start(self, info: RunInfo) -> None:
        self.n = info.n_steps

    def record(self, rows, first) -> None:
        if len(rows):
            self.callback(first + len(rows) - 1, self.n)
