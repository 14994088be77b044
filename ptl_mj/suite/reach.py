"""The reach task of every model: point-to-point reaches with phased targets and biological noise.

The method (docs/method.md): the task (#task), phased targets (#phased-targets, eq. 13-17), the
evaluation as reward (#evaluation, eq. 20-21) and the noise (#noise, eq. 28-30). One control step is one 1 ms physics step, so a 10 s reach is T = 10,000
steps. The task owns the phase schedule: when an episode ends it computes ē_R (eq. 15) and
ē_T (eq. 14) and updates d (eq. 16-17), so any agent sees phased targets through the task alone.

Observation (an ordered dict of fresh float64 arrays):

For a model of N muscles and M joint coordinates (the paper arm: N = 4, M = 2; the order is the
physics' ``muscle_names()`` and ``joint_names()``):

====================  =====  ======  ===============================================================
key                   shape  units   meaning
====================  =====  ======  ===============================================================
``joint_angles``      (M,)   rad     θ (paper arm: θ1 shoulder, θ2 elbow); with sensor noise (eq. 28-29) if on
``joint_velocities``  (M,)   rad/s   θ̇; with sensor noise if on
``target``            (M,)   rad     the phased target θ_T(t) (eq. 13)
``target_velocity``   (M,)   rad/s   the precise trajectory's velocity at the target's sample; 0 once
                                     the target is the end state (the staircase's own derivative is
                                     0 between jumps)
``error``             (M,)   rad     ``target`` − ``joint_angles`` (what the agent can measure)
``activation``        (N,)   1       muscle activations ā (the model's muscle order)
``excitation``        (N,)   1       the excitation applied in the last step, after execution noise
``tendon_force``      (N,)   N       tendon forces F^T at the current state
====================  =====  ======  ===============================================================

Action: excitations u ∈ [0, 1]^N (values outside are clipped; NaN raises ``ValueError``).

Reward: E_{i,j} of eq. 20-21, shape (N, 2) — row i muscle i, column 0 "increase", 1 "decrease" —
computed from the true (noise-free) tracking error after the step (Algorithm 1 measures e_R
before adding sensor noise). See :mod:`ptl_mj.suite.evaluation` (muscles crossing several joints
included). Discount 1.

The domains build it with :func:`make_environment`: :mod:`ptl_mj.suite.ptl_arm` (the paper arm),
:mod:`ptl_mj.suite.arm26` (OpenSim's Arm26) and :mod:`ptl_mj.suite.model_arm` (any Thelen-muscle
MJCF); the compiled loops take its steps through :mod:`ptl_mj.suite.step`.
"""


from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from ptl_mj import resources
from ptl_mj.suite.evaluation import DIRECTIONS, Evaluation, direction_tables, muscle_directions, posture_directions
from ptl_mj.suite.kinematics import check_in_range
from ptl_mj.suite.noise import ExecutionNoise, SensorNoise
from ptl_mj.suite.observation import observation_sizes
from ptl_mj.suite.phased import PhaseSchedule, geometric_rule, mean_error, precise_trajectory
from ptl_mj.suite.statics import check_can_hold
from ptl_mj.suite.task_config import READINGS, TaskConfig

TIMESTEP = 0.001  # s: one control step is one physics step of models/arm.xml (checked when a task is built)
BYTES_PER_STEP = 640  # memory per step at most: an episode, its recording (300 B measured), the checkpoint's copy


class TaskArgumentError(ValueError):
    """A task keyword argument that cannot be used. ``keywords`` names it (or the few that together
    cannot be used), ``keyword`` the first; the message starts with it, ``reason`` is the rest."""

    def __init__(self, keywords: str | tuple[str, ...], message: str):
        self.keywords = (keywords,) if isinstance(keywords, str) else tuple(keywords)
        self.keyword, self.reason = self.keywords[0], message
        prefix = ", ".join(self.keywords)
        super().__init__(message if message.startswith(self.keyword) else f"{prefix}: {message}")


def _argument(keywords, build, *args, **kwargs):
    """``build(*args, **kwargs)``; a ``TypeError``, ``ValueError`` or overflow from it becomes a
    :class:`TaskArgumentError` naming ``keywords``."""
    try:
        return build(*args, **kwargs)
    except TaskArgumentError:
        raise
    except (TypeError, ValueError) as err:
        raise TaskArgumentError(keywords, str(err)) from None
    except ArithmeticError as err:
        raise TaskArgumentError(keywords, f"the values overflow ({err})") from None


