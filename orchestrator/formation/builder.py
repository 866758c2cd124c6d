"""The one place that knows robots: a leader-follower tree expands into blocks and wires.

A user writes the formation (who follows whom, at which separation and bearing, with
which controller block) and ``build_network`` writes the forty-odd connections. The
paper's wedge (docs/scenario.md) is the default: ``i`` leads ``j`` and ``k``, ``k``
leads ``l``. Instance names: plants ``i, j, k, l``; controllers ``i_ctrl`` ...;
``reference``; ``disturbance``.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from blocks import BlockError, registry
from blocks.names import did_you_mean
from controllers import DISTURBANCE_PRESETS, FOLLOWER_GAINS, LEADER_GAINS, schedule_parameters
from controllers import paper
from controllers.geometry import reference_point

from ..errors import NetworkError
from ..fmi.units import FmuCache, interface_of
from ..networks.network import Experiment, Network
from .roles import Formation, formation_of, set_formation

__all__ = ["Robot", "FormationSpec", "wedge", "tree", "build_network", "preset", "PRESETS",
           "CONTROLLERS", "swap", "SwapReport", "ports", "ctrl_name", "paper_experiment",
           "check_tree"]

log = logging.getLogger(__name__)

#: ``--controller`` key -> built-in controller block, from the registry
CONTROLLERS = registry.controller_keys()


def ctrl_name(robot: str) -> str:
    return f"{robot}_ctrl"


def paper_experiment() -> Experiment:
    """The paper's experiment (``controllers.paper``): 0 to 160 s in steps of 5 ms."""
    return Experiment(paper.START, paper.STOP, paper.STEP)


@dataclass
class Robot:
    name: str
    pose: Tuple[float, float, float]                 # (x [m], y [m], theta [rad])
    leader: Optional[str] = None                     # None: follows the reference
    L_d: float = 0.0                                 # [m]
    Psi_d: float = 0.0                               # [rad]
    controller: Optional[str] = None                 # FMU name; None: the role default
    d: float = 0.25                                  # [m]
    gains: Dict[str, float] = field(default_factory=dict)


@dataclass
class FormationSpec:
    robots: List[Robot]
    reference: Dict[str, float] = field(default_factory=lambda: dict(
        amplitude=2.0, period=80.0, x_center=0.0, y_center=0.0))
    disturbance: Sequence[Tuple[float, float]] = ()  # steps (t [s], height [m/s])
    follower_controller: str = "Afsbsmc"
    leader_controller: str = "Afsbsmc"   # docs/scenario.md: the leader uses the fuzzy term
    experiment: Experiment = field(default_factory=paper_experiment)


def wedge() -> List[Robot]:
    """The paper's wedge (Figure 3) with docs/scenario.md's geometry and poses."""
    return [
        Robot("i", (0.0, -0.2, 0.3)),
        Robot("j", (-1.2, 0.6, 0.0), "i", 1.0, 0.75 * math.pi),
        Robot("k", (-1.0, -1.0, 0.0), "i", 1.0, 1.25 * math.pi),
        Robot("l", (-2.0, -1.9, 0.0), "k", 1.0, 1.25 * math.pi),
    ]


