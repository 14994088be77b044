"""Stable-Baselines3's ``VecEnv`` over the batched reaches (:class:`ptl_mj.gym.vec.ReachVectorEnv`).

>>> from stable_baselines3 import PPO
>>> from stable_baselines3.common.vec_env import VecMonitor
>>> from ptl_mj.gym.sb3 import ReachSB3VecEnv
>>> env = VecMonitor(ReachSB3VecEnv("ptl_mj/ReachStable-v0", num_envs=64, duration=2.0))
>>> PPO("MlpPolicy", env, seed=0).learn(100_000)

SB3 resets a finished env in the same ``step_wait`` and hands its last observation over in the
info, so this adapter runs the batch with Gymnasium's ``SAME_STEP`` autoreset and returns, as
SB3's ``DummyVecEnv`` over :class:`~ptl_mj.gym.env.ReachEnv` does: observations (float64),
float32 rewards, ``dones`` = terminated or truncated, and for each finished env an info holding
``terminal_observation``, ``TimeLimit.truncated`` (True at the end of the reach: PPO and SAC then
bootstrap from the last observation) and what ``ReachEnv`` reports at its last step (errors,
``evaluation``, ``d``, ``episode_metrics``, or the ``fault`` that ended it). ``seed(s)`` seeds env i
with s + i at the next ``reset()``, as SB3's own VecEnvs do, so a run through this adapter is
bit for bit the run through ``DummyVecEnv`` of N single envs (tested with PPO).

Infos: with ``infos="final"`` (the default) an env's info is empty except at the end of its
episode, so no Python runs per arm per step; ``infos="all"`` fills every env's info at every
step with ``ReachEnv``'s per-step keys (``tracking_error``, ``hand_error``, ``evaluation``, ``d``),
as ``DummyVecEnv`` does, at a cost per arm. ``VecMonitor`` adds the episode statistics.

Staggered starts: every arm's reach lasts the same number of steps, so arms reset together stay
in lockstep, and a rollout of n steps per arm holds the same n-step window of the reach from every
arm (PPO's update then fits one window at a time). ``stagger=True`` cuts arm i's first episode
short after (N − i) / N of a reach (arm 0's runs whole), as a time limit would: ``dones`` True,
``TimeLimit.truncated`` True, no ``episode_metrics`` (the reach was not finished), the arm reset
unseeded (its noise stream goes on) with its phase d unchanged. From then on the arms' reaches
start i / N of a reach apart, and each is a whole reach of the task. Off by default: with it, sub-env
i is no longer bit for bit the single env with seed s + i (its first reach is cut).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ptl_mj.gym.vec import ReachVectorEnv

INFOS = ("final", "all")


def _task_of(env_id: str) -> tuple[str, dict]:
    """(task, the id's own keywords) of a ``ptl_mj/...`` id, or a task name alone."""
    from ptl_mj.gym import ARM26_IDS, IDS

    if env_id in IDS:
        return IDS[env_id], {}
    if env_id in ARM26_IDS:
        return ARM26_IDS[env_id], {"model": "arm26"}
    if env_id in IDS.values():
        return env_id, {}
    raise ValueError(f"unknown env id {env_id!r}; known: {', '.join([*IDS, *ARM26_IDS])} or a task name")


class ReachSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` batched arms of ``env_id`` (a ``ptl_mj/...`` id or a task
    name); every other keyword goes to :class:`~ptl_mj.gym.vec.ReachVectorEnv` (``num_threads``,
    ``reward``, task keywords, …). ``venv`` is the Gymnasium vector env underneath."""

    def __init__(self, env_id: str = "ptl_mj/ReachStable-v0", num_envs: int = 1, *, infos: str = "final",
                 stagger: bool = False, **kwargs: Any):
        if infos not in INFOS:
            raise ValueError(f"infos must be one of {', '.join(map(repr, INFOS))}, got {infos!r}")
        if "autoreset_mode" in kwargs:
            raise TypeError("autoreset_mode is fixed: SB3 resets a finished env within the same step")
        task, own = _task_of(env_id)
        self.venv = ReachVectorEnv(num_envs, task, autoreset_mode=AutoresetMode.SAME_STEP, **{**own, **kwargs})
        self._all_infos = infos == "all"
        self._actions: np.ndarray | None = None
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        reach = -(-self.venv.get_attr_at([0], "task")[0].steps // self.venv.action_repeat)  # agent steps
        # agent steps after the first reset at which arm i's first reach is cut (0: never)
        self._cuts = np.array([reach * (num_envs - i) // num_envs if stagger and i else 0 for i in range(num_envs)])
        self._agent_steps = 0  # since the first reset
        self._first_reach = np.zeros(num_envs, dtype=bool)  # arm i is still in the reach its cut would end
        self._cutting = False  # a cut is still to come (nothing per step once none is)

    # -- VecEnv API
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options and all(o == self._options[0] for o in self._options) else None
        if options is None and any(self._options):
            raise ValueError("reset options must be the same for every env of a ReachSB3VecEnv")
        obs, info = self.venv.reset(seed=seeds, options=options or None)
        self._agent_steps, self._first_reach = 0, self._cuts > 0
        self._cutting = bool(self._first_reach.any())
        self.reset_infos = [{"d": int(d)} for d in info["d"]]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        if self._all_infos:
            infos = self._step_infos(info)
        else:
            infos = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs = info["final_obs"]
            for i in np.flatnonzero(dones):
                i = int(i)
                infos[i] = dict(self.venv.last_final_infos[i], terminal_observation=final_obs[i],
                                **{"TimeLimit.truncated": bool(truncated[i] and not terminated[i])})
                self.reset_infos[i] = {"d": int(info["d"][i])}
        if self._cutting:
            obs = self._cut(obs, dones, infos)
        return obs, reward.astype(np.float32), dones, infos

    def _cut(self, obs: np.ndarray, dones: np.ndarray, infos: list[dict]) -> np.ndarray:
        """End the first reach of the arms whose cut is due (``stagger``), as a time limit does."""
        self._first_reach &= ~dones
        self._agent_steps += 1
        due = self._first_reach & (self._cuts == self._agent_steps)
        if not due.any():
            self._cutting = bool(self._first_reach.any())
            return obs
        final = obs[due].copy()
        obs, info = self.venv.reset(options={"reset_mask": due})
        for k, i in enumerate(np.flatnonzero(due).tolist()):
            dones[i] = True
            infos[i] = {"terminal_observation": final[k], "TimeLimit.truncated": True, "stagger_cut": True}
            self.reset_infos[i] = {"d": int(info["d"][i])}
        self._first_reach &= ~due
        self._cutting = bool(self._first_reach.any())
        return obs

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self.venv.get_attr_at(self._get_indices(indices), attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        indices = list(self._get_indices(indices))
        self.venv.set_attr_at(indices, attr_name, [value] * len(indices))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self.venv.call_at(self._get_indices(indices), method_name, *method_args, **method_kwargs)

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]  # the sub-envs are bare ReachEnvs

    def get_images(self):
        return list(self.venv.render())

    # -- internals
    def _step_infos(self, info: dict) -> list[dict]:
        """Every env's per-step info, as ``ReachEnv.step`` returns it (infos="all")."""
        out = [{} for _ in range(self.num_envs)]
        if "_tracking_error" in info:
            rows = zip(info["tracking_error"].tolist(), info["hand_error"].tolist(), info["evaluation"],
                       info["d"].tolist(), info["_tracking_error"].tolist())
            for i, (tracking, hand, evaluation, d, present) in enumerate(rows):
                if present:
                    out[i] = {"tracking_error": tracking, "hand_error": hand, "evaluation": evaluation.copy(), "d": d}
        return out
