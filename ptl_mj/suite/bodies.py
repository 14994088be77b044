"""The task's physics: the arms with the geometric helpers the reach needs (forward and inverse
kinematics in the joint angles, the ghost arm that shows the target posture)."""

from __future__ import annotations

import math

import numpy as np

from ptl_mj.physics import arm, model, names
from ptl_mj.suite import kinematics
from ptl_mj.suite.kinematics import check_in_range


class Physics(arm.Physics):
    """The arm with the task's geometric helpers: forward and inverse kinematics in the paper's
    joint angles (:class:`ptl_mj.suite.kinematics.TwoLink`), and the ghost arm that shows the target
    posture."""

    def link_lengths(self) -> tuple[float, float]:
        """(shoulder → elbow, elbow → hand) in m, from the model."""
        m = self.model.ptr
        upper = float(np.linalg.norm(m.body(names.ELBOW_BISECTOR).pos + m.joint(names.ELBOW_UPPER).pos
                                     - m.joint(names.SHOULDER).pos))
        fore = float(np.linalg.norm(m.site(names.HAND).pos - m.joint(names.ELBOW_LOWER).pos))
        return upper, fore

    @property
    def kinematics(self) -> kinematics.TwoLink:
        """The arm's :class:`~ptl_mj.suite.kinematics.TwoLink` (its link lengths from the model,
        cached per compiled model)."""
        cached = getattr(self, "_cached_kinematics", None)
        if cached is None or cached[0] is not self.model.ptr:
            cached = self._cached_kinematics = (self.model.ptr, kinematics.TwoLink(*self.link_lengths()))
        return cached[1]

    def hand_at(self, theta) -> np.ndarray:
        """Hand (x, z) in m at joint angles ``theta`` (..., 2), analytically."""
        return self.kinematics.hand_at(theta)

    def joint_range(self) -> np.ndarray:
        """[[θ1 min, θ1 max], [θ2 min, θ2 max]] in rad (θ2's range is the two halves' sum)."""
        m = self.model.ptr
        return np.array([m.jnt_range[m.joint(names.SHOULDER).id],
                         m.jnt_range[m.joint(names.ELBOW_UPPER).id] + m.jnt_range[m.joint(names.ELBOW_LOWER).id]])

    def inverse_kinematics(self, hand) -> np.ndarray:
        """Joint angles (rad) putting the hand at (x, z) m, elbow branch θ2 ≥ 0 (docs/method.md#task).

        Raises ``ValueError`` with the reachable radius, or the joint range, if no posture fits.
        """
        return self.kinematics.inverse(hand, self.joint_range())

    def joint_labels(self) -> tuple[str, ...]:
        """How messages name the joints."""
        return ("shoulder θ1", "elbow θ2")

    @property
    def hand_size(self) -> int:
        """Coordinates of a hand position: (x, z)."""
        return 2

    def show_target(self, theta) -> None:
        """Pose the translucent ghost arm at joint angles ``theta`` (rad)."""
        m, d = self.model.ptr, self.data.ptr
        upper, fore = m.body_mocapid[m.body(names.TARGET_UPPER_ARM).id], m.body_mocapid[m.body(names.TARGET_FOREARM).id]
        a1, a12 = theta[0], theta[0] + theta[1]
        d.mocap_quat[upper] = (math.cos(a1 / 2), 0.0, -math.sin(a1 / 2), 0.0)  # about −y, as the hinges
        d.mocap_quat[fore] = (math.cos(a12 / 2), 0.0, -math.sin(a12 / 2), 0.0)
        elbow = self.kinematics.elbow_at(theta)  # (x, z)
        d.mocap_pos[fore] = (elbow[0], 0.0, elbow[1])


class ModelPhysics(model.Physics):
    """Any Thelen-muscle model with the task's geometric helpers: its hand (the site ``hand``, else the
    last body) by MuJoCo's forward kinematics, a numerical inverse, and no ghost arm."""

    @property
    def kinematics(self) -> kinematics.SiteKinematics:
        cached = getattr(self, "_cached_kinematics", None)
        if cached is None or cached[0] is not self.model.ptr:
            cached = self._cached_kinematics = (self.model.ptr, kinematics.SiteKinematics(self))
        return cached[1]

    def hand_at(self, theta) -> np.ndarray:
        """Hand (x, y, z) in m at joint angles ``theta`` (..., M)."""
        return self.kinematics.hand_at(theta)

    def hand_position(self) -> np.ndarray:
        """The hand (x, y, z) in m now."""
        return self.hand_at(self.joint_angles())

    def inverse_kinematics(self, hand) -> np.ndarray:
        """Joint angles (rad) within the joint ranges putting the hand at (x, y, z) m."""
        theta = self.kinematics.inverse(hand, self.joint_range())
        check_in_range(theta, self.joint_range(), f"goal {np.asarray(hand, float).tolist()} m", self.joint_labels())
        return theta

    def joint_labels(self) -> tuple[str, ...]:
        return self.joint_names()

    @property
    def hand_size(self) -> int:
        return 3

    def show_target(self, theta) -> None:
        """No ghost arm in a general model (the renderer marks the target hand instead)."""
