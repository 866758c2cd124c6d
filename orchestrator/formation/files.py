"""Formations as files: a TOML of robots that expands into the network it means.

A formation file names the robots (``[[robots]]``: name, initial pose, leader,
``L_d``, ``Psi_d``, controller and gains, plant, link to the leader), the reference,
the disturbance, the obstacles and the experiment; ``load_formation`` expands it into
a ``Network`` of blocks and wires (``formation-cosim expand`` writes that network as a
``.toml`` or an ``.ssp``). Example (the first two robots of the paper's wedge)::

    name = "wedge"

    [experiment]
    stop = 160.0
    step = 0.005

    [reference]                  # EightTrajectory's parameters
    amplitude = 2.0
    period = 80.0

    [disturbance]
    preset = "three-pulses"      # or steps = [[12.0, 0.03], [37.0, -0.03]]

    [controllers]
    leader = "Afsbsmc"           # a controller block, or sbsmc / afsbsmc
    follower = "Afsbsmc"

    [[robots]]
    name = "i"                   # no leader: follows the reference
    pose = [0.0, -0.2, 0.3]      # x [m], y [m], theta [rad]

    [[robots]]
    name = "j"
    leader = "i"
    L_d = 1.0                    # [m]
    Psi_d = "0.75 pi"            # [rad]; a number, or "<number> pi"
    gains = { k1 = 0.05 }        # any parameter of the controller block
    plant = { model = "dynamic", robot = "turtlebot3-burger", motor = 1 }
    link = { delay = 4, p_drop = 0.1, sigma_xy = 0.01, seed = 1 }

``[defaults]`` holds ``plant``, ``tracker`` and ``link`` tables that every robot
starts from (a robot's own table overrides key by key; a default link applies to the
followers only, each with the seed ``seed + its index`` unless the robot sets one).
``[[obstacles]]`` (``x``, ``y``, ``radius``) puts an ``ObstacleAvoidance`` block
between every robot's controller and its plant, with the ``[avoidance]`` table's
parameters (``eta``, ``rho_0``, ``margin``, ``rep_max``).

Expansion: the tree goes through ``formation.build_network`` (so the wedge from its
file is the wedge preset, bit for bit); then, per robot, a ``link`` puts a ``Link``
(``delay >= 1``) or an ``InstantLink`` (``delay = 0``) named ``ROBOT_link`` on the five
wires from the leader into the controller, obstacles put ``ROBOT_avoid`` on the two
command wires (its followers hear the corrected command, the one its plant executes),
and a dynamic plant turns ``ROBOT`` into a ``WmrDynamicPlant`` driven by
``ROBOT_track``, a ``VelocityTracker`` that knows the plant's model.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from blocks.names import did_you_mean
from controllers import DISTURBANCE_PRESETS
from controllers.avoidance import SLOTS, obstacle_parameters
from controllers.link import CHANNELS
from plant.dynamic import ROBOT_CLASSES, TURTLEBOT3_BURGER

from ..errors import NetworkError, OutputExistsError
from ..networks.network import (INSTANCE_NAME, Connection, Experiment, Network, number,
                                read_toml, save_toml)
from ..networks.ssp import export_ssp
from .builder import (CONTROLLERS, FormationSpec, Robot, build_network, check_tree,
                      ctrl_name, paper_experiment)
from .roles import formation_of

__all__ = ["FORMATIONS_DIR", "PRESET_FILES", "load_formation", "load_preset",
           "formation_from_dict", "is_formation_file", "obstacles_of", "preset_names"]

#: The formation files shipped with the package.
FORMATIONS_DIR = Path(__file__).resolve().parent / "formations"


def preset_names() -> List[str]:
    return sorted(p.stem for p in FORMATIONS_DIR.glob("*.toml"))


PRESET_FILES = {name: FORMATIONS_DIR / f"{name}.toml" for name in preset_names()}

_TOP = {"name", "experiment", "reference", "disturbance", "controllers", "defaults",
        "robots", "obstacles", "avoidance"}
_ROBOT = {"name", "pose", "leader", "L_d", "Psi_d", "controller", "gains", "d", "plant",
          "tracker", "link"}
_PLANTS = {"kinematic": "WmrPlant", "WmrPlant": "WmrPlant",
           "dynamic": "WmrDynamicPlant", "WmrDynamicPlant": "WmrDynamicPlant"}
_LINK_KEYS = {"delay", "p_drop", "sigma_xy", "sigma_theta", "seed"}
_PI = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)?\s*\*?\s*pi\s*$")


def _angle(value, where: str) -> float:
    """A number [rad], or ``"<number> pi"`` (``"0.75 pi"`` is ``0.75 * math.pi``); both
    finite (``"1e400 pi"`` and ``"1e308 pi"`` are not)."""
    if isinstance(value, str):
        m = _PI.match(value)
        if not m:
            raise NetworkError(f"{where} = {value!r}: write an angle as a number in rad or "
                               "as \"<number> pi\", for example \"0.75 pi\"")
        try:
            return number((float(m.group(1)) if m.group(1) else 1.0) * math.pi, where)
        except NetworkError:
            raise NetworkError(f"{where} = {value!r} is not a finite angle") from None
    return number(value, where)


def _table(data: dict, key: str, where: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise NetworkError(f"{where}: {key} must be a table")
    return value


def _numbers(table: dict, where: str) -> Dict[str, float]:
    return {str(k): number(v, f"{where}.{k}") for k, v in table.items()}


def _controller(name, where: str) -> str:
    if not isinstance(name, str):
        raise NetworkError(f"{where} = {name!r}: name a controller block")
    return CONTROLLERS.get(name.lower(), name)


class _Parsed:
    """What a formation file says, checked, before the network is written."""

    def __init__(self, data: dict, where: str, controller: Optional[str]) -> None:
        if not isinstance(data, dict):
            raise NetworkError(f"{where}: expected a table at the top level")
        extra = sorted(set(data) - _TOP)
        if extra:
            raise NetworkError(f"{where}: unknown key {extra[0]!r}; a formation file takes "
                               f"{', '.join(sorted(_TOP))}")
        self.where = where
        self.name = str(data.get("name", Path(where).stem))
        exp = _table(data, "experiment", where)
        if set(exp) - {"start", "stop", "step"}:
            raise NetworkError(f"{where}: [experiment] takes start, stop and step only")
        self.experiment = Experiment(**{**vars(paper_experiment()),
                                        **_numbers(exp, f"{where}: experiment")})
        self.reference = dict(amplitude=2.0, period=80.0, x_center=0.0, y_center=0.0)
        self.reference.update(_numbers(_table(data, "reference", where), f"{where}: reference"))
        self.disturbance = self._disturbance(_table(data, "disturbance", where))
        ctrls = _table(data, "controllers", where)
        if set(ctrls) - {"leader", "follower"}:
            raise NetworkError(f"{where}: [controllers] takes leader and follower only")
        self.leader_controller = _controller(ctrls.get("leader", "Afsbsmc"), f"{where}: controllers.leader")
        self.follower_controller = _controller(ctrls.get("follower", "Afsbsmc"),
                                               f"{where}: controllers.follower")
        if controller is not None:
            self.follower_controller = _controller(controller, "--controller")
        defaults = _table(data, "defaults", where)
        if set(defaults) - {"plant", "tracker", "link"}:
            raise NetworkError(f"{where}: [defaults] takes plant, tracker and link tables")
        self.defaults = {k: _table(defaults, k, f"{where}: defaults") for k in ("plant", "tracker", "link")}
        self.obstacles = self._obstacles(data.get("obstacles", []))
        self.avoidance = _numbers(_table(data, "avoidance", where), f"{where}: avoidance")
        robots = data.get("robots")
        if not isinstance(robots, list) or not robots:
            raise NetworkError(f"{where}: a formation needs at least one [[robots]] table")
        self.robots: List[Robot] = []
        self.extras: Dict[str, dict] = {}
        for n, r in enumerate(robots):
            self._robot(r, n, controller is not None)
        self._check_tree()

    def _disturbance(self, table: dict):
        where = f"{self.where}: disturbance"
        if set(table) - {"preset", "steps"} or ("preset" in table and "steps" in table):
            raise NetworkError(f"{where}: give either preset = \"NAME\" or steps = [[t, a], ...]")
        if "preset" in table:
            name = table["preset"]
            if name not in DISTURBANCE_PRESETS:
                raise NetworkError(f"{where}.preset = {name!r}: the presets are "
                                   f"{', '.join(DISTURBANCE_PRESETS)}")
            return DISTURBANCE_PRESETS[name]
        steps = table.get("steps", [])
        if not isinstance(steps, list) or not all(isinstance(s, list) and len(s) == 2 for s in steps):
            raise NetworkError(f"{where}.steps must be a list of [t, height] pairs")
        return [(number(t, f"{where}.steps t"), number(a, f"{where}.steps height")) for t, a in steps]

    def _obstacles(self, items) -> List[Tuple[float, float, float]]:
        where = f"{self.where}: obstacles"
        if not isinstance(items, list):
            raise NetworkError(f"{where} must be an array of tables [[obstacles]]")
        out = []
        for n, o in enumerate(items, 1):
            if not isinstance(o, dict) or set(o) != {"x", "y", "radius"}:
                raise NetworkError(f"{where}: obstacle {n} needs exactly x, y and radius")
            c = tuple(number(o[k], f"{where}[{n}].{k}") for k in ("x", "y", "radius"))
            if c[2] <= 0:
                raise NetworkError(f"{where}[{n}].radius = {c[2]!r} must be > 0")
            out.append(c)
        return out

    def _robot(self, r, n: int, override: bool) -> None:
        where = f"{self.where}: robot {n + 1}"
        if not isinstance(r, dict) or not isinstance(r.get("name"), str):
            raise NetworkError(f"{where}: each [[robots]] table needs name = \"NAME\"")
        name = r["name"]
        where = f"{self.where}: robot {name!r}"
        if not INSTANCE_NAME.fullmatch(name):
            raise NetworkError(f"{where}: a robot's name names its blocks; use letters, "
                               "digits and _ only, not starting with a digit")
        extra = sorted(set(r) - _ROBOT)
        if extra:
            raise NetworkError(f"{where}: unknown key {extra[0]!r}; a robot takes "
                               f"{', '.join(sorted(_ROBOT))}")
        pose = r.get("pose")
        if not isinstance(pose, list) or len(pose) != 3:
            raise NetworkError(f"{where}: pose = [x, y, theta] is required")
        pose = (number(pose[0], f"{where}.pose x"), number(pose[1], f"{where}.pose y"),
                _angle(pose[2], f"{where}.pose theta"))
        leader = r.get("leader")
        if leader is not None and not isinstance(leader, str):
            raise NetworkError(f"{where}: leader = {leader!r} must name a robot")
        if leader is None and ("L_d" in r or "Psi_d" in r):
            raise NetworkError(f"{where}: L_d and Psi_d need a leader; the robot without "
                               "one follows the reference")
        if leader is not None and ("L_d" not in r or "Psi_d" not in r):
            raise NetworkError(f"{where}: a follower needs L_d [m] and Psi_d [rad]")
        robot = Robot(name, pose, leader,
                      number(r["L_d"], f"{where}.L_d") if leader else 0.0,
                      _angle(r["Psi_d"], f"{where}.Psi_d") if leader else 0.0,
                      None, number(r.get("d", 0.25), f"{where}.d"),
                      _numbers(_table(r, "gains", where), f"{where}.gains"))
        if "controller" in r and not (override and leader is not None):
            robot.controller = _controller(r["controller"], f"{where}.controller")
        plant = {**self.defaults["plant"], **_table(r, "plant", where)}
        model = plant.pop("model", "kinematic")
        if model not in _PLANTS:
            raise NetworkError(f"{where}.plant.model = {model!r}: use kinematic or dynamic")
        plant_params = self._plant_params(_PLANTS[model], plant, f"{where}.plant")
        tracker = _numbers({**self.defaults["tracker"], **_table(r, "tracker", where)},
                           f"{where}.tracker")
        link = dict(_table(r, "link", where))
        if leader is not None and self.defaults["link"]:
            base = dict(self.defaults["link"])
            if "seed" not in link:
                link["seed"] = number(base.pop("seed", 0), f"{where}.link.seed") + n
            link = {**base, **link}
        elif leader is None and link:
            raise NetworkError(f"{where}: a link needs a leader; robot {name!r} follows the "
                               "reference, which it computes on board")
        if set(link) - _LINK_KEYS:
            raise NetworkError(f"{where}.link: unknown key "
                               f"{sorted(set(link) - _LINK_KEYS)[0]!r}; a link takes "
                               f"{', '.join(sorted(_LINK_KEYS))}")
        self.robots.append(robot)
        self.extras[name] = dict(plant=_PLANTS[model], plant_params=plant_params,
                                 tracker=tracker, link=_numbers(link, f"{where}.link"))

    @staticmethod
    def _plant_params(block: str, table: dict, where: str) -> Dict[str, float]:
        table = dict(table)
        robot_class = table.pop("robot", None)
        params: Dict[str, float] = {}
        if robot_class is not None:
            if block != "WmrDynamicPlant":
                raise NetworkError(f"{where}.robot = {robot_class!r}: a robot class sets "
                                   "dynamic parameters; add model = \"dynamic\"")
            if robot_class not in ROBOT_CLASSES:
                raise NetworkError(f"{where}.robot = {robot_class!r}: the robot classes are "
                                   f"{', '.join(ROBOT_CLASSES)}")
            params.update(ROBOT_CLASSES[robot_class])
            params.pop("u_max"), params.pop("tau_max")     # limits only when asked for
        params.update(_numbers(table, where))
        return params

    def _check_tree(self) -> None:
        check_tree(self.robots, self.where)


def formation_from_dict(data: dict, where: str = "formation",
                        controller: Optional[str] = None,
                        name: Optional[str] = None) -> Network:
    """The network a formation file's table means (see the module text)."""
    f = _Parsed(data, where, controller)
    spec = FormationSpec(f.robots, reference=f.reference, disturbance=f.disturbance,
                         follower_controller=f.follower_controller,
                         leader_controller=f.leader_controller, experiment=f.experiment)
    net = build_network(spec, name=name or f.name)
    poses = {r.name: r.pose for r in f.robots}
    for r in f.robots:
        extra = f.extras[r.name]
        if extra["link"]:
            _insert_link(net, r, poses[r.leader], extra["link"], f.where)
        if f.obstacles:
            _insert_avoidance(net, r, f.obstacles, f.avoidance)
        if extra["plant"] == "WmrDynamicPlant":
            _make_dynamic(net, r, extra["plant_params"], extra["tracker"])
        else:
            net.blocks[r.name].parameters.update(extra["plant_params"])
    net.check_structure()
    return net


