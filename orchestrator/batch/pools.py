"""Where the runs of a job go: one interface over this process, a local process pool
(``concurrent.futures``) and a Dask cluster (``distributed``).

A ``Pool`` is shaped like ``concurrent.futures.Executor`` and Dask's ``Client``, the two
it wraps: ``submit(fn, task, key)`` gives a future; ``wait(futures, timeout)`` gives
``(done, pending)`` as soon as one is done or ``timeout`` has passed; ``cancel``, ``stop``
and ``close``. The engine (``batch.engine.run_many``) drives every pool the same way.

The worker side: a run asks ``step_reporter(index)`` for its progress callback. It
reports the steps done to the parent (in this process directly, from a local worker
through a queue; a Dask worker reports whole runs only) and, once the parent has been
asked to stop, asks the run to stop at its next step as a SIGTERM would: the rows
computed so far are kept.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import queue as _queue
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as _wait
from typing import Callable, Dict, Iterable, Optional, Set, Tuple

from ..errors import OrchestratorError

__all__ = ["Pool", "InlinePool", "LocalPool", "DaskPool", "local_pool", "worker_count",
           "step_reporter"]

log = logging.getLogger(__name__)

Report = Callable[[int, int, int], None]      # (task index, step done, steps)

#: this process's link to the parent: set in a local worker by ``_init_worker``, in
#: the parent by ``InlinePool`` while it runs a task
_WORKER: Dict[str, object] = {"stop": None, "report": None}


def step_reporter(index: int) -> Callable[[int, int], None]:
    """The progress callback ``(k, n)`` of the run of task ``index`` (see the module)."""
    stop, report = _WORKER["stop"], _WORKER["report"]

    def progress(k: int, n: int) -> None:
        if report is not None:
            report(index, k, n)
        if stop is not None and stop.is_set():
            from ..running.signals import active
            request = active()
            if request is not None and not request:
                request.request(signal.SIGTERM)    # the master stops at the next step
    return progress


def stopping() -> bool:
    """Whether the parent has asked the job to stop (a task checks before it starts)."""
    stop = _WORKER["stop"]
    return stop is not None and stop.is_set()


def worker_count(jobs: Optional[int], n_tasks: int, what: str = "paper") -> int:
    """Processes for ``n_tasks`` runs: ``jobs`` (default: the cores), capped at the
    number of cores and of runs."""
    cores = os.cpu_count() or 1
    if jobs is not None and jobs < 1:
        raise OrchestratorError(f"{what}: --jobs {jobs}: give 1 or more processes")
    capped = max(1, min(jobs or cores, cores, n_tasks))
    if jobs and capped < jobs:
        log.info("%s: --jobs %d capped at %d (%d runs, %d cores)", what, jobs, capped,
                 n_tasks, cores)
    return capped


class Pool:
    """The interface (see the module). ``workers``: how many tasks run at once;
    ``reports_steps``: whether the tasks' steps reach ``report``."""

    workers = 1
    reports_steps = False

    def submit(self, fn: Callable, task, key: str):
        raise NotImplementedError

    def wait(self, futures: Set, timeout: float) -> Tuple[Set, Set]:
        raise NotImplementedError

    def stop(self, futures: Iterable) -> None:
        """Cancel the tasks not started; ask the running ones to stop at a step."""
        raise NotImplementedError

    def terminate(self) -> None:
        """End the running tasks now (they did not stop when asked)."""

    def close(self) -> None:
        pass

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Flag:
    """The stop flag of tasks run in this process."""

    def __init__(self) -> None:
        self.flag = False

    def set(self) -> None:
        self.flag = True

    def is_set(self) -> bool:
        return self.flag


