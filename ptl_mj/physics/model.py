"""Any Thelen-muscle arm as a dm_control ``Physics``: N muscles and M joint coordinates read from the MJCF.

Muscles are the user (Thelen) actuators (:mod:`.actuation`), in actuator order; each drives one
spatial tendon. Joint coordinates are the model's hinge and slide joints in joint order, except
that joints tied by a joint equality ``q_a = q_b`` (``polycoef="0 1 0 0 0"``) form one coordinate
whose angle is their sum, split equally among them (the paper arm's elbow: two hinges on the
bisector, eq. 9), and that a joint held by any other joint equality (``joint1`` =
polynomial of ``joint2``: a converted OpenSim knee's translations, a moving path point) is no
coordinate but follows its ``joint2`` (:attr:`ModelIds.dependents`). Per-muscle arrays follow the
muscle order, per-joint arrays the coordinate order.

Checks on loading, each naming the element: every tendon is the path of a muscle, every muscle
spans a joint, joints are hinges or slides.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl.control import PhysicsError

from ptl_mj.physics import actuation
from ptl_mj.physics.muscle import equilibrium, params_from_model

BUNDLED = {"arm": "arm.xml", "arm26": "arm26.xml"}  # names load_physics accepts for the bundled models
_TIE = np.array([0.0, 1.0, 0.0, 0.0, 0.0])  # joint equality polycoef of q_joint1 = q_joint2


def model_path(name: str = "arm.xml") -> Path:
    """Path of a bundled MJCF: inside the installed package, or ``models/`` of a source checkout."""
    here = Path(__file__).resolve().parent.parent  # the ptl_mj package
    for candidate in (here / "models" / name, here.parent / "models" / name):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"model {name!r} not found in {here / 'models'} or {here.parent / 'models'}")


def resolve(model: str | os.PathLike | None) -> Path:
    """The MJCF file of ``model``: a bundled name (:data:`BUNDLED`; None is ``"arm"``) or a path."""
    if model is None:
        return model_path()
    if isinstance(model, str) and model in BUNDLED:
        return model_path(BUNDLED[model])
    path = Path(model)
    if not path.is_file():
        raise FileNotFoundError(f"MJCF file not found: {path} (bundled models: {', '.join(BUNDLED)})")
    return path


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


def _held_joints(m) -> dict[int, tuple[int, np.ndarray]]:
    """Joints held by a joint equality other than the tie: joint1 -> (joint2, polycoef a0..a4)."""
    out = {}
    for e in range(m.neq):
        if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_active0[e] and m.eq_obj2id[e] >= 0 \
                and not np.array_equal(m.eq_data[e, :5], _TIE):
            out[int(m.eq_obj1id[e])] = (int(m.eq_obj2id[e]), m.eq_data[e, :5].copy())
    return out


def _coordinates(m) -> list[tuple[int, ...]]:
    """Joint ids of each coordinate, in joint order; joints tied by q_a = q_b equalities grouped,
    joints held by other joint equalities left out."""
    held = _held_joints(m)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ValueError(f"joint {m.joint(j).name!r}: only hinge and slide joints can be arm coordinates")
    group = list(range(m.njnt))

    def root(j):
        while group[j] != j:
            j = group[j]
        return j

    for e in range(m.neq):
        if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_active0[e] and np.array_equal(m.eq_data[e, :5], _TIE):
            a, b = root(int(m.eq_obj1id[e])), root(int(m.eq_obj2id[e]))
            group[max(a, b)] = min(a, b)
    coords: dict[int, list[int]] = {}
    for j in range(m.njnt):
        if j not in held:
            coords.setdefault(root(j), []).append(j)
    return [tuple(v) for _, v in sorted(coords.items())]


def _coordinate_name(m, joints) -> str:
    names = [m.joint(j).name for j in joints]
    if len(names) == 1:
        return names[0]
    prefix = os.path.commonprefix(names).rstrip("_")
    return prefix or "+".join(names)


def _body_joints(m, body: int) -> set[int]:
    """Joints between the world and ``body``."""
    out = set()
    while body > 0:
        out.update(range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]))
        body = m.body_parentid[body]
    return out


def _tendon_bodies(m, t: int) -> list[int]:
    bodies = []
    for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
        kind, obj = int(m.wrap_type[w]), m.wrap_objid[w]
        if kind == int(mujoco.mjtWrap.mjWRAP_SITE):
            bodies.append(int(m.site_bodyid[obj]))
        elif kind in (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER)):
            bodies.append(int(m.geom_bodyid[obj]))
    return bodies


def spanned_joints(m, tendon: int) -> set[int]:
    """Joints that move the sites and geoms of a spatial tendon relative to each other."""
    chains = [_body_joints(m, b) for b in _tendon_bodies(m, tendon)]
    if not chains:
        return set()
    return set.union(*chains) - set.intersection(*chains)


@dataclasses.dataclass(frozen=True)
class ModelIds:
    """Indices into a compiled model, looked up once: muscles, their tendons, the coordinates."""

    muscles: np.ndarray  # (N,) actuator ids, actuator order
    tendons: np.ndarray  # (N,) their tendon ids
    coordinates: tuple[tuple[int, ...], ...]  # (M,) joint ids of each coordinate
    qpos: tuple[np.ndarray, ...]  # (M,) qpos addresses of each coordinate's joints
    dof: tuple[np.ndarray, ...]  # (M,) their dof addresses
    spans: np.ndarray  # (N, M) bool: muscle i spans coordinate j
    # held joints: (qpos address, dof address, coordinate, qpos address of the joint it follows,
    # polycoef a0..a4, the two joints' qpos0): q = q0 + sum a_k (x - x0)^k
    dependents: tuple = ()

    @classmethod
    def of(cls, m: mujoco.MjModel) -> "ModelIds":
        muscles = np.array([i for i in range(m.nu) if m.actuator_dyntype[i] == actuation.USER], dtype=int)
        if muscles.size == 0:
            raise ValueError("the model has no Thelen muscles (general actuators with dyntype=\"user\")")
        tendons = np.array([m.actuator_trnid[i, 0] for i in muscles], dtype=int)
        for t in range(m.ntendon):
            if t not in tendons:
                raise ValueError(f"tendon {m.tendon(t).name!r} has no muscle: every tendon must be the path "
                                 "of one Thelen actuator")
        coords = _coordinates(m)
        if not coords:
            raise ValueError("the model has no joints")
        coord_of = {j: c for c, joints in enumerate(coords) for j in joints}
        held = _held_joints(m)
        for j, (k, _) in held.items():
            if k not in coord_of:
                raise ValueError(f"joint {m.joint(j).name!r} follows joint {m.joint(k).name!r}, which is no "
                                 "coordinate (a joint equality may hold a joint only to a coordinate)")
            coord_of[j] = coord_of[k]
        dependents = tuple((int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), coord_of[k], int(m.jnt_qposadr[k]), coef,
                            float(m.qpos0[m.jnt_qposadr[j]]), float(m.qpos0[m.jnt_qposadr[k]]))
                           for j, (k, coef) in held.items())
        spans = np.zeros((muscles.size, len(coords)), dtype=bool)
        for k, (i, t) in enumerate(zip(muscles, tendons)):
            if m.tendon_num[t] and int(m.wrap_type[m.tendon_adr[t]]) == int(mujoco.mjtWrap.mjWRAP_JOINT):
                joints = {int(m.wrap_objid[w]) for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])}
            else:
                joints = spanned_joints(m, t)
            if not joints:
                raise ValueError(f"muscle {m.actuator(i).name!r} spans no joint (its tendon "
                                 f"{m.tendon(t).name!r} has all its points on one rigid body)")
            spans[k, sorted({coord_of[j] for j in joints})] = True
        return cls(muscles=muscles, tendons=tendons, coordinates=tuple(coords),
                   qpos=tuple(np.array([m.jnt_qposadr[j] for j in c]) for c in coords),
                   dof=tuple(np.array([m.jnt_dofadr[j] for j in c]) for c in coords), spans=spans,
                   dependents=dependents)


def moment_arms(m: mujoco.MjModel, d: mujoco.MjData, ids: ModelIds) -> np.ndarray:
    """(N, M) moment arms r_ij = −∂L_i/∂θ_j of the muscles about the joint coordinates from the
    tendon Jacobian ``d.ten_J`` (sparse) at ``d``'s pose (after ``mj_fwdPosition``); a coordinate
    of several tied joints gets the mean over its joints. The one home of this computation
    (:meth:`Physics.moment_arms`, the evaluation's directions, the statics)."""
    jac = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    r = np.empty((ids.muscles.size, len(ids.dof)))
    for j, dofs in enumerate(ids.dof):
        r[:, j] = -jac[ids.tendons][:, dofs].sum(axis=1) / len(dofs)
    for j, dadr, slope in held_slopes(d, ids):  # joints held to a coordinate by a joint equality
        r[:, j] -= jac[ids.tendons, dadr] * slope
    return r


def held_slopes(d: mujoco.MjData, ids: ModelIds) -> list:
    """(coordinate, dof, dq/dθ) of each joint held to a coordinate (``ids.dependents``) at ``d``'s pose."""
    q = d.qpos
    return [(c, dadr, np.polynomial.polynomial.polyval(q[xadr] - x0, np.polynomial.polynomial.polyder(coef))
             / len(ids.qpos[c])) for _, dadr, c, xadr, coef, _, x0 in ids.dependents]


class Physics(dm_mujoco.Physics):
    """A Thelen-muscle arm: the same accessors, names and meanings for every model.

    Shapes: N muscles (:meth:`muscle_names`), M joint coordinates (:meth:`joint_names`).
    """

    @property
    def model_ids(self) -> ModelIds:
        """The model's :class:`ModelIds`, cached per compiled model."""
        m = self.model.ptr
        cached = getattr(self, "_cached_model_ids", None)
        if cached is None or cached[0] is not m:
            cached = self._cached_model_ids = (m, ModelIds.of(m))
        return cached[1]

    # -- names and structure
    def muscle_names(self) -> tuple[str, ...]:
        """The N muscles (actuator names), in the order of every per-muscle array."""
        return tuple(self.model.ptr.actuator(int(i)).name for i in self.model_ids.muscles)

    def joint_names(self) -> tuple[str, ...]:
        """The M joint coordinates, in the order of every per-joint array."""
        m = self.model.ptr
        return tuple(_coordinate_name(m, c) for c in self.model_ids.coordinates)

    def muscle_spans(self) -> np.ndarray:
        """(N, M) bool: muscle i crosses coordinate j (from the model's structure)."""
        return self.model_ids.spans.copy()

    def joint_range(self) -> np.ndarray:
        """(M, 2) [min, max] of each coordinate in rad (or m), the sum of its joints' ranges."""
        m = self.model.ptr
        return np.array([m.jnt_range[list(c)].sum(axis=0) for c in self.model_ids.coordinates])

    # -- state in joint coordinates
    def joint_angles(self) -> np.ndarray:
        """(M,) joint angles in rad."""
        q = self.data.qpos
        return np.array([q[a].sum() for a in self.model_ids.qpos])

    def joint_velocities(self) -> np.ndarray:
        """(M,) joint velocities in rad/s."""
        v = self.data.qvel
        return np.array([v[a].sum() for a in self.model_ids.dof])

    def set_joint_angles(self, theta) -> None:
        """Pose the arm at rest at ``theta`` (M,) rad, kinematics recomputed. Fiber lengths are
        left as they were; call :meth:`equilibrate_muscles` to settle them."""
        ids = self.model_ids
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (len(ids.qpos),) or not np.isfinite(theta).all():
            raise ValueError(f"joint angles need {len(ids.qpos)} finite values in rad "
                             f"({', '.join(self.joint_names())}), got {theta.tolist()}")
        for value, qadr, dadr in zip(theta, ids.qpos, ids.dof):
            self.data.qpos[qadr] = value / len(qadr)
            self.data.qvel[dadr] = 0.0
        for qadr, dadr, _, xadr, coef, q0, x0 in ids.dependents:
            self.data.qpos[qadr] = q0 + np.polynomial.polynomial.polyval(self.data.qpos[xadr] - x0, coef)
            self.data.qvel[dadr] = 0.0
        self.forward()

    def _held_slopes(self):
        return held_slopes(self.data.ptr, self.model_ids)

    def moment_arms(self) -> np.ndarray:
        """(N, M) moment arms r_ij = −∂L_i/∂θ_j in m (per rad; for a slide joint, unitless) of muscle
        i (:meth:`muscle_names` order) about coordinate j (:meth:`joint_names` order), from MuJoCo's
        tendon Jacobian at the current pose. The same shape and meaning for every model, the paper
        arm included ((4, 2): eq. 8's r1..r4 are its entries where :meth:`muscle_spans` is true);
        zero where a muscle does not cross a joint. A coordinate of several tied joints (the paper
        arm's elbow) gets the mean over its joints. Joint torques are ``moment_arms().T @ tendon_forces()``."""
        return self.moment_arm_matrix()

    def moment_arm_matrix(self) -> np.ndarray:
        """The same as :meth:`moment_arms` (the (N, M) matrix), under the name it had first."""
        return moment_arms(self.model.ptr, self.data.ptr, self.model_ids)

    def joint_torques(self) -> np.ndarray:
        """(M,) the muscles' generalized forces on the coordinates in N·m (``qfrc_actuator``)."""
        f = self.data.qfrc_actuator
        tau = np.array([f[a].sum() / len(a) for a in self.model_ids.dof])
        for j, dadr, slope in self._held_slopes():
            tau[j] += f[dadr] * slope
        return tau

    # -- muscles
    def tendon_forces(self) -> np.ndarray:
        """(N,) tendon forces F^T in N (>= 0) at the current state (``act`` and tendon lengths); raises
        :class:`~ptl_mj.physics.actuation.MuscleStateError` naming a muscle whose state is not valid."""
        m, d = self.model.ptr, self.data.ptr
        actuation.check_states(m, d)
        out = np.zeros(m.nu)
        actuation.tendon_forces_at(m.actuator_dyntype, m.actuator_dynprm, m.actuator_biasprm,
                                   m.actuator_actadr, d.act, d.actuator_length, out)
        return out[self.model_ids.muscles]

    def activations(self) -> np.ndarray:
        """(N,) activations ā = clamp(a, a_min, 1) that scale the muscles' forces."""
        m = self.model.ptr
        ids = self.model_ids.muscles
        return np.clip(self.data.act[m.actuator_actadr[ids]], m.actuator_dynprm[ids, 7], 1.0)

    def fiber_lengths(self) -> np.ndarray:
        """(N,) fiber lengths in m."""
        m = self.model.ptr
        return self.data.act[m.actuator_actadr[self.model_ids.muscles] + 1].copy()

    def set_excitation(self, u) -> None:
        """Set the N excitations. Values outside [0, 1] or NaN raise ``ValueError`` (rejected, not clipped)."""
        ids = self.model_ids.muscles
        u = np.asarray(u, dtype=float)
        if u.shape != (ids.size,):
            raise ValueError(f"excitation needs {ids.size} values (one per muscle), got shape {u.shape}")
        if not ((u >= 0) & (u <= 1)).all():
            raise ValueError(f"excitation must lie in [0, 1], got {u.tolist()}")
        self.data.ctrl[ids] = u

    def equilibrate_muscles(self) -> None:
        """Set each fiber to static equilibrium at the current pose, activation from ``ctrl``."""
        self.forward()
        m, d = self.model.ptr, self.data.ptr
        for i, p in zip(self.model_ids.muscles, params_from_model(m)):
            a = min(max(float(d.ctrl[i]), p.minimum_activation), 1.0)
            j = m.actuator_actadr[i]
            d.act[j], d.act[j + 1] = a, equilibrium(p, a, float(d.actuator_length[i]))[0]
        actuation.clear_error(m, d)
        self.forward()

    # -- stepping and state
    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` steps; raises :class:`~ptl_mj.physics.actuation.MuscleStateError` naming the
        muscle whose state turned non-finite or diverged (a NaN written into ``qpos`` or ``qvel`` by hand
        included: MuJoCo would reset the state and leave only a warning)."""
        d = self.data.ptr
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            mujoco.mj_forward(self.model.ptr, d)  # the callbacks see the muscles' lengths and record the first bad one
            actuation.raise_if_invalid(self.model.ptr, d)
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


def compile_physics(path: Path, cls: type[Physics]) -> Physics:
    """Compile ``path`` as ``cls``, check its muscles and structure, install the callbacks, start at rest."""
    with callbacks_suspended():
        physics = cls.from_xml_path(str(path))
        actuation.check_model(physics.model.ptr)
        params_from_model(physics.model.ptr)  # validates every muscle's numbers
        ModelIds.of(physics.model.ptr)  # every tendon a muscle's, every muscle on a joint
        actuation.install()
    with SIMULATION_LOCK.shared():
        physics.reset()
    return physics


def load_physics(model: str | os.PathLike | None = None, cls: type[Physics] | None = None) -> Physics:
    """Load a Thelen-muscle arm as ``cls`` (default :class:`Physics`): a bundled name (:data:`BUNDLED`;
    None is ``"arm"``) or the path of an MJCF. (:func:`ptl_mj.physics.load_physics` loads the paper
    arm as :class:`ptl_mj.physics.arm.Physics`.)"""
    return compile_physics(resolve(model), cls or Physics)
