"""The two-link, four-muscle arm of ``models/arm.xml`` as a dm_control ``Physics`` (docs/method.md#arm).

Joint angles follow the paper: θ1 at the shoulder, θ2 at the elbow, θ = (0, 0) hanging down,
positive angles flex. The elbow is two hinges tied by an equality (θ2 = q_upper + q_lower) so
that the elbow muscles' turning points stay on the elbow's bisector (eq. 9).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from ptl_mj.physics import model, names
from ptl_mj.physics.model import SIMULATION_LOCK, callbacks_suspended, model_path  # noqa: F401 (re-exported)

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


class Physics(model.Physics):
    """The paper arm, with named helpers in the paper's terms. Muscle order: :data:`MUSCLES`.

    The accessors of :class:`ptl_mj.physics.model.Physics`, with the same shapes and meanings:
    :meth:`~ptl_mj.physics.model.Physics.moment_arms` is the (N, M) matrix, here (4, 2), zero
    where a muscle does not cross a joint. Eq. 8's r1..r4 (each muscle about its own joint) are
    its non-zero entries, ``moment_arms()[muscle_spans()]``."""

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

    def joint_torques(self) -> np.ndarray:
        """Muscles' generalized forces on (θ1, θ2) in N·m, from ``qfrc_actuator`` (τ' of eq. 8)."""
        f = self.data.qfrc_actuator[self.ids.dof]
        return np.array([f[0], (f[1] + f[2]) / 2])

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


def load_physics(path: str | Path | None = None, cls: type[Physics] = Physics) -> Physics:
    """Compile ``models/arm.xml`` (or ``path``) as ``cls``, install the muscle callbacks, start at rest."""
    path = Path(path) if path is not None else model_path()
    if not path.is_file():
        raise FileNotFoundError(f"MJCF file not found: {path}")
    return model.compile_physics(path, cls)
