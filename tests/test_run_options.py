"""The run options: each refused in one line, each good one taken, given by name only,
and what reaches the units."""
from __future__ import annotations

import math

import pytest

from orchestrator.errors import NetworkError
from orchestrator.running import master as master_mod
from orchestrator.running.master import RunOptions, simulate
from conftest import clock_net


# -- the options -----------------------------------------------------------------------
@pytest.mark.parametrize("field, value, message", [
    ("backend", "gpu", "unknown backend 'gpu': use fmu or inprocess"),
    ("stepping", "gauss", "unknown stepping 'gauss': use zero-delay or jacobi or "
                          "jacobi-zero-start"),
    ("on_limit", "warn", "on_limit = 'warn': use stop or flag"),
    ("algebraic_loops", "solve", "algebraic_loops = 'solve': use refuse or iterate"),
    ("step_timeout", 0, "--step-timeout 0: give a positive number of seconds"),
    ("step_timeout", -1.0, "--step-timeout -1.0: give a positive number of seconds"),
    ("step_timeout", math.inf, "--step-timeout inf: give a positive number of seconds"),
    ("step_timeout", math.nan, "--step-timeout nan: give a positive number of seconds"),
    ("step_timeout", "1", "--step-timeout '1': give a positive number of seconds"),
    ("limits", {"f.y": 0}, "--limit f.y=0: the bound must be a positive number"),
    ("limits", {"f.y": -2.0}, "--limit f.y=-2.0: the bound must be a positive number"),
    ("limits", {"f.y": math.inf}, "--limit f.y=inf: the bound must be a positive number"),
    ("limits", {"f.y": math.nan}, "--limit f.y=nan: the bound must be a positive number"),
    ("limits", {"f.y": True}, "--limit f.y=True: the bound must be a positive number"),
    ("limits", {"f.y": "1"}, "--limit f.y=1: the bound must be a positive number"),
])
def test_each_bad_option_is_refused_in_one_line(field, value, message):
    with pytest.raises(NetworkError) as e:
        RunOptions(**{field: value}).check()
    assert str(e.value) == message


@pytest.mark.parametrize("field, value", [
    ("backend", "fmu"), ("backend", "inprocess"), ("stepping", "zero-delay"),
    ("stepping", "jacobi"), ("stepping", "jacobi-zero-start"), ("on_limit", "stop"),
    ("on_limit", "flag"), ("algebraic_loops", "refuse"), ("algebraic_loops", "iterate"),
    ("step_timeout", None), ("step_timeout", 1e-6), ("step_timeout", 3),
    ("limits", {"f.y": 1e-9}), ("limits", {"f.y": 2}),
])
def test_each_good_option_is_taken(field, value):
    RunOptions(**{field: value}).check()


def test_simulate_takes_each_option_by_name_and_nothing_positionally(monkeypatch):
    got = []

    class Capture:
        def __init__(self, net, opts):
            got.append(opts)

        def run(self):
            return "ran"

    monkeypatch.setattr(master_mod, "Master", Capture)
    progress = print
    assert simulate("net", backend="inprocess", fmu_dir="dir", algebraic_loops="iterate",
                    progress=progress, step_timeout=2.5, stepping="jacobi",
                    limits={"a.b": 1.0}, on_limit="flag") == "ran"
    o = got[0]
    assert (o.backend, o.fmu_dir, o.algebraic_loops, o.progress, o.step_timeout,
            o.stepping, o.limits, o.on_limit) == ("inprocess", "dir", "iterate", progress,
                                                  2.5, "jacobi", {"a.b": 1.0}, "flag")
    assert o.keep_rows is True and o.isolate is False and o.observers == []
    with pytest.raises(TypeError):
        simulate("net", "inprocess")                  # an option by position: refused
    with pytest.raises(TypeError):
        RunOptions("fmu")
    assert RunOptions() == RunOptions(backend="fmu", fmu_dir=None, algebraic_loops="refuse",
                                      stepping="zero-delay", step_timeout=None, limits={},
                                      on_limit="stop", progress=None, observers=[],
                                      keep_rows=True, isolate=False)
    mine = RunOptions(backend="inprocess")
    assert simulate("net", mine) == "ran" and got[1] is mine
    assert simulate("net", options=mine) == "ran" and got[2] is mine
    with pytest.raises(TypeError, match="not both"):
        simulate("net", mine, backend="fmu")
    simulate("net")
    assert got[3].limits == {} and got[3].backend == "fmu"


def test_the_options_reach_the_units_and_their_interfaces(blocks, monkeypatch, tmp_path):
    seen = {}
    real_make, real_itfs = master_mod.make_unit, master_mod.interfaces_of

    def make(name, ref, **options):
        seen.setdefault("make", []).append(
            {k: v for k, v in options.items() if k != "cache"})
        return real_make(name, ref, **options)

    def itfs(net, *, fmu_dir, cache, backend):
        seen["itfs"] = (fmu_dir, backend)
        return real_itfs(net, fmu_dir=fmu_dir, cache=cache, backend=backend)
    monkeypatch.setattr(master_mod, "make_unit", make)
    monkeypatch.setattr(master_mod, "interfaces_of", itfs)
    net = clock_net(blocks)
    net.base = tmp_path
    master_mod.Master(net, RunOptions(backend="inprocess", fmu_dir=tmp_path / "fmus",
                                      isolate=True)).run()
    assert seen["itfs"] == (tmp_path / "fmus", "inprocess")
    # (the isolated unit's waits also get the step limit and the master's stop request)
    assert [{k: v for k, v in m.items() if k != "interrupted"} for m in seen["make"]] == [
        dict(backend="inprocess", fmu_dir=tmp_path / "fmus", base=tmp_path, isolate=True,
             step_timeout=None)] * 2
    assert all(callable(m["interrupted"]) for m in seen["make"])
