"""Which instances of a network are robots: the ``[formation]`` annotation.

A network's ``[formation]`` table (``reference``, ``leader``, ``followers = {j =
"i"}``) names the reference and the robots; the co-simulation core keeps it under
``Network.annotations["formation"]`` without looking inside (``FORMATION`` is what the
core calls to read, check and write it: TOML, and SSP as an ``org.formation-cosim``
annotation of the system that other tools ignore). It also plugs the formation into
the runs of such a network, through the core's run hooks:

* ``watch``: each follower's ``e_L`` bound by ``DIVERGENCE_BOUND`` and every
  ``guard_hits`` output (a controller's ``b = 0`` singularity guard) as a counter that
  must not rise, besides the user's ``--limit`` bounds;
* ``describe``: what an ``e_L`` or ``e_Psi`` past a bound means;
* ``kept_columns`` and ``summary``: the formation's metrics (``metrics.py``) in
  ``summary.json``.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

from blocks import registry
from controllers.interface import CONTROLLER_INPUT_NAMES, CONTROLLER_OUTPUT_NAMES
from controllers.paper import T_SETTLE

from ..errors import NetworkError, fmt_time
from ..networks.network import Annotation, Network, register_annotation
from ..networks.ssp import attribute
from ..running.observers import Bound, Counter
from ..running.results import MissingColumn
from .metrics import formation_metrics, metric_columns, window_is_empty
from .reader import recording as reader_recording

__all__ = ["Formation", "FORMATION", "DIVERGENCE_BOUND", "formation_of", "formation_info",
           "set_formation",
           "role_of"]

#: default bound on each follower's |e_L| [m] in a network with a [formation]
DIVERGENCE_BOUND = 10.0

_DIVERGED = "the follower has diverged"


@dataclass
class Formation:
    reference: str = "reference"
    leader: str = "i"
    followers: Dict[str, str] = field(default_factory=dict)   # follower -> its leader


def formation_of(net: Network) -> Optional[Formation]:
    """The network's formation, or None."""
    return net.annotations.get(FORMATION.name)



def formation_info(net) -> Optional[dict]:
    """What the figures need to know about ``net``'s formation (``None`` without one):
    the tree, each robot's controller instance and block, and ``d`` [m]."""
    f = formation_of(net)
    if f is None:
        return None
    robots = [f.leader, *f.followers]
    feeds = {c.dst: c.src.rsplit(".", 1)[0] for c in net.connections}
    ctrl = {r: feeds.get(f"{r}.v", f"{r}_ctrl") for r in robots}
    blocks = {r: Path(str(net.blocks[c].fmu)).stem for r, c in ctrl.items() if c in net.blocks}
    d = {r: net.blocks[r].parameters.get("d") for r in robots if r in net.blocks}
    return {"reference": f.reference, "leader": f.leader, "followers": dict(f.followers),
            "controllers": ctrl, "blocks": blocks,
            "d": {r: float(v) for r, v in d.items() if v is not None}}

def set_formation(net: Network, formation: Optional[Formation]) -> None:
    """Give ``net`` the formation (None: take it away)."""
    if formation is None:
        net.annotations.pop(FORMATION.name, None)
    else:
        net.annotations[FORMATION.name] = formation


def role_of(ref: str) -> str:
    """Where a block sits in a formation (``blocks.registry.ROLES``): the role it
    declares (``registry.declared_role``), else judged from its ports: the shared
    controller interface (``controllers.interface``) is a controller, a robot's ``v,
    omega -> x, y, theta`` a plant, a block without inputs a source."""
    role = registry.declared_role(ref)
    if role is not None:
        return role
    cls = registry.resolve(ref)
    inputs = {i.name for i in cls.INPUTS}
    outputs = {o.name for o in cls.OUTPUTS}
    if set(CONTROLLER_INPUT_NAMES) <= inputs and set(CONTROLLER_OUTPUT_NAMES) <= outputs:
        return "controller"
    if {"v", "omega"} <= inputs and {"x", "y", "theta"} <= outputs:
        return "plant"
    return "source" if not inputs else "other"


