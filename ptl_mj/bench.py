"""Benchmarks: ``python -m ptl_mj.bench step``.

``step``: µs per ``mj_step`` of the muscle arm and of the same model with plain motors on the
same tendons (made by editing the MjSpec), measured interleaved in one run; the last line is
JSON ``{"muscle_us": ..., "motor_us": ..., "ratio": ...}``.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from ptl_mj import actuation
from ptl_mj.arm import callbacks_suspended, load_physics, model_path


def motor_model() -> mujoco.MjModel:
    """The arm with each muscle replaced by a plain motor on its tendon."""
    spec = mujoco.MjSpec.from_file(str(model_path()))
    for actuator in spec.actuators:
        actuator.set_to_motor()
        actuator.actdim = 0
    with callbacks_suspended():
        return spec.compile()


def _time_steps(model, data, steps: int, ctrl: np.ndarray) -> float:
    data.ctrl[:] = ctrl
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps * 1e6


def bench_step(steps: int, repeats: int, python_callbacks: bool = False) -> dict:
    physics = load_physics()
    muscle_m, muscle_d = physics.model.ptr, physics.data.ptr
    motor_m = motor_model()  # compiling reinstalls the default callbacks
    if python_callbacks:
        actuation.install(python=True)
    motor_d = mujoco.MjData(motor_m)
    ctrl = np.array([0.3, 0.1, 0.2, 0.1])
    _time_steps(muscle_m, muscle_d, 200, ctrl)  # warm up (JIT, caches)
    _time_steps(motor_m, motor_d, 200, ctrl)
    muscle, motor = [], []
    for r in range(repeats):
        physics.reset()
        mujoco.mj_resetData(motor_m, motor_d)
        muscle.append(_time_steps(muscle_m, muscle_d, steps, ctrl))
        motor.append(_time_steps(motor_m, motor_d, steps, ctrl))
        print(f"  repeat {r + 1}/{repeats}: muscle {muscle[-1]:.2f} us, motor {motor[-1]:.2f} us", flush=True)
    physics.free()
    result = {"muscle_us": round(min(muscle), 3), "motor_us": round(min(motor), 3)}
    result["ratio"] = round(result["muscle_us"] / result["motor_us"], 3)
    return result


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    step = sub.add_parser("step", help="µs per physics step, muscles vs motors")
    step.add_argument("--steps", type=int, default=5000, help="steps per timing (default 5000)")
    step.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the best is kept (default 5)")
    step.add_argument("--python-callbacks", action="store_true",
                      help="time the Python fallback callbacks instead of the C ones")
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.repeats <= 0:
        parser.error("--steps and --repeats must be positive")
    result = bench_step(args.steps, args.repeats, args.python_callbacks)
    print(f"muscle arm: {result['muscle_us']:.2f} us/step   motor arm: {result['motor_us']:.2f} us/step   "
          f"ratio: {result['ratio']:.2f}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
