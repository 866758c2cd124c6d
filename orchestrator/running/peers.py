"""Run an exported SSP in the peers: libcosim (through libcosimpy) and fmpy's
``simulate_ssp``. Used by the interoperability tests, the benchmark and the docs.

Both peers step every FMU from ``t_k`` to ``t_k+1`` first and transfer outputs to
inputs afterwards (Jacobi), so a controller acts on values one step old, and each
feed-through hop (leader controller -> follower controller) adds one more step. Their
rows are returned on our grid: row ``k`` holds the outputs at ``t_k``, for
``k = 1..N`` (fmpy records after each step, under the time the step started from;
libcosim's row 0 is its initial state and is dropped so both peers cover the same
rows).

libcosim aborts the whole process when an FMU fails inside one of its worker threads,
so the tests and the benchmark call it through ``python -m orchestrator.running.peers`` in a
child process.

From the command line, ``--out FOLDER`` writes what ``formation-cosim run`` writes:
``results.csv`` (libcosim: rows ``k = 0..N``, its initial state included, so 32,001
rows for the paper's 160 s; fmpy's ``simulate_ssp`` records no initial state, so its
rows are ``k = 1..N``), ``summary.json`` with the same metrics, and ``formation.json``
(``formation-cosim plot`` reads the folder). ``--out FILE.npz`` keeps the columns and
rows ``k = 1..N`` of both peers, for the comparisons.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

__all__ = ["run_libcosim", "run_libcosim_fmu", "run_fmpy_ssp", "run_in_child"]


def run_libcosim(ssp: Path, stop: float, initial: bool = False
                 ) -> Tuple[List[str], np.ndarray, float]:
    """``(columns, rows, wall_s)``: every output of every component in the SSD's order,
    rows ``k = 1..N`` (``initial``: ``k = 0..N``, libcosim's initial state first) with
    ``time`` first. The step is the SSP's ``osp:FixedStepAlgorithm``."""
    from libcosimpy.CosimExecution import CosimExecution
    from ..networks.ssp import load_system
    net = load_system(ssp)             # an .ssp, a bare .ssd or an unpacked folder
    n_steps = int(round((stop - net.experiment.start) / net.experiment.step))
    _quiet_libcosim()
    started = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp))
    columns, rows = _libcosim_record(ex, list(net.blocks), n_steps, stop,
                                     first=0 if initial else 1)
    return columns, rows, time.perf_counter() - started


def run_libcosim_fmu(fmu: Path, stop: float, step: float, name: str = "unit",
                     start: Optional[Dict[str, float]] = None
                     ) -> Tuple[List[str], np.ndarray, float]:
    """One FMU alone in libcosim; ``start`` sets Real parameters and inputs before the
    run (libcosim's initial values); rows ``k = 1..N``."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    n_steps = int(round(stop / step))
    _quiet_libcosim()
    started = time.perf_counter()
    ex = CosimExecution.from_step_size(int(round(step * 1e9)))
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=str(Path(fmu).resolve()),
                                               instance_name=name))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(index)}
    for var, value in (start or {}).items():
        ex.real_initial_value(index, refs[var], float(value))
    columns, rows = _libcosim_record(ex, [name], n_steps, stop)
    return columns, rows, time.perf_counter() - started


def _quiet_libcosim() -> None:
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)


def _libcosim_record(ex, order: List[str], n_steps: int, stop: float, first: int = 1):
    """Observe every Real output with a time series, run to ``stop``, return
    ``(columns, rows)`` for steps ``first..n_steps``."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver
    observed: List[Tuple[int, int, str]] = []
    for info in sorted(ex.slave_infos(), key=lambda s: order.index(s.name.decode())):
        name = info.name.decode()
        for v in ex.slave_variables(info.index):
            if v.causality == CosimVariableCausality.OUTPUT.value and \
                    v.type == CosimVariableType.REAL.value:
                observed.append((info.index, v.reference, f"{name}.{v.name.decode()}"))
    ts = CosimObserver.create_time_series(buffer_size=n_steps + 1)
    ex.add_observer(ts)
    for idx, vr, _ in observed:
        ts.start_time_series(idx, vr, CosimVariableType.REAL)
    if not ex.simulate_until(int(round(stop * 1e9))):
        raise RuntimeError(f"libcosim: the simulation failed: {ex.status()}")
    count = n_steps - first + 1
    columns, data = ["time"], []
    for idx, vr, col in observed:
        times, vals = _samples(ts, idx, vr, first, count)
        if len(vals) != count:
            raise RuntimeError(f"libcosim: {len(vals)} samples of {col}, expected {count}")
        if not data:
            data.append(np.array(times, dtype=float) * 1e-9)
        columns.append(col)
        data.append(np.array(vals))
    return columns, np.column_stack(data)