class FormationAnnotation(Annotation):
    name = "formation"
    ssp_type = "org.formation-cosim"
    ssp_namespace = ("fc", "urn:formation-cosim:ssp:1")

    # -- the table ---------------------------------------------------------------------
    def from_table(self, form, where: str) -> Formation:
        if not isinstance(form, dict) or set(form) - {"reference", "leader", "followers"}:
            raise NetworkError(f"{where}: [formation] takes reference, leader, followers")
        followers = form.get("followers", {})
        if not isinstance(followers, dict) or not all(
                isinstance(v, str) for v in followers.values()):
            raise NetworkError(f"{where}: formation.followers maps follower to leader names")
        return Formation(str(form.get("reference", "reference")),
                         str(form.get("leader", "i")), dict(followers))

    def to_table(self, f: Formation) -> dict:
        return {"reference": f.reference, "leader": f.leader, "followers": dict(f.followers)}

    def check(self, net: Network, f: Formation) -> None:
        """A ``[formation]`` names existing instances only."""
        named = [("reference", f.reference), ("leader", f.leader)]
        for follower, leader in f.followers.items():
            named += [("follower", follower), (f"leader of {follower}", leader)]
        for role, inst in named:
            if inst not in net.blocks:
                raise NetworkError(f"[formation]: {role} {inst!r} is not an instance of the "
                                   f"network; the instances are {', '.join(net.blocks)}")

    # -- SSP ---------------------------------------------------------------------------
    def to_ssp(self, parent, f: Formation, q) -> None:
        el = ET.SubElement(parent, q("fc:Formation"),
                           {"reference": f.reference, "leader": f.leader})
        for follower, leader in f.followers.items():
            ET.SubElement(el, q("fc:Follower"), {"name": follower, "leader": leader})

    def from_ssp(self, ann, where: str, q) -> Formation:
        f = ann.find(q("fc:Formation"))
        if f is None:
            raise NetworkError(f"{where}: annotation {self.ssp_type} without <fc:Formation>")
        followers = {attribute(x, "name", where): attribute(x, "leader", where)
                     for x in f.findall(q("fc:Follower"))}
        return Formation(attribute(f, "reference", where), attribute(f, "leader", where),
                         followers)

    # -- the run's hooks ---------------------------------------------------------------
    def watch(self, net: Network, f: Formation,
              columns: Sequence[str]) -> Tuple[List[Bound], List[Counter]]:
        bounds = [Bound(f"{r}_ctrl.e_L", DIVERGENCE_BOUND, _DIVERGED, _OFFSET)
                  for r in f.followers if f"{r}_ctrl.e_L" in columns]
        counters = [Counter(c, c.split(".")[0] + ": |b| < b_min at t = {t} s (step k = "
                            "{k}): the b = 0 singularity guard lifted b")
                    for c in columns if c.endswith(".guard_hits")]
        return bounds, counters

    def describe(self, f: Formation, column: str) -> Optional[Tuple[str, str]]:
        if column.endswith(".e_L"):
            return _DIVERGED, _OFFSET
        if column.endswith(".e_Psi"):
            return "", _OFFSET
        return None

    def kept_columns(self, f: Formation) -> List[str]:
        return metric_columns(f)

    def recording(self, net, f: Formation, columns, t0: float, t_end: float,
                  t_settle: Optional[float]):
        """The columns the figures, the animation and the metrics read, every 10th
        row, and the zoom window at every row (``formation.reader``)."""
        t_settle = T_SETTLE if t_settle is None else t_settle
        return reader_recording(formation_info(net), columns, t0, t_end, t_settle)

    def exported(self, net, f: Formation, columns) -> List[str]:
        """Every robot's pose and every follower's errors ``e_L``, ``e_Psi``, as its
        controller outputs them (``formation_info``)."""
        info = formation_info(net)
        wanted = [f"{r}.{v}" for r in [f.leader, *f.followers] for v in ("x", "y", "theta")]
        wanted += [f"{info['controllers'][r]}.{e}" for r in f.followers
                   for e in ("e_L", "e_Psi")]
        return [c for c in wanted if c in columns]

    def summary(self, f: Formation, result, t_settle: Optional[float], rows: int) -> dict:
        """``t_settle`` (the paper's ``T_SETTLE`` when None) and, when rows were
        recorded, the formation's metrics, or ``metrics_missing`` saying which column
        they lacked; a flag when the chattering window holds no rows to measure."""
        t_settle = T_SETTLE if t_settle is None else t_settle
        out: dict = {"t_settle": t_settle}
        if not rows:
            return out
        try:
            out.update(formation_metrics(result.column, f, t_settle, chunks=result.chunks))
            t = result.column("time")
            if window_is_empty(t, t_settle):
                out["flags"] = [
                    f"the chattering window from t_settle = {fmt_time(t_settle)} s is "
                    f"empty (the rows end at t = {fmt_time(t[-1])} s): the chattering "
                    "metrics are NaN; stop the run later than t_settle"]
        except MissingColumn as exc:
            out["metrics_missing"] = (
                f"formation metrics not computed: {exc}; they need each robot's "
                "controller outputs (e_L, e_Psi, v, omega, guard_hits) and the "
                "reference's x, y")
        return out


#: what an e_L or e_Psi already past its bound at t_0 is
_OFFSET = "the initial offset of the formation"


FORMATION = register_annotation(FormationAnnotation())
