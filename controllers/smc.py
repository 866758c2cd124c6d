"""Separation-bearing sliding-mode controllers SBSMC and AFSBSMC (docs/math.md sections 3-5).

Both share one interface so one swaps for the other without rewiring:

- inputs ``x_l, y_l, theta_l, v_l, omega_l`` (the leader's pose and its *commanded*
  velocities) and ``x, y, theta`` (own pose);
- outputs ``v, omega`` and the diagnostics ``L, Psi, e_L, e_Psi, e1, e2, e3, sigma1,
  sigma2, sigma_star1, sigma_star2, guard_hits``.

The law, with ``sigma = [L1 e1, L2 e2 + L3 e3]``, ``b = L2 (e1 + d) + L3``,
``B_s = [[-L1, L1 e2], [0, -b]]`` and ``sigma* = B_s^T sigma``::

    u = -B_s^-1 A_s - S(sigma*) - K sigma*

with ``S = G sign(sigma*)`` (SBSMC) or ``S = F(sigma*)``, the adaptive fuzzy term
(AFSBSMC). Then ``sigmadot = -B_s (S + K sigma*)`` and ``V = sigma^T sigma / 2`` has
``Vdot = -sigma*^T (S + K sigma*) <= 0``.

The leader is the same problem with ``L_d = 0`` and ``d_l = 0``, the reference robot
in the ``_l`` inputs.
"""
from __future__ import annotations

import math
from typing import Tuple

from blocks import Block, Output, Param, nonnegative, positive

from . import paper
from .fuzzy import TABLE1_OMEGA, TABLE1_V, FuzzySystem
from .geometry import feedforward, reference_point, tracking_error
from .interface import (ALL_INPUTS, CONTROLLER_INPUTS, FORMATION_OUTPUTS,
                        GEOMETRY_PARAMETERS, POSE_INPUTS, formation_errors)

__all__ = ["SlidingModeController", "Sbsmc", "Afsbsmc", "SbsmcSat", "SuperTwisting",
           "sliding_terms", "guarded_b", "sat", "super_twisting_gains",
           "FOLLOWER_GAINS", "LEADER_GAINS"]

#: Section 6.1 of the paper.
FOLLOWER_GAINS = dict(Lambda1=5.0, Lambda2=5.0, Lambda3=0.2, k1=0.01, k2=0.01,
                      g1=0.01, g2=0.01)
LEADER_GAINS = dict(Lambda1=1.0, Lambda2=6.0, Lambda3=1.0, k1=0.1, k2=0.1,
                    g1=1.0, g2=1.0)


def guarded_b(e1: float, Lambda2: float, Lambda3: float, d: float,
              b_min: float) -> Tuple[float, bool]:
    """``b = Lambda2 (e1 + d) + Lambda3`` of ``B_s``, lifted to ``+-b_min`` (the sign of
    ``b``, ``+`` at 0) when ``|b| < b_min``; and whether it was lifted."""
    b = Lambda2 * (e1 + d) + Lambda3
    if abs(b) < b_min:
        return (-b_min if b < 0.0 else b_min), True
    return b, False


def sliding_terms(e1: float, e2: float, e3: float, a1: float, a2: float, a3: float,
                  Lambda1: float, Lambda2: float, Lambda3: float, d: float,
                  b_min: float):
    """Sliding variables and the nominal term of the law.

    Returns ``(sigma1, sigma2, s1, s2, n1, n2, guarded)``: ``sigma``, ``sigma* =
    B_s^T sigma``, ``n = -B_s^-1 A_s``, and whether ``|b| < b_min`` was lifted to
    ``b_min`` (keeping the sign of ``b``, ``+`` when ``b == 0``).
    """
    sigma1 = Lambda1 * e1
    sigma2 = Lambda2 * e2 + Lambda3 * e3
    b, guarded = guarded_b(e1, Lambda2, Lambda3, d, b_min)
    A1 = Lambda1 * a1
    A2 = Lambda2 * a2 + Lambda3 * a3
    # B_s^-1 = [[-1/L1, -e2/b], [0, -1/b]]  (the print's eq. 19 has typos)
    n1 = A1 / Lambda1 + e2 * A2 / b
    n2 = A2 / b
    # sigma* = B_s^T sigma, B_s^T = [[-L1, 0], [L1 e2, -b]]
    s1 = -Lambda1 * sigma1
    s2 = Lambda1 * e2 * sigma1 - b * sigma2
    return sigma1, sigma2, s1, s2, n1, n2, guarded


