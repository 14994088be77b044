"""The reaches of :mod:`ptl_mj.suite` as Gymnasium environments: a thin wrapper over it, for any
model (``model=``: the paper arm ``"arm"``, ``"arm26"``, or the path of an MJCF file).

Why a wrapper of ours and not shimmy's ``DmControlCompatibilityV0``: shimmy registers only its
own list of dm_control ids, returns the task's (4, 2) evaluation as the reward (Gymnasium wants
a scalar), keeps the observation a dict and the actions in the task's [0, 1], so it would need
three wrappers of ours on top of it anyway; one class over ``ptl_mj.suite.load`` is less code,
one dependency fewer, and reads the task's noise-free state through its public accessors.
"""

from __future__ import annotations

import atexit
import inspect
import math
import weakref
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ptl_mj import suite
from ptl_mj.suite import kinematics, ptl_arm
from ptl_mj.suite.ptl_arm import TaskArgumentError

REWARDS = ("tracking", "hand", "evaluation")
_BOUNDS = {"activation": (0.0, 1.0), "excitation": (0.0, 1.0), "tendon_force": (0.0, np.inf)}  # others: ±inf


def observation_layout(muscles: int, joints: int) -> tuple[tuple[str, int, float, float], ...]:
    """(key of the dm_control observation, size, low, high) for N ``muscles`` and M ``joints``: the
    flat Box in this order."""
    return tuple((key, size, *_BOUNDS.get(key, (-np.inf, np.inf)))
                 for key, size in ptl_arm.observation_sizes(muscles, joints))


def observation_slices(muscles: int, joints: int) -> dict[str, slice]:
    """key -> slice of the flat observation for N ``muscles`` and M ``joints``."""
    out, start = {}, 0
    for key, size, _, _ in observation_layout(muscles, joints):
        out[key] = slice(start, start + size)
        start += size
    return out


_RENDERING = weakref.WeakSet()  # environments holding a GL renderer, closed at exit (see _close_renderers)


class UnknownKeywordError(TaskArgumentError, TypeError):
    """A keyword neither :class:`ReachEnv` nor its task takes: a :class:`TaskArgumentError` (with
    ``.keyword``) that is also the ``TypeError`` Python raises for an unexpected keyword.
    (``gymnasium.make`` re-raises a ``TypeError`` as ``type(err)(message)``: one argument works too.)"""

    def __init__(self, keyword: str, message: str | None = None):
        if message is None:  # re-raised with the message alone: its first word is the keyword
            keyword, message = keyword.partition(":")[0], keyword
        super().__init__(keyword, message)


_MAX_PIXELS = 16384  # render()'s width and height at most


def check_keywords(task: str = "reach_stable", model: str = "arm", **keywords: Any) -> None:
    """Type and range checks of :class:`ReachEnv`'s own keywords, and the names of the task's:
    a :class:`~ptl_mj.suite.ptl_arm.TaskArgumentError` (a ``ValueError``, with ``.keyword``) naming
    the first keyword that cannot be used. A bool keyword takes only ``True`` or ``False``; the
    task checks its own values when it is built."""
    if not isinstance(task, str) or task not in ptl_arm.SUITE:
        raise TaskArgumentError("task", f"task must be one of {', '.join(map(repr, ptl_arm.SUITE))}, got {task!r}")
    if not isinstance(model, str) or not (model in suite.MODEL_DOMAINS or model.endswith(".xml")):
        raise TaskArgumentError("model", f"model must be one of {', '.join(map(repr, suite.MODEL_DOMAINS))} or "
                                         f"the path of an MJCF file (.xml), got {model!r}")
    own = {"reward": "tracking", "symmetric_actions": False, "render_mode": None, "width": 640, "height": 480,
           "camera": "side", "model": "arm"}
    factories = suite.task_module(suite.domain_of(model)[0]).SUITE
    allowed = set(inspect.signature(factories[task]).parameters) - {"model"}
    for key, value in keywords.items():
        if key not in own and key not in allowed:
            raise UnknownKeywordError(key, f"{key}: unknown keyword {key!r} of {task}; valid: "
                                           f"{', '.join(list(own) + sorted(allowed))}")
    values = {**own, **keywords}
    if not isinstance(values["reward"], str) or values["reward"] not in REWARDS:
        raise TaskArgumentError("reward", f"reward must be one of {', '.join(map(repr, REWARDS))}, "
                                          f"got {values['reward']!r}")
    for key in ("symmetric_actions", "phased"):
        if key in values and not isinstance(values[key], (bool, np.bool_)):
            raise TaskArgumentError(key, f"{key} must be True or False, got {values[key]!r}")
    if values["render_mode"] is not None and values["render_mode"] not in ReachEnv.metadata["render_modes"]:
        raise TaskArgumentError("render_mode", f"render_mode must be None or 'rgb_array', got {values['render_mode']!r}")
    for key in ("width", "height"):
        v = values[key]
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not 1 <= v <= _MAX_PIXELS:
            raise TaskArgumentError(key, f"{key} must be an integer in [1, {_MAX_PIXELS}], got {v!r}")
    if not isinstance(values["camera"], str):
        raise TaskArgumentError("camera", f"camera must be a camera's name, got {values['camera']!r}")


