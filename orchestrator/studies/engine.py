"""Run a study on Dask distributed: one task per run, rows written as runs finish.

By default a ``LocalCluster`` with one single-threaded worker process per core (a
pythonfmu FMU holds the GIL while it steps, so threads would not run side by side);
``scheduler="tcp://HOST:8786"`` sends the runs to a cluster started with ``dask
scheduler`` and ``dask worker``. A worker needs only the package installed: the FMUs
are built once here and shipped to every worker (also to one that joins or restarts
later) by a worker plugin, which writes them into the worker's own scratch folder.

A task never raises: a run that fails is a row with ``status = "failed"`` and the
reason. A worker lost mid-run has its tasks rescheduled by the scheduler; a run whose
worker died on it ``distributed.scheduler.allowed-failures`` times is a failed row. The
client writes each run's row once, keyed by its content hash, so a run that was
rescheduled or finished twice still appears once.
"""
from __future__ import annotations

import hashlib
import logging
import math
import os
import shutil
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

from ..errors import OutputExistsError, RunInterrupted
from .spec import CONTROLLER, Run, Study, StudyError, apply, check_factors, expand, load_study
from .table import (TABLE_CSV, TABLE_PARQUET, TableWriter, columns_for, flatten_summary,
                    read_journal, settling_times)

__all__ = ["run_study", "execute", "base_networks", "tasks_of", "ShipFiles", "Outcome", "Progress", "STUDY_FILE"]

log = logging.getLogger(__name__)

STUDY_FILE = "study.toml"
_SHIPPED_PREFIX = "fcosim-fmus-"


@dataclass
class Outcome:
    out: Path
    total: int
    skipped: int                  # already in the table (--resume)
    done: int                     # finished in this session
    failed: int                   # of the whole table
    wall_s: float
    figures: List[Path] = field(default_factory=list)
    dashboard: str = ""
    cluster_s: float = 0.0        # starting the cluster (or connecting) and the plugin
    tasks_s: float = 0.0          # from the first task submitted to the last row written


# -- the worker side ----------------------------------------------------------------------
try:
    from distributed import WorkerPlugin as _PluginBase
except ImportError:  # pragma: no cover - dask[distributed] is a runtime dependency
    _PluginBase = object


class ShipFiles(_PluginBase):
    """Write ``files`` (name -> bytes) into ``<worker scratch>/fcosim-fmus-<digest>``
    on every worker, now and on workers that join later."""

    def __init__(self, files: Dict[str, bytes]) -> None:
        h = hashlib.sha256()
        for name in sorted(files):
            h.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
        self.digest = h.hexdigest()[:16]
        self.name = f"formation-cosim-fmus-{self.digest}"
        self.files = dict(files)

    def setup(self, worker) -> None:
        folder = shipped_folder(worker.local_directory, self.digest)
        partial = folder.with_name(folder.name + ".partial")
        if folder.is_dir():
            return
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        for name, data in self.files.items():
            (partial / name).write_bytes(data)
        os.replace(partial, folder)

    def teardown(self, worker) -> None:
        shutil.rmtree(shipped_folder(worker.local_directory, self.digest), ignore_errors=True)


def shipped_folder(local_directory: str, digest: str) -> Path:
    return Path(local_directory) / f"{_SHIPPED_PREFIX}{digest}"


def execute(task: dict, fmu_dir: Optional[Path] = None) -> dict:
    """One run (on a worker): the table row, and the time series when asked for.
    ``fmu_dir``: the FMUs' folder when not run by a worker (the shipped ones otherwise).

    Never raises: any failure is the row's ``status = "failed"`` and ``reason``."""
    # what the master would log (a flagged guard, a bound) is in the row: flags, reason
    quiet = logging.getLogger("orchestrator")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        return _execute(task, fmu_dir)
    finally:
        quiet.setLevel(level)


