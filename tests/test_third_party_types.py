"""Third-party-style FMUs (C, compiled here; see tests/thirdparty.py) of every FMI type
through the master. Each numbered test is one case of the issue of a general FMI 2.0
master: every type runs, wires and parameters are typed, the schedule is per variable,
and each unit's results equal fmpy's ``simulate_fmu`` of the same FMU given the same
inputs, bit for bit."""
import numpy as np
import pytest

from conftest import (A_PARAMS, STEP, STOP, pair, run_cli, same_bits, warn_on_every_call,
                      wrap_units)
from orchestrator.errors import NetworkError, SimulationError
from orchestrator.networks.network import Network, save_toml
from orchestrator.running.master import simulate
from thirdparty import library, typed_fmu


def fmpy_unit(fmu, result, unit, inputs, start):
    """fmpy's simulate_fmu of one unit, its inputs the columns our run recorded."""
    from fmpy import simulate_fmu
    types = {"u_r": np.float64, "u_late": np.float64, "n_i": np.int32, "b_in": np.bool_,
             "mode": np.int32}
    t = result.column("time")
    sig = np.zeros(len(t), dtype=[("time", np.float64)] + [(i, types[i]) for i in inputs])
    sig["time"] = t
    for i, src in inputs.items():
        sig[i] = result.column(src)
    return simulate_fmu(str(fmu), start_time=0.0, stop_time=STOP, step_size=STEP,
                        output_interval=STEP, input=sig, start_values=start,
                        output=["x", "count", "tick", "y_ft", "n_out", "b_out", "mode_out"])


# 1 ------------------------------------------------------------------------------------
def test_1_every_type_runs_and_each_unit_equals_fmpy_simulate_fmu(fmu):
    r = simulate(pair(fmu))
    assert r.status == "ok" and len(r.rows) == round(STOP / STEP) + 1
    # Integer, Boolean and Enumeration columns exactly (Booleans as 0/1)
    assert list(r.column("A.count")) == list(range(len(r.rows)))
    assert set(r.column("A.tick")) == {0.0, 1.0}
    assert list(r.column("B.n_out")) == [k - 1 for k in range(len(r.rows))]
    assert set(r.column("B.mode_out")) == {1.0}
    # Strings are not in the numeric table: they are events in result.strings
    assert "A.s_out" not in r.columns and ("A.s_out" in {n for _, n, _ in r.strings})
    echoes = [(t, v) for t, n, v in r.strings if n == "B.s_echo"]
    assert echoes[0] == (0.0, "A#0") and echoes[-1] == (STOP, f"A#{len(r.rows) - 1}")
    # a String is kept when it changes: A.s_echo (A.s_in unwired) once, B.s_echo each row
    assert [(t, v) for t, n, v in r.strings if n == "A.s_echo"] == [(0.0, "")]
    assert len(echoes) == len(r.rows)
    # each unit against fmpy with the same inputs: the outputs without feed-through at
    # every row (fmpy samples the others after fmi2DoStep, before it sets the new
    # inputs), and every output at t_0
    a_start = dict(A_PARAMS, level=3)
    ours = {"A": (a_start, {"u_r": "B.y_ft", "u_late": "B.x"}),
            "B": ({"offset": -1, "label": "B"},
                  {"u_r": "A.x", "n_i": "A.count", "b_in": "A.tick", "mode": "A.mode_out"})}
    for unit, (start, inputs) in ours.items():
        ref = fmpy_unit(fmu, r, unit, inputs, start)
        assert same_bits(ref["time"], r.column("time"))
        for o in ("x", "count", "tick"):
            assert same_bits(ref[o], r.column(f"{unit}.{o}")), f"{unit}.{o}"
        for o in ("y_ft", "n_out", "b_out", "mode_out"):
            assert same_bits(ref[o][:1], r.column(f"{unit}.{o}")[:1]), f"{unit}.{o}"
    # the state moved and depended on every kind of input
    assert r.column("B.x")[-1] > 1.0


def test_1_the_cli_writes_numbers_to_results_csv_and_strings_to_strings_csv(
        fmu, tmp_path, capsys):
    from fmpy.util import read_csv
    net = tmp_path / "pair.toml"
    save_toml(pair(fmu), net)
    code, out, err = run_cli(capsys, "run", net, "--out", tmp_path / "o", "--quiet")
    assert code == 0, err
    data = read_csv(str(tmp_path / "o" / "results.csv"))
    assert list(data["A.count"]) == list(range(len(data)))
    text = (tmp_path / "o" / "strings.csv").read_text().splitlines()
    assert text[0] == '"time","variable","value"' and '0.0,"B.s_echo","A#0"' in text


