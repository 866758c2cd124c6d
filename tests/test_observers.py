"""The rows of a run on plain blocks in process: on the grid ``t_0 + k h`` with steps of
``t_k+1 - t_k``, in chunks and across their edges (1, 511, 512, 513 rows), to every
observer once, and what a failing observer does."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.errors import SimulationError
from orchestrator.networks.network import Network
from orchestrator.running import master as master_mod
from orchestrator.running.master import RunOptions, simulate
from orchestrator.running.observers import CHUNK_ROWS, Observer
from conftest import clock_net


# -- the grid ------------------------------------------------------------------------
def test_rows_are_on_the_grid_and_each_step_is_the_difference_of_two_grid_points(blocks):
    # start 0.25, h = 0.001, 1300 steps: over two chunks of rows, and times that are
    # not sums of h (t_k = t_0 + k h, the step t_k+1 - t_k, as fmpy takes them)
    t0, h, n = 0.25, 0.001, 1300
    assert n + 1 > 2 * CHUNK_ROWS
    net = clock_net(blocks, stop=t0 + n * h, step=h, start=t0)
    r = simulate(net, backend="inprocess")
    grid = np.array([t0 + k * h for k in range(n + 1)])
    assert r.status == "ok" and r.steps == n and r.recorded == n + 1 == len(r.rows)
    assert np.array_equal(r.column("time"), grid)
    assert np.array_equal(r.column("c.t"), grid)              # stepped to t_k+1 exactly
    assert np.array_equal(r.column("c.h")[1:], np.diff(grid))
    assert r.column("c.h")[0] == 0.0
    # the follower sees the clock of the same time point (zero delay)
    assert np.array_equal(r.column("f.e_L"), grid) and np.array_equal(r.column("f.y"), 2 * grid)
    assert r.columns == ["c.t", "c.h", "c.y", "c.guard_hits", "f.e_L", "f.y"]
    assert r.backend == "inprocess" and r.stepping == "zero-delay"
    assert 60 > r.wall_s >= r.loop_s > 0.0 and r.warnings == [] and r.reason in ("", None)


def test_progress_is_told_after_each_chunk_and_at_the_end(blocks):
    seen = []
    n = 1300
    simulate(clock_net(blocks, stop=n * 0.001, step=0.001), backend="inprocess",
             progress=lambda k, total: seen.append((k, total)))
    chunks = [min((j + 1) * CHUNK_ROWS, n + 1) - 1 for j in range(math.ceil((n + 1) / CHUNK_ROWS))]
    assert seen == [(k, n) for k in chunks] + [(n, n)]


def test_without_rows_in_memory_an_observer_still_gets_every_row_once(blocks):
    class Count(Observer):
        def __init__(self):
            self.firsts, self.rows = [], []

        def record(self, rows, first):
            self.firsts.append(first)
            self.rows.append(rows.copy())

    obs = Count()
    n = 1100
    net = clock_net(blocks, stop=n * 0.001, step=0.001)
    r = master_mod.Master(net, RunOptions(backend="inprocess", keep_rows=False,
                                          observers=[obs])).run()
    assert r.rows.shape == (0, 7) and r.recorded == n + 1 and r.steps == n
    assert obs.firsts == [0, CHUNK_ROWS, 2 * CHUNK_ROWS]
    rows = np.concatenate(obs.rows)
    assert np.array_equal(rows[:, 0], [k * 0.001 for k in range(n + 1)])


# -- the edges of the loop ---------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, CHUNK_ROWS - 1, CHUNK_ROWS, CHUNK_ROWS + 1])
def test_runs_of_any_length_keep_every_row_across_the_chunks(blocks, n):
    # one step; a last chunk of one row (n = 512: 513 rows); a chunk exactly full
    class Info(Observer):
        def start(self, info):
            self.info = info

        def finish(self, rows_recorded):
            self.finished = rows_recorded

    obs = Info()
    net = clock_net(blocks, stop=0.5 + n * 0.01, step=0.01, start=0.5)
    r = master_mod.Master(net, RunOptions(backend="inprocess", observers=[obs])).run()
    assert r.steps == n and r.recorded == n + 1 == len(r.rows) == obs.finished
    assert np.array_equal(r.column("time"), [0.5 + k * 0.01 for k in range(n + 1)])
    i = obs.info
    assert (i.columns, i.n_steps, i.start, i.step) == (r.columns, n, 0.5, 0.01)


def test_a_stop_in_a_later_chunk_keeps_the_rows_until_its_row(blocks):
    n = 1300
    with pytest.raises(SimulationError) as e:
        simulate(clock_net(blocks, stop=n * 0.001, step=0.001, bad_at=0.7, mode=1),
                 backend="inprocess")
    assert str(e.value).startswith("c.y is nan at t = 0.7 s (step k = 700)")
    r = e.value.result
    assert len(r.rows) == 701 == r.recorded and r.steps == 700
    assert not np.isnan(r.rows[:-1, 1:]).any()


def test_a_stop_at_the_first_row_has_no_step(blocks):
    with pytest.raises(SimulationError, match=r"^c\.y is nan at t = 0\.0 s \(step k = 0\)"):
        simulate(clock_net(blocks, bad_at=0.0, mode=1), backend="inprocess")
    try:
        simulate(clock_net(blocks, bad_at=0.0, mode=1), backend="inprocess")
    except SimulationError as exc:
        assert exc.result.steps == 0 and exc.result.recorded == 1


def test_an_observer_that_fails_is_the_reason_and_the_rows_are_kept(blocks, caplog):
    class Broken(Observer):
        def record(self, rows, first):
            raise OSError("disk full")

    caplog.set_level("WARNING", logger="orchestrator.running.master")
    net = clock_net(blocks)
    with pytest.raises(SimulationError) as e:
        master_mod.Master(net, RunOptions(backend="inprocess", observers=[Broken()])).run()
    assert str(e.value) == "at t = 1.0 s: OSError: disk full"
    assert [r.getMessage() for r in caplog.records] == ["while keeping the rows: disk full"]


def test_a_network_of_one_output_column_runs(blocks):
    net = Network(name="one")
    net.experiment.stop, net.experiment.step = 0.3, 0.1
    net.add("s", f"{blocks}:Sink")
    r = simulate(net, backend="inprocess")
    assert r.columns == ["s.s"] and list(r.column("s.s")) == [0.0] * 4
