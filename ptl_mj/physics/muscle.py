"""Thelen 2003 muscle (paper eq. 1-5), as OpenSim 4.6's ``Thelen2003Muscle`` implements it.

State per muscle: activation ``a`` and fiber length ``lce`` (m); input: excitation ``u``.

- Activation (eq. 1): ``ā = clamp(a, a_min, 1)``, ``u`` clamped to [0, 1],
  ``τ = τ_act(0.5 + 1.5ā)`` if ``u > ā`` else ``τ_deact / (0.5 + 1.5ā)``, ``ȧ = (u − ā)/τ``.
  Like OpenSim, the state itself is not clamped (it may drift below ``a_min`` while ``u = 0``);
  every force uses ``ā``.
- Pennation (eq. 2): constant-width parallelogram, ``sin φ = lopt·sin α0 / lce``.
- Tendon force-strain: Thelen's exponential toe and linear region; ``F^T = F0·f_se``.
- Contractile element (eq. 3-5): Gaussian active force-length, exponential passive force,
  Thelen's inverse force-velocity continued linearly outside ``(0, 0.95·Flen·ā·f_l)``.

Each curve is one compiled function, written once: :func:`activation_time_constant` (eq. 1),
:func:`pennation` (eq. 2), :func:`tendon_force_length`, :func:`active_force_length` (eq. 3),
:func:`passive_force_length` (eq. 4), :func:`force_velocity` (eq. 5) and its inverse
:func:`dlce_norm`. :func:`rates` composes them into the state derivatives; computed muscle
control (:mod:`ptl_mj.control.cmc`) composes them into the force it inverts.

Integration (ours, not OpenSim's; docs/model.md, "Integration scheme"): one call to
:func:`advance` moves a muscle over one time step. Where the fiber is mild, classical RK4 in as
many equal substeps as the fiber ODE's stiffness at the step's start needs (``|∂l̇ce/∂lce|·h <= 0.5``,
at most :data:`_MAX_EXPLICIT`), accepted only if the fiber ends valid and, where the step has
several substeps, the stiffness at every substep boundary and at the end stays well inside RK4's
stability region (``<= 1`` per substep). Otherwise the step
is taken again implicitly: the activation by RK4 (its ODE does not involve the fiber) and the
fiber by backward Euler in :data:`_IMPLICIT_SUBSTEPS` substeps, each a bracketed root of one
equation, stable at any stiffness (inactive muscles stretched fast reach eigenvalues of -10⁶ 1/s).
The same function is used by :func:`simulate` and inside MuJoCo (:mod:`ptl_mj.physics.actuation`),
so the OpenSim checks in ``tests/`` cover both.

Parameters live in the MJCF: ``actuator_dynprm`` holds :data:`DYNPRM_FIELDS`, ``actuator_biasprm``
holds :data:`BIASPRM_FIELDS`, in that order.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numba
import numpy as np

DYNPRM_FIELDS = (
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle",
    "max_contraction_velocity",
    "activation_time_constant",
    "deactivation_time_constant",
    "minimum_activation",
)
BIASPRM_FIELDS = (
    "tendon_strain_at_max_force",
    "muscle_strain_at_max_force",
    "active_shape",
    "passive_shape",
    "force_velocity_shape",
    "max_lengthening_force",
    "fv_linear_threshold",
    "max_pennation_angle",
)
_STIFF_STEP = 0.5  # largest |∂l̇ce/∂lce|·h allowed per RK4 substep, from the step's start
_RK4_STABLE = 1.0  # largest stiffness·substep at a substep's ends: inside RK4's stability region (2.785 on the real axis) with room, so also accurate
_RK4_AGREE = 1e-4  # largest |RK4 − midpoint rule| per substep, in optimal fiber lengths
_MAX_EXPLICIT = 16  # more RK4 substeps than this: the implicit step (cheaper, and stable)
_IMPLICIT_SUBSTEPS = 4  # backward Euler substeps per step where the fiber is stiff


@dataclasses.dataclass(frozen=True)
class MuscleParams:
    """One Thelen2003Muscle. SI units: N, m, s, rad. Defaults are OpenSim 4.6's.

    ``max_contraction_velocity`` is in optimal fiber lengths per second;
    ``tendon_strain_at_max_force`` is OpenSim's FmaxTendonStrain, ``muscle_strain_at_max_force``
    FmaxMuscleStrain, ``active_shape``/``passive_shape`` KshapeActive/KshapePassive,
    ``force_velocity_shape`` Af, ``max_lengthening_force`` Flen, ``fv_linear_threshold``
    fv_linear_extrap_threshold.
    """

    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float = 0.0
    max_contraction_velocity: float = 10.0
    activation_time_constant: float = 0.015
    deactivation_time_constant: float = 0.05
    minimum_activation: float = 0.01
    tendon_strain_at_max_force: float = 0.04
    muscle_strain_at_max_force: float = 0.6
    active_shape: float = 0.45
    passive_shape: float = 5.0
    force_velocity_shape: float = 0.25
    max_lengthening_force: float = 1.4
    fv_linear_threshold: float = 0.95
    max_pennation_angle: float = math.acos(0.1)

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"MuscleParams.{field.name} must be a number, got {value!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"MuscleParams.{field.name} must be finite, got {value}")
            object.__setattr__(self, field.name, value)
        positive = (
            "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
            "max_contraction_velocity", "activation_time_constant", "deactivation_time_constant",
            "tendon_strain_at_max_force", "muscle_strain_at_max_force", "active_shape",
            "passive_shape", "force_velocity_shape",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"MuscleParams.{name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.pennation_angle < math.pi / 2:
            raise ValueError(
                f"MuscleParams.pennation_angle must be in [0, pi/2) rad, got {self.pennation_angle}")
        if not 0 < self.max_pennation_angle <= math.pi / 2:
            raise ValueError(
                f"MuscleParams.max_pennation_angle must be in (0, pi/2] rad, got {self.max_pennation_angle}")
        if self.pennation_angle >= self.max_pennation_angle:
            raise ValueError("MuscleParams.pennation_angle must be below max_pennation_angle")
        if not 0.01 <= self.minimum_activation < 1:
            raise ValueError(
                f"MuscleParams.minimum_activation must be in [0.01, 1) as in OpenSim, got {self.minimum_activation}")
        if self.max_lengthening_force <= 1:
            raise ValueError(f"MuscleParams.max_lengthening_force must be > 1, got {self.max_lengthening_force}")
        if self.fv_linear_threshold <= 1 / self.max_lengthening_force:
            raise ValueError("MuscleParams.fv_linear_threshold must exceed 1/max_lengthening_force")

    def pack(self) -> tuple[np.ndarray, np.ndarray]:
        """The (dynprm, biasprm) vectors as stored on a MuJoCo actuator (10 entries each)."""
        dyn = np.zeros(10)
        bias = np.zeros(10)
        dyn[: len(DYNPRM_FIELDS)] = [getattr(self, f) for f in DYNPRM_FIELDS]
        bias[: len(BIASPRM_FIELDS)] = [getattr(self, f) for f in BIASPRM_FIELDS]
        return dyn, bias

    @classmethod
    def unpack(cls, dynprm, biasprm) -> "MuscleParams":
        values = dict(zip(DYNPRM_FIELDS, map(float, dynprm)))
        values.update(zip(BIASPRM_FIELDS, map(float, biasprm)))
        return cls(**values)


def params_from_model(model) -> list[MuscleParams]:
    """The muscles of a compiled model (``mujoco.MjModel`` or dm_control's wrapper), in actuator order.

    For ``models/arm.xml`` that is the paper's order: 1 shoulder flexor, 2 shoulder extensor,
    3 elbow flexor, 4 elbow extensor. Raises ``ValueError`` naming a muscle with bad numbers.
    """
    model = getattr(model, "ptr", model)
    import mujoco

    muscles = []
    for i in range(model.nu):
        if model.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_USER:
            continue
        try:
            muscles.append(MuscleParams.unpack(model.actuator_dynprm[i], model.actuator_biasprm[i]))
        except ValueError as err:
            raise ValueError(f"actuator {model.actuator(i).name!r}: {err}") from None
    return muscles


# --------------------------------------------------------------------------- compiled core
# The curves of eq. 1-5, one function each; :func:`rates` composes them, and so does
# :mod:`ptl_mj.control.cmc` (which inverts the model). Scalars in, scalars out.
_E3 = math.exp(3.0)
_TINY = 1e-100


@numba.njit(cache=True)
def activation_time_constant(rising, a, tact, tdeact):
    """Eq. 1's τ at activation ā: τ_act·(0.5 + 1.5ā) while rising (u > ā), else τ_deact/(0.5 + 1.5ā)."""
    if rising:
        return tact * (0.5 + 1.5 * a)
    return tdeact / (0.5 + 1.5 * a)


@numba.njit(cache=True)
def activation_rate(uc, a, tact, tdeact, amin):
    """Eq. 1's ȧ = (u − ā)/τ at excitation ``uc`` (in [0, 1]) and state ``a`` (ā = clamp(a, a_min, 1))."""
    ac = min(max(a, amin), 1.0)
    return (uc - ac) / activation_time_constant(uc > ac, ac, tact, tdeact)


@numba.njit(cache=True)
def pennation(lopt, alpha0, phimax, lce):
    """Eq. 2, constant-width pennation: (fiber length held at or above the shortest one, cos φ, shortest
    fiber length). The shortest is lopt·sin α0/sin φmax (1 % of lopt without a largest angle)."""
    height = lopt * math.sin(alpha0)
    sin_max = math.sin(phimax)
    lmin = height / sin_max if phimax > 1e-14 else 0.01 * lopt
    lc = max(lce, lmin)
    cosphi = 1.0
    if alpha0 > 2.2e-16:
        if lc > lmin and height / lc < sin_max:
            cosphi = math.cos(math.asin(height / lc))
        else:
            cosphi = math.cos(phimax)
    return lc, cosphi, lmin


@numba.njit(cache=True)
def tendon_force_length(strain, e0t):
    """Thelen's tendon force-strain f_se: exponential toe, then linear; F^T = F0·f_se."""
    etoe = 99.0 * e0t * _E3 / (166.0 * _E3 - 67.0)
    if strain > etoe:
        return 0.67 / (e0t - etoe) * (strain - etoe) + 0.33
    if strain > 0.0:
        return 0.33 / (_E3 - 1.0) * (math.exp(3.0 * strain / etoe) - 1.0)
    return 0.0


@numba.njit(cache=True)
def active_force_length(ln, kact):
    """Eq. 3, the Gaussian active force-length f_l at normalised fiber length l̃ = lce/lopt."""
    return math.exp(-(ln - 1.0) * (ln - 1.0) / kact)


@numba.njit(cache=True)
def passive_force_length(ln, kpas, e0m):
    """Eq. 4, the exponential passive fiber force f_pe at l̃ (0 when l̃ <= 1)."""
    if ln > 1.0:
        return (math.exp(kpas * (ln - 1.0) / e0m) - 1.0) / (math.exp(kpas) - 1.0)
    return 0.0


@numba.njit(cache=True)
def dlce_norm(a, fal, fm, af, flen, threshold):
    """Thelen 2003 eq. 6-7 inverted for the normalised fiber velocity (OpenSim's calcdlceN)."""
    afl = max(a * fal, _TINY)  # > 0: f_l underflows to 0 only far outside any valid fiber length
    asym = afl * flen
    c = 0.25 + 0.75 * a
    if 0.0 < fm < asym * threshold:
        if fm <= afl:
            b = afl + fm / af
        else:
            b = (2.0 + 2.0 / af) * (afl * flen - fm) / (flen - 1.0)
        return c * (fm - afl) / b
    if fm <= 0.0:
        fm0 = 0.0
        b = afl + fm0 / af
        db = 1.0 / af
    else:
        fm0 = threshold * asym
        b = (2.0 + 2.0 / af) * (afl * flen - fm0) / (flen - 1.0)
        db = -(2.0 + 2.0 / af) / (flen - 1.0)
    v0 = c * (fm0 - afl) / b
    slope = c / b - c * (fm0 - afl) / (b * b) * db
    return v0 + slope * (fm - fm0)


@numba.njit(cache=True)
def force_velocity(a, vn, af, flen, threshold):
    """Eq. 5, Thelen's force-velocity multiplier f_v at activation ā and normalised fiber velocity
    ṽ = l̇ce/(vmax·lopt) (negative shortening): the inverse of :func:`dlce_norm`, whose fiber force
    is ā·f_l·f_v. Continued linearly (C¹) where :func:`dlce_norm` is: for ṽ < −c (f_v < 0) and
    above the lengthening threshold (f_v > threshold·Flen), with c = 0.25 + 0.75ā."""
    c = 0.25 + 0.75 * a
    if vn < -c:
        return (vn + c) / (c * (1.0 + 1.0 / af))
    if vn <= 0.0:
        return (c + vn) / (c - vn / af)
    k = (2.0 + 2.0 / af) / (flen - 1.0)
    b_top = k * flen * (1.0 - threshold)  # Thelen's b/(ā·f_l) at f_v = threshold·Flen
    v_top = c * (threshold * flen - 1.0) / b_top
    if vn <= v_top:
        return (c + vn * k * flen) / (c + vn * k)
    return threshold * flen + (vn - v_top) * b_top * b_top / (c * b_top + c * (threshold * flen - 1.0) * k)


@numba.njit(cache=True)
def rates(pd, pb, a, lce, lmt, u):
    """(ȧ, l̇ce, F^T) of one muscle; pd/pb are its dynprm/biasprm rows."""
    f0, lopt, lts, alpha0, vmax = pd[0], pd[1], pd[2], pd[3], pd[4]
    tact, tdeact, amin = pd[5], pd[6], pd[7]
    e0t, e0m, kact, kpas, af, flen, fvth, phimax = pb[0], pb[1], pb[2], pb[3], pb[4], pb[5], pb[6], pb[7]
    # eq. 1, activation
    uc = min(max(u, 0.0), 1.0)
    ac = min(max(a, amin), 1.0)
    adot = activation_rate(uc, a, tact, tdeact, amin)
    # eq. 2, constant-width pennation; the tendon's force-strain
    lc, cosphi, lmin = pennation(lopt, alpha0, phimax, lce)
    fse = tendon_force_length((lmt - lc * cosphi) / lts - 1.0, e0t)
    # eq. 3-5, fiber force-length and inverse force-velocity
    ln = lc / lopt
    fal = active_force_length(ln, kact)
    fpe = passive_force_length(ln, kpas, e0m)
    vn = dlce_norm(ac, fal, fse / cosphi - fpe, af, flen, fvth)
    if lce <= lmin and vn <= 0.0:
        vn = 0.0
    return adot, vn * vmax * lopt, f0 * fse


@numba.njit(cache=True)
def _rk4(pd, pb, a, lce, u, h, l0, l1, l2, n, adot, vdot):
    """n classical RK4 substeps of h/n from (a, lce), whose rates (adot, vdot) are given. Returns
    (a, lce, ok): ok is False unless the end is a valid fiber (finite, between the shortest fiber and
    10·lopt) and, for n > 1, the fiber's stiffness·(h/n) at every substep boundary and at the end lies
    inside RK4's stability region (:data:`_RK4_STABLE`): a step that runs into a stiff region shows
    it at the next boundary. A one-substep step (the start's stiffness·h <= 0.5) is checked by its
    end state only, at no extra cost; the next step starts from its stiffness."""
    dt = h / n
    for k in range(n):
        s = k * dt
        la = l0 + s * (l1 + s * l2)
        sm = s + 0.5 * dt
        lm = l0 + sm * (l1 + sm * l2)
        se = s + dt
        le = l0 + se * (l1 + se * l2)
        if k > 0:
            adot, vdot, _ = rates(pd, pb, a, lce, la, u)
            if not _stable(pd, pb, a, lce, la, u, vdot, dt):
                return a, lce, False
        a2, v2, _ = rates(pd, pb, a + 0.5 * dt * adot, lce + 0.5 * dt * vdot, lm, u)
        a3, v3, _ = rates(pd, pb, a + 0.5 * dt * a2, lce + 0.5 * dt * v2, lm, u)
        a4, v4, _ = rates(pd, pb, a + dt * a3, lce + dt * v3, le, u)
        a = a + dt / 6.0 * (adot + 2.0 * a2 + 2.0 * a3 + a4)
        lce = lce + dt / 6.0 * (vdot + 2.0 * v2 + 2.0 * v3 + v4)
    # the end: a valid fiber, still inside RK4's stability region (a step that crossed into a stiff
    # region shows it here, or in a fiber length gone out of range)
    lmin = pennation(pd[1], pd[3], pb[7], lce)[2]
    if not (math.isfinite(a) and lmin < lce <= 10.0 * pd[1]):
        return a, lce, False
    if n == 1:
        return a, lce, True
    le = l0 + h * (l1 + h * l2)
    return a, lce, _stable(pd, pb, a, lce, le, u, rates(pd, pb, a, lce, le, u)[1], dt)


@numba.njit(cache=True)
def _stable(pd, pb, a, lce, lmt, u, vdot, dt):
    """Whether the fiber's stiffness |∂l̇ce/∂lce| at (a, lce, lMT), whose l̇ce is ``vdot``, times ``dt`` lies
    inside RK4's stability region (:data:`_RK4_STABLE`)."""
    eps = 1e-7 * pd[1]
    return abs(rates(pd, pb, a, lce + eps, lmt, u)[1] - vdot) / eps * dt <= _RK4_STABLE


@numba.njit(cache=True)
def _fiber_residual(pd, pb, a, x, lmt, u, lce0, dt):
    """Backward Euler's residual for the fiber: x − lce0 − dt·l̇ce(a, x, lMT)."""
    return x - lce0 - dt * rates(pd, pb, a, x, lmt, u)[1]


@numba.njit(cache=True)
def _solve_fiber(pd, pb, a, lce0, lmt, u, dt):
    """The fiber length x with x = lce0 + dt·l̇ce(a, x, lMT) (backward Euler), by regula falsi
    (Illinois) inside a bracket: first [lce0, explicit Euler's guess], widened by doubling, and
    at last the whole valid range (the shortest fiber, 10·lopt), where the residual changes sign
    (at the shortest fiber l̇ce >= 0, at 10·lopt the passive force makes it negative)."""
    lopt = pd[1]
    lmin = pennation(lopt, pd[3], pb[7], lce0)[2]
    top = 10.0 * lopt
    lo, glo = lce0, _fiber_residual(pd, pb, a, lce0, lmt, u, lce0, dt)
    if glo == 0.0:
        return lce0
    step = -glo  # = dt·l̇ce(lce0): explicit Euler's move
    hi, ghi = lo, glo
    for _ in range(60):
        hi = min(max(lce0 + step, lmin), top)
        ghi = _fiber_residual(pd, pb, a, hi, lmt, u, lce0, dt)
        if (ghi > 0.0) != (glo > 0.0) or hi == lmin or hi == top:
            break
        step *= 2.0
    if (ghi > 0.0) == (glo > 0.0):  # no sign change on the way: the whole valid range
        lo, glo = lmin, _fiber_residual(pd, pb, a, lmin, lmt, u, lce0, dt)
        hi, ghi = top, _fiber_residual(pd, pb, a, top, lmt, u, lce0, dt)
        if (ghi > 0.0) == (glo > 0.0):
            return math.nan
    side = 0
    for _ in range(200):
        x = (lo * ghi - hi * glo) / (ghi - glo)
        if not lo < x < hi and not hi < x < lo:
            x = 0.5 * (lo + hi)
        gx = _fiber_residual(pd, pb, a, x, lmt, u, lce0, dt)
        if gx == 0.0 or abs(hi - lo) <= 1e-13 * lopt:
            return x
        if (gx > 0.0) == (ghi > 0.0):
            hi, ghi = x, gx
            if side == 1:
                glo *= 0.5
            side = 1
        else:
            lo, glo = x, gx
            if side == -1:
                ghi *= 0.5
            side = -1
    return 0.5 * (lo + hi)


@numba.njit(cache=True)
def _implicit(pd, pb, a, lce, u, h, l0, l1, l2, n):
    """n substeps of h/n, L-stable: the activation by RK4 (its ODE does not involve the fiber),
    then the fiber by backward Euler at the substep's end (:func:`_solve_fiber`)."""
    dt = h / n
    tact, tdeact, amin = pd[5], pd[6], pd[7]
    uc = min(max(u, 0.0), 1.0)
    for k in range(n):
        k1 = activation_rate(uc, a, tact, tdeact, amin)
        k2 = activation_rate(uc, a + 0.5 * dt * k1, tact, tdeact, amin)
        k3 = activation_rate(uc, a + 0.5 * dt * k2, tact, tdeact, amin)
        k4 = activation_rate(uc, a + dt * k3, tact, tdeact, amin)
        a = a + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        se = (k + 1) * dt
        lce = _solve_fiber(pd, pb, a, lce, l0 + se * (l1 + se * l2), u, dt)
    return a, lce


@numba.njit(cache=True)
def advance(pd, pb, a, lce, u, h, l0, l1, l2):
    """One step of length h with lMT(s) = l0 + l1·s + l2·s²: returns (a, lce, F^T at the start).

    Explicit where the fiber is mild, implicit where it is stiff (docs/model.md, "Integration"):
    RK4 in n = 1 + ⌊|∂l̇ce/∂lce|·h/0.5⌋ substeps while n <= :data:`_MAX_EXPLICIT` and every
    substep's own stiffness stays inside RK4's stability region; otherwise the step is taken
    again by :func:`_implicit` (backward Euler on the fiber, :data:`_IMPLICIT_SUBSTEPS` substeps),
    which is stable at any stiffness."""
    adot, vdot, force = rates(pd, pb, a, lce, l0, u)
    eps = 1e-7 * pd[1]
    _, vdot_eps, _ = rates(pd, pb, a, lce + eps, l0, u)
    stiffness = abs(vdot_eps - vdot) / eps
    if stiffness * h <= _STIFF_STEP * _MAX_EXPLICIT:
        n = 1 + int(stiffness * h / _STIFF_STEP)
        if n <= _MAX_EXPLICIT:
            a1, lce1, ok = _rk4(pd, pb, a, lce, u, h, l0, l1, l2, n, adot, vdot)
            if ok:
                return a1, lce1, force
    a1, lce1 = _implicit(pd, pb, a, lce, u, h, l0, l1, l2, _IMPLICIT_SUBSTEPS)
    return a1, lce1, force


@numba.njit(cache=True)
def _equilibrium(pd, pb, a, lmt):
    """Fiber length with l̇ce = 0 (fiber force balances the tendon), by bisection."""
    lopt = pd[1]
    height = lopt * math.sin(pd[3])
    lo = height / math.sin(pb[7]) if pb[7] > 1e-14 else 0.01 * lopt
    hi = math.sqrt(lmt * lmt + height * height)
    _, v_lo, _ = rates(pd, pb, a, lo, lmt, a)
    if not v_lo > 0.0:  # tendon slack even with the shortest fiber
        return lo
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        _, v, _ = rates(pd, pb, a, mid, lmt, a)
        if v > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    return 0.5 * (lo + hi)


@numba.njit(cache=True)
def _simulate(pd, pb, u, lmt, dt, a, lce, out_a, out_l, out_f):
    n = u.shape[0]
    for k in range(n):
        l0, lm, l1 = lmt[2 * k], lmt[2 * k + 1], lmt[2 * k + 2]
        c1 = (4.0 * lm - 3.0 * l0 - l1) / dt
        c2 = 2.0 * (l1 - 2.0 * lm + l0) / (dt * dt)
        out_a[k], out_l[k] = a, lce
        a, lce, out_f[k] = advance(pd, pb, a, lce, u[k], dt, l0, c1, c2)
    out_a[n], out_l[n] = a, lce
    out_f[n] = rates(pd, pb, a, lce, lmt[2 * n], 0.0)[2]


# --------------------------------------------------------------------------- public API
def equilibrium(params: MuscleParams, activation: float, mtu_length: float) -> tuple[float, float]:
    """Static equilibrium at zero fiber velocity: ``(fiber_length, tendon_force)`` in (m, N)."""
    activation, mtu_length = _finite("activation", activation), _finite("mtu_length", mtu_length)
    if mtu_length <= 0:
        raise ValueError(f"mtu_length must be > 0 m, got {mtu_length}")
    pd, pb = params.pack()
    ac = min(max(activation, params.minimum_activation), 1.0)
    lce = _equilibrium(pd, pb, ac, mtu_length)
    return float(lce), float(rates(pd, pb, ac, lce, mtu_length, ac)[2])


def simulate(
    params: MuscleParams,
    excitation: Callable[[float], float],
    mtu_length: Callable[[float], float],
    duration: float,
    dt: float = 1e-3,
    activation: float | None = None,
    fiber_length: float | None = None,
) -> dict[str, np.ndarray]:
    """Integrate one muscle with a prescribed musculotendon length.

    ``excitation(t)`` is sampled at t_k = k·dt and held on [t_k, t_k+1) (right-continuous);
    values outside [0, 1] or NaN raise ``ValueError`` (they are rejected, not clipped).
    ``mtu_length(t)`` (m) is sampled at t_k and at half steps. Returns ``time``, ``activation``
    (ā = the state clamped to [a_min, 1], as OpenSim's ``getActivation``), ``fiber_length`` (m)
    and ``tendon_force`` (N), sampled at 0, dt, ..., duration. ``activation`` and
    ``fiber_length`` set the initial state.
    """
    dt, duration = _finite("dt", dt), _finite("duration", duration)
    if dt <= 0 or duration <= 0:
        raise ValueError(f"dt and duration must be > 0 s, got dt={dt}, duration={duration}")
    n = int(round(duration / dt))
    time = np.arange(n + 1) * dt
    u = np.array([excitation(t) for t in time[:-1]], dtype=float)
    bad = ~((u >= 0) & (u <= 1))
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"excitation must lie in [0, 1]; excitation({time[k]:g}) = {u[k]}")
    lmt = np.array([mtu_length(t) for t in np.arange(2 * n + 1) * (dt / 2)], dtype=float)
    if not (np.isfinite(lmt).all() and (lmt > 0).all()):
        raise ValueError("mtu_length must return finite lengths > 0 m")
    u0 = float(excitation(0.0)) if n == 0 else u[0]
    a0 = min(max(u0, params.minimum_activation), 1.0) if activation is None else _finite("activation", activation)
    l0 = equilibrium(params, a0, lmt[0])[0] if fiber_length is None else _finite("fiber_length", fiber_length)
    if l0 <= 0:
        raise ValueError(f"fiber_length must be > 0 m, got {l0}")
    pd, pb = params.pack()
    out = {k: np.empty(n + 1) for k in ("activation", "fiber_length", "tendon_force")}
    _simulate(pd, pb, u, lmt, dt, a0, l0, out["activation"], out["fiber_length"], out["tendon_force"])
    if not all(np.isfinite(v).all() for v in out.values()):
        k = int(np.argmax(~np.isfinite(out["tendon_force"] + out["fiber_length"] + out["activation"])))
        raise FloatingPointError(f"muscle state diverged at t = {time[k]:g} s "
                                 f"(activation {out['activation'][k]}, fiber length {out['fiber_length'][k]} m)")
    out["activation"] = np.clip(out["activation"], params.minimum_activation, 1.0)
    return {"time": time, **out}


def _finite(name, value) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value
