"""The engine of many runs: what ``paper``, ``compare`` and ``study`` share.

``run_many(fn, tasks, pool, progress)`` sends every task to the pool (``batch.pools``)
and hands each outcome back as it comes (``on_done``), under one signal handling: while
it runs, SIGINT, SIGTERM and SIGHUP are a request to stop (``running.signals``): the
tasks not started are cancelled, the runs in progress stop at their next step and keep
their rows, and a run that does not stop within ``GRACE`` seconds is ended. One progress
display (``orchestrator.progress``) counts the steps of every run when the pool reports
them, else the runs done.

``run_one(net, folder, ...)`` is one run of such a job, in a worker: through
``running.job.run_into`` like ``formation-cosim run`` (the folder checked and locked,
the size bound before the first row, the rows streamed to disk with the chosen columns
and every n-th row, the metrics from every row, ``summary.json``), with the columns the
job computes more from (``keep``) at every row in memory beside it.

The job's own folder (``paper --out``, ``compare --out``, a study's folder) is an
``running.store.OutputFolder`` held for the whole job, so a second job into it is
refused while the first runs. ``safe_name`` is the one way a name becomes a folder
under ``results/``.
"""
from __future__ import annotations

import logging
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence

import numpy as np

from blocks import registry

from ..running.observers import Observer, RunInfo
from .pools import Pool

__all__ = ["run_many", "Done", "run_one", "OneRun", "Columns", "safe_name", "block_label",
           "GRACE"]

log = logging.getLogger(__name__)

#: seconds the runs in progress have to stop after a signal before they are ended
GRACE = 30.0


