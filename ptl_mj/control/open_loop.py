"""A hand-made open-loop reach, no learning: ``python -m ptl_mj.open_loop OUT.npz [--duration S]``.

The excitations rise smoothly from zero to a fixed co-contraction (:data:`LEVEL`, times
``--scale``) over the first 60 % of the episode and are held; at scale 1 the arm settles near
the ``reach_stable`` goal. It stands in for learned runs in the renderer's tests, benchmark and
documentation; the trajectory file is :mod:`ptl_mj.suite.rollout`'s.
"""

from __future__ import annotations

import argparse

import numpy as np

from ptl_mj.physics.names import MUSCLES

LEVEL = (0.22, 0.05, 0.25, 0.10)  # holds θ ≈ (0.6, 1.3) rad, near reach_stable's goal (0.59, 1.32)


class OpenLoop:
    """``policy(time_step)``: excitations ``level``·s(t/ramp), s a smoothstep, ignoring observations."""

    def __init__(self, level=LEVEL, ramp: float = 6.0, timestep: float = 0.001):
        self.level = np.asarray(level, float)
        if self.level.shape != (len(MUSCLES),) or not ((self.level >= 0) & (self.level <= 1)).all():
            raise ValueError(f"level needs {len(MUSCLES)} excitations in [0, 1] (the paper arm's muscles), "
                             f"got {list(level)}")
        if not ramp > 0:
            raise ValueError(f"ramp must be > 0 s, got {ramp}")
        self.ramp, self.timestep, self._k = float(ramp), float(timestep), 0

    def __call__(self, time_step) -> np.ndarray:
        if time_step.first():
            self._k = 0
        self._k += 1
        s = min(1.0, self._k * self.timestep / self.ramp)
        return self.level * (s * s * (3 - 2 * s))


def trajectory(task: str = "reach_stable", duration: float = 10.0, scale: float = 1.0,
               seed: int = 0, **task_kwargs) -> dict:
    """One episode of :class:`OpenLoop` (ramp over 60 % of ``duration``) as a trajectory dict."""
    from ptl_mj import suite
    from ptl_mj.suite.rollout import record_episode

    level = np.asarray(LEVEL) * scale
    env = suite.load("ptl_arm", task, task_kwargs={"duration": duration, "random": seed, **task_kwargs})
    try:
        policy = OpenLoop(level, ramp=0.6 * duration, timestep=env.physics.timestep())
        return record_episode(env, policy, task_name=task)
    finally:
        env.physics.free()


def main(argv=None) -> None:
    from ptl_mj.rundir import save_trajectory

    parser = argparse.ArgumentParser(prog="python -m ptl_mj.open_loop", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", help="trajectory file to write (.npz)")
    parser.add_argument("--task", default="reach_stable", help="task of the ptl_arm domain (default reach_stable)")
    parser.add_argument("--duration", type=float, default=10.0, help="episode length in s (default 10)")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="multiplies the held excitations " + str(dict(zip(MUSCLES, LEVEL))))
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error("--duration must be > 0")
    if not 0 <= args.scale * max(LEVEL) <= 1:
        parser.error(f"--scale must keep the excitations in [0, 1] (at most {1 / max(LEVEL):.2f})")
    try:
        traj = trajectory(args.task, args.duration, args.scale, args.seed)
    except (ValueError, TypeError) as err:
        parser.error(str(err))
    try:
        path = save_trajectory(args.out, traj)
    except OSError as err:
        raise SystemExit(f"open_loop: error: cannot write {args.out}: {err.strerror or err}") from None
    th = traj["theta"][-1]
    print(f"wrote {path}: {args.task}, {args.duration:g} s, final θ = ({th[0]:.3f}, {th[1]:.3f}) rad")


if __name__ == "__main__":
    main()