# 2 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("src,dst,types", [("A.x", "B.n_i", "A.x is Real and B.n_i is Integer"),
                                           ("A.tick", "B.u_r", "A.tick is Boolean and B.u_r is Real"),
                                           ("A.s_out", "B.n_i", "A.s_out is String and B.n_i is Integer")])
@pytest.mark.parametrize("command", ["validate", "run"])
def test_2_a_wire_between_types_is_refused_naming_both_ends(fmu, tmp_path, capsys, src, dst,
                                                            types, command):
    net = pair(fmu)
    net.connections = [c for c in net.connections if c.dst != dst]
    net.connect(src, dst)
    path = tmp_path / "bad.toml"
    save_toml(net, path)
    args = [command, path] + (["--out", tmp_path / "o", "--quiet"] if command == "run" else [])
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and types in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_2_enumeration_and_integer_join():
    from orchestrator.fmi.model import Variable, wire_compatible
    i, e = Variable("i", 0, "Integer"), Variable("e", 1, "Enumeration")
    assert wire_compatible(i, e) and wire_compatible(e, i)
    assert not wire_compatible(Variable("r", 0, "Real"), i)


# 3 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("setting,message", [
    ("B.offset=1.7", "Integer parameter, 1.7 is refused: not a whole number"),
    ("B.offset=3e10", "Integer parameter, 30000000000.0 is refused: not a whole number"
     if False else "outside the 32-bit range"),
    ("B.flag=0.5", "Boolean parameter, 0.5 is refused: give true or false"),
    ("B.flag=1", "Boolean parameter, 1 is refused: give true or false"),
    ("B.level=Warp", "Enumeration parameter, 'Warp' is refused: not an item"),
    ("B.level=7", "Enumeration parameter, 7 is refused: not a value of the enumeration"),
    ("B.gain=true", "Real parameter, true is refused: give a number"),
])
def test_3_a_parameter_takes_values_of_its_own_type_only(fmu, tmp_path, capsys, setting,
                                                         message):
    path = tmp_path / "pair.toml"
    save_toml(pair(fmu), path)
    code, _, err = run_cli(capsys, "run", path, "--set", setting, "--out", tmp_path / "o",
                           "--quiet")
    assert code == 2 and message in err and "block 'B'" in err, err


def test_3_a_value_that_is_not_a_finite_number_is_refused_before_its_type_is_asked(
        fmu, tmp_path, capsys):
    path = tmp_path / "pair.toml"
    save_toml(pair(fmu), path)
    code, _, err = run_cli(capsys, "run", path, "--set", "B.offset=nan", "--out",
                           tmp_path / "o", "--quiet")
    assert code == 2 and err.strip() == ("formation-cosim: error: --set B.offset = nan "
                                         "must be a finite number"), err


def test_3_parameters_of_every_type_reach_the_fmu(fmu):
    net = pair(fmu)
    net.blocks["B"].parameters.update(offset=2, flag=True, level="Slow", label="bee",
                                      gain=2)
    r = simulate(net)
    assert list(r.column("B.n_out"))[:3] == [2, 3, 4]               # n_i + offset
    assert set(r.column("B.b_out")) == {0.0, 1.0}
    assert ("B.s_out" in {n for _, n, _ in r.strings}
            and [v for _, n, v in r.strings if n == "B.s_out"][0] == "bee#0")


# 4 and 5 ------------------------------------------------------------------------------
def test_4_a_loop_of_units_that_is_no_loop_of_variables_runs_at_zero_delay(fmu):
    r = simulate(pair(fmu))
    sched = r.plan
    assert not sched.loops
    # B.y_ft (= 2 B.u_r + B.x, B.u_r = A.x) reaches A.y_ft at the same t_k
    assert same_bits(r.column("A.y_ft"), 2 * r.column("B.y_ft") + r.column("A.x"))
    assert same_bits(r.column("B.y_ft"), 2 * r.column("A.x") + r.column("B.x"))


def test_4_a_real_loop_of_variables_is_refused_naming_its_wires(fmu):
    with pytest.raises(NetworkError, match=r"algebraic loop: A\.y_ft -> B\.u_r, B\.y_ft -> A\.u_r\."):
        simulate(pair(fmu, loop=True))


def test_5_a_unit_with_inputs_that_feed_through_and_one_that_does_not(fmu):
    r = simulate(pair(fmu))
    sched = r.plan
    assert sched.late["A"] == ("u_late",)
    visits = [v for phase in sched.phases for v in phase if v.unit == "A"]
    assert [v.sets for v in visits] == [(), ("u_r",)]     # x first, then y_ft
    # u_late (= B.x at t_k) moved A's state over the step from t_k
    x = r.column("A.x")
    assert x[-1] != x[0]


