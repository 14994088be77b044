"""Phased targets: from the end state to the precise trajectory (paper §3.1.1, eq. 13-17).

Time is counted in control steps t = 0..T (t = 0 the start). The precise trajectory θ(t) is
the constant-velocity reach of docs/method.md#task; the simplified target (eq. 13) holds every d-th sample
for d steps, so d = T shows the end state only and d = 1 the precise trajectory. Errors between
two trajectories of joint angles are the Euclidean norm over the two joints (rad), averaged
over t = 1..T (the start, t = 0, is given, not tracked).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np


def precise_trajectory(theta0, theta_goal, steps: int) -> np.ndarray:
    """θ(t) = θ0 + (θg − θ0)·t/T for t = 0..T: shape (T + 1, 2), rad."""
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    theta0, theta_goal = np.asarray(theta0, float), np.asarray(theta_goal, float)
    t = np.arange(steps + 1)[:, None] / steps
    return theta0 + (theta_goal - theta0) * t


STAIRCASES = ("ceil", "floor")  # eq. 13's alignment: the held sample leads (ceil) or lags (floor)


def target_indices(steps: int, d: int, staircase: str = "ceil") -> np.ndarray:
    """Eq. 13's sample index for t = 0..T: min(T, ⌈t/d⌉·d) (``"ceil"``, the default: the target
    leads and d = T shows the end state) or ⌊t/d⌋·d (``"floor"``: the target lags the precise
    trajectory, holding each sample from its own time on — an open reading of eq. 13, docs/method.md#readings,
    since the paper's words "the simplified target … remains θ(kd) for d steps" fix no side)."""
    if int(d) != d or not 1 <= d <= steps:
        raise ValueError(f"d must be an integer in [1, T={steps}], got {d!r}")
    if staircase not in STAIRCASES:
        raise ValueError(f"staircase must be one of {', '.join(map(repr, STAIRCASES))}, got {staircase!r}")
    t = np.arange(steps + 1)
    if staircase == "floor":
        return t // int(d) * int(d)
    return np.minimum(steps, -(-t // int(d)) * int(d))


def simplified_target(precise: np.ndarray, d: int, staircase: str = "ceil") -> np.ndarray:
    """Eq. 13: θ_T(t) = θ(min(T, ⌈t/d⌉·d)) (or the floor staircase), shape like ``precise``."""
    return precise[target_indices(len(precise) - 1, d, staircase)]


def mean_error(a: np.ndarray, b: np.ndarray) -> float:
    """mean over t = 1..T of ‖a(t) − b(t)‖ (rad)."""
    return float(np.linalg.norm(a[1:] - b[1:], axis=-1).mean())


def allowed_error(precise: np.ndarray, d: int, staircase: str = "ceil") -> float:
    """Eq. 14: ē_T = mean_t ‖θ(t) − θ_T(t)‖, a function of d alone (rad)."""
    return mean_error(precise, simplified_target(precise, d, staircase))


def geometric_rule(factor: float) -> Callable[[int], int]:
    """D(d) = ⌊factor·d⌋, at least one step smaller than d: the default phase rule."""
    if not 0 < factor < 1:
        raise ValueError(f"the phase factor must lie in (0, 1), got {factor!r}")

    def shrink(d: int) -> int:
        return min(d - 1, math.floor(factor * d))

    shrink.__name__ = f"geometric({factor})"
    return shrink


class PhaseSchedule:
    """The forgetting factor d and its update (eq. 16-17).

    ``rule`` is D: a callable int → int with D(d) < d, or a float factor for
    :func:`geometric_rule`. ``phased=False`` pins d = 1 (the precise trajectory throughout).
    """

    def __init__(self, precise: np.ndarray, initial_d: int | None = None,
                 rule: float | Callable[[int], int] = 0.9, phased: bool = True, staircase: str = "ceil"):
        self.precise = np.asarray(precise, float)
        self.staircase = staircase
        self.steps = len(self.precise) - 1
        self.phased = bool(phased)
        self.rule = geometric_rule(rule) if isinstance(rule, (int, float)) else rule
        if not callable(self.rule):
            raise TypeError(f"the phase rule D(d) must be a number in (0, 1) or a callable, got {rule!r}")
        d = (self.steps if initial_d is None else initial_d) if self.phased else 1
        target_indices(self.steps, d, staircase)  # validates d and the staircase
        self.d = int(d)
        self._cache: dict[int, np.ndarray] = {}

    def indices(self) -> np.ndarray:
        """Eq. 13's sample index for t = 0..T at the current d (cached per d; do not modify)."""
        if self.d not in self._cache:
            self._cache = {self.d: target_indices(self.steps, self.d, self.staircase)}
        return self._cache[self.d]

    def target(self) -> np.ndarray:
        """θ_T(t) for t = 0..T at the current d."""
        return self.precise[self.indices()]

    def allowed_error(self) -> float:
        """ē_T at the current d (eq. 14)."""
        return mean_error(self.precise, self.target())

    def update(self, actual_error: float) -> int:
        """Eq. 16-17: d ← max(1, D(d)) if ē_T − ē_R > 0, else d unchanged. Returns the new d."""
        if not math.isfinite(actual_error):
            raise ValueError(f"actual error must be finite, got {actual_error!r}")
        if self.phased and self.d > 1 and self.allowed_error() - actual_error > 0:
            new = int(self.rule(self.d))
            if new >= self.d:
                raise ValueError(f"the phase rule must shrink d: D({self.d}) = {new}")
            self.d = max(1, new)
        return self.d