def _samples(ts, idx: int, vr: int, first: int, count: int):
    """``(times [ns], values)`` of steps ``first .. first + count - 1`` through
    libcosimpy's ``time_series_real_samples``. libcosimpy 0.0.6 trims what it returns
    by counting the step numbers equal to 0, so a range that starts at step 0 (the
    initial state) loses its last sample: step 0 is read alone (with the sample after
    it, which the trim then drops), and the rest from step 1."""
    if first == 0:
        t0, _, v0 = ts.time_series_real_samples(idx, vr, 0, 2)
        times, values = _samples(ts, idx, vr, 1, count - 1) if count > 1 else ([], [])
        return list(t0[:1]) + list(times), list(v0[:1]) + list(values)
    times, _, values = ts.time_series_real_samples(idx, vr, first, count)
    return times, values


def run_fmpy_ssp(ssp: Path, stop: float, step: float) -> Tuple[List[str], np.ndarray, float]:
    """``(columns, rows, wall_s)`` from fmpy's ``simulate_ssp``, with the parameters
    handed over as fmpy needs them (``fmpy_parameter_set``); rows ``k = 1..N``."""
    from fmpy.ssp.simulation import simulate_ssp
    from ..networks.ssp import fmpy_parameter_set, load_ssp
    started = time.perf_counter()
    net = load_ssp(ssp)
    res = simulate_ssp(str(ssp), start_time=net.experiment.start, stop_time=stop,
                       step_size=step, parameter_set=fmpy_parameter_set(net))
    wall = time.perf_counter() - started
    n = int(round((stop - net.experiment.start) / step))
    res = res[:n]                 # time accumulates by +=, which may add one row
    # fmpy records every connector; the inputs among them are the wires' ends (inputs
    # are declared only when wired), the rest are the outputs
    inputs = {c.dst for c in net.connections}
    columns = ["time"] + [c for c in res.dtype.names[1:] if c not in inputs]
    rows = np.column_stack([net.experiment.start + step * np.arange(1, len(res) + 1)]
                           + [res[c] for c in columns[1:]])
    return columns, rows, wall