def string_at(result, name, t):
    """A String output's value at ``t``: results keep a String when it changes."""
    changes = [(tc, v) for tc, n, v in result.strings if n == name and tc <= t + 1e-12]
    return changes[-1][1]


def test_5_jacobi_moves_every_type_one_step_late_and_its_zero_start_zeroes_every_type(fmu):
    z = simulate(pair(fmu))
    r = simulate(pair(fmu), stepping="jacobi")
    count, n_out = r.column("A.count"), r.column("B.n_out")
    assert list(count) == list(z.column("A.count"))          # no input of A changes count
    # B.n_out = B.n_i - 1, its n_i set before the step from A.count of the row before
    assert n_out[0] == -1 and list(n_out[1:]) == [c - 1 for c in count[:-1]]
    assert list(z.column("B.n_out")) == [c - 1 for c in count]          # zero delay
    assert [string_at(r, "B.s_echo", k * STEP) for k in range(3)] == ["A#0", "A#0", "A#1"]
    b_in = r.column("A.tick")
    assert list(r.column("B.b_out")[1:]) == list(b_in[:-1])         # B's flag is false
    # zero start: the first step takes 0, false and "" for every input, then as Jacobi;
    # 0 is no item of the enumeration Mode, and this FMU says so
    with pytest.raises(SimulationError, match=r"instance 'B' \(typed\.fmu\): fmi2SetInteger "
                                              r"returned error at t = 0\.0 s: mode = 0 is not "
                                              r"1, 2 or 3"):
        simulate(pair(fmu), stepping="jacobi-zero-start")
    net = pair(fmu)
    net.connections = [c for c in net.connections if c.dst != "B.mode"]
    j0 = simulate(net, stepping="jacobi-zero-start")
    assert set(j0.column("B.mode_out")) == {1.0}              # unwired: its start
    assert j0.column("B.n_out")[1] == -1 and j0.column("A.y_ft")[1] == j0.column("A.x")[1]
    assert [string_at(j0, "B.s_echo", k * STEP) for k in range(3)] == ["A#0", "", "A#1"]
    assert same_bits(j0.column("B.n_out")[2:], n_out[2:])


def test_5_a_call_that_fails_in_initialization_mode_names_the_start_time(fmu):
    # A.n_out = 0 + 0 feeds B's Enumeration mode, whose items are 1, 2, 3: B refuses it
    # when the master sets it in initialization mode
    net = Network(name="bad-start")
    net.experiment.start, net.experiment.stop, net.experiment.step = 2.5, 3.0, STEP
    net.add("A", str(fmu))
    net.add("B", str(fmu))
    net.connect("A.n_out", "B.mode")
    with pytest.raises(SimulationError) as e:
        simulate(net)
    assert str(e.value) == ("instance 'B' (typed.fmu): fmi2SetInteger returned error at "
                            "t = 2.5 s: mode = 0 is not 1, 2 or 3")
    assert len(e.value.result.rows) == 0


def test_5_a_string_that_is_not_utf_8_is_kept_with_a_replacement_character(fmu):
    # the FMU keeps 63 bytes of its label: the "e" with an accent loses its second byte
    net = Network(name="cut")
    net.experiment.stop, net.experiment.step = 0.2, STEP
    net.add("A", str(fmu), label="a" * 62 + "\u00e9")
    r = simulate(net)
    assert string_at(r, "A.s_out", 0.0) == "a" * 62 + "\ufffd#0"
    assert string_at(r, "A.s_out", 0.2) == "a" * 62 + "\ufffd#2"


def test_5_outputs_of_interleaved_types_are_each_read_into_their_own_column(tmp_path, fmu):
    # a String first, then Real, Integer, Real, Boolean: the Reals' columns are not
    # next to each other, and every group after the String is read as well
    mixed = typed_fmu(tmp_path / "mixed", order=("s_out", "x", "count", "y_ft", "tick"))
    for stepping in ("zero-delay", "jacobi"):
        ours, theirs = (simulate(pair(f), stepping=stepping) for f in (mixed, fmu))
        assert ours.columns.index("A.count") == ours.columns.index("A.x") + 1
        assert ours.columns.index("A.y_ft") == ours.columns.index("A.x") + 2
        for col in theirs.columns:
            assert same_bits(ours.column(col), theirs.column(col)), (stepping, col)
        assert sorted(ours.strings) == sorted(theirs.strings)


