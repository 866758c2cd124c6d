"""A shortened paper run through FMUs: chattering, convergence, figures, and
summary.json recomputed from the CSVs; the default output small; a diverging run, a
short stop, a late chattering window and SIGTERM each leave tables, figures of what
exists and one line."""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import largest_prime_factor
from orchestrator.analysis.paper import run_paper
from orchestrator.batch.pools import worker_count
from orchestrator.errors import SimulationError
from orchestrator.files.csv import read_csv

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def paper(tmp_path_factory, fmu_paths):
    out = tmp_path_factory.mktemp("paper")
    summary = run_paper(out, stop=40.0, t_settle=20.0, quiet=True, record="all",
                        animation="none")
    return out, summary


def test_four_runs_complete(paper):
    out, s = paper
    assert [(r["scenario"], r["controller"]) for r in s["runs"]] == [
        ("kinematic", "sbsmc"), ("kinematic", "afsbsmc"), ("disturbed", "sbsmc"), ("disturbed", "afsbsmc")]
    assert all(r["status"] == "ok" and r["rows"] == 8001 for r in s["runs"])
    assert json.loads((out / "summary.json").read_text())["runs"] == s["runs"]
    tables = (out / "tables.md").read_text()
    assert "Table 2" in tables and "t = 0..40 s" in tables and "160" not in tables.split("\n")[2]
    assert "MATH" ".md" not in tables      # the design notes are not the users'
    # the leader runs the same law in both runs: no row of ratio 1 for it
    assert "| kinematic | i |" not in tables and "| kinematic | j | v" in tables


def _run(s, scen, ctrl):
    return next(r for r in s["runs"] if r["scenario"] == scen and r["controller"] == ctrl)


@pytest.mark.parametrize("scen,followers", [("kinematic", "jkl"), ("disturbed", "j")])
def test_afsbsmc_total_variation_far_below_sbsmc(paper, scen, followers):
    _, s = paper
    sb, af = _run(s, scen, "sbsmc"), _run(s, scen, "afsbsmc")
    for f in followers:
        assert sb["chattering"][f]["v"]["tv_per_s"] > 10 * af["chattering"][f]["v"]["tv_per_s"]
        assert sb["chattering"][f]["v"]["sign_changes"] > 10 * af["chattering"][f]["v"]["sign_changes"]


def test_sbsmc_k_does_not_slide_while_the_pulse_exceeds_its_gain(paper):
    # Disturbed, [20 s, 37 s): rho = +0.03 m/s > g = 0.01, so SBSMC cannot reach the
    # surface: sigma*_1 of k keeps one sign and v does not chatter in the 40 s window.
    # (Over the full 160 s, k chatters 35 times more than under AFSBSMC.)
    out, s = paper
    cols, rows = read_csv(out / _run(s, "disturbed", "sbsmc")["csv"])
    t = rows[:, 0]
    s1 = rows[(t >= 20.0) & (t < 37.0), cols.index("k_ctrl.sigma_star1")]
    assert np.all(s1 > 0) or np.all(s1 < 0)
    assert _run(s, "disturbed", "sbsmc")["chattering"]["k"]["v"]["sign_changes"] < 50


def test_formation_errors_fall_from_their_initial_values(paper):
    # Every run but SBSMC under the disturbance: its +0.03 m/s pulse on [12, 37) s
    # exceeds SBSMC's g = 0.01, so SBSMC's errors stay large there while AFSBSMC,
    # which needs no bound, rejects it (the paper's claim).
    out, s = paper
    late_rms = {}
    for r in s["runs"]:
        cols, rows = read_csv(out / r["csv"])
        for f in ("j", "k", "l"):
            e = np.hypot(rows[:, cols.index(f"{f}_ctrl.e_L")], rows[:, cols.index(f"{f}_ctrl.e_Psi")])
            late = e[rows[:, 0] >= 30.0]
            late_rms[r["scenario"], r["controller"], f] = np.sqrt(np.mean(late ** 2))
            if (r["scenario"], r["controller"]) != ("disturbed", "sbsmc"):
                assert late_rms[r["scenario"], r["controller"], f] < 0.6 * e[0], (r["scenario"], r["controller"], f)
    for f in ("j", "k", "l"):
        assert late_rms["disturbed", "afsbsmc", f] < 0.5 * late_rms["disturbed", "sbsmc", f]


def test_every_figure_is_a_png_with_a_panel_per_controller(paper):
    out, s = paper
    assert len(s["figures"]) == 6
    from PIL import Image
    for name in s["figures"]:
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000
        with Image.open(out / name) as im:
            w, h = im.size
            assert w > 1.5 * h or "velocities" in name     # two panels side by side
            assert w > 1000


def _rms(col):
    return math.sqrt(sum(x * x for x in col) / len(col))


