"""Modern RL baselines on the ``ptl_arm`` reaches: Stable-Baselines3's PPO and SAC through
:mod:`ptl_mj.gym`, with or without the task's phased targets (PTL as a curriculum for them).

``python -m ptl_mj.baselines --algo ppo --task reach_stable --phased --steps 200000 --seed 0 --out DIR``
(:mod:`ptl_mj.baselines.cli`); ``python -m ptl_mj.baselines.summary DIR`` tabulates a folder of runs.
Needs the ``gym`` extra.
"""
