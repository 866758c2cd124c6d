"""The schedule (orchestrator/running/schedule.py): the phases of a leader loop line by
line, algebraic loops named by their wires, the wiring refusals of a network, Tarjan's
strongly connected components, and the schedule on interfaces written by hand."""
import pytest

from orchestrator.errors import NetworkError
from orchestrator.networks.network import Network


# -- the schedule as `info` prints it, and the wiring refusals of a network ---------------
def leader_network():
    net = Network(name="n")
    net.add("reference", "EightTrajectory")
    net.add("i_ctrl", "Sbsmc", L_d=0, d_l=0.0)
    net.add("i", "WmrPlant")
    for v in ("x", "y", "theta", "v", "omega"):
        net.connect(f"reference.{v}", f"i_ctrl.{v}_l")
    for v in ("x", "y", "theta"):
        net.connect(f"i.{v}", f"i_ctrl.{v}")
    net.connect("i_ctrl.v", "i.v")
    net.connect("i_ctrl.omega", "i.omega")
    return net


def planned(net, **kw):
    from orchestrator.fmi.units import BUILTIN_BLOCKS, interface_from_block
    from orchestrator.running.schedule import plan
    itfs = {n: interface_from_block(BUILTIN_BLOCKS[b.fmu]) for n, b in net.blocks.items()}
    return plan(net, itfs, **kw)


def test_the_schedule_of_a_leader_loop_line_by_line():
    p = planned(leader_network())
    assert p.describe() == "i_ctrl"
    assert p.order_lines() == [
        "phase 0: reference: get x, y, theta, v, omega",
        "phase 0: i: get x, y, theta",
        "phase 1: i_ctrl: set x_l, y_l, theta_l, v_l, omega_l, x, y, theta; get v, omega, L, "
        "Psi, e_L, e_Psi, e1, e2, e3, sigma1, sigma2, sigma_star1, sigma_star2, guard_hits",
        "before the step: i: set v, omega"]
    assert p.unconnected == ["i.rho", "i.delta_x", "i.delta_y", "i.delta_theta"]
    assert p.late == {"reference": (), "i_ctrl": (), "i": ("v", "omega")}
    assert p.static_units == ["reference", "i"]
    assert p.connected_inputs("i") == ["v", "omega"]
    assert p.parameters["i_ctrl"] == {"L_d": 0.0, "d_l": 0.0}
    assert type(p.parameters["i_ctrl"]["L_d"]) is float
    assert p.columns[:3] == ["reference.x", "reference.y", "reference.theta"]
    assert p.string_columns == [] and p.loops == []
    assert p.outputs["i"] == ["x", "y", "theta"]


def link_chain(n):
    """``n`` instant links, each one's x into the next one's x_s."""
    net = Network(name="chain")
    for k in range(n):
        net.add(f"l{k}", "InstantLink")
        if k:
            net.connect(f"l{k - 1}.x", f"l{k}.x_s")
    return net


def test_describe_of_a_long_chain_and_of_no_chain():
    p = planned(link_chain(14))
    assert p.describe() == ("l1 -> l2 -> l3 -> l4 -> l5 -> ... (3 more) -> l9 -> l10 -> l11 "
                            "-> l12 -> l13")
    assert len(p.phases) == 14
    alone = Network(name="alone")
    alone.add("p", "WmrPlant")
    assert planned(alone).describe() == "(no feed-through blocks)"
    assert planned(alone).order_lines() == ["phase 0: p: get x, y, theta"]


def test_an_algebraic_loop_is_named_by_its_wires_and_iterated_as_one_group():
    net = Network(name="loop")
    net.add("a", "InstantLink")
    net.add("b", "InstantLink")
    net.add("c", "InstantLink")
    net.connect("a.x", "b.x_s")
    net.connect("b.x", "a.x_s")
    net.connect("b.y", "c.y_s")
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value) == ("algebraic loop: a.x -> b.x_s, b.x -> a.x_s. Each output on it "
                            "depends on its unit's input at the same time point; break the "
                            "loop (a block with a delay) or pass --algebraic-loops iterate for "
                            "fixed-point iteration of these variables")
    p = planned(net, algebraic_loops="iterate")
    # the loop reads no output of another unit: it is swept in phase 0, before c
    assert p.describe() == "c" and len(p.loops) == 1
    assert p.loops[0].units == ["a", "b"] and p.loops[0].wires == "a.x -> b.x_s, b.x -> a.x_s"
    assert p.order_lines() == [
        "phase 0: a: set x_s; get x (algebraic loop, iterated)",
        "phase 0: b: set x_s; get x (algebraic loop, iterated)",
        "phase 0: a: get y, theta, v, omega, lost",
        "phase 0: b: get y, theta, v, omega, lost",
        "phase 1: c: set y_s; get x, y, theta, v, omega, lost"]


