"""The two-link, four-muscle arm of ``models/arm.xml`` as a dm_control ``Physics`` (SPEC section 1).

Joint angles follow the paper: θ1 at the shoulder, θ2 at the elbow, θ = (0, 0) hanging down,
positive angles flex. The elbow is two hinges tied by an equality (θ2 = q_upper + q_lower) so
that the elbow muscles' turning points stay on the elbow's bisector (eq. 9).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl.control import PhysicsError

from ptl_mj.physics import actuation, names
from ptl_mj.physics.muscle import equilibrium, params_from_model

MUSCLES = names.MUSCLES  # re-exported: the muscle order of every per-muscle array


@dataclasses.dataclass(frozen=True)
class ArmIds:
    """Indices into a compiled arm model, looked up once by name (:mod:`ptl_mj.physics.names`)."""

    qpos: np.ndarray  # (3,) qpos addresses of shoulder, elbow_upper, elbow_lower
    dof: np.ndarray  # (3,) their qvel / dof addresses
    hand_site: int
    muscles: np.ndarray  # (4,) actuator ids in MUSCLES order

    @classmethod
    def of(cls, m: mujoco.MjModel) -> "ArmIds":
        joints = [m.joint(n) for n in names.JOINTS]
        return cls(qpos=np.array([j.qposadr[0] for j in joints]), dof=np.array([j.dofadr[0] for j in joints]),
                   hand_site=int(m.site(names.HAND).id), muscles=np.array([m.actuator(n).id for n in MUSCLES]))


def model_path(name: str = "arm.xml") -> Path:
    """Path of a bundled MJCF: inside the installed package, or ``models/`` of a source checkout."""
    here = Path(__file__).resolve().parent.parent  # the ptl_mj package
    for candidate in (here / "models" / name, here.parent / "models" / name):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"model {name!r} not found in {here / 'models'} or {here.parent / 'models'}")


class _SimulationLock:
    """Simulations may run together (shared), but compiling a model (exclusive) unsets the
    process-global muscle callbacks, so no simulation may run meanwhile. A waiting compile
    goes before new simulations."""

    def __init__(self):
        self._cond = threading.Condition()
        self._running = 0
        self._compiling = False
        self._waiting = 0

    @contextlib.contextmanager
    def shared(self):
        with self._cond:
            while self._compiling or self._waiting:
                self._cond.wait()
            self._running += 1
        try:
            yield
        finally:
            with self._cond:
                self._running -= 1
                self._cond.notify_all()

    @contextlib.contextmanager
    def exclusive(self):
        with self._cond:
            self._waiting += 1
            while self._compiling or self._running:
                self._cond.wait()
            self._waiting -= 1
            self._compiling = True
        try:
            yield
        finally:
            with self._cond:
                self._compiling = False
                self._cond.notify_all()


SIMULATION_LOCK = _SimulationLock()
"""Hold ``SIMULATION_LOCK.shared()`` while stepping in a thread beside others that may load models."""


@contextlib.contextmanager
def callbacks_suspended():
    """MuJoCo's compiler rejects user actuators while actuator callbacks are set (and the
    callbacks are process-global: no simulation in another thread may run meanwhile)."""
    with SIMULATION_LOCK.exclusive():
        had = mujoco.get_mjcb_act_dyn() is not None
        actuation.uninstall()
        try:
            yield
        finally:
            if had:
                actuation.install()


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Muscle attachment distances (m), read from the compiled model (paper Fig. 2, eq. 9).

    l11, l12: shoulder flexor origin (trunk) and insertion (upper arm) from the shoulder;
    l21, l22: the same for the shoulder extensor; l32 (= l31): elbow flexor origin/insertion from
    the elbow, d33: its turning point on the bisector; l42 (= l41), d43: the elbow extensor's.
    """

    l11: float
    l12: float
    l21: float
    l22: float
    l32: float
    d33: float
    l42: float
    d43: float

    @classmethod
    def from_model(cls, model) -> "Geometry":
        m = getattr(model, "ptr", model)

        def site(name):
            return m.site(name).pos.copy()

        def anchor(joint):  # joint position in its body's frame
            return m.joint(joint).pos.copy()

        shoulder_in_world = m.body("upper_arm").pos + anchor(names.SHOULDER)
        elbow_in_upper = m.body("elbow_bisector").pos + anchor(names.ELBOW_UPPER)
        dist = lambda p, q: float(np.linalg.norm(p - q))
        f_origin, e_origin = site("shoulder_flexor_origin"), site("shoulder_extensor_origin")
        if abs(f_origin[2] - shoulder_in_world[2]) > 1e-12 or abs(e_origin[0] - shoulder_in_world[0]) > 1e-12:
            raise ValueError("shoulder muscle origins must lie beside (flexor) and below (extensor) the shoulder")
        g = cls(
            l11=dist(f_origin, shoulder_in_world),
            l12=dist(site("shoulder_flexor_insertion"), anchor(names.SHOULDER)),
            l21=dist(e_origin, shoulder_in_world),
            l22=dist(site("shoulder_extensor_insertion"), anchor(names.SHOULDER)),
            l32=dist(site("elbow_flexor_insertion"), anchor(names.ELBOW_LOWER)),
            d33=dist(site("elbow_flexor_via"), anchor(names.ELBOW_UPPER)),
            l42=dist(site("elbow_extensor_insertion"), anchor(names.ELBOW_LOWER)),
            d43=dist(site("elbow_extensor_via"), anchor(names.ELBOW_UPPER)),
        )
        for muscle, insertion in (("elbow_flexor", g.l32), ("elbow_extensor", g.l42)):
            origin = dist(site(f"{muscle}_origin"), elbow_in_upper)
            if abs(origin - insertion) > 1e-9:
                raise ValueError(f"{muscle}: origin ({origin} m) and insertion ({insertion} m) must be "
                                 "equally far from the elbow (l31 = l32, l41 = l42)")
        return g

    def lengths(self, theta1, theta2) -> np.ndarray:
        """Musculotendon path lengths L1..L4 (m) at joint angles (rad)."""
        s1, c1, h = np.sin(theta1), np.cos(theta1), np.sin(np.asarray(theta2) / 2)
        return np.array([
            np.sqrt(self.l11**2 + self.l12**2 - 2 * self.l11 * self.l12 * s1),
            np.sqrt(self.l21**2 + self.l22**2 - 2 * self.l21 * self.l22 * c1),
            2 * np.sqrt(self.l32**2 + self.d33**2 - 2 * self.l32 * self.d33 * h),
            2 * np.sqrt(self.l42**2 + self.d43**2 + 2 * self.l42 * self.d43 * h),
        ])

    def moment_arms(self, theta1, theta2) -> np.ndarray:
        """Eq. 8-9: r1 = l12 sinγ1, r2 = −l22 sinγ2, r3 = l32 sinγ3, r4 = −l42 sinγ4 (m).

        The sin γ follow from the law of sines in each muscle's triangle; for the elbow the
        triangle is (elbow, turning point, insertion), whose angle at the elbow is half the
        inner (flexor) or outer (extensor) elbow angle.
        """
        L1, L2, L3, L4 = self.lengths(theta1, theta2)
        half = np.cos(np.asarray(theta2) / 2)
        sin_g1 = self.l11 * np.cos(theta1) / L1
        sin_g2 = self.l21 * np.sin(theta1) / L2
        sin_g3 = self.d33 * half / (L3 / 2)
        sin_g4 = self.d43 * half / (L4 / 2)
        return np.array([self.l12 * sin_g1, -self.l22 * sin_g2, self.l32 * sin_g3, -self.l42 * sin_g4])


