"""Step-schedule disturbance ``rho(t)`` of eq. (45) (docs/math.md section 6, docs/scenario.md).

``rho(t) = rho0 + sum_n a_n H(t - t_n)`` with right-continuous Heaviside ``H(0) = 1``;
a step at ``t_n`` is on at ``t_k`` when ``t_k >= t_n - 1e-9`` (robust to the rounding of
``t_0 + k h``). Under this tolerance ``>`` would do the same as ``>=``: they differ only
for a ``t_k`` equal to ``t_n - 1e-9`` to the last bit, which no grid point meets unless
``t_n`` is set 1e-9 s off it on purpose (an equivalent mutant, docs/testing.md). The schedule is ``SLOTS`` pairs of plain Real parameters ``t_n``, ``a_n``
(an FMU parameter cannot be a list; Real parameters work in every FMI and SSP tool);
a slot with ``a_n = 0`` is unused.

Eq. (45) as printed settles at -0.65 m/s after 105 s, three times the reference speed;
the default reading is three pulses (docs/scenario.md). Both are presets.
"""
from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

from blocks import Block, Output, Param, ParameterError, any_finite

from . import paper

__all__ = ["StepDisturbance", "PRESETS", "SLOTS", "schedule_parameters", "rho_at",
           "STEP_TOLERANCE"]

SLOTS = 8
STEP_TOLERANCE = 1e-9   # [s]

#: Named schedules: lists of (t_n [s], a_n [m/s]).
PRESETS: Dict[str, List[Tuple[float, float]]] = {
    "none": [],
    # Default reading: +0.03 on [12, 37), -0.05 on [70, 81), +0.05 on [90, 105).
    "three-pulses": [(12.0, 0.03), (37.0, -0.03), (70.0, -0.05), (81.0, 0.05),
                     (90.0, 0.05), (105.0, -0.05)],
    # Eq. (45) exactly as printed: settles at -0.65 m/s.
    "as-printed": [(12.0, 0.03), (37.0, -0.03), (70.0, -0.05), (81.0, -0.05),
                   (90.0, -0.5), (105.0, -0.05)],
}


def schedule_parameters(steps: Sequence[Tuple[float, float]], rho0: float = 0.0,
                        block: str = "disturbance") -> Dict[str, float]:
    """Parameters ``rho0, t_1, a_1, ...`` for a list of ``(t_n, a_n)`` steps."""
    steps = list(steps)
    if len(steps) > SLOTS:
        raise ParameterError(f"{block}: a schedule holds at most {SLOTS} steps, got "
                             f"{len(steps)}; merge steps at the same time")
    params = {"rho0": float(rho0)}
    for n in range(SLOTS):
        t_n, a_n = steps[n] if n < len(steps) else (0.0, 0.0)
        params[f"t_{n + 1}"] = float(t_n)
        params[f"a_{n + 1}"] = float(a_n)
    return params


def rho_at(t: float, rho0: float, steps: Sequence[Tuple[float, float]]) -> float:
    rho = rho0
    for t_n, a_n in steps:
        if t >= t_n - STEP_TOLERANCE:
            rho += a_n
    return rho


def _slot_params() -> tuple:
    out = []
    for n in range(1, SLOTS + 1):
        out.append(Param(f"t_{n}", 0.0, "s", f"time of step {n}", any_finite))
        out.append(Param(f"a_{n}", 0.0, "m/s", f"height of step {n} (0 = unused slot)", any_finite))
    return tuple(out)


class StepDisturbance(Block):
    """Source block: ``rho(t_k)``, a sum of Heaviside steps."""

    DESCRIPTION = "Matched velocity disturbance rho(t): a schedule of Heaviside steps (eq. 45)"
    DEFAULT_EXPERIMENT = paper.EXPERIMENT
    PARAMETERS = (Param("rho0", 0.0, "m/s", "value before any step", any_finite),) + _slot_params()
    OUTPUTS = (Output("rho", "m/s", "matched disturbance (add to the robots' rho input)"),)

    def steps(self) -> List[Tuple[float, float]]:
        return [(getattr(self, f"t_{n}"), getattr(self, f"a_{n}"))
                for n in range(1, SLOTS + 1) if getattr(self, f"a_{n}") != 0.0]

    def _check_more(self) -> None:
        last = -math.inf
        for n in range(1, SLOTS + 1):
            t_n, a_n = getattr(self, f"t_{n}"), getattr(self, f"a_{n}")
            if a_n == 0.0:
                continue
            if t_n < last:
                raise ParameterError(
                    f"{self.name}: malformed schedule: step {n} at t_{n} = {t_n!r} s comes "
                    f"before the previous step at {last!r} s; list the steps in time order")
            last = t_n

    def _reset(self, start_time: float) -> None:
        self.t = start_time
        self._steps = self.steps()

    def _evaluate(self) -> tuple:
        return (rho_at(self.t, self.rho0, self._steps),)

    def _advance(self, t: float, h: float) -> None:
        self.t = t + h
