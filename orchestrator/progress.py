"""Progress of long work on stderr: a tqdm bar on a terminal, plain periodic lines
otherwise (a log file or a pipe gets one readable line every few seconds instead of
thousands of ``\\r`` updates).

``Progress(total, unit, desc)`` is updated with the amount done so far
(``update(done)``, with a short ``note`` such as ``"2 failed"``) and closed once; it is
silent for work shorter than ``delay`` seconds, so quick runs print nothing. It is the
one display of every command: a run's steps, the steps of ``paper``'s and
``compare``'s runs together, a study's runs.
"""
from __future__ import annotations

import sys
import time
from typing import Optional, TextIO

__all__ = ["Progress", "NoProgress"]


class Progress:
    """One progress display over ``total`` units of work.

    Parameters
    ----------
    total : number of units (steps, runs ...), may be set later with ``update(done, total)``
    unit : the unit's name, for the display (``"step"``)
    desc : a short label in front (``"paper"``)
    delay : seconds of silence before anything is shown [s]
    every : seconds between two plain lines when ``stream`` is not a terminal [s]
    """

    def __init__(self, total: Optional[int] = None, unit: str = "step", desc: str = "",
                 stream: Optional[TextIO] = None, delay: float = 1.0,
                 every: float = 5.0) -> None:
        self.total, self.unit, self.desc = total, unit, desc
        self.stream = stream if stream is not None else sys.stderr
        self.delay, self.every = delay, every
        self.done = 0
        self.note = ""
        self._bar = None
        self._started = time.monotonic()
        self._last_line = None
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False

    def update(self, done: int, total: Optional[int] = None,
               note: Optional[str] = None) -> None:
        if total is not None:
            self.total = total
        self.done = done
        if self.tty:
            if self._bar is None:
                from tqdm import tqdm
                self._bar = tqdm(total=self.total, unit=self.unit, desc=self.desc or None,
                                 delay=self.delay, file=self.stream, leave=False,
                                 mininterval=0.5)
            if total is not None and self._bar.total != total:
                self._bar.total = total
            if note is not None and note != self.note:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(done - self._bar.n)
            if note is not None:
                self.note = note
            return
        if note is not None:
            self.note = note
        now = time.monotonic()
        if now - self._started < self.delay:
            return
        if self._last_line is not None and now - self._last_line < self.every:
            return
        self._last_line = now
        self._line(now)

    def _line(self, now: float) -> None:
        head = f"{self.desc}: " if self.desc else ""
        if self.total:
            pct = 100.0 * self.done / self.total
            text = f"{head}{pct:3.0f}% ({self.done}/{self.total} {self.unit}s)"
        else:
            text = f"{head}{self.done} {self.unit}s"
        note = f", {self.note}" if self.note else ""
        print(f"{text}{note}, {now - self._started:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif not self.tty and self._last_line is not None:
            self._line(time.monotonic())     # the last line says where it ended
            self._last_line = None


class NoProgress:
    """The display of ``--quiet``: ``update`` and ``close`` do nothing."""

    def update(self, done: int, total: Optional[int] = None,
               note: Optional[str] = None) -> None:
        pass

    def close(self) -> None:
        pass
