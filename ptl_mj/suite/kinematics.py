"""Where the hand is: the arm's forward and inverse kinematics, written once.

:class:`TwoLink` is the paper arm's closed form (docs/method.md#task: shoulder at the origin, x forward, z up,
θ = 0 hanging down); :class:`SiteKinematics` any model's, by MuJoCo's forward kinematics of its
hand site on a scratch ``MjData`` (the simulation's own state untouched) and damped least squares
for the inverse. Both map joint angles (..., M) to hand positions (..., D) in m: D = 2 (x, z) for
the paper arm, 3 (world x, y, z) for any other model.
"""

from __future__ import annotations

import ctypes
import functools
import math
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core.extending import intrinsic

HAND = "hand"  # the site whose position is "the hand" of any model (docs/own_arm.md)


def check_in_range(theta, joint_range, what, joint_names=("shoulder θ1", "elbow θ2")) -> None:
    """``ValueError`` naming the first joint of ``theta`` (rad) outside its ``joint_range`` (M, 2)."""
    for j, name in enumerate(joint_names):
        lo, hi = joint_range[j]
        if not lo <= theta[j] <= hi:
            raise ValueError(f"{what} needs {name} = {theta[j]:.4f} rad, outside the joint range "
                             f"[{lo:.4f}, {hi:.4f}] rad")


class TwoLink:
    """The paper arm's planar two-link kinematics: upper arm ``l1``, forearm ``l2`` (m)."""

    def __init__(self, l1: float, l2: float):
        self.l1, self.l2 = float(l1), float(l2)

    def hand_at(self, theta) -> np.ndarray:
        """Hand (x, z) in m at joint angles ``theta`` (..., 2)."""
        l1, l2 = self.l1, self.l2
        theta = np.asarray(theta, float)
        a1, a12 = theta[..., 0], theta[..., 0] + theta[..., 1]
        return np.stack([l1 * np.sin(a1) + l2 * np.sin(a12), -l1 * np.cos(a1) - l2 * np.cos(a12)], axis=-1)

    def elbow_at(self, theta) -> np.ndarray:
        """Elbow (x, z) in m at joint angles ``theta`` (2,)."""
        return np.array([self.l1 * np.sin(theta[0]), -self.l1 * np.cos(theta[0])])

    def points(self, theta) -> np.ndarray:
        """(3, 2): shoulder, elbow, hand at ``theta`` (2,) rad."""
        return np.array([[0.0, 0.0], self.elbow_at(theta), self.hand_at(theta)])

    def distance(self, a1, a2, b1, b2) -> float:
        """‖h(a) − h(b)‖ in m for postures a, b (rad), on scalars (:meth:`hand_at`'s twin, a tenth of
        its cost on one posture)."""
        l1, l2 = self.l1, self.l2
        dx = l1 * (math.sin(a1) - math.sin(b1)) + l2 * (math.sin(a1 + a2) - math.sin(b1 + b2))
        dz = l1 * (math.cos(b1) - math.cos(a1)) + l2 * (math.cos(b1 + b2) - math.cos(a1 + a2))
        return math.hypot(dx, dz)

    def inverse(self, hand, joint_range) -> np.ndarray:
        """Joint angles (rad) putting the hand at (x, z) m, elbow branch θ2 ≥ 0 (docs/method.md#task).

        Raises ``ValueError`` with the reachable radius, or the joint range, if no posture fits."""
        l1, l2 = self.l1, self.l2
        x, z = (float(c) for c in np.asarray(hand, float).reshape(2))
        r = math.hypot(x, z)
        if not (abs(l1 - l2) <= r <= l1 + l2):
            raise ValueError(f"goal ({x}, {z}) m is {r:.4f} m from the shoulder; the hand reaches "
                             f"{abs(l1 - l2):.4f} to {l1 + l2:.4f} m")
        c2 = np.clip((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        theta2 = math.acos(c2)
        theta1 = math.atan2(x, -z) - math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2))
        theta = np.array([theta1, theta2])
        check_in_range(theta, joint_range, f"goal ({x}, {z}) m")
        return theta


