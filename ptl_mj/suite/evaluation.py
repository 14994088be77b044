"""The evaluation that the task returns as its reward (paper eq. 20-21, SPEC §5).

E(e) = p·exp(m·g(e)²) + k with g(e) = min(|e|, e0): increasing in the error, E_min = p + k > 0,
E_max = p·exp(m·e0²) + k. Per muscle i and action j (0 "increase", 1 "decrease"): muscle i acts
on joint j(i) in direction σ_i (+1 for the flexors, muscles 1 and 3; −1 for the extensors). With
that joint's tracking error e = (θ_T − θ_R) + κ·(θ̇_T − θ̇_R), the action that removes the error
(increase when σ_i·e > 0, else decrease) is evaluated E(e), the other E(0).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numba
import numpy as np

MUSCLE_JOINT = np.array([0, 0, 1, 1])  # j(i): shoulder muscles act on θ1, elbow muscles on θ2
MUSCLE_SIGN = np.array([1.0, -1.0, 1.0, -1.0])  # σ_i: flexors +1, extensors −1
ACTIONS = ("increase", "decrease")


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Parameters of eq. 20-21 and the velocity weight κ.

    p, k: dimensionless, > 0; m: 1/rad², > 0; e0: saturation error in rad, > 0;
    kappa: velocity weight κ in s, ≥ 0 (0: angles only).
    Defaults keep E_max = 0.0091 below 1 − γ for γ ≤ 0.99, so sigmoid Q values can represent
    E/(1 − γ), and make E(e0)/E(0) = 9.1 with m = ln(10)/e0². e0 = 0.03 rad: on 2 s reaches
    (40 iterations of PTL) it gave a lower error than e0 = 0.05 or 0.1 (6.5 vs 7.3 and 8.4 cm).
    """

    p: float = 0.0009
    m: float = 2558.4  # ln(10)/0.03²
    k: float = 0.0001
    e0: float = 0.03
    kappa: float = 0.1

    def __post_init__(self):
        for name in ("p", "m", "k", "e0"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"evaluation parameter {name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.kappa, (int, float)) and math.isfinite(self.kappa) and self.kappa >= 0):
            raise ValueError(f"velocity weight kappa must be a finite number >= 0, got {self.kappa!r}")
        if not math.isfinite(self.maximum):
            raise ValueError(f"E_max = p·exp(m·e0²) + k overflows for m={self.m}, e0={self.e0}")

    @property
    def minimum(self) -> float:
        """E(0) = p + k."""
        return self.p + self.k

    @property
    def maximum(self) -> float:
        """E(e ≥ e0) = p·exp(m·e0²) + k."""
        return self.p * math.exp(self.m * self.e0**2) + self.k

    def value(self, e):
        """Eq. 20-21: E(e) = p·exp(m·min(|e|, e0)²) + k, elementwise."""
        g = np.minimum(np.abs(e), self.e0)
        return self.p * np.exp(self.m * g * g) + self.k

    @functools.cached_property
    def params(self) -> np.ndarray:
        """(p, m, k, e0, κ) for :func:`evaluate` (built once: :meth:`rewards` runs every step)."""
        return np.array([self.p, self.m, self.k, self.e0, self.kappa])

    def rewards(self, angle_error, velocity_error) -> np.ndarray:
        """E_{i,j}, shape (4, 2): rows muscles 1-4, columns ("increase", "decrease")."""
        out = np.empty((4, 2))
        evaluate(np.asarray(angle_error, float), np.asarray(velocity_error, float), self.params, out)
        return out


@numba.njit(cache=True)
def evaluate(angle_error, velocity_error, params, out):
    """Eq. 20-21 per muscle and action into ``out`` (4, 2); params = (p, m, k, e0, κ).

    Compiled, and shared by the task and the compiled episode loop so both compute the same bits.
    """
    p, m, k, e0, kappa = params[0], params[1], params[2], params[3], params[4]
    low = p + k
    for i in range(4):
        j = MUSCLE_JOINT[i]
        e = angle_error[j] + kappa * velocity_error[j]
        g = min(abs(e), e0)
        high = p * math.exp(m * g * g) + k
        if MUSCLE_SIGN[i] * e > 0:
            out[i, 0], out[i, 1] = high, low
        else:
            out[i, 0], out[i, 1] = low, high
