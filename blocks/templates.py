"""Templates of user blocks, as ``formation-cosim new controller|plant|block NAME``
writes them: short, commented, and each builds, validates and runs as written."""
from __future__ import annotations

import ast
import builtins
import keyword
import re
from pathlib import Path
from typing import Optional

from . import BlockError

__all__ = ["KINDS", "render", "write_template", "default_file"]

_HEADER = '''"""{name}: a {kind} block, written by `formation-cosim new {kind} {name}`.

The block protocol (docs/blocks.md): declare PARAMETERS, INPUTS and OUTPUTS, then
_reset(start_time) sets the state, _evaluate() returns the outputs at t_k (one per
OUTPUTS entry, in order) and _advance(t, h) moves the state to t + h, inputs held.
Inputs and parameters are attributes named like their declarations.

    formation-cosim build {file}:{name}            # a standalone FMI 2.0 FMU
{usage}"""
'''

_CONTROLLER = '''from blocks import Block, Output, Param, positive
from controllers.geometry import feedforward, reference_point, tracking_error
from controllers.interface import (ALL_INPUTS, CONTROLLER_INPUTS, FORMATION_OUTPUTS,
                                   GEOMETRY_PARAMETERS, formation_errors)


class {name}(Block):
    """Proportional follower: drives its look-ahead point to the slot at (L_d, Psi_d)
    behind the leader, so the position error decays as exp(-kp t)."""

    DESCRIPTION = "Proportional formation controller: v = a1 + kp e1, omega = (a2 + kp e2) / d"
    # Fixed during a run. The formation sets L_d, Psi_d, d_l and d for each robot; a
    # swap carries only the parameters declared here. Add your gains below.
    PARAMETERS = GEOMETRY_PARAMETERS + (
        Param("d", 0.25, "m", "own look-ahead distance", positive),
        Param("kp", 1.0, "1/s", "proportional gain on the position error", positive),
    )
    # The shared controller interface: the leader's pose and commands, then own pose.
    INPUTS = CONTROLLER_INPUTS
    # A controller slot needs v and omega (wired to the robot) and e_L, e_Psi (read by
    # the metrics and compare). `depends` lists the inputs an output reflects at once.
    OUTPUTS = (
        Output("v", "m/s", "commanded linear velocity", ALL_INPUTS),
        Output("omega", "rad/s", "commanded angular velocity", ALL_INPUTS),
    ) + FORMATION_OUTPUTS

    def _reset(self, start_time):
        pass                                     # no state: nothing to reset

    def _evaluate(self):
        # the slot (reference point) and the error in the robot's frame (e1 ahead, e2 left)
        x_r, y_r, th_r = reference_point(self.x_l, self.y_l, self.theta_l, self.d_l,
                                         self.L_d, self.Psi_d)
        e1, e2, e3 = tracking_error(x_r, y_r, th_r, self.x, self.y, self.theta)
        # the slot's own velocity in the robot's frame, from the leader's commands
        a1, a2, _ = feedforward(self.v_l, self.omega_l, e3, self.L_d, self.Psi_d)
        v = a1 + self.kp * e1
        omega = (a2 + self.kp * e2) / self.d
        return (v, omega) + formation_errors(self.x_l, self.y_l, self.theta_l, self.d_l,
                                             self.x, self.y, self.L_d, self.Psi_d)

    def _advance(self, t, h):
        pass                                     # no state: nothing to advance
'''

_PLANT = '''import math

from blocks import Block, Input, Output, Param, any_finite, nonnegative


class {name}(Block):
    """A wheeled robot at its look-ahead point, integrated by explicit Euler."""

    DESCRIPTION = "Unicycle kinematics at the look-ahead point, explicit Euler step"
    PARAMETERS = (
        Param("d", 0.25, "m", "look-ahead distance", nonnegative),
        Param("x0", 0.0, "m", "initial x", any_finite),
        Param("y0", 0.0, "m", "initial y", any_finite),
        Param("theta0", 0.0, "rad", "initial heading", any_finite),
    )
    # A robot slot of a formation wires v, omega, rho in and x, y, theta out.
    INPUTS = (
        Input("v", 0.0, "m/s", "commanded linear velocity"),
        Input("omega", 0.0, "rad/s", "commanded angular velocity"),
        Input("rho", 0.0, "m/s", "disturbance added to the linear velocity"),
    )
    # The outputs are the state: no feed-through, so `depends` stays empty.
    OUTPUTS = (
        Output("x", "m", "x of the look-ahead point"),
        Output("y", "m", "y of the look-ahead point"),
        Output("theta", "rad", "heading"),
    )

    def _reset(self, start_time):
        self.q = (self.x0, self.y0, self.theta0)

    def _evaluate(self):
        return self.q

    def _advance(self, t, h):
        x, y, th = self.q
        c, s = math.cos(th), math.sin(th)
        self.q = (x + h * ((self.v + self.rho) * c - self.d * self.omega * s),
                  y + h * ((self.v + self.rho) * s + self.d * self.omega * c),
                  th + h * self.omega)
'''

