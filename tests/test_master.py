"""The master: FMU backend = in-process backend, zero delay against a monolithic loop,
algebraic loops refused, every output at every t_k; a missing FMU named by its block,
an input left unconnected, and a layer of its own plugged in through an annotation."""
import math

import numpy as np
import pytest

from controllers import Afsbsmc, EightTrajectory, LEADER_GAINS, Sbsmc
from orchestrator.errors import NetworkError, SimulationError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Network
from orchestrator.running.job import OutputOptions
from orchestrator.running.master import RunOptions, simulate
from plant import WmrPlant

from conftest import clock_net


@pytest.mark.parametrize("controller", ["sbsmc", "afsbsmc"])
def test_wedge_through_fmus_equals_in_process(fmu_paths, controller):
    net = preset("disturbed", controller)
    net.experiment.stop = 15.0        # through the first disturbance step at 12 s
    fmu = simulate(net, backend="fmu")
    inproc = simulate(net, backend="inprocess")
    assert fmu.columns == inproc.columns
    assert fmu.rows.shape == (3001, 1 + len(fmu.columns))
    assert np.max(np.abs(fmu.rows - inproc.rows)) <= 1e-9
    assert fmu.column("time")[-1] == 15.0 and fmu.column("time")[1] == 0.005


def chain_network(stop):
    """reference -> i_ctrl -> j_ctrl, with the two plants: three feed-through hops."""
    net = Network(name="chain")
    net.experiment.stop = stop
    lead = {k: v for k, v in LEADER_GAINS.items() if not k.startswith("g")}
    net.add("reference", "EightTrajectory")
    net.add("i", "WmrPlant", x0=0.0, y0=-0.2, theta0=0.3)
    net.add("j", "WmrPlant", x0=-1.2, y0=0.6, theta0=0.0)
    net.add("i_ctrl", "Afsbsmc", L_d=0.0, d_l=0.0, Psi_d=0.0, **lead)
    net.add("j_ctrl", "Sbsmc", L_d=1.0, Psi_d=0.75 * math.pi)
    for a, b in [("x", "x_l"), ("y", "y_l"), ("theta", "theta_l"), ("v", "v_l"), ("omega", "omega_l")]:
        net.connect(f"reference.{a}", f"i_ctrl.{b}")
    for v in ("x", "y", "theta"):
        net.connect(f"i.{v}", f"i_ctrl.{v}")
        net.connect(f"i.{v}", f"j_ctrl.{v}_l")
        net.connect(f"j.{v}", f"j_ctrl.{v}")
    net.connect("i_ctrl.v", "j_ctrl.v_l")
    net.connect("i_ctrl.omega", "j_ctrl.omega_l")
    for r in ("i", "j"):
        net.connect(f"{r}_ctrl.v", f"{r}.v")
        net.connect(f"{r}_ctrl.omega", f"{r}.omega")
    return net


def monolithic(stop, h=0.005, delay=False):
    """The same system as one hand-written loop; ``delay`` gives the follower its
    leader's command one step late, as a Jacobi master would."""
    lead = {k: v for k, v in LEADER_GAINS.items() if not k.startswith("g")}
    ref, pi, pj = EightTrajectory(), WmrPlant(x0=0.0, y0=-0.2, theta0=0.3), WmrPlant(x0=-1.2, y0=0.6)
    ci, cj = Afsbsmc(L_d=0.0, d_l=0.0, Psi_d=0.0, **lead), Sbsmc(L_d=1.0, Psi_d=0.75 * math.pi)
    for b in (ref, pi, pj, ci, cj):
        b.initialize(0.0)
    prev = (0.0, 0.0)
    out = []
    for k in range(int(round(stop / h)) + 1):
        t = k * h
        ci.set_inputs(ref.outputs() + pi.outputs())
        oi = ci.outputs()
        cj.set_inputs(pi.outputs() + (prev if delay else oi[:2]) + pj.outputs())
        oj = cj.outputs()
        out.append(oj[:2] + pj.outputs())
        prev = oi[:2]
        pi.set_inputs((oi[0], oi[1], 0, 0, 0, 0))
        pj.set_inputs((oj[0], oj[1], 0, 0, 0, 0))
        for b in (ref, pi, pj, ci, cj):
            b.step(t, h)
    return np.array(out)


@pytest.mark.parametrize("backend", ["fmu", "inprocess"])
def test_no_one_step_delay_against_a_monolithic_loop(fmu_paths, backend):
    r = simulate(chain_network(10.0), backend=backend)
    got = np.column_stack([r.column(c) for c in ("j_ctrl.v", "j_ctrl.omega", "j.x", "j.y", "j.theta")])
    mono, jacobi = monolithic(10.0), monolithic(10.0, delay=True)
    assert np.max(np.abs(got - mono)) <= 1e-12
    assert np.max(np.abs(got - jacobi)) > 1e-3      # the check has teeth