def episode_steps(duration, timestep: float = TIMESTEP) -> int:
    """T = duration / timestep, checked: a positive, whole number of steps, whose episode fits in
    memory (:data:`BYTES_PER_STEP` per step; refused before anything is allocated)."""
    if isinstance(duration, bool) or not (isinstance(duration, (int, float)) and math.isfinite(duration)
                                          and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    steps = duration / timestep
    if math.isfinite(steps) and abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ValueError(f"duration {duration} s is not a whole number of {timestep} s steps")
    if steps < 0.5:
        raise ValueError(f"duration {duration} s is shorter than one step of {timestep} s")
    needed, available = steps * BYTES_PER_STEP, resources.available_memory()
    if not math.isfinite(steps) or (available is not None and needed > available):
        have = f"; {resources.format_bytes(available)} is available" if available is not None else ""
        raise ValueError(f"duration {duration:g} s is T = {steps:,.0f} steps, and an episode that long needs "
                         f"about {resources.format_bytes(needed)} of memory{have}")
    return int(round(steps))


class Environment(control.Environment):
    """dm_control's ``Environment`` with the task's reward spec ((N, 2) evaluations; the base
    class always reports a scalar reward), which says so when used after ``physics.free()``."""

    def reward_spec(self):
        return self.task.reward_spec()

    def reset(self):
        self._require_physics()
        return super().reset()

    def step(self, action):
        self._require_physics()
        return super().step(action)

    def use_physics(self, physics) -> None:
        """Step ``physics`` from now on (a ``Physics`` of the same model, e.g. one sharing its ``MjModel``)."""
        self._physics = physics

    def _require_physics(self):
        try:
            self.physics.data
        except AttributeError:
            raise RuntimeError("this environment's physics was freed (physics.free()); load a new "
                               "environment with ptl_mj.suite.load") from None


def check_can_move(physics, directions) -> None:
    """``ValueError`` naming a joint that no muscle moves, or moves one way only (its muscles'
    directions, :func:`~ptl_mj.suite.evaluation.muscle_directions`, all of one sign)."""
    for j, name in enumerate(physics.joint_names()):
        w = directions[:, j]
        if not (w != 0).any():
            raise ValueError(f"joint {name!r}: no muscle crosses it, so nothing can move it")
        for sign, verb in ((1, "increases"), (-1, "decreases")):
            if not (sign * w > 0).any():
                raise ValueError(f"joint {name!r}: no muscle {verb} its angle (every muscle crossing it pulls the "
                                 "other way), so the arm cannot be moved both ways")


def joint_angles_argument(physics, key, value) -> np.ndarray:
    """``value`` as the model's M joint angles (rad) within range, else a :class:`TaskArgumentError` on ``key``."""
    joints = len(physics.joint_names())
    try:
        theta = np.asarray(value, float)
    except (TypeError, ValueError):
        theta = np.empty(0)
    if theta.shape != (joints,) or not np.isfinite(theta).all():
        raise TaskArgumentError(key, f"{key} needs {joints} finite values in rad "
                                     f"({', '.join(physics.joint_names())}), got {value!r}")
    _argument(key, check_in_range, theta, physics.joint_range(), key, physics.joint_labels())
    return theta


def _resolve_goal(physics, goal, goal_joint_angles, default_goal=None) -> np.ndarray:
    if goal_joint_angles is not None:
        if goal is not None and goal is not default_goal:
            raise TypeError("give either goal (hand position, m) or goal_joint_angles (rad), not both")
        return joint_angles_argument(physics, "goal_joint_angles", goal_joint_angles)
    size = physics.hand_size
    try:
        hand = np.asarray(default_goal if goal is None else goal, float)
    except (TypeError, ValueError):
        hand = np.empty(0)
    if hand.shape != (size,) or not np.isfinite(hand).all():
        axes = "(x, z)" if size == 2 else "(x, y, z)"
        raise TaskArgumentError("goal", f"goal needs {size} finite values {axes} in m, got {goal!r}")
    return _argument("goal", physics.inverse_kinematics, hand)


_E = Evaluation()  # the evaluation's defaults (eq. 20-21), their one home is the dataclass


def make_environment(load, start, kw: dict, default_goal=None) -> Environment:
    """The environment of a task factory of any model: ``load()`` the task's physics (a :class:`Physics`
    or :class:`ModelPhysics`), ``start`` its joint angles (rad; or a callable of the physics),
    ``kw`` the factory's keyword arguments (its ``locals()``), ``default_goal`` the hand position
    that ``goal=None`` means (None: ``goal_joint_angles`` is needed)."""
    kw = dict(kw)
    env_kwargs = dict(kw.pop("environment_kwargs") or {})
    for fixed in ("time_limit", "control_timestep", "n_sub_steps"):
        if fixed in env_kwargs:
            raise TypeError(f"environment_kwargs: {fixed!r} is fixed by the task (1 ms steps, "
                            f"T = duration / 1 ms); set the task's duration instead")
    _argument("duration", episode_steps, kw["duration"])  # before anything is allocated
    evaluation = {name: kw.pop(name) for name in ("p", "m", "k", "e0", "kappa")}
    for name, value in evaluation.items():
        _argument(name, Evaluation, **{name: value})
    changed = tuple(name for name, value in evaluation.items() if value != getattr(_E, name)) or tuple(evaluation)
    evaluation = _argument(changed, Evaluation, **evaluation)  # together: E_max = p·exp(m·e0²) + k must be finite
    physics = load()
    try:
        start = start(physics) if callable(start) else start
        check_in_range(np.asarray(start, float), physics.joint_range(), "start", physics.joint_labels())
        goal_kw, goal_angles = kw.pop("goal"), kw.pop("goal_joint_angles")
        if goal_kw is None and goal_angles is None and default_goal is None:
            raise TaskArgumentError(("goal", "goal_joint_angles"), "this model's tasks need goal (hand position, "
                                    "m) or goal_joint_angles (rad)")
        goal = _resolve_goal(physics, goal_kw, goal_angles, default_goal)
        if physics.timestep() != TIMESTEP:
            raise ValueError(f"the model's timestep is {physics.timestep()} s; the reach tasks and configs "
                             f"count steps of TIMESTEP = {TIMESTEP} s")
        directions = muscle_directions(physics)
        check_can_move(physics, directions)
        _argument("goal_joint_angles" if goal_angles is not None else "goal", check_can_hold, physics, goal)
        random = kw.pop("random")
        task = Reach(start=start, goal=goal, timestep=TIMESTEP, evaluation=evaluation, directions=directions,
                     settings=TaskConfig(**kw), random=random, tables=direction_tables(physics))
        return Environment(physics, task, **env_kwargs)
    except Exception:
        physics.free()
        raise


def _phase_rule(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return geometric_rule(value)
    if not callable(value):
        raise ValueError(f"phase_rule must be a factor in (0, 1) or a callable D(d), got {value!r}")
    return value


def _sensor(value, count="centred"):
    if value is None or isinstance(value, SensorNoise):
        return value
    try:
        rate, scale = value
    except (TypeError, ValueError):
        raise ValueError(f"sensor_noise must be (rate, scale) or None, got {value!r}") from None
    return SensorNoise(rate=rate, scale=scale, count=count)


def _execution(value):
    if value is None or isinstance(value, ExecutionNoise):
        return value
    return ExecutionNoise(v=value)


@dataclasses.dataclass(frozen=True)
class EpisodeArrays:
    """One episode's per-step arrays, rows t = 0..T, drawn or computed when the episode starts.

    ``theta`` and ``theta_dot`` are the episode's recording: the task fills row t after step t
    (or an external loop does, then calls :meth:`Reach.record_external_steps`). The rest is
    fixed for the episode. Read these; do not rebind or resize them.
    """

    target: np.ndarray  # (T+1, M) rad: the phased target θ_T(t) (eq. 13)
    target_velocity: np.ndarray  # (T+1, M) rad/s: the precise velocity at the target's sample, 0 at the end
    theta: np.ndarray  # (T+1, M) rad: true joint angles θ_R (filled as the episode runs)
    theta_dot: np.ndarray  # (T+1, M) rad/s: true joint velocities
    band_low: np.ndarray  # (T+1, M) rad: the learner's error is clip(θ_R, band_low, band_high) − θ_R;
    band_high: np.ndarray  # both are ``target`` itself by default, the band between θ and θ_T for "region"
    sensor: np.ndarray | None  # (T+1, 2M): sensor noise on (θ, θ̇) (eq. 28-29), None when off
    execution: np.ndarray | None  # (T, N): the unit normal draws of execution noise (eq. 30), None when off


class Reach(base.Task):
    """Point-to-point reach from ``start`` to ``goal`` (rad) with phased targets; see the module doc."""

    def __init__(self, *, start, goal, timestep, evaluation, directions, settings: TaskConfig, random, tables=None):
        """``start`` and ``goal`` in rad, ``timestep`` in s, ``evaluation`` an :class:`Evaluation`,
        ``directions`` the model's (N, M) :func:`~ptl_mj.suite.evaluation.muscle_directions`,
        ``tables`` the model's :func:`~ptl_mj.suite.evaluation.direction_tables` (needed unless
        ``settings.directions`` is ``"fixed"``),
        ``settings`` the task's :class:`~ptl_mj.suite.task_config.TaskConfig` (its duration, phase and
        noise fields and the readings are read here, as :func:`ptl_mj.suite.ptl_arm.reach_stable`
        describes them), ``random`` a seed or ``RandomState`` for the noise.

        The open readings (docs/method.md#readings), the literal one the default:

        - ``staircase``: eq. 13's held sample, ``"ceil"`` θ(⌈t/d⌉·d) or ``"floor"`` θ(⌊t/d⌋·d)
          (:func:`ptl_mj.suite.phased.target_indices`).
        - ``progress_error``: ē_R of the progress test (eq. 15-16) against the phased target
          (``"target"``) or against the precise trajectory (``"precise"``: "when the motion accuracy
          achieves the average allowed error range", §3.1.1).
        - ``error_signal``: the error the reward evaluates (Algorithm 1 line 10): θ_T − θ_R
          (``"target"``), or ``"region"``: zero while θ_R lies between θ(t) and θ_T(t), else the signed
          distance to that band ("ē_T can be considered as the width of the equivalent error region";
          "when target motion is considered as a region, fluctuations are tolerated", §3.1.1, §3.2.1).
          Per joint, e = clip(θ_R, min(θ, θ_T), max(θ, θ_T)) − θ_R; the velocity term κ(θ̇_T − θ̇_R) is
          kept. Needs phased targets (with d = 1 the band is the line θ_T = θ).
        - ``sensor_count``: ``"centred"`` or ``"raw"`` Poisson count (:class:`ptl_mj.suite.noise.SensorNoise`).
        """
        duration, phased, initial_d, phase_rule = (settings.duration, settings.phased, settings.initial_d,
                                                   settings.phase_rule)
        sensor_noise, execution_noise = settings.sensor_noise, settings.execution_noise
        staircase, progress_error = settings.staircase, settings.progress_error
        error_signal, sensor_count = settings.error_signal, settings.sensor_count
        for key, value in (("staircase", staircase), ("progress_error", progress_error),
                           ("error_signal", error_signal), ("sensor_count", sensor_count)):
            if value not in READINGS[key]:
                raise TaskArgumentError(key, f"{key} must be one of {', '.join(map(repr, READINGS[key]))}, "
                                             f"got {value!r}")
        if settings.directions not in DIRECTIONS:
            raise TaskArgumentError("directions", f"directions must be one of {', '.join(map(repr, DIRECTIONS))}, "
                                                  f"got {settings.directions!r}")
        if settings.directions != DIRECTIONS[0] and tables is None:
            raise TaskArgumentError("directions", f"directions={settings.directions!r} needs the model's tables")
        self.direction_kind = DIRECTIONS.index(settings.directions)
        self.direction_tables = tables
        if error_signal == "region" and not phased:
            raise TaskArgumentError("error_signal", "error_signal='region' needs phased targets (phased=True): "
                                    "with d = 1 the region between θ and θ_T is empty")
        self.readings = {"staircase": staircase, "progress_error": progress_error,
                         "error_signal": error_signal, "sensor_count": sensor_count}
        self.steps = _argument("duration", episode_steps, duration, timestep)
        self.timestep = float(timestep)
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        self.evaluation = evaluation
        self.directions = np.array(directions, float)
        self.muscles, self.joints = self.directions.shape
        self._posture_directions = np.zeros_like(self.directions)
        if self.start.shape != (self.joints,) or self.goal.shape != (self.joints,):
            raise ValueError(f"start and goal need {self.joints} joint angles, got {self.start.shape}, "
                             f"{self.goal.shape}")
        self._hand_precise = None
        self.sensor_noise = _argument("sensor_noise", _sensor, sensor_noise, sensor_count)
        self.execution_noise = _argument("execution_noise", _execution, execution_noise)
        rule = _argument("phase_rule", _phase_rule, phase_rule)
        self.precise = precise_trajectory(self.start, self.goal, self.steps)
        self.schedule = _argument("initial_d", PhaseSchedule, self.precise, initial_d=initial_d, rule=rule,
                                  phased=phased, staircase=staircase)
        self._velocity = (self.goal - self.start) / duration
        self._metrics = None
        _argument("random", super().__init__, random=random)

    # -- the schedule
    @property
    def d(self) -> int:
        """The current forgetting factor d (steps)."""
        return self.schedule.d

    def episode_metrics(self) -> dict:
        """Metrics of the last completed episode (d is the value it ran with; ``next_d`` after eq. 17)."""
        if self._metrics is None:
            raise RuntimeError("no episode has been completed yet: step the environment T times first")
        return dict(self._metrics)

    def trajectories(self) -> dict:
        """The current (or last) episode's θ(t), θ_T(t), θ_R(t) for t = 0..T, rad (copies)."""
        return {"precise": self.precise.copy(), "target": self._target.copy(),
                "actual": self._theta.copy(), "t": np.arange(self.steps + 1) * self.timestep}

    # -- dm_control Task API
    def action_spec(self, physics):
        return specs.BoundedArray((self.muscles,), np.float64, 0.0, 1.0, name="excitation")

    def observation_spec(self, physics):
        return collections.OrderedDict((name, specs.Array((size,), np.float64, name=name))
                                       for name, size in observation_sizes(self.muscles, self.joints))

    def reward_spec(self):
        e = self.evaluation
        return specs.BoundedArray((self.muscles, 2), np.float64, e.minimum, e.maximum, name="evaluation")

    def initialize_episode(self, physics):
        physics.set_excitation(np.zeros(self.muscles))
        physics.set_joint_angles(self.start)
        physics.equilibrate_muscles()
        self._t = 0
        idx = self.schedule.indices()
        self._target = self.precise[idx]
        self._target_velocity = np.where((idx < self.steps)[:, None], self._velocity, 0.0)
        self._target_changed = np.r_[True, idx[1:] != idx[:-1]]
        self._theta = np.empty((self.steps + 1, self.joints))
        self._theta_dot = np.empty((self.steps + 1, self.joints))
        self._excitation = np.zeros(self.muscles)
        self._sensor = (self.sensor_noise.draw(self.random, (self.steps + 1, 2 * self.joints))
                        if self.sensor_noise else None)
        self._execution = (self.execution_noise.draw(self.random, (self.steps, self.muscles))
                           if self.execution_noise else None)
        if self.readings["error_signal"] == "region":
            low, high = np.minimum(self.precise, self._target), np.maximum(self.precise, self._target)
        else:
            low = high = self._target
        self._episode = EpisodeArrays(self._target, self._target_velocity, self._theta, self._theta_dot,
                                      low, high, self._sensor, self._execution)
        self._record(physics)

    def before_step(self, action, physics):
        u = np.asarray(action)
        if u.dtype.kind not in "biuf":
            raise ValueError(f"action must be {self.muscles} real excitations, got {u.dtype} values: {action!r}")
        u = u.astype(np.float64)
        if u.shape != (self.muscles,):
            raise ValueError(f"action needs {self.muscles} excitations (one per muscle), got shape {u.shape}")
        if np.isnan(u).any():
            raise ValueError(f"action contains NaN: {u.tolist()}")
        u = np.clip(u, 0.0, 1.0)
        if self._execution is not None:
            u = self.execution_noise.apply(u, physics.tendon_forces(), self._execution[self._t])
        self._excitation = u
        physics.set_excitation(u)

    def after_step(self, physics):
        self._t += 1
        self._record(physics)
        if self._t == self.steps:
            self._finish_episode(physics)

    def observed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the agent sees now: (joint angles, joint velocities, with sensor noise when enabled;
        phased target, target velocity) as fresh arrays: the observation's first four entries."""
        t = self._t
        angles, velocities = self._theta[t].copy(), self._theta_dot[t].copy()
        if self._sensor is not None:
            angles += self._sensor[t, :self.joints]
            velocities += self._sensor[t, self.joints:]
        return angles, velocities, self._target[t].copy(), self._target_velocity[t].copy()

    @property
    def step_count(self) -> int:
        """Control steps taken in the current episode (t)."""
        return self._t

    @property
    def episode(self) -> EpisodeArrays:
        """The current episode's arrays (:class:`EpisodeArrays`); set by ``initialize_episode``."""
        return self._episode

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(θ, θ̇) now, noise-free (rad, rad/s), as fresh arrays: what the reward is computed from."""
        return self._theta[self._t].copy(), self._theta_dot[self._t].copy()

    def target_now(self) -> tuple[np.ndarray, np.ndarray]:
        """(θ_T, θ̇_T) now (rad, rad/s), as fresh arrays: the phased target and its velocity."""
        return self._target[self._t].copy(), self._target_velocity[self._t].copy()

    def record_external_steps(self, physics, step: int) -> None:
        """Take ``step`` steps of this episode as done by an external loop (the compiled episode of
        :mod:`ptl_mj.learn.episode`) that filled :attr:`episode`'s ``theta``/``theta_dot`` rows 1..step
        exactly as :meth:`after_step` would; at step T the episode ends as after the last ``env.step``
        (metrics, eq. 16-17)."""
        if not 0 <= step <= self.steps:
            raise ValueError(f"step must lie in [0, T = {self.steps}], got {step}")
        self._t = int(step)
        if self._t == self.steps:
            self._finish_episode(physics)

    def record_excitation(self, u) -> None:
        """Take ``u`` (N,) as the excitation an external loop applied in the last step (after
        execution noise): the observation's ``excitation``."""
        self._excitation = np.array(u, dtype=np.float64)

    def get_observation(self, physics):
        angles, velocities, target, target_velocity = self.observed()
        obs = collections.OrderedDict()
        obs["joint_angles"] = angles
        obs["joint_velocities"] = velocities
        obs["target"] = target
        obs["target_velocity"] = target_velocity
        obs["error"] = target - angles
        obs["activation"] = physics.activations()
        obs["excitation"] = self._excitation.copy()
        obs["tendon_force"] = physics.tendon_forces()
        return obs

    def get_reward(self, physics):
        t = self._t
        ep, theta = self._episode, self._theta[t]
        directions = self.directions
        if self.direction_kind:  # the current posture's (evaluation.DIRECTIONS), as the compiled step
            posture_directions(self.direction_kind, physics.data.ptr.ten_J, self.direction_tables,
                               self._posture_directions)
            directions = self._posture_directions
        return self.evaluation.rewards(np.minimum(np.maximum(theta, ep.band_low[t]), ep.band_high[t]) - theta,
                                       self._target_velocity[t] - self._theta_dot[t], directions)

    def get_termination(self, physics):
        return 1.0 if self._t >= self.steps else None

    # -- bookkeeping
    def _record(self, physics):
        t = self._t
        self._theta[t] = physics.joint_angles()
        self._theta_dot[t] = physics.joint_velocities()
        if self._target_changed[t]:
            physics.show_target(self._target[t])

    def _finish_episode(self, physics):
        d = self.d
        allowed = self.schedule.allowed_error()
        reference = self.precise if self.readings["progress_error"] == "precise" else self._target
        actual = mean_error(reference, self._theta)
        if self._hand_precise is None:  # the precise trajectory is the task's: its hand path once
            self._hand_precise = physics.hand_at(self.precise)
        hand_precise, hand_actual = self._hand_precise, physics.hand_at(self._theta)
        hand_error = np.linalg.norm(hand_precise - hand_actual, axis=-1)
        next_d = self.schedule.update(actual)
        self._metrics = {
            "d": d,
            "allowed_error": allowed,
            "actual_error": actual,
            "mean_joint_error_rad": mean_error(self.precise, self._theta),
            "mean_hand_error_cm": float(hand_error[1:].mean() * 100),
            "final_hand_error_cm": float(hand_error[-1] * 100),
            "next_d": next_d,
        }