class Physics(dm_mujoco.Physics):
    """The arm, with named helpers in the paper's terms. Muscle order: :data:`MUSCLES`."""

    @property
    def ids(self) -> ArmIds:
        """The model's :class:`ArmIds`, cached per compiled model."""
        m = self.model.ptr
        cached = getattr(self, "_cached_ids", None)
        if cached is None or cached[0] is not m:
            cached = self._cached_ids = (m, ArmIds.of(m))
        return cached[1]

    # -- state in the paper's coordinates
    def joint_angles(self) -> np.ndarray:
        """(θ1, θ2) in rad."""
        q = self.data.qpos[self.ids.qpos]
        return np.array([q[0], q[1] + q[2]])

    def joint_velocities(self) -> np.ndarray:
        """(θ̇1, θ̇2) in rad/s."""
        v = self.data.qvel[self.ids.dof]
        return np.array([v[0], v[1] + v[2]])

    def bisector_violation(self) -> float:
        """|q_upper − q_lower| in rad: how far the elbow link is off the bisector."""
        q = self.data.qpos[self.ids.qpos]
        return float(abs(q[1] - q[2]))

    def hand_position(self) -> np.ndarray:
        """(x, z) of the hand in m, shoulder at the origin, x forward, z up."""
        return self.data.site_xpos[self.ids.hand_site][[0, 2]].copy()

    def moment_arms(self) -> np.ndarray:
        """r1..r4 in m from MuJoCo's tendon Jacobian, signed as eq. 8 (r = −∂L/∂θ)."""
        m, d = self.model.ptr, self.data.ptr
        jac = np.zeros((m.ntendon, m.nv))
        mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        dofs = self.ids.dof
        tendons = [m.actuator_trnid[i, 0] for i in self.ids.muscles]
        r = np.empty(4)
        for k, t in enumerate(tendons):
            r[k] = -jac[t, dofs[0]] if k < 2 else -(jac[t, dofs[1]] + jac[t, dofs[2]]) / 2
        return r

    def joint_torques(self) -> np.ndarray:
        """Muscles' generalized forces on (θ1, θ2) in N·m, from ``qfrc_actuator`` (τ' of eq. 8)."""
        f = self.data.qfrc_actuator[self.ids.dof]
        return np.array([f[0], (f[1] + f[2]) / 2])

    # -- muscles
    def tendon_forces(self) -> np.ndarray:
        """F^T of the four muscles in N (>= 0) at the current state (``act`` and tendon lengths).

        Tendon lengths are those of the last position computation, which ``step()``,
        ``forward()``, ``reset()`` and ``set_joint_angles()`` keep current.
        """
        m, d = self.model.ptr, self.data.ptr
        out = np.zeros(m.nu)
        actuation.tendon_forces_at(m.actuator_dyntype, m.actuator_dynprm, m.actuator_biasprm,
                                   m.actuator_actadr, d.act, d.actuator_length, out)
        return out[self.ids.muscles]

    def activations(self) -> np.ndarray:
        """The four activations ā = clamp(a, a_min, 1) that scale the muscles' forces."""
        m = self.model.ptr
        ids = self.ids.muscles
        a = self.data.act[m.actuator_actadr[ids]]
        return np.clip(a, m.actuator_dynprm[ids, 7], 1.0)

    def fiber_lengths(self) -> np.ndarray:
        """The four fiber lengths in m."""
        m = self.model.ptr
        return self.data.act[m.actuator_actadr[self.ids.muscles] + 1].copy()

    def set_excitation(self, u) -> None:
        """Set the four excitations. Values outside [0, 1] or NaN raise ``ValueError`` (rejected,
        not clipped; MuJoCo's ctrlrange would clamp values written to ``data.ctrl`` directly)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (4,):
            raise ValueError(f"excitation needs 4 values (one per muscle), got shape {u.shape}")
        if not ((u >= 0) & (u <= 1)).all():
            raise ValueError(f"excitation must lie in [0, 1], got {u.tolist()}")
        self.data.ctrl[self.ids.muscles] = u

    def set_joint_angles(self, theta) -> None:
        """Pose the arm at rest at (θ1, θ2) rad (both elbow halves), kinematics recomputed.

        Fiber lengths are left as they were; call :meth:`equilibrate_muscles` to settle them."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (2,) or not np.isfinite(theta).all():
            raise ValueError(f"joint angles need 2 finite values in rad, got {theta.tolist()}")
        qadr, dadr = self.ids.qpos, self.ids.dof
        self.data.qpos[qadr] = (theta[0], theta[1] / 2, theta[1] / 2)
        self.data.qvel[dadr] = 0.0
        self.forward()

    def equilibrate_muscles(self) -> None:
        """Set each fiber to static equilibrium at the current pose, activation from ``ctrl``."""
        self.forward()
        m, d = self.model.ptr, self.data.ptr
        for i, p in zip(self.ids.muscles, params_from_model(m)):
            a = min(max(float(d.ctrl[i]), p.minimum_activation), 1.0)
            j = m.actuator_actadr[i]
            d.act[j], d.act[j + 1] = a, equilibrium(p, a, float(d.actuator_length[i]))[0]
        actuation.clear_error(m, d)
        self.forward()

    # -- stepping and state
    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` steps; raises :class:`~ptl_mj.physics.actuation.MuscleStateError` naming the
        muscle whose state turned non-finite or diverged."""
        try:
            super().step(nstep)
        except PhysicsError as err:  # e.g. NaN accelerations: name the muscle if one caused it
            actuation.raise_if_invalid(self.model.ptr, self.data.ptr, cause=err)
            raise
        actuation.raise_if_invalid(self.model.ptr, self.data.ptr)

    def reset(self, keyframe_id=None) -> None:
        """MuJoCo's reset, then muscles in equilibrium at the initial pose."""
        super().reset(keyframe_id)
        self.equilibrate_muscles()

    def copy(self, share_model: bool = False) -> "Physics":
        """A copy that steps bit-identically to this physics (derived quantities recomputed:
        dm_control's copy does not carry all of them, and the next step relies on them)."""
        new = super().copy(share_model)
        new.forward()
        return new

    def get_state(self) -> np.ndarray:
        """The full integration state (``mjSTATE_INTEGRATION``: includes the solver's warm start)."""
        m, d = self.model.ptr, self.data.ptr
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return state

    def set_state(self, physics_state) -> None:
        m, d = self.model.ptr, self.data.ptr
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.asarray(physics_state, dtype=float)
        if state.shape != (mujoco.mj_stateSize(m, spec),):
            raise ValueError(f"state must have {mujoco.mj_stateSize(m, spec)} values (from get_state()), "
                             f"got shape {state.shape}")
        mujoco.mj_setState(m, d, state, spec)
        mujoco.mj_forward(m, d)
        actuation.raise_if_invalid(m, d)


def load_physics(path: str | Path | None = None, cls: type[Physics] = Physics) -> Physics:
    """Compile ``models/arm.xml`` (or ``path``) as ``cls``, install the muscle callbacks, start at rest."""
    path = Path(path) if path is not None else model_path()
    if not path.is_file():
        raise FileNotFoundError(f"MJCF file not found: {path}")
    with callbacks_suspended():
        physics = cls.from_xml_path(str(path))
        actuation.check_model(physics.model.ptr)
        params_from_model(physics.model.ptr)  # validates every muscle's numbers
        actuation.install()
    with SIMULATION_LOCK.shared():
        physics.reset()
    return physics
