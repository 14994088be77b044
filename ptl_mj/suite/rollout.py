"""One episode of a policy in a ``ptl_mj.suite`` environment, recorded step by step, as
the dict the learner, the reference controller and the renderer share.

The trajectory's arrays and its file are :mod:`ptl_mj.rundir`'s.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

def record_episode(env, policy: Callable, task_name: str = "") -> dict:
    """Run one episode with ``policy(time_step) -> excitations`` and return its trajectory."""
    task = env.task
    d = task.d
    time_step = env.reset()
    obs = time_step.observation
    excitation, activation, force = [obs["excitation"]], [obs["activation"]], [obs["tendon_force"]]
    while not time_step.last():
        time_step = env.step(policy(time_step))
        obs = time_step.observation
        excitation.append(obs["excitation"])
        activation.append(obs["activation"])
        force.append(obs["tendon_force"])
    return episode_trajectory(task, task_name, d, np.array(excitation), np.array(activation), np.array(force))


def episode_trajectory(task, task_name, d, excitation, activation, force) -> dict:
    """The trajectory dict of ``task``'s current episode plus the per-step muscle arrays."""
    traj = task.trajectories()
    return {"t": traj["t"], "theta": traj["actual"], "theta_target": traj["target"],
            "theta_precise": traj["precise"], "excitation": excitation, "activation": activation,
            "tendon_force": force, "d": np.int64(d), "task": np.str_(task_name)}