@pytest.mark.parametrize("src,dst,message", [
    ("i.v", "i_ctrl.x", "i.v is an input of WmrPlant; a wire starts at an output (outputs: x, y, theta)"),
    ("i.d", "i_ctrl.x", "i.d is a parameter of WmrPlant; a wire starts at an output"),
    ("i.q", "i_ctrl.x", "i.q is not a variable of WmrPlant; a wire starts at an output"),
    ("i.x", "reference.x", "reference.x is an output of EightTrajectory; a wire ends at an "
                           "input (inputs: none)"),
    ("i.x", "i_ctrl.k1", "i_ctrl.k1 is a parameter of Sbsmc; a wire ends at an input (inputs: "
                         "x_l, y_l, theta_l, v_l, omega_l, x, y, theta)"),
    ("i.x", "i_ctrl.q", "i_ctrl.q is not a variable of Sbsmc; a wire ends at an input"),
])
def test_a_wire_from_an_input_or_to_an_output_is_refused_naming_both(src, dst, message):
    net = Network(name="w")
    net.add("reference", "EightTrajectory")
    net.add("i_ctrl", "Sbsmc")
    net.add("i", "WmrPlant")
    net.connect(src, dst)
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value).startswith(f"connection 1 ({src} -> {dst}): {message}")


def test_an_unknown_parameter_is_refused_naming_the_file_and_the_block():
    net = Network(name="p")
    net.add("i", "WmrPlant", q=1.0)
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value) == ("block 'i' (WmrPlant): unknown parameter 'q'; its parameters are d, "
                            "x0, y0, theta0, v_max, omega_max")
    net.source = "net.toml"
    with pytest.raises(NetworkError) as e:
        planned(net)
    assert str(e.value).startswith("net.toml: block 'i' (WmrPlant): unknown parameter 'q'")
    src = Network(name="s")
    src.add("r", "EightTrajectory", zz=1)
    with pytest.raises(NetworkError, match=r"its parameters are amplitude, period, x_center, "
                                           r"y_center$"):
        planned(src)


@pytest.mark.parametrize("succ,comps", [
    ([[1], [2], []], [[0], [1], [2]]),
    ([[1], [0], [1]], [[2], [0, 1]]),
    ([[0], []], [[0], [1]]),
    ([[1], [2], [0], [2, 4], []], [[3], [0, 1, 2], [4]]),
    ([[2], [0], [1, 3], [4], [3]], [[0, 1, 2], [3, 4]]),
    ([], []),
])
def test_strongly_connected_components_in_topological_order(succ, comps):
    from orchestrator.running.schedule import strongly_connected
    got = strongly_connected(len(succ), succ)
    assert sorted(map(tuple, got)) == sorted(map(tuple, comps))
    # a component comes before every component it reaches
    where = {v: k for k, comp in enumerate(got) for v in comp}
    for v, edges in enumerate(succ):
        for w in edges:
            assert where[v] <= where[w]


def test_a_loop_fed_from_outside_is_shown_in_braces_and_logged(caplog):
    import logging
    net = Network(name="loop2")
    net.add("src", "WmrPlant")
    for n in ("a", "b", "c"):
        net.add(n, "InstantLink")
    net.connect("src.x", "a.y_s")          # every output of a link reflects every input
    net.connect("a.x", "b.x_s")
    net.connect("b.x", "a.x_s")
    net.connect("b.y", "c.y_s")
    with caplog.at_level(logging.INFO, logger="orchestrator.running.schedule"):
        p = planned(net, algebraic_loops="iterate")
    # the loop's x in phase 1, then the links' other outputs, which reflect the loop's x_s
    assert p.describe() == "{a, b} -> a -> b -> c"
    assert [r.getMessage() for r in caplog.records] == [
        "algebraic loop a.x -> b.x_s, b.x -> a.x_s: solved by fixed-point iteration"]


def test_a_unit_wired_to_itself_is_a_loop():
    net = Network(name="self")
    net.add("a", "InstantLink")
    net.connect("a.x", "a.x_s")
    with pytest.raises(NetworkError, match=r"^algebraic loop: a\.x -> a\.x_s\. "):
        planned(net)


def test_a_chain_of_twelve_is_shown_whole():
    assert planned(link_chain(13)).describe() == " -> ".join(f"l{k}" for k in range(1, 13))


def test_a_parameter_of_the_wrong_type_is_refused_naming_the_block():
    net = Network(name="p")
    net.add("i", "WmrPlant", d="fast")
    with pytest.raises(NetworkError, match=r"block 'i': parameter 'd'"):
        planned(net)


