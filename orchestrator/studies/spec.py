"""A study: a base network, factors and a seed; its expansion into runs.

A study file (TOML) says what the command-line shorthand says::

    [study]
    name = "disturbance-height"
    base = "disturbed"          # a preset, or a .toml/.ssp network (relative to this file)
    stop = 160.0                # [s], optional: the base's experiment otherwise
    backend = "inprocess"       # or "fmu" (the default)
    seed = 1
    samples = 200               # draws of the random factors

    [factors]
    controller = "all"                          # or ["sbsmc", "afsbsmc"]
    "disturbance.pulse" = { linspace = [0.0, 0.1, 11] }
    "j_ctrl.g1" = [0.005, 0.01, 0.02]           # a grid: the values themselves
    "j.dx0" = { normal = [0.0, 0.2] }           # a random factor: normal(mu, sigma)
    "j.dy0" = { uniform = [-0.1, 0.1] }         # or uniform(lo, hi)

Grid factors (lists and linspaces, the controller among them) combine as a full
factorial, the last one varying fastest; each grid point is run with the same
``samples`` draws of the random factors (common random numbers: the controllers are
compared on the same initial poses). Draw ``s`` of every random factor comes from one
``numpy.random.Generator(PCG64(seed))``, factor after factor in the order written, so
the same study and seed give the same runs on any machine and any number of workers.

A factor's name is any ``INSTANCE.PARAMETER`` that ``--set`` accepts, the controller,
or a formation-level quantity (see ``QUANTITIES``):

- ``DIST.pulse`` [m/s]: the height of every pulse of the step disturbance ``DIST``:
  every step ``a_n != 0`` of the base's schedule becomes ``sign(a_n) * value``;
- ``ROBOT.dx0``, ``ROBOT.dy0`` [m], ``ROBOT.dtheta0`` [rad]: an offset added to the
  robot's initial pose ``x0``, ``y0``, ``theta0``;
- ``followers.PARAM``: ``PARAM`` set on every follower's controller; a name without
  its index sets both (``followers.g`` sets ``g1 = g2``, ``followers.k`` sets
  ``k1 = k2``).

Each run has a content hash of the base (its preset name, or the file's bytes), its
factor values, the experiment, the backend and the code version (a digest of the
project's sources): ``--resume`` skips the runs whose hash is in the table.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import tomli_w

from ..formation.metrics import T_SETTLE
from ..formation.roles import formation_of
from ..errors import NetworkError
from ..networks.network import Network, number, read_toml, split_ref

__all__ = ["Factor", "Study", "Run", "StudyError", "load_study", "parse_grid",
           "parse_linspace", "parse_random", "controller_names", "expand", "apply",
           "check_factors", "code_version", "QUANTITIES", "CONTROLLER", "BACKENDS",
           "MAX_RUNS", "controller_choice", "check_size"]

CONTROLLER = "controller"
BACKENDS = ("fmu", "inprocess")
DISTRIBUTIONS = {"normal": ("mu", "sigma"), "uniform": ("lo", "hi")}

#: formation-level quantities, for messages and the docs
QUANTITIES = {
    "DIST.pulse": "height of every pulse of the step disturbance DIST [m/s]",
    "ROBOT.dx0": "offset added to the robot's initial x0 [m]",
    "ROBOT.dy0": "offset added to the robot's initial y0 [m]",
    "ROBOT.dtheta0": "offset added to the robot's initial theta0 [rad]",
    "followers.PARAM": "PARAM on every follower's controller (g: g1 = g2, k: k1 = k2)",
}
_OFFSETS = {"dx0": "x0", "dy0": "y0", "dtheta0": "theta0"}
_STUDY_KEYS = {"name", "base", "stop", "step", "backend", "seed", "samples", "t_settle",
               "settle_band", "on_limit", "description"}
ON_LIMIT = ("stop", "flag")
#: the most runs one study may have: a study larger than this is refused before its
#: runs are listed (each run's own rows are bound as ``run``'s are, ``--max-rows``)
MAX_RUNS = 100_000


class StudyError(NetworkError):
    """A study file or a factor is malformed; the message names the factor or key."""


Value = Union[float, str]


@dataclass
class Factor:
    """One factor: a grid of ``values`` or a random draw from ``dist(*params)``."""

    name: str
    values: Tuple[Value, ...] = ()
    dist: str = ""                       # "" (a grid), "normal" or "uniform"
    params: Tuple[float, ...] = ()

    @property
    def random(self) -> bool:
        return bool(self.dist)

    def to_toml(self):
        if self.random:
            return {self.dist: list(self.params)}
        return list(self.values)


@dataclass
class Run:
    run: int                              # index in expansion order
    values: Dict[str, Value]
    sample: int                           # draw index of the random factors, -1: none
    hash: str = ""


@dataclass
class Study:
    base: str                             # a preset name or an absolute network path
    factors: List[Factor] = field(default_factory=list)
    name: str = "study"
    stop: Optional[float] = None
    step: Optional[float] = None
    backend: str = "fmu"
    seed: int = 0
    samples: int = 1
    t_settle: float = T_SETTLE
    settle_band: Tuple[float, float] = (0.1, 0.1)     # (|e_L| [m], |e_Psi| [rad])
    on_limit: str = "stop"        # a bound passed or a guard lifted: stop the run or flag it
    description: str = ""

    # -- the TOML form ---------------------------------------------------------------
    def to_dict(self) -> dict:
        study = {"name": self.name, "base": self.base, "backend": self.backend,
                 "seed": self.seed, "samples": self.samples, "t_settle": self.t_settle,
                 "settle_band": list(self.settle_band), "on_limit": self.on_limit}
        for key in ("stop", "step"):
            if getattr(self, key) is not None:
                study[key] = getattr(self, key)
        if self.description:
            study["description"] = self.description
        return {"study": study, "factors": {f.name: f.to_toml() for f in self.factors}}

    def save(self, path: Path) -> None:
        Path(path).write_text(tomli_w.dumps(self.to_dict()), encoding="utf-8")

    @classmethod
    def from_dict(cls, data: dict, where: str = "study", root: Optional[Path] = None) -> "Study":
        if not isinstance(data, dict) or set(data) - {"study", "factors"}:
            extra = sorted(set(data) - {"study", "factors"}) if isinstance(data, dict) else []
            raise StudyError(f"{where}: unknown table {extra[0] if extra else data!r}; a "
                             "study file holds [study] and [factors]")
        head = data.get("study", {})
        if not isinstance(head, dict):
            raise StudyError(f"{where}: [study] must be a table")
        extra = sorted(set(head) - _STUDY_KEYS)
        if extra:
            raise StudyError(f"{where}: unknown key study.{extra[0]}; the keys are "
                             f"{', '.join(sorted(_STUDY_KEYS))}")
        if "base" not in head or not isinstance(head["base"], str):
            raise StudyError(f"{where}: study.base must name a preset or a network file")
        s = cls(base=resolve_base(head["base"], root, where),
                name=str(head.get("name", "study")),
                description=str(head.get("description", "")))
        for key in ("stop", "step", "t_settle"):
            if key in head:
                setattr(s, key, _number(head[key], f"{where}: study.{key}"))
        for key in ("backend", "on_limit"):
            if key in head:
                setattr(s, key, str(head[key]))
        for key in ("seed", "samples"):
            if key in head:
                value = head[key]
                if isinstance(value, bool) or not isinstance(value, int):
                    raise StudyError(f"{where}: study.{key} = {value!r} must be a whole number")
                setattr(s, key, value)
        if "settle_band" in head:
            band = head["settle_band"]
            if not isinstance(band, list) or len(band) != 2:
                raise StudyError(f"{where}: study.settle_band = [E_L, E_PSI] in m and rad")
            s.settle_band = tuple(_number(b, f"{where}: study.settle_band") for b in band)
        factors = data.get("factors", {})
        if not isinstance(factors, dict):
            raise StudyError(f"{where}: [factors] must be a table NAME = VALUES")
        for name, spec in _flatten_factors(factors):
            s.factors.append(_factor_from_toml(name, spec, f"{where}: factors.{name}"))
        s.validate(where)
        return s

    def validate(self, where: str = "study") -> None:
        if self.backend not in BACKENDS:
            raise StudyError(f"{where}: backend {self.backend!r}: use fmu or inprocess")
        if self.on_limit not in ON_LIMIT:
            raise StudyError(f"{where}: on_limit {self.on_limit!r}: use stop or flag")
        if self.samples < 1:
            raise StudyError(f"{where}: samples = {self.samples}: need at least 1")
        if not 0 <= self.seed < 2 ** 63:
            raise StudyError(f"{where}: seed = {self.seed}: use a whole number >= 0")
        if self.samples > 1 and not any(f.random for f in self.factors):
            raise StudyError(f"{where}: samples = {self.samples} but no factor is random; "
                             "add a random factor or drop samples")
        for what, text in [("name", self.name)] + [("factor", f.name) for f in self.factors]:
            if not str(text).isprintable():
                raise StudyError(f"{where}: the {what} {text!r} holds a control character "
                                 "(a NUL, a newline); use letters, digits and _.-")
        names = [f.name for f in self.factors]
        for n in names:
            if names.count(n) > 1:
                raise StudyError(f"{where}: factor {n!r} is given twice; give it once")
        for f in self.factors:
            if not f.random and not f.values:
                raise StudyError(f"{where}: factor {f.name!r} has no values")
        if not all(b > 0 for b in self.settle_band):
            raise StudyError(f"{where}: settle_band = {list(self.settle_band)}: both "
                             "bands must be > 0")
        check_size(self.size, where)

    @property
    def size(self) -> int:
        """The number of runs: the grid's points times the draws, counted, not listed."""
        n = self.samples if self.randoms else 1
        for f in self.grid:
            n *= len(f.values)
        return n

    @property
    def grid(self) -> List[Factor]:
        return [f for f in self.factors if not f.random]

    @property
    def randoms(self) -> List[Factor]:
        return [f for f in self.factors if f.random]


