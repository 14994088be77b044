"""The evaluation that the task returns as its reward (paper eq. 20-21, docs/method.md#evaluation).

E(e) = p·exp(m·g(e)²) + k with g(e) = min(|e|, e0): increasing in the error, E_min = p + k > 0,
E_max = p·exp(m·e0²) + k. Per joint j the tracking error is e_j = (θ_T − θ_R)_j + κ·(θ̇_T − θ̇_R)_j.
Per muscle i and action (0 "increase", 1 "decrease"), the error muscle i can remove is

    e_i = Σ_j w_ij·e_j,   w_ij = r_ij(θ*) / ‖r_i(θ*)‖,

with r_ij the moment arm of muscle i about joint j (r = −∂L/∂θ, zero for a joint the muscle
does not cross) at a fixed reference posture θ* (:func:`muscle_directions`: the middle of the
joint ranges). The action that removes e_i (increase when e_i > 0, else decrease) is evaluated
E(e_i), the other E(0). Eq. 20-21 give each muscle one joint j(i) and one direction σ_i; on such
a model (every muscle crosses one joint, as the paper arm's four) w_i is ±1 on that joint and 0
elsewhere, and e_i = σ_i·e_{j(i)} is today's formula to the last bit (tested: the products
by ±1 and 0 and the sum with 0 are exact in IEEE arithmetic). The reading, and the alternatives
considered, are in ``docs/evaluation_multijoint.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numba
import numpy as np

ACTIONS = ("increase", "decrease")
DIRECTIONS = ("fixed", "posture", "strength")
"""Which w_ij the evaluation uses (the task keyword ``directions``): ``fixed``, r_i(θ*)/‖r_i(θ*)‖ at
the middle of the joint ranges (:func:`muscle_directions`); ``posture``, r_i(θ)/‖r_i(θ)‖ at the
current posture, every step; ``strength``, F0_i·r_i(θ)/max_k F0_k·‖r_k(θ)‖, every step: the muscles'
torque directions with their relative strengths kept. On an arm whose muscles each cross one joint
and keep the sign of their moment arm (the paper arm) ``fixed`` and ``posture`` are the same bits."""
POSTURE, STRENGTH = 1, 2  # the kinds :func:`posture_directions` computes (0: fixed)


def muscle_directions(physics, posture=None) -> np.ndarray:
    """(N, M) w_ij = r_ij(θ*)/‖r_i(θ*)‖: each muscle's unit direction in joint space (see the module
    doc). θ* is ``posture`` (rad) or the middle of the joint ranges; r_ij is 0 where muscle i does not
    cross joint j (``physics.muscle_spans()``: the structure decides, not a numerically small slope).
    Computed on a scratch ``MjData``: the physics' own state is untouched. A muscle whose moment arms
    all vanish at θ* is an error naming it."""
    import mujoco

    from ptl_mj.physics.model import moment_arms

    m = physics.model.ptr
    theta = np.mean(physics.joint_range(), axis=1) if posture is None else np.asarray(posture, float)
    scratch = mujoco.MjData(m)
    ids = physics.model_ids
    for value, qadr in zip(theta, ids.qpos):
        scratch.qpos[qadr] = value / len(qadr)
    mujoco.mj_fwdPosition(m, scratch)
    r = np.where(physics.muscle_spans(), moment_arms(m, scratch, ids), 0.0)
    norm = np.sqrt((r * r).sum(axis=1))
    for i, n in enumerate(norm):
        if not (n > 0 and math.isfinite(n)):
            raise ValueError(f"muscle {physics.muscle_names()[i]!r} has no moment arm about any joint at the "
                             f"reference posture {np.round(theta, 4).tolist()} rad: it cannot move the arm there")
    return r / norm[:, None]


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Parameters of eq. 20-21 and the velocity weight κ.

    p, k: dimensionless, > 0; m: 1/rad², > 0; e0: saturation error in rad, > 0;
    kappa: velocity weight κ in s, ≥ 0 (0: angles only).
    Defaults keep E_max = 0.0091 below 1 − γ for γ ≤ 0.99, so sigmoid Q values can represent
    E/(1 − γ), and make E(e0)/E(0) = 9.1 with m = ln(10)/e0² (why e0 = 0.03 rad: docs/method.md#evaluation).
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

    def rewards(self, angle_error, velocity_error, directions) -> np.ndarray:
        """E_{i,a}, shape (N, 2): rows muscles, columns ("increase", "decrease"); ``directions`` the
        (N, M) :func:`muscle_directions`."""
        w = np.asarray(directions, float)
        out = np.empty((w.shape[0], 2))
        evaluate_directed(np.asarray(angle_error, float), np.asarray(velocity_error, float), w, self.params, out)
        return out


def direction_tables(physics):
    """The model's static arrays :func:`posture_directions` reads: (tendons (N,), the coordinate of each
    dof (nv,; −1: none), the number of joints of each coordinate (M,), spans (N, M) as float, F0 (N,),
    ``ten_J``'s row counts, row addresses and column indices)."""
    m, ids = physics.model.ptr, physics.model_ids
    coordinate = np.full(m.nv, -1, dtype=np.int64)
    for j, dofs in enumerate(ids.dof):
        coordinate[dofs] = j
    count = np.array([len(d) for d in ids.dof], dtype=np.float64)
    f0 = np.ascontiguousarray(m.actuator_dynprm[ids.muscles, 0], dtype=np.float64)
    return (np.asarray(ids.tendons, dtype=np.int64), coordinate, count, physics.muscle_spans().astype(np.float64), f0,
            np.asarray(m.ten_J_rownnz, dtype=np.int64), np.asarray(m.ten_J_rowadr, dtype=np.int64),
            np.asarray(m.ten_J_colind, dtype=np.int64))