_BLOCK = '''import math

from blocks import Block, Input, Output, Param, any_finite, positive


class {name}(Block):
    """First-order low-pass filter y' = (u - y) / tau, stepped exactly."""

    DESCRIPTION = "First-order low-pass filter with time constant tau"
    PARAMETERS = (
        Param("tau", 1.0, "s", "time constant", positive),
        Param("y0", 0.0, "1", "initial output", any_finite),
    )
    INPUTS = (Input("u", 0.0, "1", "input signal"),)
    # y is the state: it does not reflect u at the same instant, so no `depends`.
    OUTPUTS = (Output("y", "1", "filtered signal"),)

    def _reset(self, start_time):
        self.y = self.y0

    def _evaluate(self):
        return (self.y,)

    def _advance(self, t, h):
        self.y += (1.0 - math.exp(-h / self.tau)) * (self.u - self.y)
'''

_USAGE = {
    "controller": ("    formation-cosim run kinematic --swap j_ctrl={file}:{name}\n"
                   "    formation-cosim compare --controllers {file}:{name},sbsmc,afsbsmc\n"),
    "plant": "    formation-cosim run kinematic --swap j={file}:{name}\n",
    "block": "    formation-cosim info {file}:{name}\n",
}

KINDS = {"controller": _CONTROLLER, "plant": _PLANT, "block": _BLOCK}


def default_file(name: str) -> Path:
    """``PFollower`` -> ``p_follower.py`` in the current folder."""
    return Path(re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower() + ".py")


def _taken(kind: str) -> set:
    """The names a class of ``kind`` may not take: Python's keywords and built-ins, and
    the names its template imports (``class Block(Block)`` or ``class feedforward``
    would hide what the template calls)."""
    tree = ast.parse(KINDS[kind].format(name="Name_"))
    imported = {a.asname or a.name for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom)) for a in node.names}
    return set(keyword.kwlist) | set(dir(builtins)) | imported


def render(kind: str, name: str, file: str) -> str:
    """The template of a ``kind`` block named ``name``, to be written to ``file``;
    ``BlockError`` in one line for an unknown kind or a name that is no class name of
    its own (not an identifier, a keyword such as ``class`` or ``None``, a built-in
    such as ``float``, or a name the template imports)."""
    if kind not in KINDS:
        raise BlockError(f"new {kind!r}: the kinds are {', '.join(KINDS)}")
    if not name.isidentifier() or name.startswith("_"):
        raise BlockError(f"new {kind} {name!r}: the name must be a Python class name "
                         "(letters, digits, underscores, not starting with one), e.g. PFollower")
    if name in _taken(kind):
        what = ("a Python keyword" if keyword.iskeyword(name) else
                "a Python built-in" if name in dir(builtins) else
                "a name the template imports")
        raise BlockError(f"new {kind} {name!r}: the name is {what}; choose a class name of "
                         "its own, e.g. PFollower")
    usage = _USAGE[kind].format(file=file, name=name)
    return (_HEADER.format(name=name, kind=kind, file=file, usage=usage)
            + KINDS[kind].format(name=name))


def write_template(kind: str, name: str, out: Optional[Path] = None,
                   force: bool = False) -> Path:
    """Write the template of a ``kind`` block named ``name`` to ``out`` (default
    ``default_file(name)``) in a folder that exists; refuse to overwrite a file unless
    ``force``."""
    out = Path(out) if out is not None else default_file(name)
    if out.suffix != ".py" or not out.stem.isidentifier():
        raise BlockError(f"new {kind} {name} --out {out}: the file must be a .py file with "
                         "a Python module name (letters, digits, underscores)")
    if out.exists() and not force:
        raise BlockError(f"new {kind} {name}: {out} exists; pass --force to overwrite it or "
                         "choose another --out")
    text = render(kind, name, out.as_posix())
    if not out.parent.is_dir():
        raise BlockError(f"new {kind} {name} --out {out}: the folder {out.parent} does not "
                         "exist; create it first (new writes the one file and no folder)")
    out.write_text(text, encoding="utf-8")
    return out