def check_size(runs: int, where: str) -> None:
    """Refuse, in one line, a study of more than ``MAX_RUNS`` runs."""
    if runs > MAX_RUNS:
        shown = f"{runs}" if runs < 10**15 else f"{float(runs):.3g}"
        raise StudyError(f"{where}: {shown} runs, over the limit of {MAX_RUNS} a study may "
                         "have; take fewer values or samples, or split the study")


def _number(value, where: str) -> float:
    """A number of a study file: ``networks.network.number``'s check, as a
    ``StudyError``."""
    try:
        return number(value, where)
    except StudyError:
        raise
    except NetworkError as exc:
        raise StudyError(str(exc)) from None


def _flatten_factors(table: dict, prefix: str = ""):
    """``{"j": {"dx0": {...}}}`` (unquoted dotted keys in TOML) as ``("j.dx0", {...})``."""
    for key, spec in table.items():
        name = f"{prefix}{key}"
        if isinstance(spec, dict) and not (set(spec) & (set(DISTRIBUTIONS) | {"linspace"})):
            yield from _flatten_factors(spec, f"{name}.")
        else:
            yield name, spec


def _factor_from_toml(name: str, spec, where: str) -> Factor:
    if name == CONTROLLER:
        if spec == "all":
            return Factor(CONTROLLER, tuple(controller_names()))
        if isinstance(spec, str):
            spec = [spec]
        if not isinstance(spec, list) or not all(isinstance(v, str) for v in spec):
            raise StudyError(f"{where}: the controller factor is \"all\" or a list of "
                             f"names ({', '.join(controller_names())})")
        return Factor(CONTROLLER, controller_choice(spec, where))
    if isinstance(spec, list):
        return Factor(name, _distinct([_number(v, where) for v in spec], where))
    if isinstance(spec, dict) and len(spec) == 1:
        (kind, args), = spec.items()
        if not isinstance(args, list):
            raise StudyError(f"{where}: {kind} takes a list of numbers")
        if kind == "linspace":
            if len(args) != 3:
                raise StudyError(f"{where}: linspace = [LO, HI, N]")
            return Factor(name, _linspace(_number(args[0], where), _number(args[1], where),
                                          args[2], where))
        if kind in DISTRIBUTIONS:
            return _random(name, kind, [_number(a, where) for a in args], where)
    raise StudyError(f"{where}: expected a list of values, {{ linspace = [LO, HI, N] }}, "
                     "{ normal = [MU, SIGMA] } or { uniform = [LO, HI] }")


