"""The ``arm26`` domain: point-to-point reaches of OpenSim's Arm26 (``models/arm26.xml``, six Thelen
muscles on two joints), with phased targets and biological noise as :mod:`ptl_mj.suite.ptl_arm`'s.

The tasks, their keywords, observation, action and reward are ``ptl_arm``'s (:class:`ptl_mj.suite.ptl_arm.Reach`)
with N = 6 muscles (``TRIlong, TRIlat, TRImed, BIClong, BICshort, BRA``) and M = 2 joints
(``r_shoulder_elev, r_elbow_flex``), read from the model. The goal is given in joint angles
(``goal_joint_angles``); ``goal`` is the hand site's world position (x, y, z) in m, solved by
:class:`ptl_mj.suite.kinematics.SiteKinematics`. Why these reaches make the arm use its
biarticular muscles: ``docs/arm26_tasks.md``.
"""

from __future__ import annotations

from dm_control.utils import containers

from ptl_mj.physics import model
from ptl_mj.suite import ptl_arm
from ptl_mj.suite.bodies import ModelPhysics
from ptl_mj.suite.reach import make_environment
from ptl_mj.suite.task_config import TaskConfig, task_keywords, task_settings

SUITE = containers.TaggedTasks()
MODEL = "arm26"

# rad (r_shoulder_elev, r_elbow_flex). The rest posture: where the arm settles under gravity with every
# muscle at rest (zero excitation), measured by simulating 40 s from (0, 0.4) (|θ̇| < 1e-5 rad/s).
STABLE_START = (-0.0565, 0.3951)
UNSTABLE_START = (0.6, 0.3)  # shoulder raised 34°, elbow nearly straight: gravity accelerates the arm down
GOAL_JOINT_ANGLES = (0.35, 0.9)  # upper arm raised forward 20°, elbow flexed 52°: hand in front of the body
DEFAULTS = TaskConfig(goal_joint_angles=GOAL_JOINT_ANGLES)  # Arm26's task defaults


def _load():
    return model.load_physics(MODEL, cls=ModelPhysics)


def _make(start, kw):
    if kw["goal"] is not None and kw["goal_joint_angles"] is GOAL_JOINT_ANGLES:
        kw = {**kw, "goal_joint_angles": None}  # a hand goal replaces the default posture
    return make_environment(_load, start, kw)


@SUITE.add("arm26")
@task_keywords(DEFAULTS, ptl_arm.KEYS)
def reach_stable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords):
    """Reach from the rest posture :data:`STABLE_START` to :data:`GOAL_JOINT_ANGLES`; arguments
    as :func:`ptl_mj.suite.ptl_arm.reach_stable`'s, ``goal`` the hand's (x, y, z) in m (then set
    ``goal_joint_angles=None``)."""
    return _make(STABLE_START, task_settings(reach_stable, config, keywords, random, environment_kwargs))


@SUITE.add("arm26")
@task_keywords(DEFAULTS, ptl_arm.KEYS)
def reach_unstable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords):
    """Reach from :data:`UNSTABLE_START` at rest with muscles at minimum activation, where gravity
    accelerates the arm; arguments as :func:`reach_stable`'s."""
    return _make(UNSTABLE_START, task_settings(reach_unstable, config, keywords, random, environment_kwargs))


assert ptl_arm.TIMESTEP == 0.001  # models/arm26.xml's timestep (checked when a task is built)
