"""OpenSim's one-variable functions, evaluated as OpenSim 4.6 does, and their polynomial fits.

MuJoCo ties a joint to another through a joint equality ``y = a0 + a1 x + ... + a4 x^4``
(``polycoef``); :func:`fit_polynomial` fits those five coefficients by least squares on a dense
grid of the independent coordinate's range and reports the largest error there.

``SimmSpline`` is the Forsythe-Malcolm-Moler cubic spline OpenSim uses (end conditions from the
cubics through the first and last four knots, linear beyond the knots); checked against
``opensim.SimmSpline`` in ``tests/test_osim.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

_TINY = 1e-5  # OpenSim's SimmSpline floor on a knot interval
DEGREE = 4  # MuJoCo's polycoef holds a0..a4
FIT_SAMPLES = 401


@dataclasses.dataclass(frozen=True)
class Function:
    """One OpenSim function: ``kind`` is its element name; ``x``/``y`` the knots, ``coefficients``
    (LinearFunction: slope, intercept; PolynomialFunction: highest power first), ``value``
    (Constant), ``scale`` and ``inner`` (MultiplierFunction)."""

    kind: str
    x: tuple[float, ...] = ()
    y: tuple[float, ...] = ()
    coefficients: tuple[float, ...] = ()
    value: float = 0.0
    scale: float = 1.0
    inner: "Function | None" = None

    def is_constant(self) -> bool:
        if self.kind == "Constant":
            return True
        if self.kind == "MultiplierFunction":
            return self.scale == 0 or self.inner.is_constant()
        if self.kind in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
            return len(set(self.y)) == 1
        if self.kind == "LinearFunction":
            return self.coefficients[0] == 0
        return False

    def is_identity(self) -> bool:
        """f(q) = q exactly (LinearFunction 1 0, or one in a MultiplierFunction of scale 1)."""
        if self.kind == "LinearFunction":
            return tuple(self.coefficients) == (1.0, 0.0)
        if self.kind == "MultiplierFunction":
            return self.scale == 1.0 and self.inner.is_identity()
        return False


SUPPORTED = ("Constant", "LinearFunction", "SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction",
             "PolynomialFunction", "MultiplierFunction")


def _simm_coefficients(x: np.ndarray, y: np.ndarray):
    """b, c, d of OpenSim's SimmSpline (FMM spline: y_k + b dx + c dx^2 + d dx^3)."""
    n = len(x)
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    if n < 2:
        return b, c, d
    if n == 2:
        b[:] = (y[1] - y[0]) / max(_TINY, x[1] - x[0])
        return b, c, d
    m = n - 1
    d[0] = max(_TINY, x[1] - x[0])
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, m):
        d[i] = max(_TINY, x[i + 1] - x[i])
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0], b[m], c[0], c[m] = -d[0], -d[n - 2], 0.0, 0.0
    if n > 3:
        d31, d20 = max(_TINY, x[3] - x[1]), max(_TINY, x[2] - x[0])
        d1, d2 = max(_TINY, x[m] - x[n - 3]), max(_TINY, x[n - 2] - x[n - 4])
        d30, d3 = max(_TINY, x[3] - x[0]), max(_TINY, x[m] - x[n - 4])
        c[0] = (c[2] / d31 - c[1] / d20) * d[0] * d[0] / d30
        c[m] = -(c[n - 2] / d1 - c[n - 3] / d2) * d[n - 2] * d[n - 2] / d3
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[m] /= b[m]
    for i in range(n - 2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[m] = (y[m] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[m])
    for i in range(m):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[m] *= 3.0
    d[m] = d[n - 2]
    return b, c, d


def _cubic_pieces(x, y, b, c, d, q):
    k = np.clip(np.searchsorted(x, q, side="right") - 1, 0, len(x) - 1)
    dx = q - x[k]
    v = y[k] + dx * (b[k] + dx * (c[k] + dx * d[k]))
    v = np.where(q < x[0], y[0] + (q - x[0]) * b[0], v)
    return np.where(q > x[-1], y[-1] + (q - x[-1]) * b[-1], v)


def evaluate(f: Function, q) -> np.ndarray:
    """f(q), elementwise."""
    q = np.asarray(q, dtype=float)
    if f.kind == "Constant":
        return np.full_like(q, f.value)
    if f.kind == "LinearFunction":
        return f.coefficients[0] * q + f.coefficients[1]
    if f.kind == "PolynomialFunction":
        return np.polyval(np.asarray(f.coefficients), q)
    if f.kind == "MultiplierFunction":
        return f.scale * evaluate(f.inner, q)
    x, y = np.asarray(f.x, dtype=float), np.asarray(f.y, dtype=float)
    if len(x) == 1:
        return np.full_like(q, y[0])
    if f.kind == "PiecewiseLinearFunction":
        slope0, slope1 = (y[1] - y[0]) / (x[1] - x[0]), (y[-1] - y[-2]) / (x[-1] - x[-2])
        v = np.interp(q, x, y)
        return np.where(q < x[0], y[0] + slope0 * (q - x[0]), np.where(q > x[-1], y[-1] + slope1 * (q - x[-1]), v))
    if f.kind == "SimmSpline":
        return _cubic_pieces(x, y, *_simm_coefficients(x, y), q)
    if f.kind == "NaturalCubicSpline":
        from scipy.interpolate import CubicSpline

        if len(x) == 2:
            return y[0] + (q - x[0]) * (y[1] - y[0]) / (x[1] - x[0])
        s = CubicSpline(x, y, bc_type="natural")
        v = s(np.clip(q, x[0], x[-1]))
        return np.where(q < x[0], y[0] + s(x[0], 1) * (q - x[0]), np.where(q > x[-1], y[-1] + s(x[-1], 1) * (q - x[-1]), v))
    raise ValueError(f"function {f.kind} is not supported (supported: {', '.join(SUPPORTED)})")


@dataclasses.dataclass(frozen=True)
class PolynomialFit:
    """``polycoef`` a0..a4 of y = sum a_k x^k on [lo, hi], and the largest |fit - f| there."""

    coefficients: tuple[float, ...]
    lo: float
    hi: float
    max_error: float


def fit_polynomial(values, lo: float, hi: float) -> PolynomialFit:
    """Least-squares quartic through ``values(q)`` on [lo, hi] (exact for a polynomial of degree <= 4)."""
    q = np.linspace(lo, hi, FIT_SAMPLES)
    y = np.asarray(values(q), dtype=float)
    coef = np.polynomial.polynomial.polyfit(q, y, DEGREE)
    coef[np.abs(coef) < 1e-15] = 0.0
    err = float(np.abs(np.polynomial.polynomial.polyval(q, coef) - y).max())
    return PolynomialFit(tuple(float(c) for c in coef), float(lo), float(hi), err)
