"""Gymnasium environments of the ``ptl_arm`` reaches; importing this module registers them.

>>> import gymnasium, ptl_mj.gym
>>> env = gymnasium.make("ptl_mj/ReachStable-v0", duration=2.0, phased=False)

``gymnasium.make_vec("ptl_mj/ReachStable-v0", num_envs=64, vectorization_mode="vector_entry_point")``
gives the batched :class:`ptl_mj.gym.vec.ReachVectorEnv` (every arm stepped in one compiled call);
``ptl_mj.gym.sb3.ReachSB3VecEnv`` is the same for Stable-Baselines3.

OpenSim's Arm26 (six muscles, :mod:`ptl_mj.suite.arm26`): ``ptl_mj/Arm26ReachStable-v0`` and
``ptl_mj/Arm26ReachUnstable-v0``; any Thelen-muscle MJCF: ``gymnasium.make("ptl_mj/ReachStable-v0",
model="path/to/arm.xml", goal_joint_angles=[...])``.

Or, without importing first, ``gymnasium.make("ptl_mj.gym:ptl_mj/ReachStable-v0")`` (Gymnasium's
``module:id`` form imports the module). Every keyword goes to :class:`ReachEnv`, and what it does
not take to the task. Needs the ``gym`` extra (``pip install 'ptl-mj[gym]'``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from ptl_mj.gym.env import REWARDS, ReachEnv, observation_slices

IDS = {"ptl_mj/ReachStable-v0": "reach_stable", "ptl_mj/ReachUnstable-v0": "reach_unstable"}

for _id, _task in IDS.items():
    if _id not in registry:
        register(id=_id, entry_point="ptl_mj.gym.env:ReachEnv", vector_entry_point="ptl_mj.gym.vec:ReachVectorEnv",
                 kwargs={"task": _task})

# OpenSim's Arm26 (ptl_mj.suite.arm26): six muscles, two joints
ARM26_IDS = {"ptl_mj/Arm26ReachStable-v0": "reach_stable", "ptl_mj/Arm26ReachUnstable-v0": "reach_unstable"}

for _id, _task in ARM26_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point="ptl_mj.gym.env:ReachEnv", vector_entry_point="ptl_mj.gym.vec:ReachVectorEnv",
                 kwargs={"task": _task, "model": "arm26"})

__all__ = ["ARM26_IDS", "IDS", "REWARDS", "ReachEnv", "observation_slices"]