def test_feed_through_order_follows_the_tree():
    from orchestrator.running.master import plan
    from orchestrator.fmi.units import interface_from_block, BUILTIN_BLOCKS
    net = preset("kinematic")
    itfs = {n: interface_from_block(BUILTIN_BLOCKS[b.fmu]) for n, b in net.blocks.items()}
    p = plan(net, itfs)
    order = [g[0] for g in p.ft_order]
    assert order.index("i_ctrl") < order.index("k_ctrl") < order.index("l_ctrl")
    assert order.index("i_ctrl") < order.index("j_ctrl")
    assert set(p.static_units) == {"reference", "disturbance", "i", "j", "k", "l"}


def test_algebraic_loop_is_refused_with_the_cycle_named():
    net = chain_network(1.0)
    net.connections = [c for c in net.connections if c.dst not in ("i_ctrl.v_l", "i_ctrl.omega_l")]
    net.connect("j_ctrl.v", "i_ctrl.v_l")
    net.connect("j_ctrl.omega", "i_ctrl.omega_l")
    with pytest.raises(NetworkError, match=r"algebraic loop: i_ctrl\.v -> j_ctrl\.v_l, j_ctrl\.v -> i_ctrl\.v_l"):
        simulate(net, backend="inprocess")


def test_algebraic_loop_iteration_reports_divergence():
    # Leader and follower each pass the other's command straight through (slope ~1
    # each way): Gauss-Seidel cannot converge, and says so with the time.
    net = chain_network(0.05)
    net.connections = [c for c in net.connections if c.dst not in ("i_ctrl.v_l", "i_ctrl.omega_l")]
    net.connect("j_ctrl.v", "i_ctrl.v_l")
    net.connect("j_ctrl.omega", "i_ctrl.omega_l")
    with pytest.raises(SimulationError, match=r"algebraic loop i_ctrl, j_ctrl: fixed-point "
                                              r"iteration did not converge in 100 sweeps at t = 0.0 s"):
        simulate(net, backend="inprocess", algebraic_loops="iterate")


@pytest.mark.parametrize("backend", ["fmu", "inprocess"])
def test_an_unchanged_input_is_not_set_again(fmu_paths, backend):
    # i reads only the disturbance: a step to 0.1 m/s at t = 0.5 s, then constant
    net = Network(name="slow")
    net.experiment.stop, net.experiment.step = 1.0, 0.01
    net.add("disturbance", "StepDisturbance", t_1=0.5, a_1=0.1)
    net.add("i", "WmrPlant")
    net.connect("disturbance.rho", "i.rho")
    r = simulate(net, backend=backend)
    # an FMU's input is set at t = 0 and when the step arrives; a plain block's inputs
    # are set at every step (cheaper than comparing them)
    assert r.sets_skipped == (100 - 2 if backend == "fmu" else 0)
    x = r.column("i.x")
    t = r.column("time")
    np.testing.assert_allclose(x, 0.1 * np.clip(t - 0.5, 0, None), rtol=0, atol=1e-12)


def test_at_a_coarse_step_zero_delay_holds_the_formation_where_jacobi_diverges():
    # The zero delay is not a nicety: at h = 50 ms the one-step delay per
    # feed-through hop of a Jacobi master (libcosim, fmpy's simulate_ssp) destabilises
    # l, two hops from the reference, while our stepping keeps every |e_L| below 0.35 m.
    net = preset("kinematic")
    net.experiment.step = 0.05
    ours = simulate(net, backend="inprocess")
    assert max(np.abs(ours.column(f"{f}_ctrl.e_L")).max() for f in "jkl") < 0.35
    # (at 5.8 s, where libcosim's own run of it passes the bound too)
    with pytest.raises(SimulationError, match=r"^l_ctrl\.e_L = .* past its bound 10 at "
                                              r"t = 5\.8 s .* the follower has diverged"):
        simulate(net, backend="inprocess", stepping="jacobi")


ONE_INPUT_BLOCK = '''
from blocks import Block, Input, Output


class Integrator(Block):
    """y = u at once; s = the integral of u, one forward step per communication step."""
    INPUTS = (Input("u", 0.0, "1", "input"),)
    OUTPUTS = (Output("y", "1", "the input", ("u",)), Output("s", "1", "its integral"))

    def _reset(self, start_time):
        self.s = 0.0

    def _evaluate(self):
        return (self.u, self.s)

    def _advance(self, t, h):
        self.s += self.u * h
'''