def tree(n: int, L_d: float = 1.0) -> List[Robot]:
    """A binary leader-follower tree of ``n`` robots for scaling studies: ``r0`` follows
    the reference, ``r{m}`` follows ``r{(m-1)//2}``, the left child at bearing
    ``0.75 pi`` and the right one at ``1.25 pi``, each starting at its reference point
    (docs/math.md) behind the leader's start pose, so the errors start at zero."""
    if n < 1:
        raise NetworkError(f"tree: n = {n} robots; need at least 1")
    d = Robot("r", (0, 0, 0)).d
    robots = [Robot("r0", (0.0, -0.2, 0.3))]
    for m in range(1, n):
        leader = robots[(m - 1) // 2]
        psi = 0.75 * math.pi if m % 2 else 1.25 * math.pi
        x, y, th = reference_point(*leader.pose, d, L_d, psi)
        robots.append(Robot(f"r{m}", (x, y, th), leader.name, L_d, psi))
    return robots


@dataclass(frozen=True)
class Ports:
    """The names a block declares: parameters, inputs and outputs."""

    parameters: Tuple[str, ...]
    inputs: Tuple[str, ...]
    outputs: Tuple[str, ...]


def ports(ref: str, fmu_dir=None) -> Ports:
    """The declared names of the block ``ref``: a block reference (built-in or user
    block, read from its class) or an FMU file (read from its modelDescription.xml)."""
    if registry.is_block_ref(ref):
        try:
            cls = registry.resolve(ref)
        except BlockError as exc:
            raise NetworkError(str(exc)) from None
        return Ports(tuple(p.name for p in cls.PARAMETERS), tuple(i.name for i in cls.INPUTS),
                     tuple(o.name for o in cls.OUTPUTS))
    cache = FmuCache()
    try:
        itf = interface_of(ref, where=f"block {ref!r}", cache=cache, fmu_dir=fmu_dir)
    finally:
        cache.close()
    return Ports(tuple(itf.parameters), tuple(itf.inputs), tuple(itf.outputs))


def _gains(fmu: str, role_gains: Dict[str, float], declared=None) -> Dict[str, float]:
    """The role's gains (leader or follower) that the block ``fmu`` declares."""
    declared = ports(fmu).parameters if declared is None else declared
    return {k: v for k, v in role_gains.items() if k in declared}


def check_tree(robots: Sequence[Robot], where: str = "formation") -> Robot:
    """Refuse what is not one tree of leaders in one line naming ``where``: two robots
    of one name, a leader that is no robot, a cycle of leaders, not exactly one robot
    without a leader (the one that follows the reference, returned).

    One walk up from each robot that stops at the first robot already checked, so
    every robot is walked once: linear in the number of robots, whatever the shape
    (a chain of 100,000 is checked in a fraction of a second)."""
    by_name: Dict[str, Robot] = {}
    for r in robots:
        if r.name in by_name:
            raise NetworkError(f"{where}: two robots are named {r.name!r}; every robot "
                               "needs its own name")
        by_name[r.name] = r
    for r in robots:
        if r.leader is not None and r.leader not in by_name:
            raise NetworkError(f"{where}: robot {r.name!r} follows unknown robot "
                               f"{r.leader!r}; the robots are {_some(by_name)}")
    done = set()                                  # robots whose chain ends at the root
    for r in robots:
        path: Dict[str, int] = {}                 # this walk, robot -> its place in it
        cur = r
        while cur.name not in done:
            if cur.name in path:
                loop = list(path)[path[cur.name]:] + [cur.name]
                arrows = " -> ".join(loop[:20]) + (" -> ..." if len(loop) > 20 else "")
                raise NetworkError(f"{where}: robots {_some(sorted(set(loop)))} "
                                   f"follow each other in a cycle ({arrows}); "
                                   "every chain of leaders must end at the robot that "
                                   "follows the reference")
            path[cur.name] = len(path)
            if cur.leader is None:
                break
            cur = by_name[cur.leader]
        done.update(path)
    roots = [r for r in robots if r.leader is None]
    if len(roots) != 1:
        raise NetworkError(f"{where}: exactly one robot follows the reference (has no "
                           f"leader); got {len(roots)}: "
                           f"{_some({r.name: r for r in roots}) or 'none'}")
    return roots[0]


def _some(names, shown: int = 20) -> str:
    """The first ``shown`` names, and how many more: a message stays one short line
    for a formation of any size."""
    names = list(names)
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return ", ".join(names[:shown]) + more


def build_network(spec: FormationSpec, name: str = "formation") -> Network:
    root = check_tree(spec.robots)
    robots = {r.name: r for r in spec.robots}
    net = Network(name=name, experiment=Experiment(**vars(spec.experiment)))
    net.add("reference", "EightTrajectory", **spec.reference)
    net.add("disturbance", "StepDisturbance", **schedule_parameters(spec.disturbance))
    for r in spec.robots:
        net.add(r.name, "WmrPlant", d=r.d, x0=r.pose[0], y0=r.pose[1], theta0=r.pose[2])
    declared_of: Dict[str, Tuple[str, ...]] = {}
    for r in spec.robots:
        is_leader = r.leader is None
        fmu = r.controller or (spec.leader_controller if is_leader else spec.follower_controller)
        if fmu not in declared_of:            # read each block's ports once
            declared_of[fmu] = ports(fmu).parameters
        declared = declared_of[fmu]
        role = LEADER_GAINS if is_leader else FOLLOWER_GAINS
        params = _gains(fmu, role, declared)
        if is_leader:
            geometry = dict(L_d=0.0, Psi_d=0.0, d_l=0.0, d=r.d)
        else:
            geometry = dict(L_d=r.L_d, Psi_d=r.Psi_d, d_l=robots[r.leader].d, d=r.d)
        params.update({k: v for k, v in geometry.items() if k in declared})
        params.update(r.gains)
        net.add(ctrl_name(r.name), fmu, **params)
    for r in spec.robots:
        c = ctrl_name(r.name)
        if r.leader is None:
            for src, dst in (("x", "x_l"), ("y", "y_l"), ("theta", "theta_l"),
                             ("v", "v_l"), ("omega", "omega_l")):
                net.connect(f"reference.{src}", f"{c}.{dst}")
        else:
            for v in ("x", "y", "theta"):
                net.connect(f"{r.leader}.{v}", f"{c}.{v}_l")
            net.connect(f"{ctrl_name(r.leader)}.v", f"{c}.v_l")
            net.connect(f"{ctrl_name(r.leader)}.omega", f"{c}.omega_l")
        for v in ("x", "y", "theta"):
            net.connect(f"{r.name}.{v}", f"{c}.{v}")
        net.connect(f"{c}.v", f"{r.name}.v")
        net.connect(f"{c}.omega", f"{r.name}.omega")
        net.connect("disturbance.rho", f"{r.name}.rho")
    set_formation(net, Formation("reference", root.name,
                                 {r.name: r.leader for r in spec.robots if r.leader}))
    return net


PRESETS = {
    "kinematic": "none",
    "disturbed": "three-pulses",
    "disturbed-as-printed": "as-printed",
}


def preset(name: str, controller: str = "afsbsmc") -> Network:
    """The paper's scenarios on the wedge: ``kinematic``, ``disturbed`` (three-pulse
    reading of eq. 45) and ``disturbed-as-printed``; ``controller`` (a key of
    ``CONTROLLERS`` or any block reference) in the followers' slots."""
    if name not in PRESETS:
        raise NetworkError(f"unknown preset {name!r}; the presets are {', '.join(PRESETS)}"
                           f"{did_you_mean(name, PRESETS)}")
    try:
        fmu = registry.controller_ref(controller)
    except BlockError as exc:
        raise NetworkError(str(exc)) from None
    spec = FormationSpec(wedge(), disturbance=DISTURBANCE_PRESETS[PRESETS[name]],
                         follower_controller=fmu)
    key = controller if controller in CONTROLLERS else registry.fmu_name(fmu) if \
        registry.is_block_ref(fmu) else Path(fmu).stem
    return build_network(spec, name=f"{name}-{key}")


@dataclass
class SwapReport:
    """What a swap did: the instance, the old and new block, and which parameters the
    new block got from the old one (or from the robot's role) and which it lacked."""

    instance: str
    old: str
    new: str
    carried: List[str] = field(default_factory=list)
    dropped: List[str] = field(default_factory=list)

    def line(self) -> str:
        return (f"swap {self.instance}: {self.old} -> {self.new}; carried "
                f"{', '.join(self.carried) or 'none'}; dropped "
                f"{', '.join(self.dropped) or 'none'}")


def swap(net: Network, instance: str, fmu: str, fmu_dir=None) -> SwapReport:
    """Replace the block of ``instance`` by ``fmu`` (any block reference or an FMU
    file) without rewiring.

    The new block must have every input wired into the slot and every output wired
    out of it (else ``NetworkError`` naming what is missing). It starts from its own
    defaults: only the parameters it declares are carried over from the old block, and
    a controller slot of a formation robot gets the robot's role gains (leader or
    follower) that the new block declares. Returns what was carried and dropped.
    """
    where = f"--swap {instance}={fmu}"
    if instance not in net.blocks:
        raise NetworkError(f"{where}: unknown instance {instance!r}; the instances are "
                           f"{', '.join(net.blocks)}{did_you_mean(instance, net.blocks)}")
    new = ports(fmu, fmu_dir)
    wired_in = sorted({c.dst.split(".", 1)[1] for c in net.connections
                       if c.dst.split(".", 1)[0] == instance})
    wired_out = sorted({c.src.split(".", 1)[1] for c in net.connections
                        if c.src.split(".", 1)[0] == instance})
    lack_in = [v for v in wired_in if v not in new.inputs]
    lack_out = [v for v in wired_out if v not in new.outputs]
    if lack_in or lack_out:
        what = "; ".join(x for x in (
            f"inputs {', '.join(lack_in)}" if lack_in else "",
            f"outputs {', '.join(lack_out)}" if lack_out else "") if x)
        raise NetworkError(f"{where}: its ports do not fit this slot: it lacks the {what} "
                           f"wired at {instance!r}; use a block with the same interface")
    block = net.blocks[instance]
    report = SwapReport(instance, block.fmu, fmu)
    params = {}
    for k, v in block.parameters.items():
        if k in new.parameters:
            params[k] = v
            report.carried.append(k)
        else:
            report.dropped.append(k)
    robot = instance[:-len("_ctrl")] if instance.endswith("_ctrl") else None
    form = formation_of(net)
    if robot and form is not None and (robot == form.leader or robot in form.followers):
        role = LEADER_GAINS if robot == form.leader else FOLLOWER_GAINS
        for k, v in _gains(fmu, role, new.parameters).items():
            if k not in params:
                params[k] = v
                report.carried.append(k)
    block.fmu = fmu
    block.parameters = params
    log.info("%s", report.line())
    return report
