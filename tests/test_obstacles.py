"""Obstacles: the avoidance block's field, the clearance metric, the obstacle preset."""
import math

import numpy as np
import pytest

from controllers.avoidance import ObstacleAvoidance, obstacle_parameters
from orchestrator.formation.metrics import min_clearance, rms
from orchestrator.formation.files import formation_from_dict, load_preset, obstacles_of
from orchestrator.running.master import simulate
from orchestrator.formation.roles import formation_of

ROBOTS = ("i", "j", "k", "l")


def avoid(v_c, omega_c, x, y, theta, **params):
    b = ObstacleAvoidance(name="i_avoid", **params)
    b.initialize(0.0)
    b.set_inputs([v_c, omega_c, x, y, theta])
    return dict(zip([o.name for o in b.OUTPUTS], b.outputs()))


OBS = obstacle_parameters([(1.0, 0.0, 0.2)])


def test_far_from_every_obstacle_the_command_passes_unchanged():
    out = avoid(0.3, -0.7, -2.0, 1.0, 0.4, **OBS)
    assert (out["v"], out["omega"], out["repulsion"]) == (0.3, -0.7, 0.0)
    axle = (-2.0 - 0.25 * math.cos(0.4), 1.0 - 0.25 * math.sin(0.4))
    assert out["clearance"] == pytest.approx(
        min(math.hypot(3.0, 1.0), math.hypot(axle[0] - 1.0, axle[1])) - 0.2)


def test_the_correction_moves_the_look_ahead_point_along_the_field():
    # robot facing +y, its look-ahead point 0.1 m left of the obstacle's boundary, the
    # axle point 0.6 m behind, out of reach (clearance 0.47 > rho_0 = 0.4)
    d, x, y, th = 0.6, 0.7, 0.0, math.pi / 2
    out = avoid(0.2, 0.1, x, y, th, d=d, **OBS)
    dv, dw = out["v"] - 0.2, out["omega"] - 0.1
    # J(theta) (dv, dw) is the point's extra velocity: the field, pointing away (-x)
    px = dv * math.cos(th) - d * dw * math.sin(th)
    py = dv * math.sin(th) + d * dw * math.cos(th)
    push = 2e-3 * (1 / 0.1 - 1 / 0.4) / 0.1 ** 2
    assert px == pytest.approx(-push, rel=1e-12) and py == pytest.approx(0.0, abs=1e-12)
    assert out["repulsion"] == pytest.approx(push, rel=1e-12)


def test_the_axle_point_is_pushed_through_the_speed_alone():
    # facing +x with the obstacle behind: only the axle point (0.25, 0) is within
    # reach (clearance 0.25 m), the look-ahead point (0.5, 0) is not (0.5 m)
    out = avoid(0.2, 0.3, 0.5, 0.0, 0.0, **obstacle_parameters([(-0.1, 0.0, 0.1)]))
    push = 2e-3 * (1 / 0.25 - 1 / 0.4) / 0.25 ** 2
    assert out["v"] == pytest.approx(0.2 + push, rel=1e-12)
    assert out["omega"] == 0.3
    assert out["clearance"] == pytest.approx(0.25)


def test_the_field_pushes_out_radially_and_grows_without_bound_towards_the_boundary():
    pushes = []
    for rho in (0.3, 0.1, 0.03, 0.01):
        # robot on the x axis facing away, so the axle point (behind) is nearer
        b = ObstacleAvoidance(name="a", d=0.25, rep_max=0.0, **OBS)
        b.initialize(0.0)
        px, py, near = b._field(1.2 + rho, 0.0)
        assert py == 0.0 and px > 0 and near == pytest.approx(rho)
        pushes.append(px)
        assert px == pytest.approx(2e-3 * (1 / rho - 1 / 0.4) / rho ** 2)
    assert pushes == sorted(pushes)


def test_min_clearance_of_the_body_line_and_between_robots():
    t = np.array([0.0, 1.0])
    cols = {"a.x": np.array([0.0, 1.0]), "a.y": np.array([0.0, 0.0]),
            "a.theta": np.array([0.0, 0.0]),
            "b.x": np.array([0.0, 0.0]), "b.y": np.array([2.0, 0.5]),
            "b.theta": np.array([0.0, math.pi / 2]), "time": t}
    m = min_clearance(cols.__getitem__, ["a", "b"], [(1.0, 0.3, 0.1)], {"a": 0.5, "b": 0.0})
    # a's body line at t = 1 runs from (0.5, 0) to (1, 0): 0.3 from the centre
    assert m["obstacles"]["a"] == [pytest.approx(0.2)]
    assert m["obstacles"]["b"] == [pytest.approx(math.hypot(1.0, 0.2) - 0.1)]
    assert m["robots"]["a-b"] == pytest.approx(math.hypot(1.0, 0.5))