def safe_name(name: str, fallback: str = "network") -> str:
    """``name`` as one folder name: every run of characters but letters, digits and
    ``_.-`` becomes ``_``, leading and trailing ``._-`` go, at most 80 characters; so
    ``../../x`` is ``x`` and no name leaves the folder it is made in."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("._-")[:80] or fallback


def block_label(ref: str) -> str:
    """What a folder or a legend calls the block reference ``ref``: its class (the
    FMU's name: ``Sbsmc``, ``PdFollower`` of ``my.py:PdFollower``), or the stem of an
    ``.fmu`` file."""
    return registry.fmu_name(ref) if registry.is_block_ref(ref) else Path(ref).stem


# -- one run ---------------------------------------------------------------------------
class Columns(Observer):
    """Every row of the columns ``names`` (those the run has) in memory; ``column(name)``
    as ``RunResult.column`` gives it."""

    def __init__(self, names: Iterable[str]) -> None:
        self.names = list(dict.fromkeys(["time", *names]))
        self.parts: Dict[str, List[np.ndarray]] = {}

    def start(self, info: RunInfo) -> None:
        index = {c: k for k, c in enumerate(["time", *info.columns])}
        self.index = {c: index[c] for c in self.names if c in index}
        self.parts = {c: [] for c in self.index}

    def record(self, rows, first) -> None:
        for c, k in self.index.items():
            self.parts[c].append(rows[:, k].copy())

    def column(self, name: str) -> np.ndarray:
        from ..running.results import MissingColumn
        if name not in self.parts:
            raise MissingColumn(name)
        parts = self.parts[name]
        return np.concatenate(parts) if parts else np.empty(0)

    def data(self) -> Dict[str, np.ndarray]:
        return {c: self.column(c) for c in self.parts}


@dataclass
class OneRun:
    """What ``run_one`` gives back: the run's ``summary.json``, the kept columns, and
    how it ended (``error``: the failure's line; ``interrupted``: stopped by a signal;
    ``refused``: refused before its first row, nothing written)."""

    summary: Optional[dict] = None
    columns: Optional[Columns] = None
    error: str = ""
    interrupted: bool = False
    refused: bool = False


def run_one(net, folder: Path, *, options, output, t_settle: float, force: bool = False,
            keep: Sequence[str] = (), files: Optional[Dict[str, str]] = None) -> OneRun:
    """One run of a job into ``folder`` (see the module); never raises for the run's
    own failure, which is ``OneRun.error``."""
    from ..errors import OrchestratorError, RunInterrupted
    from ..running.job import run_into
    import dataclasses
    cols = Columns(keep)
    options = dataclasses.replace(options, observers=[*options.observers, cols])
    try:
        _, s, error = run_into(net, Path(folder), force=force, options=options,
                               output=output, t_settle=t_settle, files=files,
                               pieces=False)
    except (OrchestratorError, RunInterrupted) as exc:   # refused, or stopped, before the first row
        return OneRun(error=str(exc), refused=True,
                      interrupted=isinstance(exc, RunInterrupted))
    return OneRun(summary=s, columns=cols, error=str(error) if error else "",
                  interrupted=isinstance(error, RunInterrupted))


# -- many runs ---------------------------------------------------------------------------
@dataclass
class Done:
    """The end of ``run_many``: ``results`` by task index (a task not run is missing;
    one whose worker failed holds the exception), ``signum`` of the signal that stopped
    the job (None: it ran to its end)."""

    results: Dict[int, object] = field(default_factory=dict)
    signum: Optional[int] = None
    stop: Optional[object] = None

    @property
    def exit_code(self) -> int:
        return self.stop.exit_code if self.stop else 0

    def describe(self) -> str:
        return self.stop.describe() if self.stop else ""


class StepTally:
    """The steps of every run summed for one progress display: ``report(i, k, n)``."""

    def __init__(self, bar, steps: Dict[int, int]) -> None:
        self.bar, self.steps = bar, dict(steps)
        self.done = {i: 0 for i in steps}
        bar.update(0, sum(self.steps.values()))

    def __call__(self, i: int, k: int, n: int) -> None:
        self.done[i], self.steps[i] = k, n
        self.bar.update(sum(self.done.values()), sum(self.steps.values()))

    def finished(self, i: int) -> None:
        self(i, self.steps.get(i, 0), self.steps.get(i, 0))


def run_many(fn: Callable, tasks: Sequence, pool: Pool, *,
             keys: Optional[Sequence[str]] = None,
             on_done: Optional[Callable[[int, object], None]] = None,
             grace: float = GRACE) -> Done:
    """Run ``fn(task)`` for every task on ``pool``; see the module. ``on_done(i, value)``
    is called in this process as each task ends (``value``: its return, or the
    exception its worker raised; after a stop such a task counts as not run, since its
    worker may have gone with the signal)."""
    from ..running.signals import stop_signals
    done = Done()
    with stop_signals() as stop:
        done.stop = stop
        futures = {}
        for i, task in enumerate(tasks):
            if stop:
                break
            key = keys[i] if keys is not None else f"task-{i}"
            futures[pool.submit(fn, task, key)] = i
        pending = set(futures)
        deadline = None
        try:
            while pending:
                finished, pending = pool.wait(pending, timeout=0.5)
                for f in finished:
                    i = futures[f]
                    if f.cancelled():
                        continue
                    try:
                        value = f.result()
                    except BaseException as exc:  # noqa: BLE001 - said per task
                        if isinstance(exc, KeyboardInterrupt):
                            raise
                        if stop:          # its worker went with the signal: not run
                            continue
                        value = exc
                    done.results[i] = value
                    if on_done is not None:
                        on_done(i, value)
                if stop:
                    if deadline is None:
                        pool.stop(pending)
                        deadline = time.monotonic() + grace
                    elif time.monotonic() > deadline:      # a run does not stop: end it
                        log.warning("%d run(s) did not stop within %g s; ending them",
                                    len(pending), grace)
                        pool.terminate()
                        break
        except KeyboardInterrupt:             # a second signal during a step in here
            pool.stop(pending)
        done.signum = stop.signum
    return done