@intrinsic
def call_model_data(typingctx, fn, m, d):
    """Call ``void fn(const mjModel*, mjData*)`` given integer addresses (from compiled code)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, nogil=True)
def _sites_along(kinematics, mptr, dptr, qpos, site_xpos, qadr, qcount, site, theta, out):
    """Row t of ``out``: the site's world position at joint angles ``theta[t]`` (each coordinate's
    angle split equally among its ``qcount`` joints at ``qadr``), by ``mj_kinematics``."""
    for t in range(theta.shape[0]):
        for j in range(theta.shape[1]):
            for g in range(qcount[j]):
                qpos[qadr[j, g]] = theta[t, j] / qcount[j]
        call_model_data(kinematics, mptr, dptr)
        for c in range(3):
            out[t, c] = site_xpos[site, c]


class SiteKinematics:
    """Any model's hand: the world position (m) of its site named :data:`HAND`, else of the origin of
    its last body (the end of the chain), by MuJoCo's forward kinematics."""

    def __init__(self, physics):
        m = physics.model.ptr
        self._model = m
        self._data = mujoco.MjData(m)
        ids = physics.model_ids
        width = max(len(a) for a in ids.qpos)
        self._qadr = np.zeros((len(ids.qpos), width), np.int64)
        for j, a in enumerate(ids.qpos):
            self._qadr[j, :len(a)] = a
        self._qcount = np.array([len(a) for a in ids.qpos], np.int64)
        try:
            self.site = int(m.site(HAND).id)
        except KeyError:
            self.site = -1
        if self.site < 0:  # no hand site: a site-less body frame stands in (its xpos)
            self._body = m.nbody - 1
        self._dof = ids.dof
        lib = _libmujoco_address("mj_kinematics")
        self._kinematics = lib

    def hand_at(self, theta) -> np.ndarray:
        """Hand (x, y, z) in m at joint angles ``theta`` (..., M)."""
        theta = np.asarray(theta, float)
        flat = np.ascontiguousarray(theta.reshape(-1, theta.shape[-1]))
        out = np.empty((flat.shape[0], 3))
        d = self._data
        if self.site >= 0:
            _sites_along(self._kinematics, self._model._address, d._address, d.qpos, d.site_xpos, self._qadr,
                         self._qcount, self.site, flat, out)
        else:
            _sites_along(self._kinematics, self._model._address, d._address, d.qpos, d.xpos, self._qadr,
                         self._qcount, self._body, flat, out)
        return out.reshape(theta.shape[:-1] + (3,))

    def points(self, theta) -> np.ndarray:
        """(M + 1, 3): the anchor of each joint coordinate's first joint, then the hand, in m, at
        ``theta`` (M,) rad: the arm's chain as a polyline."""
        hand = self.hand_at(np.asarray(theta, float))  # poses the scratch data
        anchors = self._data.xanchor[[int(self._model.dof_jntid[dofs[0]]) for dofs in self._dof]]
        return np.vstack([anchors, hand])

    def jacobian(self, theta) -> np.ndarray:
        """(3, M): ∂hand/∂θ at ``theta`` (rad)."""
        m, d = self._model, self._data
        self.hand_at(theta)  # poses the scratch data
        mujoco.mj_comPos(m, d)
        jp = np.zeros((3, m.nv))
        if self.site >= 0:
            mujoco.mj_jacSite(m, d, jp, None, self.site)
        else:
            mujoco.mj_jacBody(m, d, jp, None, self._body)
        return np.stack([jp[:, dofs].sum(axis=1) / len(dofs) for dofs in self._dof], axis=1)

    def inverse(self, hand, joint_range, start=None, joint_names=None) -> np.ndarray:
        """Joint angles (rad) within ``joint_range`` putting the hand at ``hand`` (x, y, z) m, by damped
        least squares from ``start`` (default: the middle of the range). ``ValueError`` if no posture
        in range comes within 1 mm."""
        goal = np.asarray(hand, float).reshape(3)
        lo, hi = joint_range[:, 0], joint_range[:, 1]
        theta = np.mean(joint_range, axis=1) if start is None else np.asarray(start, float).copy()
        for _ in range(200):
            err = goal - self.hand_at(theta)
            if np.linalg.norm(err) < 1e-7:
                break
            jac = self.jacobian(theta)
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(3), err)
            theta = np.clip(theta + step, lo, hi)
        miss = float(np.linalg.norm(goal - self.hand_at(theta)))
        if miss > 1e-3:
            raise ValueError(f"goal {goal.round(4).tolist()} m: the closest hand position within the joint ranges "
                             f"is {miss * 100:.1f} cm away")
        return theta


@functools.cache
def libmujoco() -> ctypes.CDLL:
    """The ``libmujoco`` the bindings load (looked up on first use, not at import)."""
    here = Path(mujoco.__file__).parent
    candidates = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not candidates:
        raise RuntimeError(f"libmujoco not found next to the mujoco package in {here}")
    return ctypes.CDLL(str(candidates[0]))


def _libmujoco_address(name: str) -> int:
    return ctypes.cast(getattr(libmujoco(), name), ctypes.c_void_p).value
