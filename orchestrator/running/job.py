"""A run into an output folder, nothing lost: what ``formation-cosim run`` does.

``run_into(net, out, ...)``:

1. removes the temporary folders of runs killed earlier (``store.remove_stale_temp_dirs``);
2. takes the output folder (``store.OutputFolder``: checked, locked, one run at a time);
3. runs the master, on a copy of the caller's options, with a ``DiskObserver``: before
   the first row it refuses a run over ``max_rows`` rows or larger than the disk's free
   space, then it streams the chosen columns to ``results.csv`` (or Parquet, NPZ) and
   keeps on disk the columns the network's annotations read (``kept_columns``: a
   formation's metrics), so memory stays flat whatever the run's length;
4. whatever ended the run (its end, a failure, SIGINT, SIGTERM, SIGHUP), renames the
   results into place, computes the summary from every row (``results.summary``: the
   run's facts and each annotation's part), and writes ``summary.json`` (and
   ``strings.csv`` for String outputs) through temporary names.

Signals that arrive while the results are written are kept until they are complete.
"""
from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

from ..errors import OrchestratorError, RunInterrupted, SimulationError
from ..fmi.units import fmu_logger
from ..networks.network import annotation_kind
from .master import RunOptions, simulate
from .observers import Observer, RunInfo
from .recorder import DiskRecorder, recording
from .results import MissingColumn, RunResult, summary
from .signals import stop_signals
from .store import MAX_ROWS, OutputFolder, check_capacity, remove_stale_temp_dirs

__all__ = ["OutputOptions", "DiskObserver", "run_into"]

log = logging.getLogger(__name__)


@dataclass
class OutputOptions:
    """What a run writes: ``--record``, ``--output-variables``, ``--output-interval``
    (``None``: the record's own), ``--format``, ``--max-rows`` (``recorder.recording``)."""

    variables: List[str] = field(default_factory=list)
    interval: Optional[int] = None
    record: str = "reader"
    fmt: str = "csv"
    max_rows: int = MAX_ROWS


class DiskObserver(Observer):
    """The master's observer that streams to a ``DiskRecorder``."""

    def __init__(self, folder: OutputFolder, output: OutputOptions,
                 metric_cols: Sequence[str] = (),
                 suggest: Callable = lambda columns, t0, t_end: None) -> None:
        """``suggest(columns, t0, t_end)``: what the network's annotations would record
        by default (``Annotation.recording``), or None."""
        self.folder, self.output, self.metric_cols = folder, output, list(metric_cols)
        self.suggest = suggest
        self.recorder: Optional[DiskRecorder] = None

    def start(self, info: RunInfo) -> None:
        o = self.output
        variables, interval, whole = recording(
            o.record, o.variables, o.interval,
            self.suggest(info.columns, info.start, info.start + info.n_steps * info.step))
        kept = -(-(info.n_steps + 1) // interval)
        check_capacity(self.folder.path, info.n_steps + 1, len(info.columns), o.max_rows)
        if kept > o.max_rows:       # pragma: no cover - implied by the check above
            raise SimulationError(f"{kept} rows over --max-rows {o.max_rows}")
        self.recorder = DiskRecorder(self.folder, info.columns, variables, interval,
                                     o.fmt, self.metric_cols, whole)

    def record(self, rows, first) -> None:
        self.recorder.rows(rows)


def run_into(net, out: Path, *, force: bool = False, options: Optional[RunOptions] = None,
             output: Optional[OutputOptions] = None,
             t_settle: Optional[float] = None, files: Optional[Dict[str, str]] = None,
             pieces: bool = True,
             ) -> Tuple[RunResult, dict, Optional[Union[SimulationError, RunInterrupted]]]:
    """Run ``net`` into the folder ``out``; ``(result, summary, error)`` where
    ``error`` is the ``SimulationError`` of a run that failed, or the ``RunInterrupted``
    of one that was stopped (its rows
    and summary are written all the same, and ``files``, name -> text, beside them).
    ``t_settle`` goes to the summary (``results.summary``). ``options`` is not
    changed. Bad input raises before anything runs. ``pieces``: the metrics read each
    column in pieces, so memory stays flat whatever the run's length; ``False``: each
    column whole, as the many-run jobs (``orchestrator.batch``) always summed them."""
    options = options or RunOptions()
    output = output or OutputOptions()
    remove_stale_temp_dirs()
    with stop_signals() as stop, OutputFolder(out, force) as folder, \
            _MessageLog(folder) as messages:
        cols = [c for name, value in net.annotations.items()
                for c in annotation_kind(name).kept_columns(value)]

        def suggest(columns, t0, t_end):
            # what the annotations' readers use (the first that says)
            for name, value in net.annotations.items():
                s = annotation_kind(name).recording(net, value, columns, t0, t_end,
                                                    t_settle)
                if s is not None:
                    return s
            return None
        disk = DiskObserver(folder, output, cols, suggest)
        ours = dataclasses.replace(options, observers=[*options.observers, disk],
                                   keep_rows=False)
        error: Optional[Union[SimulationError, RunInterrupted]] = None
        try:
            result = simulate(net, ours)
        except BaseException as exc:
            if not isinstance(exc, (SimulationError, RunInterrupted)) or exc.result is None or (
                    disk.recorder is None):
                if disk.recorder is not None:
                    disk.recorder.close(commit=False)
                messages.close()
                folder.discard()       # refused before its first row: nothing left
                raise
            error, result = exc, exc.result
        rec = disk.recorder
        try:
            result.reader = _missing_as_metrics_error(rec.column)
            if pieces:
                result.chunks = _missing_as_metrics_error(rec.chunks)
            s = summary(result, net, t_settle)
            s["results"] = rec.file.name
            s["rows_written"] = rec.kept
            if stop:
                s["signal"] = stop.describe()
        finally:
            rec.close(commit=True)
        if messages.count:
            s["fmu_messages"] = {"count": messages.count, "file": LOG_FILE}
        folder.write_json("summary.json", s)
        for name, text in (files or {}).items():
            folder.write_text(name, text)
        if result.strings:
            from ..files.strings import STRINGS_FILE, strings_csv
            folder.write_text(STRINGS_FILE, strings_csv(result))
        if stop and error is None:
            # the run had ended: the signal came while the results were written
            log.warning("%s while the results were written; they are complete",
                        stop.describe())
    return result, s, error


#: every message of the run's FMUs (the master keeps only the newest per instance)
LOG_FILE = "fmu.log"


class _MessageLog:
    """Every FMU message of a run into ``fmu.log`` in its folder, through a temporary
    name like every result; the file is left out when no FMU said anything."""

    def __init__(self, folder: OutputFolder) -> None:
        self.folder, self.count = folder, 0

    def __enter__(self) -> "_MessageLog":
        self.tmp, fd = self.folder.create(LOG_FILE)
        self.fh = open(fd, "w", encoding="utf-8", errors="replace", closefd=True)
        self.logger = fmu_logger()
        self.logger.sink = self._write
        return self

    def _write(self, line: str) -> None:
        self.count += 1
        self.fh.write(line)

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.fh.closed:
            return
        self.logger.sink = None
        self.fh.close()
        if self.count:
            self.folder.commit(self.tmp, LOG_FILE)
        else:
            os.unlink(self.tmp)


def _missing_as_metrics_error(read):
    """``read(name)`` with an absent column as ``MissingColumn`` (the summary then says
    which metrics it could not compute)."""
    def call(name: str):
        try:
            return read(name)
        except KeyError:
            raise MissingColumn(name) from None
    return call
