"""One FMU as a network of one (issue 25, case 1): ``run X.fmu`` as ``fmpy simulate``
runs it, on the Reference FMUs built from their sources (``reference_fmus.py``)."""
import numpy as np
import pytest

from conftest import run_cli
from orchestrator.files.folder import read_results
from orchestrator.networks.single_fmu import default_experiment, fmu_network
from reference_fmus import reference_fmu


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference_fmus")
    return {name: reference_fmu(name, folder) for name in ("Dahlquist", "Feedthrough")}


def fmpy_rows(path, **kw):
    from fmpy import simulate_fmu
    return simulate_fmu(str(path), **kw)


def test_run_of_one_fmu_equals_fmpy_simulate_bit_for_bit(ref, tmp_path, capsys):
    """``run Dahlquist.fmu --start k=2 --stop 3`` is ``fmpy simulate`` of the same FMU
    with the same start value: the same time points, every bit of x."""
    code, text, _ = run_cli(capsys, "run", ref["Dahlquist"], "--start", "k=2", "--stop", "3",
                            "--out", tmp_path / "d", "--quiet")
    assert code == 0 and "30 steps" in text
    names, rows = read_results(tmp_path / "d" / "results.csv")
    want = fmpy_rows(ref["Dahlquist"], start_values={"k": 2.0}, stop_time=3.0)
    assert names == ["time", "Dahlquist.x"]
    assert np.array_equal(rows[:, 0], want["time"])
    assert np.array_equal(rows[:, 1], want["x"])
    assert not np.array_equal(want["x"], fmpy_rows(ref["Dahlquist"], stop_time=3.0)["x"])


def test_one_fmu_records_every_output_with_fmpys_default_experiment(ref):
    """Feedthrough's DefaultExperiment has a stop and no step: fmpy's auto interval,
    and every output of every type equal to fmpy's."""
    from orchestrator.running.master import simulate
    net = fmu_network(ref["Feedthrough"])
    assert (net.experiment.start, net.experiment.stop) == (0.0, 2.0)
    result = simulate(net)
    want = fmpy_rows(ref["Feedthrough"])
    assert np.array_equal(result.rows[:, 0], want["time"])
    from fmpy import read_model_description
    md = read_model_description(str(ref["Feedthrough"]))
    numeric = [v.name for v in md.modelVariables
               if v.causality == "output" and v.type != "String"]
    assert [c.split(".", 1)[1] for c in result.columns] == numeric
    assert [s[1] for s in result.strings] == ["Feedthrough.String_output"]
    compared = [n for n in want.dtype.names if n != "time"]
    assert len(compared) >= 4
    for name in compared:
        k = result.columns.index(f"Feedthrough.{name}") + 1
        assert np.array_equal(result.rows[:, k], want[name].astype(float))


def test_default_step_follows_fmpys_rules():
    """stepSize doubled until at most 1000 steps; none: fmpy's auto interval."""
    from types import SimpleNamespace as NS
    from fmpy.util import auto_interval
    cs = NS(fixedInternalStepSize=None)
    md = NS(defaultExperiment=NS(startTime="1", stopTime="3", stepSize="0.001"),
            coSimulation=cs)
    e = default_experiment(md)
    assert (e.start, e.stop, e.step) == (1.0, 3.0, 0.002)
    assert default_experiment(md, stop=101.0).step == 0.128
    md.defaultExperiment = None
    e = default_experiment(md)
    assert (e.start, e.stop, e.step) == (0.0, 1.0, auto_interval(1.0))


def test_start_is_refused_for_a_network_and_a_bad_start_names_the_variable(ref, capsys,
                                                                         tmp_path):
    code, _, err = run_cli(capsys, "run", "kinematic", "--start", "k=2", "--quiet",
                           "--out", tmp_path / "k")
    assert code == 2 and "--set INSTANCE.PARAM=VALUE" in err
    code, _, err = run_cli(capsys, "run", ref["Dahlquist"], "--start", "k=two", "--quiet",
                           "--out", tmp_path / "d")
    assert code == 2 and "parameter 'k'" in err and "give a number" in err
    assert len(err.strip().splitlines()) == 1


INPUT = """time,Float64_continuous_input,Float64_discrete_input,Int32_input,Boolean_input
0,3,3,1,0
1,3,3,1,0
1,2,2,1,1
2,3,3,5,1
3,3.5,3,2,0
"""


def test_run_with_fmpys_input_file_equals_fmpy_simulate_bit_for_bit(ref, tmp_path, capsys):
    """Interpolated Real, held discrete Real, Integer and Boolean inputs, an event (a
    repeated time) and changes of discrete values: every output as fmpy's."""
    from fmpy.util import read_csv
    (tmp_path / "in.csv").write_text(INPUT)
    code, text, err = run_cli(capsys, "run", ref["Feedthrough"], "--input", tmp_path / "in.csv",
                              "--stop", "4", "--step", "0.1", "--out", tmp_path / "o",
                              "--quiet")
    assert code == 0 and "40 steps" in text, err
    names, rows = read_results(tmp_path / "o" / "results.csv")
    want = fmpy_rows(ref["Feedthrough"], input=read_csv(str(tmp_path / "in.csv")),
                     stop_time=4.0, output_interval=0.1)
    assert np.array_equal(rows[:, 0], want["time"])
    for name in want.dtype.names[1:]:
        got = rows[:, names.index(f"Feedthrough.{name}")]
        assert np.array_equal(got, want[name].astype(float)), name
    moving = rows[:, names.index("Feedthrough.Float64_continuous_output")]
    assert len(set(moving)) > 5
    assert set(rows[:, names.index("Feedthrough.Int32_output")]) == {1.0, 2.0, 5.0}


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace("1,2,2,1,1", "1.05,2,2,1,1").replace("1,3,3,1,0\n", "1.05,3,3,1,0\n"),
     "an input event at t = 1.05 s falls between the communication points"),
    (lambda t: t.replace("Int32_input", "Int32_output"),
     "column 'Int32_output' is not an input of the FMU"),
    (lambda t: t.replace("time,", "t,"), "the first column is 't'"),
])
def test_an_input_file_this_master_would_not_apply_as_fmpy_is_refused_in_one_line(
        ref, tmp_path, capsys, edit, message):
    (tmp_path / "in.csv").write_text(edit(INPUT))
    code, _, err = run_cli(capsys, "run", ref["Feedthrough"], "--input", tmp_path / "in.csv",
                           "--stop", "4", "--step", "0.1", "--quiet", "--out", tmp_path / "o")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_input_is_refused_for_a_network(tmp_path, capsys):
    (tmp_path / "in.csv").write_text(INPUT)
    code, _, err = run_cli(capsys, "run", "kinematic", "--input", tmp_path / "in.csv",
                           "--quiet", "--out", tmp_path / "k")
    assert code == 2 and "in a network wire a block to them" in err
