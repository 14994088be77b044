"""What a video shows: a motion from a run directory, a trajectory file or a checkpoint.

A run directory is replayed from its ``trajectory.npz`` and labelled with the directory's name;
a trajectory ``.npz`` is replayed as saved (:func:`ptl_mj.rundir.load_trajectory`); a
checkpoint ``.pt`` has its policy rolled out in its own task first
(:func:`ptl_mj.learn.learner.load_policy`, then :func:`ptl_mj.suite.rollout.record_episode`).
The learner and the suite are imported only for a checkpoint.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ptl_mj.rundir import load_trajectory


def load_source(source) -> tuple[dict, str]:
    """(trajectory, label) of a run directory, a trajectory ``.npz`` or a checkpoint ``.pt``."""
    path = Path(source)
    if path.is_dir():
        traj = path / "trajectory.npz"
        if not traj.is_file():
            hint = (f"; to roll out its policy, render {path / 'checkpoint.pt'}"
                    if (path / "checkpoint.pt").is_file() else "")
            raise FileNotFoundError(f"run directory {path} has no trajectory.npz{hint}")
        return load_trajectory(traj), path.resolve().name
    if not path.exists():
        raise FileNotFoundError(f"source not found: {path}")
    if path.suffix == ".npz":
        return load_trajectory(path), path.stem
    if path.suffix == ".pt":
        label = path.parent.resolve().name if path.stem == "checkpoint" else path.stem
        return rollout_checkpoint(path), label
    raise ValueError(f"{path}: a source is a run directory, a trajectory .npz or a checkpoint .pt")


def rollout_checkpoint(path) -> dict:
    """Roll the policy of checkpoint ``path`` out in its task (``ptl_mj.learn.learner.load_policy``)."""
    try:
        from ptl_mj.learn.learner import load_policy
    except ModuleNotFoundError as err:
        if err.name != "ptl_mj.learn.learner":
            raise
        raise RuntimeError(f"{path}: rendering a checkpoint rolls its policy out with "
                           "ptl_mj.learn.learner.load_policy, and ptl_mj.learn.learner is not available here; "
                           "render the run directory or its trajectory.npz instead") from None
    except ImportError as err:
        raise RuntimeError(f"{path}: ptl_mj.learn.learner has no load_policy ({err})") from None
    from ptl_mj import suite
    from ptl_mj.suite.rollout import record_episode

    policy = load_policy(path)
    task, kwargs = policy.task_name, dict(policy.task_kwargs or {})
    env = suite.load(getattr(policy, "domain", "ptl_arm"), task, task_kwargs=kwargs)
    try:
        print(f"render: rolling out {path} on {task} ({env.task.steps * env.physics.timestep():g} s)",
              file=sys.stderr, flush=True)
        return record_episode(env, policy, task_name=task, model=getattr(policy, "model", None))
    finally:
        env.physics.free()