@pytest.mark.parametrize("connected", ["the only input", "one of two"])
def test_a_plain_block_gets_each_input_value_of_the_same_time_point(tmp_path, connected):
    # in process, a block's inputs are set straight from the outputs at every step:
    # a block with one input (its whole input list), and with one input of two wired
    src = ONE_INPUT_BLOCK
    if connected == "one of two":
        src = src.replace('INPUTS = (Input("u", 0.0, "1", "input"),)',
                          'INPUTS = (Input("w", 7.0, "1", "unwired"), '
                          'Input("u", 0.0, "1", "input"))')
    (tmp_path / "integrator.py").write_text(src)
    net = Network(name="one-input")
    net.experiment.stop, net.experiment.step = 1.0, 0.01
    net.add("disturbance", "StepDisturbance", t_1=0.5, a_1=0.1)
    net.add("g", f"{tmp_path / 'integrator.py'}:Integrator")
    net.connect("disturbance.rho", "g.u")
    r = simulate(net, backend="inprocess")
    rho, y, s = r.column("disturbance.rho"), r.column("g.y"), r.column("g.s")
    assert rho[-1] == 0.1 and rho[0] == 0.0
    np.testing.assert_array_equal(y, rho)
    expected = np.concatenate([[0.0], np.cumsum(rho[:-1] * 0.01)])
    np.testing.assert_allclose(s, expected, rtol=0, atol=1e-15)
    assert r.sets_skipped == 0


def test_an_input_left_unconnected_is_said_at_debug_level(blocks, caplog):
    net = clock_net(blocks)
    net.add("g", f"{blocks}:Follow")
    caplog.set_level("DEBUG", logger="orchestrator.running.master")
    simulate(net, backend="inprocess")
    assert [x.getMessage() for x in caplog.records
            if x.name == "orchestrator.running.master"] == [
        "input g.u is not connected: it keeps its start value"]


def test_a_run_names_the_block_of_a_missing_fmu_and_builds_blocks_into_its_folder(
        tmp_path, monkeypatch):
    import fmus.build
    from blocks import BlockError
    net = Network(name="n")
    net.add("x", "missing.fmu")
    net.experiment.stop = 0.1
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="inprocess")
    assert str(e.value).startswith("block 'x': unknown FMU 'missing.fmu': no such file. ")
    # through FMUs a block is built into the folder given (a stand-in for the build
    # that says where it was asked to build)
    asked = []

    def build(name, fmu_dir, fmi=None):
        asked.append((name, fmu_dir))
        raise BlockError(f"not built here ({name})")
    monkeypatch.setattr(fmus.build, "build_block", build)
    net.blocks["x"].fmu = "WmrPlant"
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="fmu", fmu_dir=tmp_path / "built")
    assert str(e.value) == "block 'x': not built here (WmrPlant)"
    assert asked == [("WmrPlant", tmp_path / "built")]


def test_a_layer_of_its_own_plugs_in_through_an_annotation(blocks, tmp_path):
    from orchestrator.networks import network as N
    from orchestrator.networks.network import load_toml, save_toml
    from orchestrator.running.job import run_into
    from orchestrator.running.observers import Bound

    class Ceiling(N.Annotation):
        """``[ceiling] column = "c.y", at = 0.5``: a bound, and the column's last value."""
        name = "ceiling"

        def from_table(self, table, where):
            return dict(table)

        def to_table(self, value):
            return dict(value)

        def watch(self, net, value, columns):
            return [Bound(value["column"], value["at"], "through the ceiling")], []

        def kept_columns(self, value):
            return [value["column"]]

        def summary(self, value, result, t_settle, rows):
            return {"ceiling_last": float(result.column(value["column"])[-1])}

    N.register_annotation(Ceiling())
    try:
        net = clock_net(blocks)
        net.annotations["ceiling"] = {"column": "c.y", "at": 0.5}
        save_toml(net, tmp_path / "n.toml")
        back = load_toml(tmp_path / "n.toml")
        assert back.annotations == {"ceiling": {"column": "c.y", "at": 0.5}}
        assert 'ceiling' in (tmp_path / "n.toml").read_text()
        with pytest.raises(SimulationError, match=r"^c\.y = 0\.6 is past its bound 0\.5 .*"
                                                  r": through the ceiling; the run was"):
            simulate(back, backend="inprocess")
        opts = RunOptions(backend="inprocess", on_limit="flag")
        _, s, error = run_into(back, tmp_path / "o", options=opts,
                               output=OutputOptions(variables=["f.y"]))
        assert error is None and s["ceiling_last"] == 1.0       # kept though not written
        assert opts.observers == [] and opts.keep_rows is True   # the caller's: unchanged
    finally:
        N._ANNOTATIONS.pop("ceiling")


def test_an_annotation_no_layer_reads_is_refused_in_one_line(blocks, tmp_path):
    from orchestrator.networks.network import save_toml
    net = clock_net(blocks)
    net.annotations["colour"] = {"c": "red"}
    message = ("network annotation 'colour': no layer reads it; the annotations are "
               "formation (a layer of its own calls register_annotation)")
    with pytest.raises(NetworkError) as e:
        save_toml(net, tmp_path / "n.toml")
    assert str(e.value) == message
    with pytest.raises(NetworkError) as e:
        simulate(net, backend="inprocess")
    assert str(e.value) == message