def run_in_child(peer: str, ssp: Path, stop: float, step: float, out: Path,
                 timeout: float = 600.0, start: Optional[Dict[str, float]] = None) -> Dict:
    """Run one peer in a fresh Python process; return its JSON report (wall time,
    peak memory) and leave the rows in ``out`` (``.npz``)."""
    import subprocess
    cmd = [sys.executable, "-m", "orchestrator.running.peers", peer, str(ssp), "--stop", repr(stop),
           "--step", repr(step), "--out", str(out)]
    for k, v in (start or {}).items():
        cmd += ["--start", f"{k}={v!r}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{peer} on {ssp} failed with exit code {proc.returncode}:\n"
                           f"{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


PEER_PACKAGES = {"libcosim": "libcosimpy", "libcosim-fmu": "libcosimpy",
                 "fmpy-ssp": "fmpy"}


def write_run_folder(peer: str, ssp: Path, columns: List[str], rows: np.ndarray,
                     wall: float, stop: float, step: float, out: Path) -> dict:
    """``results.csv``, ``summary.json`` (the metrics of ``formation-cosim run``) and
    ``formation.json`` of a peer's rows in ``out``; return the summary."""
    from ..analysis.plots import write_formation
    from ..networks.ssp import load_ssp
    from .master import RunResult
    from ..files.atomic import write_json
    from ..files.csv import write_csv
    from .results import summary
    net = load_ssp(ssp)
    net.experiment.stop, net.experiment.step = stop, step
    out.mkdir(parents=True, exist_ok=True)
    result = RunResult(rows=rows, columns=list(columns[1:]), status="ok",
                       steps=int(round((stop - net.experiment.start) / step)),
                       wall_s=wall, backend=peer, stepping="jacobi")
    if peer == "fmpy-ssp":
        result.warnings.append("fmpy's simulate_ssp records no initial state: rows "
                               "k = 1..N, the metrics over them")
    write_csv(out / "results.csv", result)
    s = summary(result, net)
    write_json(out / "summary.json", s)
    write_formation(net, out)
    return s


def main(argv=None) -> int:
    """``python -m orchestrator.running.peers PEER SSP --stop T --step H --out OUT``:
    one line on stdout (JSON: wall time, rows, peak memory); errors in one line on
    stderr, exit 2 (bad input, a missing package) or 1 (the peer failed)."""
    import resource
    ap = argparse.ArgumentParser(prog="python -m orchestrator.running.peers",
                                 description="run an SSP in libcosim or fmpy's "
                                 "simulate_ssp, and write its results as formation-cosim "
                                 "run does")
    ap.add_argument("peer", choices=["libcosim", "fmpy-ssp", "libcosim-fmu"],
                    help="libcosim (through libcosimpy), fmpy-ssp (fmpy's simulate_ssp) "
                         "or libcosim-fmu (one FMU alone in libcosim)")
    ap.add_argument("ssp", type=Path, help="the .ssp (or the .fmu for libcosim-fmu)")
    ap.add_argument("--stop", type=float, required=True, help="stop time [s]")
    ap.add_argument("--step", type=float, required=True,
                    help="communication step [s] (libcosim takes the SSP's own)")
    ap.add_argument("--out", type=Path,
                    help="a folder: results.csv, summary.json, formation.json as "
                         "formation-cosim run writes; or FILE.npz: columns and rows")
    ap.add_argument("--start", action="append", default=[], metavar="NAME=VALUE",
                    help="libcosim-fmu: a Real parameter or input value (repeatable)")
    args = ap.parse_args(argv)
    prog = "python -m orchestrator.running.peers"
    package = PEER_PACKAGES[args.peer]
    try:
        __import__(package)
    except ImportError:
        print(f"{prog}: error: {args.peer} needs the Python package {package}, which is "
              f"not installed: pip install {package} (it comes with pip install -e "
              "\".[test]\")", file=sys.stderr)
        return 2
    if not args.ssp.exists():
        print(f"{prog}: error: {args.ssp}: no such file", file=sys.stderr)
        return 2
    folder = args.out is not None and args.out.suffix.lower() != ".npz"
    try:
        if args.peer == "libcosim":
            columns, rows, wall = run_libcosim(args.ssp, args.stop, initial=folder)
        elif args.peer == "libcosim-fmu":
            start = dict((k, float(v)) for k, v in (x.split("=", 1) for x in args.start))
            columns, rows, wall = run_libcosim_fmu(args.ssp, args.stop, args.step, start=start)
        else:
            columns, rows, wall = run_fmpy_ssp(args.ssp, args.stop, args.step)
    except RuntimeError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    report = {"peer": args.peer, "wall_s": wall, "rows": int(len(rows)),
              "columns": len(columns) - 1}
    if folder and args.peer != "libcosim-fmu":
        s = write_run_folder(args.peer, args.ssp, columns, rows, wall, args.stop,
                             args.step, args.out)
        report["out"] = str(args.out)
        if "rms" in s:
            report["rms"] = s["rms"]
    elif args.out:
        np.savez(args.out, columns=np.array(columns), rows=rows)
    report["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    from ..exit import end
    end(main(), native=True)        # libcosim and fmpy load the FMUs' libraries here
