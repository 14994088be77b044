"""The learner of Algorithm 1: the improved Q-network on a ``ptl_mj.suite`` task, and its policy.

Per step, in Algorithm 1's order: the task applies the excitation (with execution noise,
eq. 30) and steps the arm, measures the true error and evaluates it (eq. 20-21), adds sensor
noise to the state (eq. 28-29); the learner evaluates Q(s'), makes one TD step (eq. 22) and
forms the next excitation by eq. 18 from Q(s'). The task updates the phase d after each
iteration (eq. 16-17).

The episode runs as one compiled loop (:mod:`ptl_mj.learn.episode`) that does what
``dm_control``'s ``Environment.step`` does through the task's ``before_step``/``after_step``/
``get_reward`` — a test holds it step-for-step identical to driving ``env.step`` — at about a
tenth of the cost.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import torch
from dm_control.rl.control import PhysicsError

from ptl_mj import rundir, suite
from ptl_mj.learn import config as configs
from ptl_mj.learn import episode
from ptl_mj.learn.qnet import OnlineUpdate, QNetwork
from ptl_mj.physics import actuation
from ptl_mj.physics.arm import SIMULATION_LOCK
from ptl_mj.suite.rollout import episode_trajectory


def state_scales(cfg: configs.LearnerConfig) -> np.ndarray:
    """Per-input factors (1/scale), each repeated for the model's M joints; 5M inputs when the target
    velocity is one (state.target_velocity_scale > 0), else 4M."""
    s = cfg.state
    scales = [s["angle_scale"], s["velocity_scale"], s["angle_scale"], s["error_scale"]]
    if s["target_velocity_scale"] > 0:
        scales.append(s["target_velocity_scale"])
    return 1.0 / np.repeat(scales, configs.model_shape(cfg.model)[1])


def state_vector(angles, velocities, target, target_velocity, scales) -> np.ndarray:
    """The network's input: (θ, θ̇, θ_T, θ_T − θ[, θ̇_T]) of the observed (noisy) state, normalised."""
    with_velocity = len(scales) == 5 * len(angles)
    parts = (angles, velocities, target, target - angles) + ((target_velocity,) if with_velocity else ())
    return np.concatenate(parts) * scales