def _execute(task: dict, fmu_dir: Optional[Path]) -> dict:
    from ..errors import SimulationError
    from ..networks.network import Network
    from ..running.master import simulate
    from ..running.results import summary
    started = time.perf_counter()
    row = {"run": task["run"], "hash": task["hash"], "sample": task["sample"],
           **task["values"], "status": "ok", "reason": ""}
    series = None
    try:
        net = Network.from_dict(task["net"], where=f"run {task['run']}")
        if task["fmus"] and fmu_dir is None:
            from distributed import get_worker
            fmu_dir = shipped_folder(get_worker().local_directory, task["fmus"])
            if not fmu_dir.is_dir():
                raise StudyError(f"run {task['run']}: the shipped FMUs are missing on this "
                                 f"worker ({fmu_dir}); the worker plugin did not run")
        if task["fmus"]:
            for inst, fname in task["shipped"].items():
                net.blocks[inst].fmu = str(Path(fmu_dir) / fname)
        result = None
        try:
            result = simulate(net, backend=task["backend"], fmu_dir=fmu_dir,
                              on_limit=task["on_limit"])
        except SimulationError as exc:
            result = exc.result
            row["status"], row["reason"] = "failed", str(exc)
        if result is not None:
            s = summary(result, net, task["t_settle"])
            row["flags"] = float(len(s.get("flags", [])))
            row["t_end"] = float(result.rows[-1, 0]) if len(result.rows) else None
            if net.formation is not None and len(result.rows):
                followers = list(net.formation.followers)
                row.update(flatten_summary(s, followers))
                row.update({f"settle.{k}": v for k, v in settling_times(
                    result.column, followers, tuple(task["settle_band"])).items()})
            if task["keep_rows"]:
                series = (list(result.columns), result.rows.copy())
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a crash
        row["status"] = "failed"
        row["reason"] = str(exc) if isinstance(exc, (StudyError, SimulationError)) else (
            f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - started
    return {"row": row, "series": series}


# -- progress ------------------------------------------------------------------------------
class Progress:
    """Runs done, failed and left with an ETA: one line rewritten in place on a
    terminal, plain lines (every 5 % or 30 s) otherwise."""

    def __init__(self, total: int, already: int, quiet: bool, stream=None) -> None:
        self.total, self.already, self.quiet = total, already, quiet
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.started = time.monotonic()
        self.done = self.failed = 0
        self._last_line = 0.0
        self._last_count = 0

    def say(self, text: str) -> None:
        if not self.quiet:
            if self.tty:
                self.stream.write("\r\033[K")
            print(text, file=self.stream, flush=True)

    def line(self) -> str:
        left = self.total - self.already - self.done
        elapsed = time.monotonic() - self.started
        eta = "?" if not self.done else _duration(elapsed / self.done * left)
        return (f"{self.already + self.done}/{self.total} runs done, {self.failed} failed, "
                f"{left} left, ETA {eta}")

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        if self.quiet:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
            self.stream.flush()
            return
        step = max(1, (self.total - self.already) // 20)
        if (self.done - self._last_count >= step or now - self._last_line >= 30.0
                or self.already + self.done == self.total):
            print(self.line(), file=self.stream, flush=True)
            self._last_line, self._last_count = now, self.done

    def close(self) -> None:
        if self.tty and not self.quiet and self.done:
            self.stream.write("\n")
            self.stream.flush()


def _duration(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


# -- the client side -----------------------------------------------------------------------
def _prepare_out(study: Optional[Study], out: Path, resume: bool, force: bool) -> Study:
    out = Path(out)
    stored = out / STUDY_FILE
    if resume and stored.is_file():
        kept = load_study(stored)
        if study is not None and study.to_dict() != kept.to_dict():
            raise StudyError(f"--resume: {out} holds another study ({stored}); resume it "
                             "without changing its factors, or choose another --out")
        return kept
    if study is None:
        raise StudyError(f"--resume: {out} holds no {STUDY_FILE}; give the study to run")
    if out.exists() and any(out.iterdir()) and not resume:
        if not force:
            raise OutputExistsError(f"{out}: the output folder is not empty; pass --resume "
                                    "to continue the study in it, --force to start again, "
                                    "or choose another --out")
        for name in (TABLE_CSV, TABLE_PARQUET, STUDY_FILE, "stale.csv"):
            (out / name).unlink(missing_ok=True)
        shutil.rmtree(out / "rows", ignore_errors=True)
        shutil.rmtree(out / "figures", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    study.save(stored)
    return study


def base_networks(study: Study) -> dict:
    """The base network for each controller value (one entry, None, without a
    controller factor), with the study's stop and step."""
    from ..networks.load import load_network
    controllers = next((f.values for f in study.factors if f.name == CONTROLLER), (None,))
    nets = {}
    for c in controllers:
        net = load_network(study.base, c)
        if study.stop is not None:
            net.experiment.stop = study.stop
        if study.step is not None:
            net.experiment.step = study.step
        net.check_structure()
        check_factors(study, net)
        nets[c] = net
    return nets


def _fmu_files(nets: dict, fmu_dir: Optional[Path]):
    """``(files, shipped)``: the FMU bytes to ship by file name, and per controller value
    the blocks whose FMU is a file rather than a built-in name (instance -> name)."""
    from blocks import registry
    from fmus.build import build_fmus
    from ..fmi.units import FmuCache, resolve_fmu
    used = {b.fmu for net in nets.values() for b in net.blocks.values()}
    builtin = sorted(n for n in used if registry.is_builtin(n))
    files: Dict[str, bytes] = {}
    for name, path in build_fmus(fmu_dir, names=builtin).items():
        files[f"{name}.fmu"] = Path(path).read_bytes()
    shipped: Dict[object, Dict[str, str]] = {}
    cache = FmuCache()
    try:
        for c, net in nets.items():
            shipped[c] = {}
            for inst, b in net.blocks.items():
                if registry.is_builtin(b.fmu):
                    continue
                data = resolve_fmu(b.fmu, where=f"block {inst!r}", fmu_dir=fmu_dir,
                                   cache=cache).read_bytes()
                fname = f"{hashlib.sha256(data).hexdigest()[:12]}-{Path(b.fmu).name}"
                if not fname.endswith(".fmu"):
                    fname += ".fmu"
                files[fname] = data
                shipped[c][inst] = fname
    finally:
        cache.close()
    return files, shipped


def tasks_of(study: Study, runs: List[Run], fmu_dir: Optional[Path] = None):
    """``(tasks, files)``: each run's task as ``execute`` takes it, and the FMU files it
    needs (name -> bytes; empty in-process). For running tasks without a cluster."""
    nets = base_networks(study)
    plugin, shipped = _shipping(study, nets, fmu_dir)
    digest = plugin.digest if plugin else None
    return ([_task(study, r, nets, digest, shipped, False) for r in runs],
            plugin.files if plugin else {})


def _shipping(study: Study, nets: dict, fmu_dir: Optional[Path]):
    """``(plugin, shipped)``: the worker plugin carrying the FMUs (None in-process) and
    the blocks whose FMU is a shipped file, per controller value."""
    if study.backend != "fmu":
        return None, {}
    files, shipped = _fmu_files(nets, fmu_dir)
    return ShipFiles(files), shipped


def _task(study: Study, run: Run, nets: dict, digest: Optional[str], shipped: dict,
          keep_rows: bool) -> dict:
    c = run.values.get(CONTROLLER)
    net = apply(nets[c].copy(), run.values)
    return {"run": run.run, "hash": run.hash, "sample": run.sample, "values": run.values,
            "net": net.to_dict(), "backend": study.backend, "t_settle": study.t_settle,
            "settle_band": list(study.settle_band), "on_limit": study.on_limit, "fmus": digest,
            "shipped": shipped.get(c, {}) if digest else {}, "keep_rows": keep_rows}


#: Dask settings of the local cluster's workers. A run holds the GIL from start to end,
#: so every wake-up of a worker's event loop thread takes it from the run. Dask's
#: statistical profiler samples the stacks each 10 ms (14 % of an in-process run, 37 %
#: of an FMU one): off. The event loop's health tick (20 ms), the system monitor
#: (500 ms, the dashboard's graphs) and the memory monitor (100 ms, the spill and pause
#: checks) together took 3.5 % of the worker's CPU time from its runs: 1 s, 2 s and
#: 500 ms. For a cluster started by hand the same as environment variables
#: (docs/studies.md).
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
}


def _client(scheduler: Optional[str], workers: Optional[int]):
    from distributed import Client, LocalCluster
    if not logging.getLogger("formation_cosim").isEnabledFor(logging.INFO):
        # Dask logs every worker's start and stop at INFO; -v shows them
        for name in ("distributed", "distributed.scheduler", "distributed.nanny",
                     "distributed.core", "distributed.worker", "distributed.http.proxy"):
            logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler:
        if workers is not None:
            raise StudyError("--workers sizes the local cluster; a cluster given by "
                             "--scheduler has the workers started there")
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise StudyError(f"--scheduler {scheduler}: cannot connect ({exc}); start it "
                             "with `dask scheduler` and check the address") from None
        return client, None
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise StudyError(f"--workers {n}: need at least 1")
    import dask
    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _dashboard(client) -> str:
    try:
        if "dashboard" in client.scheduler_info().get("services", {}):
            return client.dashboard_link
    except Exception:  # noqa: BLE001 - the address is a courtesy
        pass
    return ""


def _warm_up() -> None:
    """On each worker before the first task: the imports every run needs."""
    from ..running import master, results  # noqa: F401


def _pin(core: int) -> int:
    """Every thread of this worker on ``core``; new threads inherit it."""
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), {core})
        except OSError:               # a thread that ended meanwhile
            pass
    return core


def pin_workers(client) -> Dict[str, int]:
    """Each worker of a local cluster on a core of its own (Linux; not when there are
    more workers than cores this process may use). A run holds the GIL, and the
    worker's event-loop thread takes it now and then: on two cores the two threads'
    hand-overs cross between them, and the run went 7-13 % slower than in a plain loop;
    on one core 3.5 % (``docs/studies.md``)."""
    if not hasattr(os, "sched_setaffinity") or not os.path.isdir("/proc/self/task"):
        return {}
    cores = sorted(os.sched_getaffinity(0))
    workers = sorted(client.scheduler_info().get("workers", {}))
    if not workers or len(workers) > len(cores):
        return {}
    return {addr: client.run(_pin, cores[k], workers=[addr])[addr]
            for k, addr in enumerate(workers)}


def _failed_row(run: Run, reason: str) -> dict:
    return {"run": run.run, "hash": run.hash, "sample": run.sample, **run.values,
            "status": "failed", "reason": reason}


def run_study(study: Optional[Study], out: Path, workers: Optional[int] = None,
              scheduler: Optional[str] = None, resume: bool = False, force: bool = False,
              keep_rows: bool = False, quiet: bool = False, fmu_dir: Optional[Path] = None,
              plots: bool = True, on_row: Optional[Callable[[dict], None]] = None,
              stream=None) -> Outcome:
    """Run every run of ``study`` not yet in ``out``'s table; see the module docstring.

    ``study=None`` with ``resume=True`` continues the study kept in ``out``."""
    started = time.monotonic()
    out = Path(out)
    study = _prepare_out(study, out, resume, force)
    nets = base_networks(study)
    runs = expand(study)
    columns = columns_for([f.name for f in study.factors], next(iter(nets.values())).formation)
    header, kept = read_journal(out / TABLE_CSV)
    progress = Progress(len(runs), 0, quiet, stream)
    by_hash = {r.hash: r for r in runs}
    if kept and header != columns:
        raise StudyError(f"{out / TABLE_CSV}: its columns are not this study's; choose "
                         "another --out")
    stale = [r for r in kept if r["hash"] not in by_hash]
    kept = [r for r in kept if r["hash"] in by_hash]
    if stale:
        TableWriter(out, columns, stale).close()
        os.replace(out / TABLE_CSV, out / "stale.csv")
        progress.say(f"{len(stale)} rows of an older code version or study moved to "
                     f"{out / 'stale.csv'}")
    writer = TableWriter(out, columns, kept)
    todo = [r for r in runs if r.hash not in writer.hashes]
    progress.already = len(runs) - len(todo)
    if resume and progress.already:
        progress.say(f"resume: {progress.already} of {len(runs)} runs are in the table; "
                     f"running the {len(todo)} left")
    outcome = Outcome(out, len(runs), progress.already, 0, 0, 0.0)
    try:
        if todo:
            _run_tasks(study, todo, nets, writer, progress, outcome, workers, scheduler,
                       keep_rows, fmu_dir, on_row)
    except KeyboardInterrupt:
        writer.finish()
        raise RunInterrupted(f"interrupted: {len(writer.rows)} of {len(runs)} runs are in "
                             f"{out / TABLE_CSV}; continue with --resume --out {out}") from None
    finally:
        progress.close()
    writer.finish()
    outcome.failed = sum(1 for r in writer.rows if r["status"] != "ok")
    if plots:
        from .plots import study_figures
        outcome.figures = study_figures(study, writer.rows, out / "figures")
    outcome.wall_s = time.monotonic() - started
    return outcome


def _run_tasks(study, todo, nets, writer, progress, outcome, workers, scheduler,
               keep_rows, fmu_dir, on_row) -> None:
    from distributed import as_completed
    plugin, shipped = _shipping(study, nets, fmu_dir)
    digest = plugin.digest if plugin else None
    t = time.monotonic()
    with study_client(scheduler, workers, plugin) as client:
        outcome.cluster_s = time.monotonic() - t
        t = time.monotonic()
        outcome.dashboard = _dashboard(client)
        n_workers = len(client.scheduler_info().get("workers", {}))
        where = f"the cluster at {scheduler}" if scheduler else "a local cluster"
        progress.say(f"{study.name}: {len(todo)} runs on {where} of {n_workers} workers"
                     + (f"; dashboard {outcome.dashboard}" if outcome.dashboard else ""))
        futures = {}
        for run in todo:
            fut = client.submit(execute, _task(study, run, nets, digest, shipped, keep_rows),
                                key=f"fcosim-run-{run.hash[:24]}", pure=False,
                                priority=-run.run)
            futures[fut.key] = (fut, run)
        for fut, value in as_completed([f for f, _ in futures.values()], with_results=True,
                                       raise_errors=False):
            _, run = futures.pop(fut.key)
            if isinstance(value, BaseException):
                row = _failed_row(run, f"the task failed on the cluster: "
                                       f"{type(value).__name__}: {value}")
                series = None
            else:
                row, series = value["row"], value["series"]
            fut.release()
            if not writer.add(row):
                continue
            if series is not None:
                _write_series(writer.out, row["run"], *series)
            outcome.done += 1
            progress.update(row["status"] != "ok")
            if on_row is not None:
                on_row(row)
        outcome.tasks_s = time.monotonic() - t


@contextmanager
def study_client(scheduler: Optional[str] = None, workers: Optional[int] = None,
                 plugin: Optional[ShipFiles] = None):
    """The client a study's tasks are sent to: the cluster at ``scheduler``, or a local
    cluster of ``workers`` single-threaded worker processes (``WORKER_CONFIG``, each
    pinned to a core of its own); ``plugin`` ships the FMUs to every worker; each
    worker has imported what a run needs. Closed, with its cluster, on leaving."""
    client, cluster = _client(scheduler, workers)
    try:
        if plugin is not None:
            client.register_plugin(plugin)
        client.run(_warm_up)
        if cluster is not None:                # ours: one core per worker
            pin_workers(client)
        yield client
    finally:
        for closing in (client, cluster):
            if closing is None:
                continue
            try:
                closing.close()
            except Exception as exc:  # noqa: BLE001 - the rows are written already
                log.debug("closing %s: %s", type(closing).__name__, exc)


def _write_series(out: Path, run: int, columns, rows) -> None:
    from ..running.master import RunResult
    from ..running.results import write_csv
    folder = out / "rows"
    folder.mkdir(exist_ok=True)
    write_csv(RunResult(rows, columns), folder / f"run-{run:05d}.csv")
