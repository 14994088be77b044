"""Benchmarks: ``python -m ptl_mj.bench step|env|train|render``.

``train``: learner steps per second and peak memory of a short run of ``ptl_noise`` (paper-scale
T = 10,000 steps per iteration); the last line is JSON ``{"steps_per_s": ..., "peak_rss_mb": ...}``.

``step``: µs per ``mj_step`` of the muscle arm and of the same model with plain motors on the
same tendons (made by editing the MjSpec), measured interleaved in one run; the last line is
JSON ``{"muscle_us": ..., "motor_us": ..., "ratio": ...}``.

``env``: µs per ``env.step`` of the ``ptl_arm`` ``reach_stable`` task (default noise; one control
step is one physics step) and per bare ``mj_step`` on that environment's own model and data
(muscle callbacks installed), interleaved in one run; the last line is JSON
``{"env_step_us": ..., "physics_step_us": ..., "ratio": ...}``.

``render``: frames per second of an off-screen video of a 10 s motion (a hand-made open-loop
reach) at the default preset, end to end (GL context, drawing, overlays, H.264 encoding); the
last line is JSON ``{"frames_per_s": ..., ...}``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import mujoco
import numpy as np

from ptl_mj.physics import actuation
from ptl_mj.physics.arm import callbacks_suspended, load_physics, model_path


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


def _time_env_steps(env, steps: int, action: np.ndarray) -> float:
    env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return (time.perf_counter() - start) / steps * 1e6


def bench_env(steps: int, repeats: int) -> dict:
    """Best-of-``repeats`` µs per ``env.step`` and per bare ``mj_step`` of the same arm."""
    from ptl_mj import suite

    # episodes at least steps + 1 long, so that no timing includes an episode's end or a reset
    duration = max(10.0, (steps + 1) * suite.ptl_arm.TIMESTEP)
    env = suite.load("ptl_arm", "reach_stable", task_kwargs={"random": 0, "duration": duration})
    physics = env.physics
    if round(env.control_timestep() / physics.timestep()) != 1:
        raise RuntimeError("ptl_arm's control step is no longer one physics step; env_step_us is not comparable")
    model, data = physics.model.ptr, physics.data.ptr
    action = np.array([0.3, 0.1, 0.2, 0.1])
    _time_env_steps(env, 200, action)  # warm up (JIT, caches)
    env.reset()
    _time_steps(model, data, 200, action)
    env_us, physics_us = [], []
    for r in range(repeats):
        env_us.append(_time_env_steps(env, steps, action))
        env.reset()  # the same start state for the bare steps
        physics_us.append(_time_steps(model, data, steps, action))
        print(f"  repeat {r + 1}/{repeats}: env.step {env_us[-1]:.2f} us, mj_step {physics_us[-1]:.2f} us",
              flush=True)
    physics.free()
    result = {"env_step_us": round(min(env_us), 3), "physics_step_us": round(min(physics_us), 3)}
    result["ratio"] = round(result["env_step_us"] / result["physics_step_us"], 3)
    return result


def bench_train(steps: int, config: str = "ptl_noise") -> dict:
    """Learner steps per second on ``config`` (iterations of T = 10,000 steps, at least one) and
    the process's peak resident memory; also the per-update cost of the compiled TD step against
    torch autograd on the same network, which is why the learner uses the former."""
    import copy
    import resource
    import tempfile

    from ptl_mj.learn import config as configs
    from ptl_mj.learn import train
    from ptl_mj.learn.qnet import OnlineUpdate, QNetwork, td_update

    cfg = copy.deepcopy(configs.load(config))
    T = configs.steps(cfg)
    cfg["iterations"] = max(1, round(steps / T))
    cfg = configs.validate(cfg, name=cfg["name"])
    warm = configs.validate({**cfg, "iterations": 1, "task": {**cfg["task"], "duration": 0.1}}, name="warm-up")
    with tempfile.TemporaryDirectory() as out:
        train.train(warm, Path(out) / "warm-up", progress=False)  # JIT caches, imports
        start = time.perf_counter()
        rows = train.train(cfg, Path(out) / "run", progress=False)
        wall = time.perf_counter() - start
    n = cfg["iterations"] * T
    net = QNetwork(configs.qnet_config(cfg))
    update, rng = OnlineUpdate(net), np.random.default_rng(0)
    s, s1, e = rng.normal(size=8), rng.normal(size=8), np.full((4, 2), 0.05)
    update.step(s, s1, e)
    t0 = time.perf_counter()
    for _ in range(5000):
        update.step(s, s1, e)
    compiled_us = (time.perf_counter() - t0) / 5000 * 1e6
    t0 = time.perf_counter()
    for _ in range(500):
        td_update(net, s, s1, e)
    torch_us = (time.perf_counter() - t0) / 500 * 1e6
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  {cfg['iterations']} iterations x {T} steps in {wall:.1f} s (last error "
          f"{rows[-1]['mean_hand_error_cm']:.2f} cm); TD update: compiled {compiled_us:.1f} us, "
          f"torch autograd {torch_us:.1f} us", flush=True)
    return {"steps_per_s": round(n / wall, 1), "peak_rss_mb": round(peak_mb, 1),
            "compiled_update_us": round(compiled_us, 2), "torch_update_us": round(torch_us, 2)}


def bench_runs(runs: int, steps: int, threads: int, config: str = "ptl_noise") -> dict:
    """Learner steps per second of ``runs`` runs (seeds 0..runs-1) trained together on
    ``threads`` threads (the experiment's way) and one after another, in one process."""
    import tempfile

    from ptl_mj.learn import config as configs
    from ptl_mj.learn import experiment

    base = configs.load(config)
    T = configs.steps(base)
    iterations = max(1, round(steps / T))
    exp = {"name": "bench", "configs": [config], "seeds": list(range(runs)), "single": [], "threads": threads}
    overrides = {"iterations": iterations}
    warm = {"iterations": 1, "task": {"duration": 0.1}}
    result = {}
    with tempfile.TemporaryDirectory() as out:
        experiment.run({**exp, "seeds": [0, 1]}, Path(out) / "warm-up", warm, threads=2, progress=False)
        for label, n in (("sequential", 1), ("batched", threads)):
            start = time.perf_counter()
            experiment.run(exp, Path(out) / label, overrides, threads=n, progress=False)
            wall = time.perf_counter() - start
            result[f"{label}_steps_per_s"] = round(runs * iterations * T / wall, 1)
            print(f"  {label}: {runs} runs x {iterations} x {T} steps on {n} thread(s) in {wall:.1f} s", flush=True)
    result["speedup"] = round(result["batched_steps_per_s"] / result["sequential_steps_per_s"], 3)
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
    env_cmd = sub.add_parser("env", help="µs per env.step of the ptl_arm task vs per bare physics step")
    env_cmd.add_argument("--steps", type=int, default=5000, help="steps per timing (default 5000)")
    env_cmd.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the best is kept (default 5)")
    train_cmd = sub.add_parser("train", help="learner steps per second and peak memory")
    train_cmd.add_argument("--steps", type=int, default=20000, help="learner steps, rounded to whole "
                           "iterations (default 20000)")
    train_cmd.add_argument("--config", default="ptl_noise", help="config to time (default ptl_noise)")
    train_cmd.add_argument("--runs", type=int, help="time RUNS runs trained together (batched, on --threads "
                           "threads) against one after another")
    train_cmd.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                           help="threads for --runs (default: the CPU count)")
    train_cmd.set_defaults(repeats=1)
    render_cmd = sub.add_parser("render", help="frames per second of an off-screen video")
    render_cmd.add_argument("--seconds", type=float, default=10.0, help="length of the motion (default 10)")
    render_cmd.add_argument("--preset", default="default", help="render preset name or .toml (default default)")
    args = parser.parse_args(argv)
    if args.what == "render":
        if not args.seconds > 0:
            parser.error("--seconds must be positive")
        from ptl_mj.viz.render import benchmark

        result = benchmark(args.seconds, args.preset)
        print(f"render: {result['frames']} frames ({result['size']}, preset {result['preset']}) in "
              f"{result['wall_s']:.1f} s: {result['frames_per_s']:.1f} frames/s")
        print(json.dumps(result))
        return
    if args.what == "train":
        if args.steps <= 0:
            parser.error("--steps must be positive")
        if args.runs is not None:
            if args.runs <= 0 or args.threads <= 0:
                parser.error("--runs and --threads must be positive")
            result = bench_runs(args.runs, args.steps, args.threads, args.config)
            print(f"batched: {result['batched_steps_per_s']:,.0f} steps/s   sequential: "
                  f"{result['sequential_steps_per_s']:,.0f} steps/s   speedup: {result['speedup']:.2f}")
            print(json.dumps(result))
            return
        result = bench_train(args.steps, args.config)
        print(f"learner: {result['steps_per_s']:,.0f} steps/s   peak memory: {result['peak_rss_mb']:.0f} MB   "
              f"5 M steps: {5e6 / result['steps_per_s'] / 60:.1f} min")
        print(json.dumps({"steps_per_s": result["steps_per_s"], "peak_rss_mb": result["peak_rss_mb"]}))
        return
    if args.steps <= 0 or args.repeats <= 0:
        parser.error("--steps and --repeats must be positive")
    if args.what == "env":
        result = bench_env(args.steps, args.repeats)
        print(f"env.step: {result['env_step_us']:.2f} us   bare mj_step: {result['physics_step_us']:.2f} us   "
              f"ratio: {result['ratio']:.2f}")
        print(json.dumps(result))
        return
    result = bench_step(args.steps, args.repeats, args.python_callbacks)
    print(f"muscle arm: {result['muscle_us']:.2f} us/step   motor arm: {result['motor_us']:.2f} us/step   "
          f"ratio: {result['ratio']:.2f}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