def _distinct(values: Sequence[Value], where: str) -> Tuple[Value, ...]:
    seen = set()
    for v in values:
        if v in seen:
            raise StudyError(f"{where}: the value {v!r} is given twice; every run is a "
                             "distinct point")
        seen.add(v)
    return tuple(values)


def _clean(x: float) -> float:
    """A grid value without linspace's rounding noise (0.03, not 0.030000000000000002)."""
    return float(f"{x:.12g}")


def _linspace(lo: float, hi: float, n, where: str) -> Tuple[float, ...]:
    if (isinstance(n, bool) or not isinstance(n, (int, float))
            or (isinstance(n, float) and not n.is_integer()) or n < 1):
        raise StudyError(f"{where}: linspace count N = {n!r} must be a whole number >= 1")
    n = int(n)
    check_size(n, where)                 # before a value is made
    if n == 1:
        return (_clean(lo),)
    return _distinct([_clean(lo + (hi - lo) * k / (n - 1)) for k in range(n)], where)


def _random(name: str, kind: str, args: List[float], where: str) -> Factor:
    if len(args) != 2:
        a, b = DISTRIBUTIONS[kind]
        raise StudyError(f"{where}: {kind} takes two numbers ({a}, {b})")
    if kind == "normal" and not args[1] > 0:
        raise StudyError(f"{where}: normal({args[0]:g}, {args[1]:g}): sigma must be > 0")
    if kind == "uniform" and not args[1] > args[0]:
        raise StudyError(f"{where}: uniform({args[0]:g}, {args[1]:g}): need LO < HI")
    if name == CONTROLLER:
        raise StudyError(f"{where}: the controller cannot be a random factor")
    return Factor(name, dist=kind, params=tuple(args))


