"""What a reader of a run uses: one definition for what ``run`` records by default,
for what ``paper`` keeps in its CSVs, and for what the figures say of thinned rows.

- ``reader_columns(info, columns)``: the columns ``plot``, ``animate`` and the
  summary's metrics read: the reference's path, every robot's pose, and of the block
  driving each robot and of its controller ``ROBOT_ctrl``, the commands ``v, omega``,
  formation errors ``e_L, e_Psi``, sliding variables ``sigma1, sigma2, sigma_star1,
  sigma_star2`` and ``guard_hits``;
- ``READER_EVERY``: the rows kept of them, every 10th (0.05 s at h = 0.005 s);
- ``whole_window(t0, t_end, t_settle)``: the time window whose rows are kept whole
  when the rest is thinned, so that the velocity zoom shows the chattering at the
  step itself: ``ZOOM_WIDTH`` seconds from ``t_settle`` (from ``t0`` when the run is
  shorter), known before the run, the one the zoom panels draw from thinned rows;
- ``recording(net, info, columns, t0, t_end, t_settle)``: all of the above as the
  formation annotation's answer to the recorder (``Annotation.recording``); the rule
  of which rows a thinned recording keeps is the recorder's (``running.recorder.kept``);
- ``thinning(t, step)``: from a run's times, every how many rows it kept and the
  windows it kept whole (what ``plot`` says on a figure drawn from thinned rows).

Nothing here imports matplotlib or the master: ``run`` reads it before its first row.
"""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np

__all__ = ["reader_columns", "reader_wanted", "READER_EVERY", "ZOOM_WIDTH",
           "POSE", "CONTROLLER_OUTPUTS", "zoom_start", "whole_window", "recording",
           "thinning", "thinning_note"]

#: rows kept of the reader's columns: 0.05 s at the paper's h = 0.005 s
READER_EVERY = 10
#: the width of the velocity zoom panels, and of the window kept whole [s]
ZOOM_WIDTH = 0.5
#: a robot's pose, and what a reader uses of each controller
POSE = ("x", "y", "theta")
CONTROLLER_OUTPUTS = ("v", "omega", "e_L", "e_Psi", "sigma1", "sigma2", "sigma_star1",
                      "sigma_star2", "guard_hits")


def reader_wanted(info: dict) -> List[str]:
    """Every column name a reader would use of the formation ``info``
    (``roles.formation_info``'s), whether the run has it or not."""
    robots = [info["leader"], *info["followers"]]
    want = [f"{info['reference']}.{v}" for v in POSE]
    want += [f"{r}.{v}" for r in robots for v in POSE]
    # the block that drives each robot (an avoidance layer, say) and its controller
    # ROBOT_ctrl, whose errors the metrics read
    ctrl = dict.fromkeys(c for r in robots for c in (info["controllers"].get(r), f"{r}_ctrl")
                         if c)
    want += [f"{c}.{v}" for c in ctrl for v in CONTROLLER_OUTPUTS]
    return list(dict.fromkeys(want))


def reader_columns(info: dict, columns: Sequence[str]) -> List[str]:
    """The columns of ``columns`` a reader uses (see the module), in the run's order;
    ``info`` is ``roles.formation_info``'s."""
    want = set(reader_wanted(info))
    return [c for c in columns if c in want]


def zoom_start(t0: float, t_end: float, t_from: float, width: float = ZOOM_WIDTH) -> float:
    """Where a zoom window may start: ``t_from`` when the run has ``width`` seconds
    after it, otherwise the run's start ``t0``."""
    return t_from if t_end - t_from >= width else t0


def whole_window(t0: float, t_end: float, t_settle: float,
                 width: float = ZOOM_WIDTH) -> Tuple[float, float]:
    """The window kept at every row when a run is thinned: ``width`` seconds from
    ``zoom_start`` (the whole run when it is shorter)."""
    a = zoom_start(t0, t_end, t_settle, width)
    return a, min(a + width, t_end)


def recording(info: dict, columns: Sequence[str], t0: float, t_end: float,
              t_settle: float) -> Tuple[List[str], int, List[Tuple[float, float]]]:
    """What a run of a formation records by default: ``(reader_columns, READER_EVERY,
    [whole_window])`` (``Annotation.recording``'s answer)."""
    return (reader_columns(info, columns), READER_EVERY,
            [whole_window(t0, t_end, t_settle)])


def thinning(t: np.ndarray, step: Optional[float] = None
             ) -> Tuple[int, List[Tuple[float, float]]]:
    """``(every, whole)``: every how many steps ``step`` [s] the rows at times ``t``
    were kept (1: every row), and the windows ``[a, b]`` kept at every step. ``step``
    defaults to the shortest interval between rows."""
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return 1, []
    dt = np.diff(t)
    h = float(step) if step else float(dt[dt > 0].min()) if np.any(dt > 0) else 0.0
    if not h > 0:
        return 1, []
    every = max(1, int(round(float(np.median(dt)) / h)))
    if every == 1:
        return 1, []
    fine = np.abs(dt - h) <= 1e-6 * max(h, 1e-12) + 1e-12
    whole, k, n = [], 0, len(dt)
    while k < n:
        if not fine[k]:
            k += 1
            continue
        j = k
        while j < n and fine[j]:
            j += 1
        if j - k >= every:              # a window, not the last row's short interval
            whole.append((float(t[k]), float(t[j])))
        k = j
    return every, whole


def thinning_note(every: int, step: float, whole: Sequence[Tuple[float, float]] = ()
                  ) -> str:
    """What a figure of thinned rows says: ``"every 10th row (0.05 s); every row in
    20-20.5 s"``; ``""`` for every row."""
    if every <= 1:
        return ""
    th = {1: "st", 2: "nd", 3: "rd"}.get(every % 10 if every % 100 not in (11, 12, 13)
                                          else 0, "th")
    text = f"every {every}{th} row ({every * step:.4g} s)"
    if whole:
        text += "; every row in " + ", ".join(f"{a:g}-{b:g} s" for a, b in whole)
    return text