def _chattering(t, u, t_settle):
    """docs/metrics.md, written out again: TV per second, sign changes of the nonzero
    increments, the share of the power of u - mean(u) above 5 Hz over the window's last
    m rows, m the largest count whose prime factors are at most 97."""
    keep = [k for k in range(len(t)) if t[k] >= t_settle - 1e-9]
    tw, uw = [t[k] for k in keep], [u[k] for k in keep]
    du = [b - a for a, b in zip(uw, uw[1:])]
    signs = [d > 0 for d in du if d != 0]
    changes = sum(a != b for a, b in zip(signs, signs[1:]))
    m = len(uw)
    while largest_prime_factor(m) > 97:       # the FFT's rows: the window's last m
        m -= 1
    uf = uw[len(uw) - m:]
    x = np.array(uf) - sum(uf) / len(uf)
    power = np.abs(np.fft.rfft(x)[1:]) ** 2              # without the mean's bin
    freq = np.arange(1, len(power) + 1) / (len(x) * (tw[1] - tw[0]))
    total = power.sum()
    return {"tv_per_s": sum(abs(d) for d in du) / (tw[-1] - tw[0]), "sign_changes": changes,
            "hf_power_ratio": power[freq > 5.0].sum() / total if total > 0 else 0.0}


def test_summary_equals_a_recomputation_from_the_csv(paper):
    # The formulas of docs/metrics.md written out here in plain Python, independent of
    # orchestrator.formation.metrics, applied to the CSV columns.
    out, s = paper
    on_disk = json.loads((out / "summary.json").read_text())
    for r, saved in zip(s["runs"], on_disk["runs"]):
        assert saved == r
        cols, rows = read_csv(out / r["csv"])
        col = {c: rows[:, k].tolist() for k, c in enumerate(cols)}
        for f in ("j", "k", "l"):
            assert r["rms"][f]["L"] == pytest.approx(_rms(col[f"{f}_ctrl.e_L"]), rel=1e-12)
            assert r["rms"][f]["Psi"] == pytest.approx(_rms(col[f"{f}_ctrl.e_Psi"]), rel=1e-12)
        err = [math.hypot(a - b, c - d) for a, b, c, d in
               zip(col["reference.x"], col["i.x"], col["reference.y"], col["i.y"])]
        assert r["leader_rms"] == pytest.approx(_rms(err), rel=1e-12)
        assert r["leader_final"] == pytest.approx(err[-1], rel=1e-12)
        for robot in "ijkl":
            assert r["guard_hits"][robot] == int(col[f"{robot}_ctrl.guard_hits"][-1])
            for ch in ("v", "omega"):
                want = _chattering(col["time"], col[f"{robot}_ctrl.{ch}"], s["t_settle"])
                got = r["chattering"][robot][ch]
                assert got["sign_changes"] == want["sign_changes"], (robot, ch)
                assert got["tv_per_s"] == pytest.approx(want["tv_per_s"], rel=1e-9)
                assert got["hf_power_ratio"] == pytest.approx(want["hf_power_ratio"],
                                                              rel=1e-9, abs=1e-15)


def test_every_run_folder_is_plotted_and_read_back(paper):
    out, s = paper
    from orchestrator.analysis.plots import load_run
    run = load_run(out / s["runs"][0]["folder"])
    assert run.robots == ["i", "j", "k", "l"] and run.controller == "Sbsmc"
    assert len(run.t) == 8001


def test_jobs_are_capped_at_the_runs_and_the_cores():
    cores = os.cpu_count() or 1
    assert worker_count(100, 4) == min(4, cores)
    assert worker_count(None, 4) == min(4, cores)
    assert worker_count(1, 4) == 1
    with pytest.raises(Exception, match="--jobs 0"):
        worker_count(0, 4)


def test_default_output_is_small_and_has_the_animations(tmp_path, fmu_paths):
    # 10 s of the paper's 160: what the default records grows with the stop time
    out = tmp_path / "p"
    s = run_paper(out, stop=10.0, t_settle=5.0, quiet=True)
    at_160 = 0.0
    for r in s["runs"]:
        assert r["rows"] == 2001
        cols, rows = read_csv(out / r["csv"])
        # every 10th row, and every row of the zoom window [5, 5.5] s (90 more)
        assert len(rows) == 201 + 90 and rows[-1, 0] == 10.0
        at_160 += (out / r["csv"]).stat().st_size / len(rows) * (3201 + 90)
    assert at_160 < 16e6, at_160             # under 16 MB of CSVs at 160 s
    assert s["animations"] == ["animation_kinematic.gif", "animation_disturbed.gif"]
    from PIL import Image
    for name in s["animations"]:
        with Image.open(out / name) as im:
            assert im.n_frames >= 10 and im.size[0] > 600     # two panels
    for name in s["figures"]:
        with Image.open(out / name) as im:
            assert im.size[0] > 800 and len(im.convert("RGB").getcolors(1 << 20)) > 200