# -- the schedule on interfaces written by hand ----------------------------------------
def _itf(inputs=(), outputs=(), params=(), depends=None, types=None):
    """An interface: Real variables unless ``types`` says otherwise; ``depends``:
    output -> the inputs it reflects at once."""
    from orchestrator.fmi.model import Interface, Variable
    types, depends = types or {}, depends or {}
    itf = Interface()
    for k, n in enumerate(params):
        itf.parameters[n] = Variable(n, k, types.get(n, "Real"), "parameter", "fixed", "0")
    for k, n in enumerate(inputs):
        itf.inputs[n] = Variable(n, 100 + k, types.get(n, "Real"), "input", "continuous", "0")
    for k, n in enumerate(outputs):
        itf.outputs[n] = Variable(n, 200 + k, types.get(n, "Real"), "output", "continuous")
    for n in [*depends, *outputs]:            # the order of ``depends`` first
        itf.depends.setdefault(n, tuple(depends.get(n, ())))
    return itf


def _plan_by_hand(blocks, wires=(), params=None, **kw):
    from orchestrator.running.schedule import plan
    net = Network(name="h")
    for name, (fmu, _) in blocks.items():
        net.add(name, fmu, **(params or {}).get(name, {}))
    for a, b in wires:
        net.connect(a, b)
    return plan(net, {n: itf for n, (_, itf) in blocks.items()}, **kw)


def test_the_schedule_refusals_say_none_and_name_the_types_whole():
    sink = ("sink.fmu", _itf(inputs=("u",)))
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"s": sink, "t": sink}, [("s.u", "t.u")])
    assert str(e.value) == ("connection 1 (s.u -> t.u): s.u is an input of sink.fmu; a wire "
                            "starts at an output (outputs: none)")
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"s": sink}, params={"s": {"k": 1.0}})
    assert str(e.value) == ("block 's' (sink.fmu): unknown parameter 'k'; its parameters are "
                            "none")
    counter = ("count.fmu", _itf(inputs=("n",), types={"n": "Integer"}))
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"r": ("real.fmu", _itf(outputs=("y",))), "c": counter}, [("r.y", "c.n")])
    assert str(e.value) == ("connection 1 (r.y -> c.n): r.y is Real and c.n is Integer; a wire "
                            "joins variables of one type (Enumeration and Integer also join); "
                            "convert in a block between them")


@pytest.mark.parametrize("name,problem", [("a,b", "a comma or a line break"),
                                          ('q"', "a quote at its start or end")])
def test_an_output_whose_name_would_not_read_back_from_the_csv_is_refused(name, problem):
    with pytest.raises(NetworkError) as e:
        _plan_by_hand({"p": ("odd.fmu", _itf(outputs=("ok", name)))})
    assert str(e.value) == (f"block 'p' (odd.fmu): output {name!r} has {problem} in its name, "
                            "which would not read back from results.csv (fmpy's read_csv "
                            "splits the header at commas); refusing it")


def test_a_network_without_outputs_has_one_phase_and_no_columns():
    p = _plan_by_hand({"s": ("sink.fmu", _itf(inputs=("u",))),
                       "t": ("sink.fmu", _itf(inputs=("u",)))})
    assert len(p.phases) == 1 and p.columns == [] and p.string_columns == []
    assert p.order_lines() == []


def test_a_loop_is_named_by_the_cycle_its_walk_from_the_first_output_closes():
    # two cycles through a.u: a.y1 -> o.u and a.y2 -> o.w, both back by o.y -> a.u.
    # The walk starts at a's first output (y1) and leaves a.u by its first dependant
    # (y2, listed first in depends): the cycle it closes is o.y -> a.u, a.y2 -> o.w,
    # without the lead-in a.y1 -> o.u. Instance "o" makes a key's name look like a kind.
    blocks = {"a": ("a.fmu", _itf(inputs=("u",), outputs=("y1", "y2"),
                                  depends={"y2": ("u",), "y1": ("u",)})),
              "o": ("o.fmu", _itf(inputs=("u", "w"), outputs=("y",),
                                  depends={"y": ("u", "w")}))}
    wires = [("a.y1", "o.u"), ("o.y", "a.u"), ("a.y2", "o.w")]
    with pytest.raises(NetworkError) as e:
        _plan_by_hand(blocks, wires)
    assert str(e.value).startswith("algebraic loop: o.y -> a.u, a.y2 -> o.w. ")
    # one cycle, told from a's output, whatever the other instance is called
    for other in ("o", "i", "b"):
        blocks = {"a": ("a.fmu", _itf(inputs=("u",), outputs=("y",), depends={"y": ("u",)})),
                  other: ("o.fmu", _itf(inputs=("w",), outputs=("z",),
                                        depends={"z": ("w",)}))}
        with pytest.raises(NetworkError) as e:
            _plan_by_hand(blocks, [(f"{other}.z", "a.u"), ("a.y", f"{other}.w")])
        assert str(e.value).startswith(f"algebraic loop: a.y -> {other}.w, {other}.z -> a.u. ")
