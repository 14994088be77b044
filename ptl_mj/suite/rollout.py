"""One episode of a policy in a ``ptl_mj.suite`` environment, recorded step by step, as
the dict the learner, the reference controller and the renderer share.

The trajectory's arrays and its file are :mod:`ptl_mj.rundir`'s.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

def record_episode(env, policy: Callable, task_name: str = "", model: str | None = None) -> dict:
    """Run one episode with ``policy(time_step) -> excitations`` and return its trajectory
    (``model``: recorded when not the paper arm, see :func:`episode_trajectory`)."""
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
    return episode_trajectory(task, task_name, d, np.array(excitation), np.array(activation), np.array(force),
                              model=model)


def episode_trajectory(task, task_name, d, excitation, activation, force, model: str | None = None) -> dict:
    """The trajectory dict of ``task``'s current episode plus the per-step muscle arrays; ``model``
    (a config's ``model``: ``"arm26"`` or an MJCF path) is recorded unless it is the paper arm's
    (None or ``"arm"``), whose trajectories have no ``model`` entry."""
    traj = task.trajectories()
    out = {"t": traj["t"], "theta": traj["actual"], "theta_target": traj["target"],
           "theta_precise": traj["precise"], "excitation": excitation, "activation": activation,
           "tendon_force": force, "d": np.int64(d), "task": np.str_(task_name)}
    if model not in (None, "arm"):
        out["model"] = np.str_(model)
    return out