# -- the command-line shorthand ----------------------------------------------------------
def _split_assign(text: str, option: str, example: str) -> Tuple[str, str]:
    if not isinstance(text, str) or "=" not in text:
        raise StudyError(f"{option} {text!r}: expected {example}")
    name, value = (s.strip() for s in text.split("=", 1))
    if not name or not value:
        raise StudyError(f"{option} {text!r}: expected {example}")
    return name, value


def _float(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise StudyError(f"{where}: {text.strip()!r} is not a number") from None
    return _number(x, where)


def parse_grid(text: str) -> Factor:
    """``NAME=V1,V2,...`` -> a grid factor."""
    name, value = _split_assign(text, "--grid", "NAME=V1,V2,... (for example j_ctrl.g1=0.01,0.02)")
    where = f"--grid {text}"
    if name == CONTROLLER:
        return Factor(CONTROLLER, controller_choice(value.split(","), where))
    return Factor(name, _distinct([_float(v, where) for v in value.split(",")], where))


def parse_linspace(text: str) -> Factor:
    """``NAME=LO:HI:N`` -> a grid factor of ``N`` equally spaced values."""
    name, value = _split_assign(text, "--linspace", "NAME=LO:HI:N (for example "
                                "disturbance.a_1=0:0.1:11)")
    where = f"--linspace {text}"
    parts = value.split(":")
    if len(parts) != 3:
        raise StudyError(f"{where}: expected NAME=LO:HI:N")
    n = _float(parts[2], where)
    return Factor(name, _linspace(_float(parts[0], where), _float(parts[1], where), n, where))


_RANDOM = re.compile(r"^(normal|uniform)\(\s*([^,()]+)\s*,\s*([^,()]+)\s*\)$")


def parse_random(text: str) -> Factor:
    """``NAME=normal(MU,SIGMA)`` or ``NAME=uniform(LO,HI)`` -> a random factor."""
    name, value = _split_assign(text, "--random", "NAME=normal(MU,SIGMA) or "
                                "NAME=uniform(LO,HI) (for example j.dx0=normal(0,0.2))")
    where = f"--random {text}"
    m = _RANDOM.match(value)
    if not m:
        raise StudyError(f"{where}: expected normal(MU,SIGMA) or uniform(LO,HI)")
    return _random(name, m.group(1), [_float(m.group(2), where), _float(m.group(3), where)],
                   where)


def controller_names() -> List[str]:
    """The registered controllers, as the command line spells them (lower case)."""
    from blocks import registry
    return [n.lower() for n in registry.names_with_role("controller")]


def controller_choice(names: Sequence[str], where: str) -> Tuple[str, ...]:
    """The controllers ``names`` (or ``["all"]``) as a controller factor's values,
    checked against the registry; ``where`` names the option or key in a refusal."""
    known = controller_names()
    names = [n.strip().lower() for n in names]
    if names == ["all"]:
        return tuple(known)
    for n in names:
        if n not in known:
            raise StudyError(f"{where}: unknown controller {n!r}; the registered "
                             f"controllers are {', '.join(known)} (or all)")
    return _distinct(names, where)


def resolve_base(base: str, root: Optional[Path], where: str) -> str:
    """A preset name as is; a network file as an absolute path (relative to ``root``)."""
    from ..formation.builder import PRESETS
    if base in PRESETS:
        return base
    path = Path(base)
    if not path.is_absolute() and root is not None:
        path = root / path
    if path.suffix.lower() not in (".toml", ".ssp"):
        raise StudyError(f"{where}: base {base!r} is not a preset ({', '.join(PRESETS)}), a "
                         ".toml network nor an .ssp archive")
    if not path.is_file():
        raise StudyError(f"{where}: base network {path} does not exist")
    return str(path.resolve())


def load_study(path: Path) -> Study:
    path = Path(path)
    try:
        data = read_toml(path, "study file")
    except StudyError:
        raise
    except NetworkError as exc:
        raise StudyError(str(exc)) from None
    return Study.from_dict(data, str(path), path.parent)


def is_study_file(path: str) -> bool:
    """Whether ``path`` is a study file (a TOML with a [study] table) and not a network."""
    p = Path(path)
    if p.suffix.lower() != ".toml" or not p.is_file():
        return False
    try:
        return "study" in read_toml(p, "study file")
    except NetworkError:      # the network's reader says why in one line
        return False


# -- expansion ---------------------------------------------------------------------------
def expand(study: Study, version: Optional[str] = None) -> List[Run]:
    """Every run of ``study`` in a fixed order, each with its content hash."""
    import numpy as np
    grid, randoms = study.grid, study.randoms
    n_samples = study.samples if randoms else 1
    draws: Dict[str, List[float]] = {}
    if randoms:
        rng = np.random.Generator(np.random.PCG64(study.seed))
        for f in randoms:
            a, b = f.params
            x = rng.normal(a, b, n_samples) if f.dist == "normal" else rng.uniform(a, b, n_samples)
            draws[f.name] = [float(v) for v in x]
    version = code_version() if version is None else version
    base_id = _base_id(study.base)
    check_size(study.size, f"study {study.name}")
    at = {f.name: k for k, f in enumerate(grid)}
    runs = []
    for point in itertools.product(*(f.values for f in grid)):
        for s in range(n_samples):
            values: Dict[str, Value] = {}
            for f in study.factors:      # in the order written
                values[f.name] = draws[f.name][s] if f.random else point[at[f.name]]
            run = Run(len(runs), values, s if randoms else -1)
            run.hash = run_hash(study, base_id, values, version)
            runs.append(run)
    return runs


def run_hash(study: Study, base_id: str, values: Dict[str, Value], version: str) -> str:
    payload = {"base": base_id, "values": {k: repr(v) for k, v in values.items()},
               "stop": repr(study.stop), "step": repr(study.step), "backend": study.backend,
               "t_settle": repr(study.t_settle), "settle_band": repr(tuple(study.settle_band)),
               "on_limit": study.on_limit, "code": version}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _base_id(base: str) -> str:
    from ..formation.builder import PRESETS
    if base in PRESETS:
        return f"preset:{base}"
    return "file:" + hashlib.sha256(Path(base).read_bytes()).hexdigest()


_VERSION: Dict[str, str] = {}

#: sources that draw or print but compute nothing of a run (relative to the project)
_PRESENTATION = {"orchestrator/cli.py", "orchestrator/__main__.py",
                 "orchestrator/analysis/plots.py", "orchestrator/analysis/paper.py",
                 "orchestrator/studies/plots.py", "orchestrator/studies/cli.py"}


def code_version() -> str:
    """A digest of the sources a run's numbers depend on: ``blocks``, ``plant``,
    ``controllers``, ``fmus`` and the ``orchestrator`` but for its plots and command
    line (a new figure does not make the runs stale)."""
    if "v" not in _VERSION:
        from fmus.build import PROJECT_ROOT
        h = hashlib.sha256()
        for pkg in ("blocks", "plant", "controllers", "fmus", "orchestrator"):
            for f in sorted((PROJECT_ROOT / pkg).rglob("*.py")):
                rel = f.relative_to(PROJECT_ROOT).as_posix()
                if rel not in _PRESENTATION:
                    h.update(rel.encode() + b"\0" + f.read_bytes())
        _VERSION["v"] = h.hexdigest()[:16]
    return _VERSION["v"]


# -- factors on a network -----------------------------------------------------------------
def _params_of(net: Network, inst: str) -> Optional[List[str]]:
    """The parameter names of ``inst``'s block when it is a built-in one, else None
    (an FMU file: the master checks its parameters when the run starts)."""
    from blocks import registry
    fmu = net.blocks[inst].fmu
    if not registry.is_builtin(fmu):
        return None
    return [p.name for p in registry.get(fmu).PARAMETERS]


def _followers(net: Network, where: str) -> List[str]:
    if formation_of(net) is None or not formation_of(net).followers:
        raise StudyError(f"{where}: the base network has no [formation] naming followers")
    return [f"{f}_ctrl" for f in formation_of(net).followers]


def _targets(net: Network, name: str) -> List[Tuple[str, str, str]]:
    """What factor ``name`` changes in ``net``: ``[(how, instance, parameter)]`` with
    ``how`` one of ``set``, ``add`` (an offset) and ``pulse``. Raises naming the factor."""
    where = f"factor {name!r}"
    if "." not in name:
        raise StudyError(f"{where}: expected INSTANCE.PARAMETER (for example j_ctrl.k1), "
                         f"a formation-level quantity ({', '.join(QUANTITIES)}) or controller")
    inst, param = split_ref(name, where)
    if inst == "followers" and "followers" not in net.blocks:
        out = []
        for c in _followers(net, where):
            known = _params_of(net, c)
            if known is None or param in known:
                out.append(("set", c, param))
            elif f"{param}1" in known and f"{param}2" in known:
                out += [("set", c, f"{param}1"), ("set", c, f"{param}2")]
            else:
                raise StudyError(f"{where}: {c} ({net.blocks[c].fmu}) has no parameter "
                                 f"{param!r}; its parameters are {', '.join(known)}")
        return out
    if inst not in net.blocks:
        raise StudyError(f"{where}: unknown instance {inst!r}; the instances are "
                         f"{', '.join(net.blocks)} (and followers.PARAM for every follower)")
    known = _params_of(net, inst)
    if known is not None and param not in known:
        if param in _OFFSETS and _OFFSETS[param] in known:
            return [("add", inst, _OFFSETS[param])]
        if param == "pulse" and net.blocks[inst].fmu == "StepDisturbance":
            if not any(v != 0.0 for k, v in net.blocks[inst].parameters.items()
                       if k.startswith("a_")):
                raise StudyError(f"{where}: the base's disturbance has no pulse (every a_n "
                                 f"is 0); start from a disturbed base or sweep {inst}.a_1 "
                                 f"(a step at {inst}.t_1)")
            return [("pulse", inst, "")]
        extra = {"StepDisturbance": ", pulse"}.get(net.blocks[inst].fmu, "")
        if any(_OFFSETS[k] in known for k in _OFFSETS):
            extra += ", " + ", ".join(k for k in _OFFSETS if _OFFSETS[k] in known)
        raise StudyError(f"{where}: {inst} ({net.blocks[inst].fmu}) has no parameter "
                         f"{param!r}; its parameters are {', '.join(known)}{extra}")
    return [("set", inst, param)]


def check_factors(study: Study, net: Network) -> None:
    """Refuse, before any run, a factor the base network cannot take, and two factors
    that reach one parameter (``followers.k`` and ``j_ctrl.k1``: the row would name one
    value, the run would use the other)."""
    reached: Dict[Tuple[str, str], str] = {}
    for f in study.factors:
        if f.name == CONTROLLER:
            continue
        for how, inst, param in _targets(net, f.name):
            params = ([k for k, a in net.blocks[inst].parameters.items()
                       if k.startswith("a_") and a != 0.0] if how == "pulse" else [param])
            for p in params:
                other = reached.setdefault((inst, p), f.name)
                if other != f.name:
                    raise StudyError(f"factors {other!r} and {f.name!r} both set "
                                     f"{inst}.{p}; keep one of them")


def apply(net: Network, values: Dict[str, Value]) -> Network:
    """``net`` (changed in place) with every factor's value but the controller's set:
    plain parameters first, then pulse heights and pose offsets."""
    later = []
    for name, value in values.items():
        if name == CONTROLLER:
            continue
        for how, inst, param in _targets(net, name):
            if how == "set":
                net.blocks[inst].parameters[param] = float(value)
            else:
                later.append((how, inst, param, float(value)))
    for how, inst, param, value in later:
        params = net.blocks[inst].parameters
        if how == "add":
            from blocks import registry
            default = {p.name: p.default for p in registry.get(net.blocks[inst].fmu).PARAMETERS}
            params[param] = params.get(param, default[param]) + value
        else:
            for k, a in list(params.items()):
                if k.startswith("a_") and a != 0.0:
                    params[k] = math.copysign(value, a)
    return net