@pytest.fixture(scope="module")
def runs():
    """One lap (80 s): the reference passes each obstacle once (t = 10 s and 50 s)."""
    net, kin = load_preset("obstacles"), load_preset("kinematic")
    net.experiment.stop = kin.experiment.stop = 80.0
    return net, simulate(net, backend="inprocess"), simulate(kin, backend="inprocess")


def test_no_robot_enters_an_obstacle(runs):
    net, r, _ = runs
    obstacles = obstacles_of(net)
    assert len(obstacles) == 2
    d = {q: net.blocks[q].parameters["d"] for q in ROBOTS}
    m = min_clearance(r.column, ROBOTS, obstacles, d)
    for q in ROBOTS:
        assert min(m["obstacles"][q]) > 0.05, q
    # the leader's path does go there: the reference runs through both obstacles
    ref = min_clearance(r.column, ["reference"], obstacles)["obstacles"]["reference"]
    assert max(ref) < 0
    assert min(m["obstacles"]["i"]) < 0.2
    assert min(m["robots"].values()) > 0.5


def windows(on, t):
    """``[(start, end)]`` of the runs of True in ``on``."""
    edges = np.flatnonzero(np.diff(on.astype(np.int8)))
    bounds = np.concatenate(([0] if on[0] else [], edges + 1, [len(on)] if on[-1] else []))
    return [(t[a], t[b - 1]) for a, b in zip(bounds[::2].astype(int), bounds[1::2].astype(int))]


def test_formation_errors_recover_after_each_obstacle(runs):
    # after each encounter (any robot pushed), within 5 s the followers' errors are
    # those of the run without obstacles again, to 2 cm and 0.02 rad
    net, r, kin = runs
    t = r.column("time")
    on = np.any([r.column(f"{q}_avoid.repulsion") > 0 for q in ROBOTS], axis=0)
    spans = windows(on, t)
    checked = 0
    for (_, end), (nxt, _) in zip(spans, spans[1:] + [(t[-1], t[-1])]):
        m = (t >= end + 5.0) & (t < nxt)
        if m.sum() < 200:                  # the next encounter comes too soon
            continue
        for f in ("j", "k", "l"):
            for e, tol in (("e_L", 0.02), ("e_Psi", 0.02)):
                diff = np.abs(r.column(f"{f}_ctrl.{e}")[m] - kin.column(f"{f}_ctrl.{e}")[m])
                assert diff.max() < tol, (end, f, e, diff.max())
        checked += 1
    assert checked >= 3
    # and during an encounter they do leave that track (by 8 cm)
    assert max(np.max(np.abs(r.column(f"{f}_ctrl.e_L") - kin.column(f"{f}_ctrl.e_L")))
               for f in ("j", "k", "l")) > 0.05


def test_followers_hear_the_corrected_command_their_leader_executes():
    # the leader's feedforward (v_l, omega_l) is the command its plant gets, after the
    # avoidance block; directly and through a link, whatever the order of the robots
    data = {"experiment": {"stop": 0.1}, "obstacles": [{"x": 1.0, "y": 1.0, "radius": 0.1}],
            "robots": [{"name": "b", "leader": "a", "L_d": 1.0, "Psi_d": "1 pi",
                        "pose": [-1.0, 0.0, 0.0], "link": {"delay": 2}},
                       {"name": "a", "pose": [0.0, 0.0, 0.0]},
                       {"name": "c", "leader": "a", "L_d": 1.0, "Psi_d": "0.75 pi",
                        "pose": [-1.0, 1.0, 0.0], "plant": {"model": "dynamic"}}]}
    srcs = {c.dst: c.src for c in formation_from_dict(data, "f.toml").connections}
    for ch in ("v", "omega"):
        assert srcs[f"a.{ch}"] == f"a_avoid.{ch}" and srcs[f"a_avoid.{ch}_c"] == f"a_ctrl.{ch}"
        assert srcs[f"b_link.{ch}_s"] == f"a_avoid.{ch}"
        assert srcs[f"c_ctrl.{ch}_l"] == f"a_avoid.{ch}"
        assert srcs[f"c_track.{ch}_c"] == f"c_avoid.{ch}"
    net = load_preset("obstacles")
    srcs = {c.dst: c.src for c in net.connections}
    for f, lead in formation_of(net).followers.items():
        assert srcs[f"{f}_ctrl.v_l"] == f"{lead}_avoid.v"
    assert not [c for c in net.connections if c.src.endswith("_ctrl.v")
                and not c.dst.endswith("_avoid.v_c")]


def test_the_wedge_keeps_its_shape_round_the_obstacles(runs):
    # the followers dodge with their leader: over the lap their RMS errors stay within
    # 25 % of the run without obstacles (hearing the uncorrected command, they took
    # the leader's dodges for errors: more than 3 times the RMS)
    net, r, kin = runs
    for f in ("j", "k", "l"):
        for e in ("e_L", "e_Psi"):
            ratio = rms(r.column(f"{f}_ctrl.{e}")) / rms(kin.column(f"{f}_ctrl.{e}"))
            assert ratio < 1.25, (f, e, ratio)
