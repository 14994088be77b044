"""``python -m ptl_mj.bench gym``: steps per second of ``env.step`` through the Gymnasium wrapper
(made by ``gymnasium.make``, with its default checker and order wrappers), of the dm_control
``env.step`` it wraps and of a bare ``mj_step`` of the same arm, interleaved in one run; the best
of ``repeats`` is kept, each rate counted in the process's CPU time. The last line printed is JSON
``{"gym_steps_per_s": ..., "dm_control_steps_per_s": ..., "mj_step_steps_per_s": ..., "overhead": ...}``,
``overhead`` = dm_control steps/s ÷ Gymnasium steps/s − 1 (the wrapper's added cost per step).
"""

from __future__ import annotations

import json
import time

import gymnasium
import mujoco
import numpy as np

import ptl_mj.gym  # noqa: F401  (registers the ids)
from ptl_mj import suite

ACTION = np.array([0.3, 0.1, 0.2, 0.1])


def _time(step, steps: int) -> float:
    """Steps per second of this process's CPU time (the other agents' load on a shared machine
    does not count; all three are single-threaded)."""
    start = time.process_time()
    for _ in range(steps):
        step()
    return steps / (time.process_time() - start)


def bench_gym(steps: int = 5000, repeats: int = 5, reward: str = "tracking") -> dict:
    """Best-of-``repeats`` steps/s of the three, each timing ``steps`` steps within one episode."""
    duration = max(10.0, (steps + 1) * suite.ptl_arm.TIMESTEP)  # no episode end inside a timing
    kwargs = {"random": 0, "duration": duration}
    genv = gymnasium.make("ptl_mj/ReachStable-v0", reward=reward, **kwargs)
    denv = suite.load("ptl_arm", "reach_stable", task_kwargs=kwargs)
    model, data = denv.physics.model.ptr, denv.physics.data.ptr
    action32 = ACTION.astype(np.float32)
    try:
        timings = {"gym": [], "dm_control": [], "mj_step": []}
        for r in range(repeats + 1):  # the first round warms up (JIT, caches) and is not kept
            n = 200 if r == 0 else steps
            genv.reset(seed=0)
            gym_rate = _time(lambda: genv.step(action32), n)
            denv.reset()
            dm_rate = _time(lambda: denv.step(ACTION), n)
            denv.reset()
            data.ctrl[:] = ACTION
            mj_rate = _time(lambda: mujoco.mj_step(model, data), n)
            if r == 0:
                continue
            for key, rate in zip(timings, (gym_rate, dm_rate, mj_rate)):
                timings[key].append(rate)
            print(f"  repeat {r}/{repeats}: gymnasium {gym_rate:,.0f}  dm_control {dm_rate:,.0f}  "
                  f"mj_step {mj_rate:,.0f} steps/s", flush=True)
    finally:
        genv.close()
        denv.physics.free()
    best = {key: max(v) for key, v in timings.items()}
    return {"gym_steps_per_s": round(best["gym"], 1), "dm_control_steps_per_s": round(best["dm_control"], 1),
            "mj_step_steps_per_s": round(best["mj_step"], 1),
            "overhead": round(best["dm_control"] / best["gym"] - 1, 4)}


def main(argv=None) -> None:
    """``python -m ptl_mj.bench gym [--steps N] [--repeats R] [--reward NAME]``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m ptl_mj.bench gym", description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps per timing (default 5000)")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the best is kept (default 5)")
    parser.add_argument("--reward", default="tracking", choices=ptl_mj.gym.REWARDS,
                        help="the wrapper's reward (default tracking)")
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.repeats <= 0:
        parser.error("--steps and --repeats must be positive")
    result = bench_gym(args.steps, args.repeats, args.reward)
    print(f"gymnasium env.step: {result['gym_steps_per_s']:,.0f} steps/s   dm_control env.step: "
          f"{result['dm_control_steps_per_s']:,.0f}   bare mj_step: {result['mj_step_steps_per_s']:,.0f}   "
          f"wrapper overhead: {100 * result['overhead']:.1f} %")
    print(json.dumps(result))