class SlidingModeController(Block):
    """Shared interface and geometry of SBSMC and AFSBSMC; subclasses give the
    switching term ``S(sigma*)`` and its adaptation."""

    DEFAULT_EXPERIMENT = paper.EXPERIMENT
    COMMON_PARAMETERS = GEOMETRY_PARAMETERS + (
        Param("d", 0.25, "m", "own look-ahead distance", nonnegative),
        Param("Lambda1", 5.0, "1", "sliding surface gain on e1", positive),
        Param("Lambda2", 5.0, "1", "sliding surface gain on e2", positive),
        Param("Lambda3", 0.2, "1", "sliding surface gain on e3", positive),
        Param("k1", 0.01, "1/s", "proportional reaching gain K11", nonnegative),
        Param("k2", 0.01, "1/s", "proportional reaching gain K22", nonnegative),
        Param("b_min", 1e-3, "1", "singularity guard: |b| is kept >= b_min", positive),
    )
    INPUTS = CONTROLLER_INPUTS
    _ALL, _POSE = ALL_INPUTS, POSE_INPUTS
    OUTPUTS = (
        Output("v", "m/s", "commanded linear velocity", _ALL),
        Output("omega", "rad/s", "commanded angular velocity", _ALL),
    ) + FORMATION_OUTPUTS + (
        Output("e1", "m", "tracking error along own heading (eq. 6)", _POSE),
        Output("e2", "m", "tracking error across own heading (eq. 6)", _POSE),
        Output("e3", "rad", "heading error wrap(theta_l - theta)", ("theta_l", "theta")),
        Output("sigma1", "m", "sliding variable Lambda1 e1 (eq. 13)", _POSE),
        Output("sigma2", "m", "sliding variable Lambda2 e2 + Lambda3 e3 (eq. 13)", _POSE),
        Output("sigma_star1", "m", "diagonalized sliding variable (B_s^T sigma)_1 (eq. 23)", _POSE),
        Output("sigma_star2", "m", "diagonalized sliding variable (B_s^T sigma)_2 (eq. 23)", _POSE),
        Output("guard_hits", "1", "samples so far (this one included) at which |b| < b_min was lifted", _POSE),
    )

    def _reset(self, start_time: float) -> None:
        self._hits = 0
        self._last = None

    def _evaluate(self) -> tuple:
        d_l, L_d, Psi_d = self.d_l, self.L_d, self.Psi_d
        x_l, y_l, th_l = self.x_l, self.y_l, self.theta_l
        x, y, th = self.x, self.y, self.theta
        L, Psi, e_L, e_Psi = formation_errors(x_l, y_l, th_l, d_l, x, y, L_d, Psi_d)
        x_r, y_r, th_r = reference_point(x_l, y_l, th_l, d_l, L_d, Psi_d)
        e1, e2, e3 = tracking_error(x_r, y_r, th_r, x, y, th)
        a1, a2, a3 = feedforward(self.v_l, self.omega_l, e3, L_d, Psi_d)
        sigma1, sigma2, s1, s2, n1, n2, guarded = sliding_terms(
            e1, e2, e3, a1, a2, a3, self.Lambda1, self.Lambda2, self.Lambda3,
            self.d, self.b_min)
        self._e = (e1, e2, e3)
        w1, w2 = self._switching(s1, s2)
        v = n1 - w1 - self.k1 * s1
        omega = n2 - w2 - self.k2 * s2
        self._last = (s1, s2, guarded)
        return (v, omega, L, Psi, e_L, e_Psi, e1, e2, e3,
                sigma1, sigma2, s1, s2, float(self._hits + guarded))

    def _advance(self, t: float, h: float) -> None:
        s1, s2, guarded = self._last
        self._hits += guarded
        self._adapt(s1, s2, h)

    # -- switching term ------------------------------------------------------------
    def _switching(self, s1: float, s2: float) -> Tuple[float, float]:
        raise NotImplementedError

    def _adapt(self, s1: float, s2: float, h: float) -> None:
        pass


def _sign(s: float) -> float:
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


class Sbsmc(SlidingModeController):
    """SBSMC: switching term ``G sign(sigma*)`` (eq. 26 as resolved). Chatters."""

    DESCRIPTION = ("Separation-bearing sliding-mode formation controller (SBSMC): "
                   "u = -B_s^-1 A_s - G sign(sigma*) - K sigma*")
    PARAMETERS = SlidingModeController.COMMON_PARAMETERS + (
        Param("g1", 0.01, "m/s", "switching gain G11", nonnegative),
        Param("g2", 0.01, "rad/s", "switching gain G22", nonnegative),
    )

    def _switching(self, s1: float, s2: float) -> Tuple[float, float]:
        return self.g1 * _sign(s1), self.g2 * _sign(s2)


class Afsbsmc(SlidingModeController):
    """AFSBSMC: adaptive fuzzy switching term ``F(sigma*)`` (eq. 29, 33, 36).

    The consequents start at the Table 1 peaks and adapt by explicit Euler in
    ``step``: ``theta_k+1 = theta_k + h gamma sigma*_k Psi(sigma*_k)`` per channel.
    """

    DESCRIPTION = ("Adaptive fuzzy separation-bearing sliding-mode formation controller "
                   "(AFSBSMC): u = -B_s^-1 A_s - F(sigma*) - K sigma*, chatter-free")
    PARAMETERS = SlidingModeController.COMMON_PARAMETERS + (
        Param("gamma", 1.0, "1", "adaptation gain of eq. (33) (the print shows none: 1)", nonnegative),
    )

    def _reset(self, start_time: float) -> None:
        super()._reset(start_time)
        self.fuzzy_v = FuzzySystem(TABLE1_V)
        self.fuzzy_omega = FuzzySystem(TABLE1_OMEGA)

    def _switching(self, s1: float, s2: float) -> Tuple[float, float]:
        return self.fuzzy_v.evaluate(s1)[0], self.fuzzy_omega.evaluate(s2)[0]

    def _adapt(self, s1: float, s2: float, h: float) -> None:
        gh = self.gamma * h
        if gh:
            self.fuzzy_v.adapt(s1, gh)
            self.fuzzy_omega.adapt(s2, gh)


