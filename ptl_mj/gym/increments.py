"""Discrete excitation increments: the action set of a conventional Q-network over the reaches.

The paper's Q-network (docs/method.md#qnet) chooses, for each of the N muscles, to raise or lower
its excitation by a fixed step. A conventional DQN (Mnih et al. 2015) has one discrete action per
joint choice, so action ``a`` in ``Discrete(2**N)`` raises muscle i's excitation by ``increment``
when bit i of ``a`` is set and lowers it otherwise — the same choices, one Q value per
combination. The excitation is an integrator: u ← clip(u + increment · s(a), 0, 1), from the
excitation the episode starts with. What the agent commands is part of its state, so the
observation gains the commanded excitation ``u`` (N values after the environment's own
observation; the environment's ``excitation`` entry is what the muscles received, execution
noise included).

:class:`ExcitationIncrements` wraps one :class:`~ptl_mj.gym.env.ReachEnv` (Gymnasium),
:class:`VecExcitationIncrements` an SB3 ``VecEnv`` of them (the batched
:class:`~ptl_mj.gym.sb3.ReachSB3VecEnv`); both step through :class:`Increments`.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper


def increment_signs(muscles: int) -> np.ndarray:
    """(2**N, N) of ±1: row a raises muscle i (+1) where bit i of a is set, lowers it (−1) elsewhere."""
    if muscles < 1:
        raise ValueError(f"muscles must be >= 1, got {muscles}")
    bits = (np.arange(2**muscles)[:, None] >> np.arange(muscles)[None, :]) & 1
    return (2 * bits - 1).astype(np.float64)


class Increments:
    """The commanded excitations of ``rows`` agents of N ``muscles``, moved by ``increment`` per action."""

    def __init__(self, muscles: int, increment: float, rows: int = 1):
        if not 0 < increment <= 1:
            raise ValueError(f"increment must lie in (0, 1], got {increment!r}")
        self.signs = increment_signs(muscles)
        self.increment = float(increment)
        self.u = np.zeros((rows, muscles))

    def step(self, actions) -> np.ndarray:
        """Apply one action per row (integers in [0, 2**N)); the new commanded excitations (rows, N)."""
        a = np.asarray(actions).reshape(-1)
        if a.shape != (len(self.u),) or a.dtype.kind not in "iu" or (a < 0).any() or (a >= len(self.signs)).any():
            raise ValueError(f"actions must be {len(self.u)} integer(s) in [0, {len(self.signs)}), got {actions!r}")
        self.u = np.clip(self.u + self.increment * self.signs[a], 0.0, 1.0)
        return self.u.copy()


def _to_action(u: np.ndarray, space: spaces.Box) -> np.ndarray:
    """Excitations in [0, 1] as the environment's action (its Box is [0, 1] or [−1, 1])."""
    return (space.low + u * (space.high - space.low)).astype(space.dtype)


def _observation_space(space: spaces.Box, muscles: int) -> spaces.Box:
    low = np.concatenate([space.low, np.zeros(muscles)]).astype(space.dtype)
    high = np.concatenate([space.high, np.ones(muscles)]).astype(space.dtype)
    return spaces.Box(low, high, dtype=space.dtype)


class ExcitationIncrements(gymnasium.Wrapper):
    """A reach with ``Discrete(2**N)`` actions and the commanded excitations appended to the
    observation; every step moves each muscle's excitation by ± ``increment``."""

    def __init__(self, env: gymnasium.Env, increment: float):
        super().__init__(env)
        self.muscles = int(env.action_space.shape[0])
        self._excitation = env.unwrapped.observation_slices["excitation"]
        self.increments = Increments(self.muscles, increment)
        self.action_space = spaces.Discrete(2**self.muscles)
        self.observation_space = _observation_space(env.observation_space, self.muscles)

    def observe(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.increments.u[0]])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.increments.u[0] = obs[self._excitation]
        return self.observe(obs), info

    def action(self, action) -> np.ndarray:
        """The environment's action for the discrete ``action`` (moves the commanded excitations)."""
        return _to_action(self.increments.step([action])[0], self.env.action_space)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        return self.observe(obs), reward, terminated, truncated, info


class VecExcitationIncrements(VecEnvWrapper):
    """:class:`ExcitationIncrements` for an SB3 ``VecEnv`` of reaches: a finished env's commanded
    excitations restart from its new episode's, and its ``terminal_observation`` carries the
    last commanded ones."""

    def __init__(self, venv, increment: float, excitation: slice):
        muscles = int(venv.action_space.shape[0])
        super().__init__(venv, observation_space=_observation_space(venv.observation_space, muscles),
                         action_space=spaces.Discrete(2**muscles))
        self._excitation = excitation
        self._env_space = venv.action_space
        self.increments = Increments(muscles, increment, rows=venv.num_envs)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.increments.u], axis=1)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.increments.u[:] = obs[:, self._excitation]
        return self._observe(obs)

    def step_async(self, actions) -> None:
        self.venv.step_async(_to_action(self.increments.step(actions), self._env_space))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            info = infos[i]
            if "terminal_observation" in info:
                info["terminal_observation"] = np.concatenate([info["terminal_observation"], self.increments.u[i]])
            self.increments.u[i] = obs[i, self._excitation]
        return self._observe(obs), rewards, dones, infos