def test_5_a_boolean_true_that_is_not_1_is_recorded_as_1(tmp_path, fmu):
    # fmi2True is 1, but a C FMU may return any non-zero for true
    odd = typed_fmu(tmp_path / "odd", lib=library(tmp_path / "odd", true_value=7))
    ours, theirs = simulate(pair(odd)), simulate(pair(fmu))
    assert set(ours.column("A.tick")) == {0.0, 1.0}
    for col in ("A.tick", "A.b_out", "B.b_out", "B.x"):
        assert same_bits(ours.column(col), theirs.column(col)), col


def test_5_an_input_that_did_not_change_is_not_set_again_whatever_its_type(fmu):
    # B.mode from A.mode_out (always 1) and B.s_in from A.s_echo (always ""): each set
    # in initialization and at t_0, then left out at each of the 30 time points after
    net = Network(name="still")
    net.experiment.stop, net.experiment.step = STOP, STEP
    net.add("A", str(fmu))
    net.add("B", str(fmu))
    net.connect("A.mode_out", "B.mode")
    net.connect("A.s_echo", "B.s_in")
    r = simulate(net)
    assert r.sets_skipped == 2 * round(STOP / STEP)
    assert set(r.column("B.mode_out")) == {1.0}
    # a changing input is set at every time point: none left out
    net.connections = [c for c in net.connections if c.dst != "B.mode"]
    net.connect("A.count", "B.mode")
    with pytest.raises(SimulationError, match="mode = 0 is not 1, 2 or 3"):
        simulate(net)
    net.connections = [c for c in net.connections if c.dst != "B.mode"]
    net.connect("A.count", "B.n_i")
    r = simulate(net)
    assert r.sets_skipped == round(STOP / STEP)              # only s_in's
    assert list(r.column("B.n_out")) == list(r.column("A.count"))


def test_5_a_warning_from_every_call_of_an_fmu_is_no_failure(fmu, monkeypatch):
    plain = simulate(pair(fmu))
    wrap_units(monkeypatch, warn_on_every_call)
    warned = simulate(pair(fmu))
    for col in plain.columns:
        assert same_bits(warned.column(col), plain.column(col)), col
    assert warned.strings == plain.strings


def typed_loop(fmu, b_offset):
    """A and B feeding each other's Integer and String through (n_out = n_i + offset,
    s_echo = s_in): loops of variables of two types."""
    net = Network(name="typed-loop")
    net.experiment.stop, net.experiment.step = 0.3, STEP
    net.add("A", str(fmu), offset=3)
    net.add("B", str(fmu), offset=b_offset)
    for src, dst in [("A.n_out", "B.n_i"), ("B.n_out", "A.n_i"), ("A.s_echo", "B.s_in"),
                     ("B.s_echo", "A.s_in")]:
        net.connect(src, dst)
    return net


def test_5_a_loop_of_integers_and_strings_iterates_to_its_fixed_point_or_says_it_does_not(fmu):
    # offsets +3 and -3: n_A = n_B + 3 and n_B = n_A - 3 hold from the second sweep on
    r = simulate(typed_loop(fmu, -3), algebraic_loops="iterate")
    assert [list(lp.units) for lp in r.plan.loops] == [["A", "B"], ["A", "B"]]
    assert set(r.column("A.n_out")) == {3.0} and set(r.column("B.n_out")) == {0.0}
    assert {v for _, n, v in r.strings if n.endswith("s_echo")} == {""}
    # +3 and -2: n_A = n_A + 1, no fixed point
    with pytest.raises(SimulationError, match=r"^algebraic loop A, B: fixed-point iteration "
                                              r"did not converge in 100 sweeps at t = 0\.0 s"):
        simulate(typed_loop(fmu, -2), algebraic_loops="iterate")


def test_5_a_loop_of_booleans_that_flips_each_sweep_does_not_converge(fmu):
    # b_out = b_in xor flag: with A's flag true, b_A = not b_B = not b_A
    net = Network(name="bool-loop")
    net.experiment.stop, net.experiment.step = 0.3, STEP
    net.add("A", str(fmu), flag=True)
    net.add("B", str(fmu))
    net.connect("A.b_out", "B.b_in")
    net.connect("B.b_out", "A.b_in")
    with pytest.raises(SimulationError, match=r"did not converge in 100 sweeps at t = 0\.0 s"):
        simulate(net, algebraic_loops="iterate")
    # both flags false: false is a fixed point
    net.blocks["A"].parameters["flag"] = False
    r = simulate(net, algebraic_loops="iterate")
    assert set(r.column("A.b_out")) == {0.0} and r.steps == 3
