"""Desai, Ostrowski and Kumar's separation-bearing controller by input-output feedback
linearization (IEEE Trans. Robotics and Automation 17(6), 2001), in this project's
geometry (docs/math.md, "Desai-Ostrowski-Kumar").

With ``gamma = Psi + theta_l - theta``, the separation and bearing of eq. (10) obey::

    Ldot   = v cos(gamma) + d omega sin(gamma) - v_l cos(Psi)
    Psidot = (v_l sin(Psi) - v sin(gamma) + d omega cos(gamma)) / L - omega_l

a system whose input matrix has determinant ``d / L``. Solving it for ``Ldot = a_L
e_L`` and ``Psidot = a_Psi e_Psi`` gives::

    R1 = a_L e_L + v_l cos(Psi)
    R2 = a_Psi L e_Psi + L omega_l - v_l sin(Psi)
    v     = cos(gamma) R1 - sin(gamma) R2
    omega = (sin(gamma) R1 + cos(gamma) R2) / d

so that, without disturbance, ``e_L(t) = e_L(0) exp(-a_L t)`` and ``e_Psi(t) =
e_Psi(0) exp(-a_Psi t)``. ``L`` is kept ``>= L_min`` (counted in ``guard_hits``).

The formation's leader (``L_d = 0``) tracks the reference point with the same
linearization of its look-ahead point: ``v = a1 + a_L e1``, ``omega = (a2 + a_L e2) /
d`` makes the position error decay as ``exp(-a_L t)``.
"""
from __future__ import annotations

import math

from blocks import Block, Output, Param, positive

from . import paper
from .geometry import feedforward, reference_point, tracking_error
from .interface import (ALL_INPUTS, CONTROLLER_INPUTS, FORMATION_OUTPUTS,
                        GEOMETRY_PARAMETERS, POSE_INPUTS, formation_errors)

__all__ = ["DesaiFl"]


class DesaiFl(Block):
    """Separation-bearing (l-psi) control by input-output feedback linearization."""

    DESCRIPTION = ("Desai-Ostrowski-Kumar separation-bearing controller by input-output "
                   "feedback linearization: first-order decay of e_L and e_Psi")
    DEFAULT_EXPERIMENT = paper.EXPERIMENT
    PARAMETERS = GEOMETRY_PARAMETERS + (
        Param("d", 0.25, "m", "own look-ahead distance (> 0: the linearization needs it)", positive),
        Param("a_L", 1.0, "1/s", "decay rate of e_L (and of the leader's position error)", positive),
        Param("a_Psi", 1.0, "1/s", "decay rate of e_Psi", positive),
        Param("L_min", 0.05, "m", "singularity guard: L is kept >= L_min", positive),
    )
    INPUTS = CONTROLLER_INPUTS
    OUTPUTS = (
        Output("v", "m/s", "commanded linear velocity", ALL_INPUTS),
        Output("omega", "rad/s", "commanded angular velocity", ALL_INPUTS),
    ) + FORMATION_OUTPUTS + (
        Output("guard_hits", "1", "samples so far (this one included) at which L < L_min was lifted", POSE_INPUTS),
    )

    def _reset(self, start_time: float) -> None:
        self._hits = 0
        self._guarded = False

    def _evaluate(self) -> tuple:
        x_l, y_l, th_l, v_l, w_l = self.x_l, self.y_l, self.theta_l, self.v_l, self.omega_l
        x, y, th, d = self.x, self.y, self.theta, self.d
        L, Psi, e_L, e_Psi = formation_errors(x_l, y_l, th_l, self.d_l, x, y,
                                              self.L_d, self.Psi_d)
        guarded = False
        if self.L_d == 0.0:
            x_r, y_r, th_r = reference_point(x_l, y_l, th_l, self.d_l, 0.0, 0.0)
            e1, e2, e3 = tracking_error(x_r, y_r, th_r, x, y, th)
            a1, a2, _ = feedforward(v_l, w_l, e3, 0.0, 0.0)
            v = a1 + self.a_L * e1
            omega = (a2 + self.a_L * e2) / d
        else:
            Lg = L
            if Lg < self.L_min:
                Lg, guarded = self.L_min, True
            gamma = Psi + th_l - th
            cg, sg = math.cos(gamma), math.sin(gamma)
            r1 = self.a_L * e_L + v_l * math.cos(Psi)
            r2 = self.a_Psi * Lg * e_Psi + Lg * w_l - v_l * math.sin(Psi)
            v = cg * r1 - sg * r2
            omega = (sg * r1 + cg * r2) / d
        self._guarded = guarded
        return (v, omega, L, Psi, e_L, e_Psi, float(self._hits + guarded))

    def _advance(self, t: float, h: float) -> None:
        self._hits += self._guarded
