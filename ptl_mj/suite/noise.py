"""Biological noise (paper §3.2, eq. 28-30).

Sensor noise (eq. 28-29): s_RN = s_R + N1. The paper adds a raw Poisson count ("N1 is the
Poisson noise", eq. 28-29), which biases the state by scale·λ; by default we centre and scale
it, N1 = scale·(P − λ) with P ~ Poisson(λ), so its mean is 0 and its variance scale²·λ, in the
state's own units (rad for angles, rad/s for velocities). ``count="raw"`` is the literal reading
of the equations, N1 = scale·P (an open reading, docs/method.md#readings).

Execution noise (eq. 30): u_N = clip(u + N2, 0, 1) with N2 ~ N(0, (v·F^T)²), F^T the muscle's
current tendon force in N (v in 1/N): signal-dependent noise, larger in a muscle that pulls harder.

Both draw from the task's ``numpy.random.RandomState`` once per episode (:meth:`draw`), so a
seed fixes every sample and the per-step cost is an array lookup.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def _positive(name, value, allow_zero=False):
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")


@dataclasses.dataclass(frozen=True)
class SensorNoise:
    """Scaled Poisson noise on the observed joint angles and velocities.

    rate: λ of the Poisson law (counts per sample); scale: state units per count;
    count: ``"centred"`` (P − λ, mean 0) or ``"raw"`` (P, mean λ, as eq. 28-29 write it).
    """

    rate: float = 4.0
    scale: float = 0.0025
    count: str = "centred"

    COUNTS = ("centred", "raw")

    def __post_init__(self):
        _positive("sensor noise rate", self.rate)
        _positive("sensor noise scale", self.scale)
        if self.count not in self.COUNTS:
            raise ValueError(f"sensor_count must be one of {', '.join(map(repr, self.COUNTS))}, got {self.count!r}")

    @property
    def std(self) -> float:
        return self.scale * math.sqrt(self.rate)

    def draw(self, random: np.random.RandomState, shape) -> np.ndarray:
        """N1 samples of the given shape: scale·(Poisson(λ) − λ), or scale·Poisson(λ) when raw."""
        counts = random.poisson(self.rate, size=shape)
        return self.scale * (counts - self.rate if self.count == "centred" else counts)


@dataclasses.dataclass(frozen=True)
class ExecutionNoise:
    """Gaussian excitation noise with SD v·F^T (v in 1/N)."""

    v: float = 1e-4

    def __post_init__(self):
        _positive("execution noise v", self.v)

    def draw(self, random: np.random.RandomState, shape) -> np.ndarray:
        """Standard normal samples; :meth:`apply` scales them by v·F^T."""
        return random.standard_normal(size=shape)

    def apply(self, excitation, tendon_force, standard_normal) -> np.ndarray:
        """Eq. 30: clip(u + v·F^T·z, 0, 1)."""
        return np.clip(excitation + self.v * np.asarray(tendon_force) * standard_normal, 0.0, 1.0)