def sat(z: float) -> float:
    """The unit saturation ``max(-1, min(1, z))``."""
    return 1.0 if z > 1.0 else (-1.0 if z < -1.0 else z)


class SbsmcSat(SlidingModeController):
    """SBSMC with a boundary layer (Slotine and Li): ``G sat(sigma*/phi)`` for
    ``G sign(sigma*)``. Continuous: inside ``|sigma*_i| < phi_i`` the switching term
    is the linear gain ``g_i / phi_i``, so the chattering goes and a bounded
    disturbance leaves an error that grows with ``phi`` (docs/math.md).
    ``phi_i = 0`` is SBSMC's ``sign``."""

    DESCRIPTION = ("SBSMC with a boundary layer: u = -B_s^-1 A_s - G sat(sigma*/phi) "
                   "- K sigma*, continuous")
    PARAMETERS = Sbsmc.PARAMETERS + (
        Param("phi1", 0.05, "m", "boundary-layer width on sigma*_1 (0 = sign)", nonnegative),
        Param("phi2", 0.05, "m", "boundary-layer width on sigma*_2 (0 = sign)", nonnegative),
    )

    def _switching(self, s1: float, s2: float) -> Tuple[float, float]:
        return (self.g1 * (sat(s1 / self.phi1) if self.phi1 else _sign(s1)),
                self.g2 * (sat(s2 / self.phi2) if self.phi2 else _sign(s2)))


def super_twisting_gains(C: float) -> Tuple[float, float]:
    """Gains ``(alpha, beta)`` of the super-twisting algorithm for a perturbation whose
    rate is bounded by ``C``: Levant's ``alpha = 1.5 sqrt(C)`` and, for that ``alpha``,
    Moreno and Osorio's sufficient condition ``beta > 3 C + 2 C^2 / alpha^2`` with a
    10 % margin (docs/math.md)."""
    alpha = 1.5 * math.sqrt(C)
    return alpha, 1.1 * (3.0 * C + (2.0 * C * C / (alpha * alpha) if alpha else 0.0))


class SuperTwisting(SlidingModeController):
    """Super-twisting sliding mode (Levant) on ``sigma*``.

    ``u = -B_s^-1 A_s - K sigma* + (B_s^T B_s)^-1 nu`` makes
    ``sigma*dot = nu + phi`` per channel, where ``phi`` collects what vanishes on the
    surface and the disturbance; ``nu_i = -alpha_i |sigma*_i|^(1/2) sign(sigma*_i) +
    z_i``, ``z_i dot = -beta_i sign(sigma*_i)`` (explicit Euler in ``step``). The
    control is continuous, and ``sigma*`` reaches 0 in finite time (docs/math.md).
    """

    DESCRIPTION = ("Super-twisting sliding-mode formation controller on sigma* "
                   "(Levant; gains by Moreno and Osorio's condition), continuous")
    PARAMETERS = SlidingModeController.COMMON_PARAMETERS + (
        Param("C1", 0.02, "m/s2", "bound on the rate of the perturbation of sigma*_1", nonnegative),
        Param("C2", 0.02, "m/s2", "bound on the rate of the perturbation of sigma*_2", nonnegative),
    )

    def _reset(self, start_time: float) -> None:
        super()._reset(start_time)
        self.z1 = self.z2 = 0.0
        self._gains = (super_twisting_gains(self.C1), super_twisting_gains(self.C2))

    def _switching(self, s1: float, s2: float) -> Tuple[float, float]:
        (a1, _), (a2, _) = self._gains
        nu1 = -a1 * math.sqrt(abs(s1)) * _sign(s1) + self.z1
        nu2 = -a2 * math.sqrt(abs(s2)) * _sign(s2) + self.z2
        e1, e2, _ = self._e
        b, _ = guarded_b(e1, self.Lambda2, self.Lambda3, self.d, self.b_min)
        # (B_s^T B_s)^-1 = B_s^-1 B_s^-T = [[1/L1^2 + e2^2/b^2, e2/b^2], [e2/b^2, 1/b^2]]
        ib2 = 1.0 / (b * b)
        m11 = 1.0 / (self.Lambda1 * self.Lambda1) + e2 * e2 * ib2
        m12 = e2 * ib2
        return -(m11 * nu1 + m12 * nu2), -(m12 * nu1 + ib2 * nu2)

    def _adapt(self, s1: float, s2: float, h: float) -> None:
        (_, b1), (_, b2) = self._gains
        self.z1 -= h * b1 * _sign(s1)
        self.z2 -= h * b2 * _sign(s2)
