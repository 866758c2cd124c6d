"""Eight-shaped reference trajectory (docs/scenario.md), analytic to second order.

``x = x_c + A sin(w t)``, ``y = y_c + (A/2) sin(2 w t)``, ``w = 2 pi / T``; heading
``atan2(ydot, xdot)``, speed ``hypot(xdot, ydot)`` and turn rate
``(xdot yddot - ydot xddot) / v^2`` are computed from the closed-form derivatives.
The speed never vanishes: where ``xdot = 0``, ``|ydot| = A w``.
"""
from __future__ import annotations

import math
from typing import Tuple

from blocks import Block, Output, Param, any_finite, positive

from . import paper

__all__ = ["EightTrajectory", "eight"]


def eight(t: float, amplitude: float, period: float, x_center: float = 0.0,
          y_center: float = 0.0) -> Tuple[float, float, float, float, float]:
    """``(x [m], y [m], theta [rad], v [m/s], omega [rad/s])`` of the eight at ``t``."""
    w = 2.0 * math.pi / period
    A = amplitude
    s1, c1 = math.sin(w * t), math.cos(w * t)
    s2, c2 = math.sin(2.0 * w * t), math.cos(2.0 * w * t)
    xd, yd = A * w * c1, A * w * c2
    xdd, ydd = -A * w * w * s1, -2.0 * A * w * w * s2
    v2 = xd * xd + yd * yd
    return (x_center + A * s1, y_center + 0.5 * A * s2, math.atan2(yd, xd),
            math.sqrt(v2), (xd * ydd - yd * xdd) / v2)


class EightTrajectory(Block):
    """Source block: the reference robot's pose and velocities at ``t_k``."""

    DESCRIPTION = "Eight-shaped reference trajectory with analytic heading, speed and turn rate"
    DEFAULT_EXPERIMENT = paper.EXPERIMENT
    PARAMETERS = (
        Param("amplitude", 2.0, "m", "half-width A of the eight along x", positive),
        Param("period", 80.0, "s", "time T of one lap", positive),
        Param("x_center", 0.0, "m", "x of the crossing point", any_finite),
        Param("y_center", 0.0, "m", "y of the crossing point", any_finite),
    )
    OUTPUTS = (
        Output("x", "m", "reference x"),
        Output("y", "m", "reference y"),
        Output("theta", "rad", "reference heading atan2(ydot, xdot)"),
        Output("v", "m/s", "reference speed"),
        Output("omega", "rad/s", "reference turn rate"),
    )

    def _reset(self, start_time: float) -> None:
        self.t = start_time

    def _evaluate(self) -> tuple:
        return eight(self.t, self.amplitude, self.period, self.x_center, self.y_center)

    def _advance(self, t: float, h: float) -> None:
        self.t = t + h
