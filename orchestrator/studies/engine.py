"""Run a study on Dask distributed: one task per run, rows written as runs finish.

A study is one use of the engine of many runs (``orchestrator.batch``): its tasks go
to a ``DaskPool`` through ``run_many`` (the signal handling ``paper`` and ``compare``
have), each run goes through ``run``'s path (``batch.engine.run_one``) into a scratch
folder of its worker, and the study's folder is locked while it runs.

By default a ``LocalCluster`` with one single-threaded worker process per core (a
pythonfmu FMU holds the GIL while it steps, so threads would not run side by side);
``scheduler="tcp://HOST:8786"`` sends the runs to a cluster started with ``dask
scheduler`` and ``dask worker``. A worker needs only the package installed: the FMUs
are built once here and shipped to every worker (also to one that joins or restarts
later) by a worker plugin, which writes them into the worker's own scratch folder.

A task never raises: a run that fails is a row with ``status = "failed"`` and the
reason. A worker lost mid-run has its tasks rescheduled by the scheduler; a run whose
worker died on it ``distributed.scheduler.allowed-failures`` + 1 times (a run that ends
its process) is a row with ``status = "crashed"`` and its grid point, and the study goes
on. The client writes each run's row once, keyed by its content hash, so a run that was
rescheduled or finished twice still appears once.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

from ..errors import OutputExistsError, RunInterrupted
from ..formation.roles import formation_of
from .spec import CONTROLLER, Run, Study, StudyError, apply, check_factors, expand, load_study
from .table import (TABLE_CSV, TABLE_PARQUET, TableWriter, columns_for, flatten_summary,
                    read_journal, settling_times)

__all__ = ["run_study", "execute", "base_networks", "tasks_of", "ShipFiles",
           "IgnoreInterrupt", "Outcome", "STUDY_FILE", "check_cluster", "differences"]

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
        from ..files.atomic import write_bytes
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        for name, data in self.files.items():
            write_bytes(partial / name, data, fsync=False)
        os.replace(partial, folder)       # the folder whole: a rename, no helper for it

    def teardown(self, worker) -> None:
        shutil.rmtree(shipped_folder(worker.local_directory, self.digest), ignore_errors=True)


class IgnoreInterrupt(_PluginBase):
    """A local cluster's workers ignore SIGINT, now and after a restart: Ctrl-C reaches
    the whole process group, and the client alone stops the study (workers that died
    with it made Dask log a ``CommClosedError`` traceback); the client closes them."""

    name = "formation-cosim-ignore-sigint"

    def setup(self, worker) -> None:
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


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


#: the scratch folders of runs on a worker: ``fcosim_run_<pid>_*`` (one left by a worker
#: killed with SIGKILL is removed by the next run there)
RUN_PREFIX = "fcosim_run_"


def _execute(task: dict, fmu_dir: Optional[Path]) -> dict:
    import tempfile
    from ..batch.engine import run_one
    from ..errors import SimulationError
    from ..networks.network import Network
    from ..running.master import RunOptions
    from ..running.store import remove_stale_temp_dirs
    started = time.perf_counter()
    row = {"run": task["run"], "hash": task["hash"], "sample": task["sample"],
           **task["values"], "status": "ok", "reason": ""}
    series = None
    scratch = None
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
        followers = list(formation_of(net).followers) if formation_of(net) is not None else []
        remove_stale_temp_dirs((RUN_PREFIX,))
        scratch = Path(tempfile.mkdtemp(prefix=f"{RUN_PREFIX}{os.getpid()}_"))
        one = run_one(net, scratch / "run", options=RunOptions(
            backend=task["backend"], fmu_dir=fmu_dir, on_limit=task["on_limit"]),
            output=_output(net, task["keep_rows"]), t_settle=task["t_settle"],
            keep=[f"{f}_ctrl.{e}" for f in followers for e in ("e_L", "e_Psi")])
        if one.error:
            row["status"], row["reason"] = "failed", one.error
        s = one.summary
        if s is not None:
            t = one.columns.column("time")
            row["flags"] = float(len(s.get("flags", [])))
            row["t_end"] = float(t[-1]) if len(t) else None
            if formation_of(net) is not None and s["rows"]:
                metrics = {k: v for k, v in s.items() if k not in _ABOUT_FILES}
                row.update(flatten_summary(metrics, followers))
                row.update({f"settle.{k}": v for k, v in settling_times(
                    one.columns.column, followers, tuple(task["settle_band"])).items()})
            if task["keep_rows"] and s["rows"]:
                series = (scratch / "run" / s["results"]).read_bytes()
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a crash
        row["status"] = "failed"
        row["reason"] = str(exc) if isinstance(exc, (StudyError, SimulationError)) else (
            f"{type(exc).__name__}: {exc}")
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    row["reason"] = _one_line(row["reason"])     # one row, one line, whatever the cause
    row["wall_s"] = time.perf_counter() - started
    return {"row": row, "series": series}


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


#: what ``run_into`` adds to a summary about its files, not metrics of the run
_ABOUT_FILES = {"results", "rows_written", "signal", "fmu_messages"}


def _output(net, keep_rows: bool):
    """What a study's run writes in its scratch folder: with ``--keep-rows`` every
    output at every step (sent to the study's ``rows/``), else the time of its first and
    last rows only (the row of the table is made from the metrics, from every row)."""
    from ..running.job import OutputOptions
    if keep_rows:                  # every output at every step, as docs/studies.md says
        return OutputOptions(record="all")
    exp = net.experiment
    steps = int(round((exp.stop - exp.start) / exp.step)) if exp.step > 0 else 1
    return OutputOptions(variables=["time"], interval=max(1, steps))


# -- progress ------------------------------------------------------------------------------
class _Runs:
    """The study's progress: runs done and failed on the one progress display
    (``orchestrator.progress.Progress``), and its messages (``say``)."""

    def __init__(self, total: int, quiet: bool, stream=None, desc: str = "study") -> None:
        from ..progress import Progress
        self.total, self.quiet, self.already = total, quiet, 0
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self.bar = None if quiet else Progress(total, unit="run", desc=desc,
                                               stream=self.stream)

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=self.stream, flush=True)

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        if self.bar is not None:
            self.bar.update(self.already + self.done, self.total,
                            note=f"{self.failed} failed")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# -- the client side -----------------------------------------------------------------------
def _prepare_out(study: Optional[Study], out: Path, resume: bool, force: bool) -> Study:
    out = Path(out)
    stored = out / STUDY_FILE
    if resume and stored.is_file():
        kept = load_study(stored)
        changed = [] if study is None else differences(kept, study)
        if not changed:
            return kept
        if not force:
            raise StudyError(f"--resume: {out} holds another study ({stored}): "
                             f"{'; '.join(changed)}; resume it as it is, pass --force to "
                             "start this one there instead, or choose another --out")
        resume = False                     # --force: this study, started again
    if study is None:
        raise StudyError(f"--resume: {out} holds no {STUDY_FILE}; give the study to run")
    from ..running.store import LOCK_NAME
    if any(p.name != LOCK_NAME for p in out.iterdir()) and not resume:
        if not force:
            raise OutputExistsError(f"{out}: the output folder is not empty; pass --resume "
                                    "to continue the study in it, --force to start again, "
                                    "or choose another --out")
        for name in (TABLE_CSV, TABLE_PARQUET, STUDY_FILE, "stale.csv"):
            (out / name).unlink(missing_ok=True)
        shutil.rmtree(out / "rows", ignore_errors=True)
        shutil.rmtree(out / "figures", ignore_errors=True)
    study.save(stored)
    return study


def differences(kept: Study, given: Study) -> List[str]:
    """What ``given`` changes in the ``kept`` study, one phrase per key or factor:
    ``stop 8.0 kept, 9.0 given``."""
    a, b = kept.to_dict(), given.to_dict()
    out = []
    for table in ("study", "factors"):
        ka, kb = a[table], b[table]
        for key in list(ka) + [k for k in kb if k not in ka]:
            if ka.get(key) != kb.get(key):
                name = key if table == "study" else f"factor {key}"
                out.append(f"{name} {_shown(ka.get(key))} kept, {_shown(kb.get(key))} given")
    return out


def _shown(value) -> str:
    return "(none)" if value is None else repr(value)


def base_networks(study: Study) -> dict:
    """The base network for each controller value (one entry, None, without a
    controller factor), with the study's stop and step."""
    from ..formation.load import load_network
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


def check_cluster(scheduler: Optional[str], workers: Optional[int]) -> None:
    """Refuse, in one line, ``--workers`` below 1 or with ``--scheduler``, and a
    ``--scheduler`` that is not a Dask address (``tcp://HOST:PORT``, ``HOST:PORT``)."""
    if scheduler is None:
        if workers is not None and workers < 1:
            raise StudyError(f"--workers {workers}: need at least 1")
        return
    if workers is not None:
        raise StudyError("--workers sizes the local cluster; a cluster given by "
                         "--scheduler has the workers started there")
    from distributed.comm.addressing import get_address_host_port
    address = scheduler
    try:
        _, port = get_address_host_port(address)
    except ValueError as exc:
        raise StudyError(f"--scheduler {address!r}: not a Dask scheduler address ({exc}); "
                         "give tcp://HOST:PORT, as `dask scheduler` prints it") from None
    if not 0 < port < 65536:
        raise StudyError(f"--scheduler {address!r}: port {port} is not 1..65535")


def _client(scheduler: Optional[str], workers: Optional[int]):
    from distributed import Client, LocalCluster
    if not logging.getLogger("formation_cosim").isEnabledFor(logging.INFO):
        # Dask logs every worker's start and stop at INFO; -v shows them
        for name in ("distributed", "distributed.scheduler", "distributed.nanny",
                     "distributed.core", "distributed.worker", "distributed.http.proxy"):
            logging.getLogger(name).setLevel(logging.WARNING)
    check_cluster(scheduler, workers)
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise StudyError(f"--scheduler {scheduler}: cannot connect ({exc}); start it "
                             "with `dask scheduler` and check the address") from None
        return client, None
    n = workers if workers is not None else (os.cpu_count() or 1)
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


def _lost_row(run: Run, exc: BaseException) -> dict:
    """The row of a run whose task gave no row: ``crashed`` when its worker died on it
    ``distributed.scheduler.allowed-failures`` + 1 times (Dask's ``KilledWorker``: the
    run ends its process, by ``os._exit``, a segfault or the kernel's OOM killer),
    ``failed`` for any other error of the cluster. One line either way."""
    from distributed import KilledWorker
    if isinstance(exc, KilledWorker):
        status = "crashed"
        reason = ("its worker process died each time it ran it (ended by the run: "
                  "os._exit, a crash in native code, out of memory); Dask gave it up "
                  "after distributed.scheduler.allowed-failures retries")
    else:
        status = "failed"
        reason = f"the task failed on the cluster: {type(exc).__name__}: {exc}"
    return {"run": run.run, "hash": run.hash, "sample": run.sample, **run.values,
            "status": status, "reason": _one_line(reason)}


def run_study(study: Optional[Study], out: Path, workers: Optional[int] = None,
              scheduler: Optional[str] = None, resume: bool = False, force: bool = False,
              keep_rows: bool = False, quiet: bool = False, fmu_dir: Optional[Path] = None,
              plots: bool = True, on_row: Optional[Callable[[dict], None]] = None,
              stream=None) -> Outcome:
    """Run every run of ``study`` not yet in ``out``'s table; see the module docstring.
    ``out`` is locked while the study runs (``running.store.OutputFolder``): a second
    study into it is refused in one line.

    ``study=None`` with ``resume=True`` continues the study kept in ``out``."""
    from ..running.signals import stop_signals
    from ..running.store import OutputFolder
    started = time.monotonic()
    check_cluster(scheduler, workers)      # refused before a folder is made
    nets = base_networks(study) if study is not None else None
    # the signals are a request to stop from the first moment to the last, so that a
    # SIGTERM while the cluster starts or closes stops the study as one in a run does
    with stop_signals() as stop, OutputFolder(out, force=True, what="--out") as folder:
        out = folder.path
        given = study
        study = _prepare_out(study, out, resume, force)
        outcome = _run_locked(study, out, workers, scheduler, resume, keep_rows, quiet,
                              fmu_dir, plots, on_row, stream, stop,
                              nets if study is given else None)
    outcome.wall_s = time.monotonic() - started
    return outcome


def _run_locked(study, out, workers, scheduler, resume, keep_rows, quiet, fmu_dir, plots,
                on_row, stream, stop, nets) -> Outcome:
    import tempfile
    from ..files.atomic import write_bytes
    nets = nets or base_networks(study)
    runs = expand(study)
    columns = columns_for([f.name for f in study.factors], formation_of(next(iter(nets.values()))))
    header, kept = read_journal(out / TABLE_CSV)
    progress = _Runs(len(runs), quiet, stream, study.name)
    by_hash = {r.hash: r for r in runs}
    if kept and header != columns:
        raise StudyError(f"{out / TABLE_CSV}: its columns are not this study's; choose "
                         "another --out")
    stale = [r for r in kept if r["hash"] not in by_hash]
    kept = [r for r in kept if r["hash"] in by_hash]
    if stale:
        with tempfile.TemporaryDirectory(dir=out, prefix=".stale-") as tmp:
            TableWriter(Path(tmp), columns, stale).close()
            write_bytes(out / "stale.csv", (Path(tmp) / TABLE_CSV).read_bytes())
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
        if todo and not stop:
            _run_tasks(study, todo, nets, writer, progress, outcome, workers, scheduler,
                       keep_rows, fmu_dir, on_row)
    finally:
        progress.close()
        writer.finish()          # both files from the journal's rows, whatever ended it
    if stop:
        exc = RunInterrupted(f"{stop.describe()}: {len(writer.rows)} of {len(runs)} runs "
                             f"are in {out / TABLE_CSV}; continue with --resume --out {out}")
        exc.exit_code = stop.exit_code
        raise exc
    outcome.failed = sum(1 for r in writer.rows if r["status"] != "ok")
    if plots:
        from .plots import study_figures
        outcome.figures = study_figures(study, writer.rows, out / "figures")
    return outcome


def _run_tasks(study, todo, nets, writer, progress, outcome, workers, scheduler,
               keep_rows, fmu_dir, on_row):
    """The runs ``todo`` on the engine of many runs over the study's Dask client (a
    signal that stops them is in the study's stop request)."""
    from ..batch.engine import run_many
    from ..batch.pools import DaskPool
    plugin, shipped = _shipping(study, nets, fmu_dir)
    digest = plugin.digest if plugin else None
    t = time.monotonic()
    with study_client(scheduler, workers, plugin) as client:
        outcome.cluster_s = time.monotonic() - t
        t = time.monotonic()
        outcome.dashboard = _dashboard(client)
        pool = DaskPool(client, priority=lambda task: -task["run"])
        where = f"the cluster at {scheduler}" if scheduler else "a local cluster"
        progress.say(f"{study.name}: {len(todo)} runs on {where} of {pool.workers} workers"
                     + (f"; dashboard {outcome.dashboard}" if outcome.dashboard else ""))

        def done(i: int, value) -> None:
            run = todo[i]
            if isinstance(value, BaseException):
                row, series = _lost_row(run, value), None
            else:
                row, series = value["row"], value["series"]
            if not writer.add(row):
                return
            if series is not None:
                _write_series(writer.out, row["run"], series)
            outcome.done += 1
            progress.update(row["status"] != "ok")
            if on_row is not None:
                on_row(row)

        tasks = [_task(study, run, nets, digest, shipped, keep_rows) for run in todo]
        run_many(execute, tasks, pool, on_done=done,
                 keys=[f"fcosim-run-{run.hash[:24]}" for run in todo])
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
        if cluster is not None:
            client.register_plugin(IgnoreInterrupt())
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


def _write_series(out: Path, run: int, data: bytes) -> None:
    """A run's ``results.csv`` (``--keep-rows``) as ``rows/run-NNNNN.csv``."""
    from ..files.atomic import write_bytes
    folder = out / "rows"
    folder.mkdir(exist_ok=True)
    write_bytes(folder / f"run-{run:05d}.csv", data, fsync=False)