@numba.njit(cache=True, nogil=True)
def posture_directions(kind, ten_j, tables, out):
    """The (N, M) directions ``out`` of kind :data:`POSTURE` or :data:`STRENGTH` (:data:`DIRECTIONS`)
    at the pose whose sparse tendon Jacobian is ``ten_j`` (``mjData.ten_J`` after ``mj_fwdPosition``);
    ``tables`` is :func:`direction_tables`. r_ij = −Σ J[tendon_i, dof]/(joints of j) over the dofs
    of coordinate j, as :func:`ptl_mj.physics.model.moment_arms`; a muscle with no moment arm at the
    pose gets w_i = 0 (it can remove no error there)."""
    tendons, coordinate, count, spans, f0, rownnz, rowadr, colind = tables
    n, joints = out.shape
    out[:] = 0.0
    for i in range(n):
        row = tendons[i]
        for q in range(rowadr[row], rowadr[row] + rownnz[row]):
            j = coordinate[colind[q]]
            if j >= 0:
                out[i, j] += ten_j[q]
        for j in range(joints):
            out[i, j] = -out[i, j] / count[j] if spans[i, j] != 0.0 else 0.0
    if kind == STRENGTH:
        top = 0.0
        for i in range(n):
            norm = 0.0
            for j in range(joints):
                norm += out[i, j] * out[i, j]
            top = max(top, f0[i] * math.sqrt(norm))
        for i in range(n):
            for j in range(joints):
                out[i, j] = f0[i] * out[i, j] / top if top > 0.0 else 0.0
        return
    for i in range(n):
        norm = 0.0
        for j in range(joints):
            norm += out[i, j] * out[i, j]
        norm = math.sqrt(norm)
        for j in range(joints):
            out[i, j] = out[i, j] / norm if norm > 0.0 else 0.0


@numba.njit(cache=True, nogil=True)
def evaluate_directed(angle_error, velocity_error, directions, params, out):
    """Eq. 20-21 per muscle and action into ``out`` (N, 2), muscle i removing the error
    e_i = Σ_j w_ij·e_j (``directions`` (N, M), see the module doc); params = (p, m, k, e0, κ).

    Compiled, and shared by the task and the compiled episode loop so both compute the same bits.
    """
    p, m, k, e0, kappa = params[0], params[1], params[2], params[3], params[4]
    low = p + k
    for i in range(directions.shape[0]):
        e = 0.0
        for j in range(directions.shape[1]):
            e += directions[i, j] * (angle_error[j] + kappa * velocity_error[j])
        g = min(abs(e), e0)
        high = p * math.exp(m * g * g) + k
        if e > 0:
            out[i, 0], out[i, 1] = high, low
        else:
            out[i, 0], out[i, 1] = low, high