def _reroute(net: Network, dst: str, new_dst: str) -> None:
    """Point the wire into ``dst`` at ``new_dst`` instead."""
    for k, c in enumerate(net.connections):
        if c.dst == dst:
            net.connections[k] = Connection(c.src, new_dst)
            return
    raise NetworkError(f"formation: no wire into {dst}")   # pragma: no cover - build_network wires all


def _insert_link(net: Network, r: Robot, leader_pose, params: Dict[str, float], where: str) -> None:
    delay = number(params.get("delay", 0.0), f"{where}: robot {r.name!r}: link.delay",
                   minimum=0.0, whole=True)             # [steps]
    block = "Link" if delay >= 1 else "InstantLink"
    p = dict(params)
    if block == "InstantLink":
        p.pop("delay", None)
    name = f"{r.name}_link"
    p.update(x0=leader_pose[0], y0=leader_pose[1], theta0=leader_pose[2])
    net.add(name, block, **p)
    c = ctrl_name(r.name)
    for ch in CHANNELS:
        _reroute(net, f"{c}.{ch}_l", f"{name}.{ch}_s")
        net.connect(f"{name}.{ch}", f"{c}.{ch}_l")


def _insert_avoidance(net: Network, r: Robot, obstacles, params: Dict[str, float]) -> None:
    name = f"{r.name}_avoid"
    net.add(name, "ObstacleAvoidance", d=r.d, **params, **obstacle_parameters(obstacles, name))
    for ch in ("v", "omega"):
        _reroute(net, f"{r.name}.{ch}", f"{name}.{ch}_c")
        net.connect(f"{name}.{ch}", f"{r.name}.{ch}")
        # the followers (or their links) hear the command the robot executes, the
        # corrected one: with the controller's, they mistook a dodge for an error
        src, into = f"{ctrl_name(r.name)}.{ch}", f"{name}.{ch}_c"
        for k, c in enumerate(net.connections):
            if c.src == src and c.dst != into:
                net.connections[k] = Connection(f"{name}.{ch}", c.dst)
    for ch in ("x", "y", "theta"):
        net.connect(f"{r.name}.{ch}", f"{name}.{ch}")