def test_a_diverging_run_gives_marked_tables_figures_and_one_line(tmp_path, fmu_paths):
    out = tmp_path / "p"
    with pytest.raises(SimulationError) as info:
        run_paper(out, stop=20.0, step=0.1, t_settle=5.0, quiet=True, animation="none")
    message = str(info.value)
    assert message.startswith("paper: ") and "\n" not in message and "diverged" in message
    s = json.loads((out / "summary.json").read_text())
    failed = [r for r in s["runs"] if r["status"] == "failed"]
    assert failed and all(r["t_end"] < 20.0 for r in failed)
    tables = (out / "tables.md").read_text()
    assert "*" in tables and "stopped early" in tables
    assert len(s["figures"]) == 6 and all((out / f).is_file() for f in s["figures"])


@pytest.mark.parametrize("stop,t_settle", [(10.0, 20.0), (10.0, 200.0)])
def test_a_chattering_window_past_the_end_is_marked_n_a(tmp_path, fmu_paths, stop, t_settle):
    out = tmp_path / "p"
    with pytest.raises(SimulationError, match="--t-settle"):
        run_paper(out, stop=stop, t_settle=t_settle, quiet=True, animation="none")
    tables = (out / "tables.md").read_text()
    assert f"t = 0..{stop:g} s" in tables and "n/a" in tables
    assert "is empty" in tables
    assert len(json.loads((out / "summary.json").read_text())["figures"]) == 6


def sigterm_paper(out, *extra):
    """``(exit code, stderr, the workers' pids)`` of a long ``paper`` into ``out`` sent
    SIGTERM a second after its workers started their runs."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "paper", "--out", str(out),
                             "--stop", "4000", "--jobs", "2", "--animation", "none", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("runs/*")) and time.monotonic() < deadline:
            time.sleep(0.2)     # the workers have started their runs
        time.sleep(1.0)
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                              text=True).stdout.split()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err, kids


def test_sigterm_stops_the_workers_and_keeps_their_rows(tmp_path, fmu_paths):
    out = tmp_path / "p"
    code, err, kids = sigterm_paper(out)
    assert code == 143, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("formation-cosim: error: paper: stopped by SIGTERM")
    assert not [k for k in kids if os.path.exists(f"/proc/{k}")], "workers left running"
    s = json.loads((out / "summary.json").read_text())
    started = [r for r in s["runs"] if r["status"] != "skipped"]
    assert started and all(r["rows"] >= 1 for r in started)
    for r in started:
        _, rows = read_csv(out / r["csv"])
        assert len(rows) >= 1


# -- issue 26: one recording definition, figures when stopped, one file mode ------------
def test_paper_csvs_are_what_run_records_with_the_zoom_window_whole(tmp_path):
    from orchestrator.formation.reader import READER_EVERY, reader_columns
    s = run_paper(tmp_path / "p", stop=20.6, t_settle=20.0, quiet=True, backend="inprocess",
                  animation="none")
    info = json.loads((tmp_path / "p" / s["runs"][0]["folder"] / "formation.json").read_text())
    for r in s["runs"]:
        names, rows = read_csv(tmp_path / "p" / r["csv"])
        assert list(names[1:]) == reader_columns(info, names[1:])
        assert {f"{f}_ctrl.sigma_star1" for f in info["followers"]} <= set(names)
        t = rows[:, 0]
        assert len(t[(t >= 20.0) & (t <= 20.5)]) == 101    # every step of the zoom window
        assert np.allclose(np.diff(t[t < 19.9]), READER_EVERY * 0.005)


def test_an_interrupted_paper_writes_the_figures_of_what_ran(tmp_path):
    out = tmp_path / "p"
    code, err, _ = sigterm_paper(out, "--backend", "inprocess")
    assert code == 143, err
    s = json.loads((out / "summary.json").read_text())
    assert s["figures"], s["problems"]
    for name in s["figures"]:
        assert (out / name).read_bytes()[:8] == PNG
    assert any(n.startswith("fig4_") for n in s["figures"])
    assert not list(out.glob("animation_*"))


def test_every_file_paper_writes_has_the_umasks_mode(tmp_path):
    old = os.umask(0o027)
    try:
        run_paper(tmp_path / "p", stop=0.5, t_settle=0.2, quiet=True, backend="inprocess",
                  animation="none")
    finally:
        os.umask(old)
    modes = {p.relative_to(tmp_path).as_posix(): p.stat().st_mode & 0o777
             for p in (tmp_path / "p").rglob("*") if p.is_file()}
    assert "p/summary.json" in modes and "p/runs/kinematic-sbsmc/results.csv" in modes
    assert set(modes.values()) == {0o640}, modes