class InlinePool(Pool):
    """The tasks one after the other in this process (``--jobs 1``): a task runs when
    it is waited for, so a stop between two tasks leaves the rest not started."""

    reports_steps = True

    def __init__(self, report: Optional[Report] = None) -> None:
        self.report = report
        self.flag = _Flag()
        self._queue: Dict[Future, Tuple[Callable, object]] = {}

    def submit(self, fn, task, key):
        f: Future = Future()
        self._queue[f] = (fn, task)
        return f

    def wait(self, futures, timeout):
        futures = set(futures)
        done = {f for f in futures if f.done()}
        if not done:
            f = next(f for f in self._queue if f in futures)
            fn, task = self._queue.pop(f)
            if f.set_running_or_notify_cancel():
                saved = dict(_WORKER)
                _WORKER.update(stop=self.flag, report=self.report)
                try:
                    f.set_result(fn(task))
                except Exception as exc:  # noqa: BLE001 - the engine says which task
                    f.set_exception(exc)
                finally:
                    _WORKER.update(saved)
            done = {f}
        return done, futures - done

    def stop(self, futures):
        self.flag.set()
        for f in futures:
            f.cancel()


def _init_worker(stop_event, queue) -> None:
    """In each local worker: the parent's stop event and progress queue. An idle
    worker ignores SIGINT (the run in progress has its own handler, ``running.signals``,
    while it runs); a SIGTERM to the worker asks its run to stop."""
    _WORKER["stop"] = stop_event
    _WORKER["report"] = lambda i, k, n: queue.put((i, k, n))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: stop_event.set())


class LocalPool(Pool):
    """``workers`` processes of this machine (``ProcessPoolExecutor``); the steps they
    report come back through a queue to ``report``, read by a thread of this process."""

    reports_steps = True

    def __init__(self, workers: int, report: Optional[Report] = None) -> None:
        self.workers = workers
        ctx = multiprocessing.get_context()
        self.event = ctx.Event()
        self.queue = ctx.Queue()
        self.report = report
        self._listening = threading.Event()
        self._listening.set()
        self._listener = threading.Thread(target=self._listen, daemon=True)
        self._listener.start()
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                        initializer=_init_worker,
                                        initargs=(self.event, self.queue))

    def _listen(self) -> None:
        while self._listening.is_set():
            try:
                i, k, n = self.queue.get(timeout=0.2)
            except (_queue.Empty, OSError, ValueError, EOFError):
                continue
            if self.report is not None:
                self.report(i, k, n)

    def submit(self, fn, task, key):
        return self.pool.submit(fn, task)

    def wait(self, futures, timeout):
        done, pending = _wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)
        return set(done), set(pending)

    def stop(self, futures):
        self.event.set()
        for f in futures:
            f.cancel()

    def terminate(self) -> None:
        for child in multiprocessing.active_children():
            child.terminate()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        self._listening.clear()
        self._listener.join(timeout=2.0)


def local_pool(workers: int, report: Optional[Report] = None) -> Pool:
    """This process for one worker, a process pool for more."""
    return InlinePool(report) if workers <= 1 else LocalPool(workers, report)


class DaskPool(Pool):
    """The workers of a Dask ``client`` (a ``LocalCluster`` or a scheduler's). A task
    key is kept, so that a rescheduled run is one task; a stop cancels every task not
    finished (a Dask worker cannot be asked to stop a run midway)."""

    def __init__(self, client, priority: Optional[Callable[[object], int]] = None) -> None:
        self.client = client
        self.priority = priority
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def submit(self, fn, task, key):
        prio = self.priority(task) if self.priority is not None else 0
        return self.client.submit(fn, task, key=key, pure=False, priority=prio)

    def wait(self, futures, timeout):
        from distributed import wait
        from distributed.client import FuturesCancelledError
        cancelled = {f for f in futures if f.cancelled()}
        live = [f for f in futures if f not in cancelled]
        if cancelled or not live:            # Dask's wait refuses cancelled futures
            return cancelled, set(live)
        try:
            done, pending = wait(live, timeout=timeout, return_when=FIRST_COMPLETED)
        except TimeoutError:
            return set(), set(live)
        except FuturesCancelledError:        # cancelled meanwhile: the next wait has it
            return set(), set(live)
        return set(done), set(pending)

    def stop(self, futures):
        futures = list(futures)
        if futures:
            self.client.cancel(futures)