_MODEL = ("m", "I", "r", "b", "R", "k", "N", "c_f")


def _make_dynamic(net: Network, r: Robot, plant: Dict[str, float], tracker: Dict[str, float]) -> None:
    b = net.blocks[r.name]
    b.fmu = "WmrDynamicPlant"
    b.parameters.update(plant)
    name = f"{r.name}_track"
    model = {k: plant.get(k, TURTLEBOT3_BURGER[k]) for k in _MODEL}
    net.add(name, "VelocityTracker", **{**model, **tracker})
    for ch in ("v", "omega"):
        _reroute(net, f"{r.name}.{ch}", f"{name}.{ch}_c")
        net.connect(f"{r.name}.{ch}", f"{name}.{ch}")
    for ch in ("tau_R", "tau_L", "u_R", "u_L"):
        net.connect(f"{name}.{ch}", f"{r.name}.{ch}")


def _read(path: Path) -> dict:
    return read_toml(path, "formation file")


def is_formation_file(path: Path) -> bool:
    """Whether the TOML at ``path`` is a formation file (it has ``[[robots]]``) rather
    than a network of blocks and wires. An unreadable file is left to the loader."""
    try:
        return "robots" in _read(path)
    except NetworkError:
        return False


def load_formation(path: Path, controller: Optional[str] = None,
                   name: Optional[str] = None, data: Optional[dict] = None) -> Network:
    """The network of the formation file at ``path`` (``data``: its table, read
    already); ``controller`` replaces the followers' controller block."""
    net = formation_from_dict(_read(path) if data is None else data, str(path),
                              controller, name)
    net.source = Path(path)
    return net