class ReachEnv(gymnasium.Env):
    r"""## Description

    A two-joint arm driven by four Thelen muscles reaches from a start posture to a goal along
    a constant-velocity joint trajectory in T = duration / 1 ms steps (docs/method.md#task), tracking the
    task's phased target θ_T(t) (eq. 13), whose phase d the task updates after every episode
    (eq. 16-17). Ids: ``ptl_mj/ReachStable-v0`` (start hanging at rest, θ = (0, 0)) and
    ``ptl_mj/ReachUnstable-v0`` (start θ = (1.0, 0.2) rad, where gravity pulls the arm down).

    The same for OpenSim's Arm26 (``model="arm26"``; ids ``ptl_mj/Arm26ReachStable-v0`` and
    ``ptl_mj/Arm26ReachUnstable-v0``: six muscles, :mod:`ptl_mj.suite.arm26`) and any Thelen-muscle
    MJCF (``model="path/to/arm.xml"``, :mod:`ptl_mj.suite.model_arm`): N muscles and M joints read
    from the model. The tables below are the paper arm's (N = 4, M = 2); for another model the
    action is (N,), the observation has the same entries with M or N values each
    (:attr:`observation_slices`), ``evaluation`` is (N, 2) and the hand is (x, y, z).

    ## Action Space

    ``Box(0, 1, (4,), float32)``: muscle excitations u; ``Box(-1, 1, (4,), float32)`` with
    ``symmetric_actions=True``, mapped to u = (a + 1) / 2. Values outside are clipped; NaN raises.

    | Num | Action                                  | Min | Max | Unit |
    |-----|-----------------------------------------|-----|-----|------|
    | 0   | excitation of the shoulder flexor       | 0   | 1   | 1    |
    | 1   | excitation of the shoulder extensor     | 0   | 1   | 1    |
    | 2   | excitation of the elbow flexor          | 0   | 1   | 1    |
    | 3   | excitation of the elbow extensor        | 0   | 1   | 1    |

    Execution noise (eq. 30) is added to u inside the task when ``execution_noise`` is on.

    ## Observation Space

    ``Box(low, high, (22,), float64)``, the task's observation (``ptl_mj.suite.ptl_arm``) flattened
    in this order (:attr:`ReachEnv.observation_slices` names the slices). Angles and velocities carry sensor
    noise (eq. 28-29) when ``sensor_noise`` is on; the reward never does.

    | Num   | Observation                                        | Min  | Max | Unit  |
    |-------|----------------------------------------------------|------|-----|-------|
    | 0-1   | joint angles θ1 (shoulder), θ2 (elbow)             | -Inf | Inf | rad   |
    | 2-3   | joint velocities θ̇1, θ̇2                            | -Inf | Inf | rad/s |
    | 4-5   | phased target θ_T(t) (eq. 13)                      | -Inf | Inf | rad   |
    | 6-7   | target velocity θ̇_T (0 once the target is the end) | -Inf | Inf | rad/s |
    | 8-9   | error θ_T − θ (of the observed angles)             | -Inf | Inf | rad   |
    | 10-13 | muscle activations ā (muscle order of the actions) | 0    | 1   | 1     |
    | 14-17 | excitation applied in the last step (after noise)  | 0    | 1   | 1     |
    | 18-21 | tendon forces F^T                                  | 0    | Inf | N     |

    ## Rewards

    After each step t = 1..T, from the true (noise-free) state θ_R(t), θ̇_R(t) against the current
    phased target θ_T(t), θ̇_T(t); ``reward=`` picks one:

    - ``"tracking"`` (default): r = −‖θ_T(t) − θ_R(t)‖₂ in rad. Its episode mean is −ē_R, the
      task's ``actual_error`` (eq. 15), so the return is −T·ē_R.
    - ``"hand"``: r = −‖h(θ_T(t)) − h(θ_R(t))‖₂ in m, h the hand position (x, z) of a posture.
    - ``"evaluation"``: r = −Σ_i Σ_j E_{i,j}(t), minus the sum of the paper's eight evaluations
      (eq. 20-21: E(e) = p·exp(m·min(|e|, e0)²) + k of e = (θ_T − θ_R) + κ·(θ̇_T − θ̇_R); per muscle
      the action that removes the error scores E(e), the other E(0)), in [−8·E_max, −8·(p + k)].
      The paper's evaluations rate the two actions of each muscle, not the state: their sum is
      Σ_i (E(e_j(i)) + E(0)), which grows with the error whatever the agent did, so as one scalar
      it is a cost and enters with a minus sign.

    ``info`` holds every part at every step: ``tracking_error`` (rad, ‖θ_T − θ_R‖), ``hand_error``
    (m, ‖h(θ_T) − h(θ_R)‖), ``evaluation`` ((4, 2), E_{i,j}) and ``d`` (the episode's phase; at its
    last step the next episode's, after eq. 16-17). At the last step also ``episode_metrics``: the
    task's ``episode_metrics()`` (ē_T, ē_R, hand errors against the precise trajectory, ``next_d``)
    plus ``mean_excitation`` (the mean of the clipped actions u over steps and muscles).

    ## Starting State

    At rest at the task's start posture with the muscles at the equilibrium of zero excitation,
    every episode the same; only the sensor and execution noise are drawn (from the task's
    random state, reseeded by ``reset(seed=...)``).

    ## Episode End

    Never terminates. Truncates after T = duration / 1 ms steps (``truncated=True``); the phase
    schedule then updates d (eq. 16-17) for the next episode. Step again only after ``reset()``.
    ``reset()`` in the middle of an episode abandons it without updating d.

    ## Arguments

    ``gymnasium.make("ptl_mj/ReachStable-v0", duration=2.0, phased=False, reward="hand")``:

    | Parameter           | Type  | Default      | Description                                          |
    |---------------------|-------|--------------|------------------------------------------------------|
    | `reward`            | str   | `"tracking"` | one of ``"tracking"``, ``"hand"``, ``"evaluation"``  |
    | `symmetric_actions` | bool  | `False`      | actions in [−1, 1] instead of [0, 1]                 |
    | `render_mode`       | str   | `None`       | ``"rgb_array"``: ``render()`` returns H × W × 3 uint8|
    | `width`, `height`   | int   | 640, 480     | ``render()``'s picture in pixels                     |
    | `camera`            | str   | `"side"`     | a camera of ``models/arm.xml`` (``"side"``, ``"wide"``) |
    | `model`             | str   | `"arm"`      | ``"arm"``, ``"arm26"`` or the path of an MJCF file    |
    | any task keyword    |       | the task's   | passed to the task unchanged: ``goal``, ``goal_joint_angles``, ``duration``, ``phased``, ``initial_d``, ``phase_rule``, ``sensor_noise``, ``execution_noise``, ``p``, ``m``, ``k``, ``e0``, ``kappa``, ``random`` (see ``help(ptl_mj.suite.ptl_arm.reach_stable)``) |

    The task's phase d persists across episodes: it is the curriculum. ``reset(seed=s)`` reseeds
    the noise only; a fresh environment made with the same arguments and reset with the same
    seeds gives the same episodes bit for bit for the same actions.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str = "reach_stable", reward: str = "tracking", symmetric_actions: bool = False,
                 render_mode: str | None = None, width: int = 640, height: int = 480, camera: str = "side",
                 model: str = "arm", **task_kwargs: Any):
        check_keywords(task, model=model, reward=reward, symmetric_actions=symmetric_actions,
                       render_mode=render_mode, width=width, height=height, camera=camera, **task_kwargs)
        self.task_name, self.reward_name, self.model = task, reward, model
        self.symmetric_actions = symmetric_actions
        self.render_mode = render_mode
        self._render_size, self._camera = (height, width), camera
        self._view = None
        try:
            self._env = suite.load(suite.domain_of(model)[0], task, task_kwargs=task_kwargs)
        except TypeError as err:  # keywords that cannot go together (goal and goal_joint_angles)
            named = tuple(k for k in task_kwargs if k in str(err)) or tuple(task_kwargs) or ("task",)
            raise TaskArgumentError(named, str(err)) from None
        self.task, self.physics = self._env.task, self._env.physics
        n = self.task.muscles
        two_link = getattr(self.physics, "kinematics", None)
        self._two_link = two_link if isinstance(two_link, kinematics.TwoLink) else None
        self._links = (two_link.l1, two_link.l2) if self._two_link else None  # the paper arm's, else None
        layout = observation_layout(n, self.task.joints)
        self.observation_slices = observation_slices(n, self.task.joints)
        low = 0.0 if not self.symmetric_actions else -1.0
        self.action_space = spaces.Box(low, 1.0, (n,), np.float32)
        self.observation_space = spaces.Box(
            np.concatenate([np.full(size, lo) for _, size, lo, _ in layout]),
            np.concatenate([np.full(size, hi) for _, size, _, hi in layout]), dtype=np.float64)
        self._needs_reset = True
        self._actions = np.zeros((self.task.steps, n))  # the episode's excitations u before clipping
        self._activation = np.zeros(n)

    # -- Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.task.random.seed(seed)  # the task's noise draws (RandomState.seed reseeds in place)
        obs = self._env.reset().observation
        self._needs_reset = False
        self._activation = obs["activation"]
        return np.concatenate(tuple(obs.values())), {"d": self.task.d}

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("the episode has ended (or not begun): call reset() before step()")
        u = np.asarray(action, dtype=np.float64)
        if self.symmetric_actions:
            u = (u + 1.0) * 0.5
        ts = self._env.step(u)  # checks the shape and NaN, clips to [0, 1]
        self._actions[self.task.step_count - 1] = u
        obs = ts.observation
        self._activation = obs["activation"]
        episode, t = self.task.episode, self.task.step_count
        x, y = episode.target[t].tolist(), episode.theta[t].tolist()
        tracking = math.hypot(*(a - b for a, b in zip(x, y)))
        hand = self._hand_distance(*x, *y) if self._two_link else \
            float(np.linalg.norm(self.physics.hand_at(episode.target[t]) - self.physics.hand_at(episode.theta[t])))
        info = {"tracking_error": tracking, "hand_error": hand, "evaluation": ts.reward, "d": self.task.schedule.d}
        if self.reward_name == "tracking":
            reward = -tracking
        elif self.reward_name == "hand":
            reward = -hand
        else:
            reward = -float(ts.reward.sum())
        truncated = ts.last()
        if truncated:
            self._needs_reset = True
            metrics = self._episode_metrics()
            info["episode_metrics"] = metrics
            info["d"] = metrics["next_d"]
        return np.concatenate(tuple(obs.values())), reward, False, truncated, info

    def render(self):
        """The arm now (H × W × 3 uint8): its posture, the target posture as a ghost arm, tendons
        coloured by activation, the precise hand path and the hand's trail (:class:`ptl_mj.viz.scene.ArmView`)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self._view is None:
            from ptl_mj.viz import gl, presets

            gl.require_gl()
            from ptl_mj.viz.scene import ArmView

            h, w = self._render_size
            self._view = ArmView(presets.from_dict({"camera": self._camera, "width": w, "height": h},
                                                   name="gym"), h, w, model=self.model)
            _RENDERING.add(self)
        episode, t = self.task.episode, self.task.step_count
        return self._view.draw(episode.theta[t], episode.target[t], self._activation,
                               path=self.physics.hand_at(self.task.precise),
                               trail=self.physics.hand_at(episode.theta[:t + 1]))

    def close(self):
        """Free the physics and the renderer (idempotent)."""
        if self._view is not None:
            self._view.close()
            self._view = None
        if getattr(self, "physics", None) is not None:
            self.physics.free()
            self.physics = None

    # -- the curriculum
    @property
    def d(self) -> int:
        """The task's current phase (forgetting factor d, steps)."""
        return self.task.d

    def set_phase(self, d: int) -> None:
        """Set the phase d (1 ≤ d ≤ T) for the next episode, e.g. when resuming a run."""
        if not self.task.schedule.phased and d != 1:
            raise ValueError(f"this task has phased=False: d stays 1, got {d}")
        if int(d) != d or not 1 <= d <= self.task.steps:
            raise ValueError(f"d must be an integer in [1, T = {self.task.steps}], got {d!r}")
        self.task.schedule.d = int(d)

    # -- for an external loop that steps this env's physics and task (ptl_mj.gym.vec)
    @property
    def link_lengths(self) -> tuple[float, float] | None:
        """The paper arm's link lengths (l1, l2) in m (its hand distance); None for another model."""
        return self._links

    @property
    def needs_reset(self) -> bool:
        """Whether the episode has ended (or not begun): :meth:`step` raises until :meth:`reset`."""
        return self._needs_reset

    @property
    def episode_actions(self) -> np.ndarray:
        """The episode's actions before clipping (T, N), row t those of step t + 1: the array
        itself, for an external loop to fill (``mean_excitation`` is read from it)."""
        return self._actions

    def use_physics(self, physics) -> None:
        """Free this env's physics and step ``physics`` instead (e.g. ``other.physics.copy(share_model=True)``)."""
        self.physics.free()
        self._env.use_physics(physics)
        self.physics = physics

    def sync_from_batch(self, step: int, observation: np.ndarray, ended: bool) -> None:
        """Catch up with an external loop that took ``step`` steps of this episode (filling the task's
        :attr:`~ptl_mj.suite.ptl_arm.Reach.episode` and :attr:`episode_actions`): ``observation`` the
        last flat one, ``ended`` whether the episode is over. At T, :meth:`end_batch_episode` ends it."""
        task = self.task
        if task.step_count != step and step < task.steps:
            task.record_external_steps(self.physics, step)
        self._activation = observation[self.observation_slices["activation"]].copy()
        task.record_excitation(observation[self.observation_slices["excitation"]])
        self._needs_reset = bool(ended)
        self.physics.show_target(task.episode.target[task.step_count])

    def end_batch_episode(self, completed: bool = True) -> dict | None:
        """End the episode an external loop stepped: ``completed`` (all T steps) records it (metrics,
        d by eq. 16-17) and returns ``info["episode_metrics"]`` as :meth:`step` does; otherwise (a
        fault) abandons it, d unchanged. Either way :meth:`reset` comes next."""
        if completed:
            self.task.record_external_steps(self.physics, self.task.steps)
        self._needs_reset = True
        return self._episode_metrics() if completed else None

    def _episode_metrics(self) -> dict:
        metrics = self.task.episode_metrics()
        metrics["mean_excitation"] = float(self._actions.clip(0.0, 1.0).mean())
        return metrics

    def _hand_distance(self, a1, a2, b1, b2) -> float:
        """The paper arm's ‖h(a) − h(b)‖ in m for postures a, b (rad):
        :meth:`ptl_mj.suite.kinematics.TwoLink.distance` (a tested twin of ``hand_at``; the array
        version costs a third of an ``env.step``)."""
        return self._two_link.distance(a1, a2, b1, b2)


@atexit.register
def _close_renderers() -> None:
    """Close renderers left open, while the GL library is still loaded: otherwise MuJoCo's
    ``Renderer.__del__`` runs during interpreter shutdown and prints a traceback."""
    for env in list(_RENDERING):
        env.close()