class Learner:
    """The Q-network, its compiled online update and the task it trains on."""

    def __init__(self, cfg: configs.LearnerConfig):
        self.cfg = cfg
        self.net = QNetwork(configs.qnet_config(cfg), seed=cfg.seed)
        self.update = OnlineUpdate(self.net)
        self.scales = state_scales(cfg)
        self.env = suite.load(configs.domain(cfg), cfg.task_name, task_kwargs=configs.task_kwargs(cfg))
        self.task, self.physics = self.env.task, self.env.physics
        self.compiled = episode.CompiledEpisode(self.physics, self.task, self.update, self.scales)
        self.episodes = 0  # completed: seeds the conventional network's exploration (plain data to checkpoint)

    def close(self):
        self.physics.free()

    def iteration(self, record: bool = False) -> tuple[dict, dict | None]:
        """One episode of T steps, learning online. Returns its metrics (and the trajectory)."""
        with SIMULATION_LOCK.shared():  # other threads may be loading models (ptl_mj.learn.experiment)
            return self._iteration(record)

    def _iteration(self, record):
        task, physics, update = self.task, self.physics, self.update
        self.env.reset()
        s = state_vector(*task.observed(), self.scales)
        explore = None
        if update.conventional:  # ε-greedy draws of this episode, from the seed and the episode's number
            explore = np.random.default_rng([self.cfg.seed, self.episodes]).random((task.steps + 1, task.muscles))
            u = update.act(update.q(s), np.zeros(task.muscles), explore[0])
        else:
            u = update.excitation(update.q(s))
        status, step, total_u, rec = self.compiled.run(s, u, record=record, explore=explore)
        if status == episode.MUSCLE_ERROR:
            actuation.raise_if_invalid(physics.model.ptr, physics.data.ptr)
        if status == episode.MUJOCO_WARNING:
            raise PhysicsError(f"MuJoCo flagged an invalid physics state at step {step} "
                               f"(t = {physics.data.time:.3f} s): {_warnings(physics)}")
        if status == episode.NOT_FINITE:
            raise FloatingPointError(f"joint angles turned non-finite at step {step}")
        task.record_external_steps(physics, step)
        self.episodes += 1
        metrics = task.episode_metrics()
        metrics["mean_excitation"] = float(total_u / (task.muscles * task.steps))
        if not math.isfinite(metrics["mean_excitation"]):
            raise FloatingPointError("the Q-network diverged: excitations are not finite")
        traj = episode_trajectory(task, self.cfg.task_name, metrics["d"], *rec,
                                  model=self.cfg.model) if record else None
        return metrics, traj

    # -- checkpoints
    def state(self) -> dict:
        """The learner's state as plain data (tensors, numbers, strings): the network's parameters,
        the phase d and the noise generator's state (:func:`ptl_mj.rundir.write_checkpoint`)."""
        kind, keys, pos, has_gauss, cached = self.task.random.get_state()
        random = {"bit_generator": kind, "keys": torch.from_numpy(np.asarray(keys, np.int64)), "pos": int(pos),
                  "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}
        return {"net": self.net.state_dict(), "d": int(self.task.d), "random": random, "episodes": self.episodes}

    def load_state(self, state: dict) -> None:
        """Continue from :meth:`state`'s result, bit for bit."""
        self.net.load_state_dict(state["net"])  # copies into the same storage the kernel views
        self.task.schedule.d = int(state["d"])
        self.episodes = int(state.get("episodes", 0))
        r = state["random"]
        self.task.random.set_state((r["bit_generator"], r["keys"].numpy().astype(np.uint32), r["pos"],
                                    r["has_gauss"], r["cached_gaussian"]))


def _warnings(physics) -> str:
    counts = physics.data.warning.number
    return ", ".join(name for name, n in zip(mujoco.mjtWarning.__members__, counts) if n) or "unknown"


# -- using a trained network

class Policy:
    """A trained network as a policy for the task it was trained on (weights frozen).

    ``policy(time_step) -> excitations``; ``task_name`` and ``task_kwargs`` rebuild its task."""

    def __init__(self, cfg: configs.LearnerConfig, net_state: dict, d: int | None = None):
        self.cfg = cfg
        self.net = QNetwork(configs.qnet_config(cfg))
        self.net.load_state_dict(net_state)
        self.update = OnlineUpdate(self.net)
        self.scales = state_scales(cfg)
        self.task_name = cfg.task_name
        self.model, self.domain = cfg.model, configs.domain(cfg)
        self.task_kwargs = configs.task_kwargs(cfg)
        self.muscles = self.update.outputs // 2
        self.u = np.zeros(self.muscles)  # the conventional network's excitation, kept between steps
        if d is not None and self.task_kwargs["phased"]:
            self.task_kwargs["initial_d"] = d

    def __call__(self, time_step) -> np.ndarray:
        o = time_step.observation
        q = self.update.q(state_vector(o["joint_angles"], o["joint_velocities"], o["target"],
                                       o["target_velocity"], self.scales))
        if not self.update.conventional:
            return self.update.excitation(q)
        if time_step.first():  # greedy (no exploration), from rest, as in training
            self.u = np.zeros(self.muscles)
        self.u = self.update.act(q, self.u, np.ones(self.muscles))
        return self.u


def load_checkpoint(path) -> dict:
    """A training checkpoint (:func:`ptl_mj.rundir.read_checkpoint`: plain data only, nothing in it
    runs) with its config parsed and validated; a malformed one is a :class:`~ptl_mj.rundir.RunError`."""
    ckpt = rundir.read_checkpoint(path)
    if isinstance(ckpt["config"], dict):
        ckpt = _from_earlier_version(ckpt, path)
    try:
        cfg = configs.loads(ckpt["config"], source=f"{path} (its config)")
    except configs.ConfigError as err:
        raise rundir.RunError(str(err)) from None
    if not _well_formed(ckpt):
        raise rundir.RunError(f"checkpoint {path} is not a ptl_mj.train checkpoint (its learner state or "
                              "rows are malformed)")
    learner = ckpt["learner"]
    try:
        QNetwork(configs.qnet_config(cfg)).load_state_dict(learner["net"])
    except RuntimeError as err:
        raise rundir.RunError(f"checkpoint {path}: its network does not fit its config ({err})") from None
    return {**ckpt, "config": cfg}


def _from_earlier_version(ckpt: dict, path) -> dict:
    """A checkpoint as ptl_mj wrote it before checkpoints held plain data (the config as a dict, the
    noise generator's state as numpy's tuple), in today's form; resuming writes today's."""
    learner = ckpt["learner"]
    random = learner.get("random") if isinstance(learner, dict) else None
    if isinstance(random, tuple) and len(random) == 5 and isinstance(random[1], np.ndarray):
        learner = {**learner, "random": {
            "bit_generator": random[0], "keys": torch.from_numpy(random[1].astype(np.int64)), "pos": int(random[2]),
            "has_gauss": int(random[3]), "cached_gaussian": float(random[4])}}
    try:
        config = configs.dumps(ckpt["config"])
    except TypeError as err:
        raise rundir.RunError(f"checkpoint {path} holds a config that is not one ({err})") from None
    return {**ckpt, "config": config, "learner": learner}


def _well_formed(ckpt: dict) -> bool:
    """Whether a checkpoint's entries have the types :meth:`Learner.state` and ``train`` write."""
    learner, iteration, rows = ckpt["learner"], ckpt["iteration"], ckpt["rows"]
    if not (isinstance(iteration, int) and isinstance(rows, list) and len(rows) == iteration >= 0
            and all(isinstance(r, dict) for r in rows) and isinstance(learner, dict)
            and (ckpt.get("trajectory") is None or isinstance(ckpt["trajectory"], dict))):
        return False
    net, random = learner.get("net"), learner.get("random")
    kinds = {"bit_generator": str, "keys": torch.Tensor, "pos": int, "has_gauss": int, "cached_gaussian": float}
    return (isinstance(net, dict) and all(isinstance(v, torch.Tensor) for v in net.values())
            and isinstance(learner.get("d"), int) and isinstance(random, dict)
            and all(isinstance(random.get(k), kind) for k, kind in kinds.items()) and random["keys"].shape == (624,))


def load_policy(path) -> Policy:
    """The policy in a checkpoint (``checkpoint.pt`` or its run directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / rundir.CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    ckpt = load_checkpoint(path)
    return Policy(ckpt["config"], ckpt["learner"]["net"], d=ckpt["learner"]["d"])