def load_preset(name: str, controller: Optional[str] = None) -> Network:
    """A formation file shipped with the package, named ``NAME-CONTROLLER`` as the
    paper's presets are (``kinematic-afsbsmc``)."""
    if name not in PRESET_FILES:
        raise NetworkError(f"unknown preset {name!r}; the presets are {', '.join(PRESET_FILES)}"
                           f"{did_you_mean(name, PRESET_FILES)}")
    if controller is not None and controller not in CONTROLLERS:
        raise NetworkError(f"unknown controller {controller!r}: use "
                           f"{' or '.join(CONTROLLERS)}{did_you_mean(controller, CONTROLLERS)}")
    net = load_formation(PRESET_FILES[name], controller and CONTROLLERS[controller])
    follower = controller or {v: k for k, v in CONTROLLERS.items()}.get(
        _follower_block(net), "custom")
    net.name = f"{name}-{follower}"
    return net


def _follower_block(net: Network) -> str:
    form = formation_of(net)
    followers = list(form.followers) if form else []
    return net.blocks[ctrl_name(followers[0])].fmu if followers else ""


def obstacles_of(net: Network) -> List[Tuple[float, float, float]]:
    """The obstacles of a network expanded from a formation file: those of its first
    ``ObstacleAvoidance`` block (every robot's holds the same)."""
    for b in net.blocks.values():
        if b.fmu == "ObstacleAvoidance":
            p = b.parameters
            return [(p[f"ox_{n}"], p[f"oy_{n}"], p[f"or_{n}"]) for n in range(1, SLOTS + 1)
                    if p.get(f"or_{n}", 0.0) > 0.0]
    return []


