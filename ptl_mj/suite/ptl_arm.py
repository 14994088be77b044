"""The ``ptl_arm`` domain: the paper arm's point-to-point reaches (``models/arm.xml``, four muscles on
two joints), with phased targets and biological noise.

The task, its observation, action and reward are :class:`ptl_mj.suite.reach.Reach`'s (see that
module); here are the paper arm's task factories (with
:func:`ptl_mj.suite.task_config.task_keywords`: a :class:`~ptl_mj.suite.task_config.TaskConfig`
record or keywords) and its defaults: the goal and the two starts. The arm's physics is
:class:`ptl_mj.suite.bodies.Physics`.
"""

from __future__ import annotations

from dm_control.utils import containers

from ptl_mj.physics import arm
from ptl_mj.suite.bodies import ModelPhysics, Physics  # noqa: F401 (re-exported)
from ptl_mj.suite.kinematics import check_in_range  # noqa: F401 (re-exported)
from ptl_mj.suite.observation import OBSERVATION_KEYS, observation_sizes  # noqa: F401 (re-exported)
from ptl_mj.suite.reach import (BYTES_PER_STEP, READINGS, TIMESTEP, Environment, EpisodeArrays,  # noqa: F401
                                Reach, TaskArgumentError, check_can_move, episode_steps, joint_angles_argument,
                                make_environment)
from ptl_mj.suite.statics import check_can_hold, holding_activations  # noqa: F401 (re-exported)
from ptl_mj.suite.task_config import (DURATION, EXECUTION_NOISE, FIELDS, MODEL_FILE_ONLY,  # noqa: F401
                                      PHASE_FACTOR, SENSOR_NOISE, TaskConfig, task_keywords, task_settings)

SUITE = containers.TaggedTasks()

GOAL = (0.45, -0.15)  # hand position (x forward, z up) in m, shoulder at the origin: θg ≈ (0.59, 1.32) rad
_STABLE_START = (0.0, 0.0)  # rad: hanging at rest
_UNSTABLE_START = (1.0, 0.2)  # rad: shoulder raised; gravity accelerates the arm down
KEYS = tuple(key for key in FIELDS if key not in MODEL_FILE_ONLY)  # the paper arm's (and Arm26's) task keywords
DEFAULTS = TaskConfig(goal=GOAL)  # the paper arm's task defaults


def _make(start, kw: dict) -> Environment:
    """Build the paper arm's environment of a task factory from its settings ``kw``."""
    return make_environment(lambda: arm.load_physics(cls=Physics), start, kw, default_goal=GOAL)


@SUITE.add("paper")
@task_keywords(DEFAULTS, KEYS)
def reach_stable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords) -> Environment:
    """Reach from hanging at rest, θ = (0, 0) (the paper's main experiment, Fig. 10).

    The settings are ``config`` (a :class:`~ptl_mj.suite.task_config.TaskConfig`; default
    :data:`DEFAULTS`), each keyword overriding its field.

    Args:
      duration: reach time t_f in s; T = duration / 1 ms steps per episode.
      goal: hand position (x, z) in m, x forward, z up, shoulder at the origin; or
      goal_joint_angles: (θ1, θ2) in rad instead (then leave ``goal`` unset). Reached at constant
        joint velocity (the precise trajectory, docs/method.md#task).
      phased: phased targets (eq. 13-17); False keeps d = 1, the precise trajectory.
      initial_d: the initial forgetting factor d in steps; None: T (the end state only).
      phase_rule: D(d), a factor in (0, 1) for D(d) = ⌊factor·d⌋ (at least d − 1), or a callable.
      sensor_noise: (Poisson rate λ, scale in rad or rad/s per count) of eq. 28-29, or None (off).
      execution_noise: v in 1/N of eq. 30 (SD v·F^T), or None (off).
      p, m, k, e0: the evaluation's parameters (eq. 20-21: p, k dimensionless, m in 1/rad², e0 in rad).
      kappa: velocity weight κ in s of the tracking error e = (θ_T − θ) + κ(θ̇_T − θ̇).
      staircase, progress_error, error_signal, sensor_count: the paper's open readings (docs/method.md#readings),
        each with the literal reading as default; see :data:`READINGS` and :class:`Reach`.
      directions: the evaluation's muscle directions (docs/evaluation_multijoint.md): "fixed" at the
        middle of the joint ranges, "posture" the current posture's unit moment arms every step,
        "strength" its torque directions with the muscles' relative strengths.
      config: every other task keyword as one :class:`~ptl_mj.suite.task_config.TaskConfig` record
        (None: :data:`DEFAULTS`); a keyword given beside it overrides its field.
      random: seed or ``numpy.random.RandomState`` for the noise.
      environment_kwargs: passed to ``dm_control.rl.control.Environment``.
    """
    return _make(_STABLE_START, task_settings(reach_stable, config, keywords, random, environment_kwargs))


@SUITE.add("paper")
@task_keywords(DEFAULTS, KEYS)
def reach_unstable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None,
                   **keywords) -> Environment:
    """Reach from θ = (1.0, 0.2) rad at rest with muscles at minimum activation, where gravity
    accelerates the arm (paper Fig. 11). Arguments as :func:`reach_stable`'s."""
    return _make(_UNSTABLE_START, task_settings(reach_unstable, config, keywords, random, environment_kwargs))