def expand(source: str, out: Path, controller: Optional[str] = None,
           fmu_dir: Optional[Path] = None, force: bool = False) -> Network:
    """Write the network of a formation file (or of a preset) to ``out``: a ``.toml``
    network of blocks and wires, or an ``.ssp`` archive with the FMUs. ``controller``
    is what ``run --controller`` takes: a key (``sbsmc`` ...) or any block reference."""
    from .load import load_network          # load.py imports this module
    out = Path(out)
    if source not in PRESET_FILES and Path(source).suffix.lower() != ".toml":
        raise NetworkError(f"{source!r}: not a preset ({', '.join(PRESET_FILES)}) nor a "
                           f"formation file (.toml){did_you_mean(source, PRESET_FILES)}")
    net = load_network(source, controller)  # --controller as run takes it
    if formation_of(net) is None:
        raise NetworkError(f"{source}: not a formation file (no [[robots]]); expand writes "
                           "the network of a formation file or a preset")
    suffix = out.suffix.lower()
    if suffix == ".ssp":
        export_ssp(net, out, fmu_dir=fmu_dir, force=force)
    elif suffix == ".toml":
        if out.exists() and not force:
            raise OutputExistsError(f"{out}: the file exists; pass --force to overwrite it")
        save_toml(net, out)
    else:
        raise NetworkError(f"{out}: write the expanded network to a .toml or an .ssp file")
    return net
