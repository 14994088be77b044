"""Benchmarks: ``python -m ptl_mj.bench step|env|train|render|gym|vec|sweep``.

``sweep``: runs per minute of a small sweep (8 runs of K = 20, T = 10,000) one at a time, on
threads and on Ray, and Ray's start-up (:func:`sweep_benchmark`); the last line
is JSON ``{"sequential_runs_per_min": ..., "threads_runs_per_min": ..., "ray_runs_per_min": ...,
"ray_startup_s": ...}``.

``train``: learner steps per second of ``ptl_noise`` (paper-scale T = 10,000 steps per
iteration; by default 5 runs of 20 iterations after a warm-up): best and median of the wall
clock, and per second of CPU time (steady on a shared machine); where a step's CPU time goes
(MuJoCo step, muscle callbacks, task, network forward, backward + update, and what train()
does outside the compiled loop; µs and share, measured between the runs); peak memory. The last
line is JSON ``{"steps_per_s": ..., "steps_per_s_median": ..., "cpu_steps_per_s": ...,
"loop_steps_per_s": ..., "peak_rss_mb": ..., "breakdown_us": {...}}``.

``step``: µs per ``mj_step`` of the muscle arm and of the same model with plain motors on the
same tendons (made by editing the MjSpec), measured interleaved in one run; the last line is
JSON ``{"muscle_us": ..., "motor_us": ..., "ratio": ...}``.

``step`` and ``train`` take ``--model arm|arm26|PATH`` (``step``: default ``arm``, the paper arm;
``train``: default the config's model): the same measurement on OpenSim's Arm26 or an MJCF of
one's own (``train``: the config's method, network and state on that model's ``[task]`` defaults;
a model of one's own needs a config that gives its goal).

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
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ptl_mj import rundir
from ptl_mj.commands import CommandError, command
from ptl_mj.files import write_json
from ptl_mj.physics import actuation
from ptl_mj.physics.arm import callbacks_suspended, load_physics, model_path


CONTROL = (0.3, 0.1, 0.2, 0.1)  # the timed excitations, repeated over the muscles


def _load(model: str = "arm"):
    """The physics of ``model`` (``"arm"``: the paper arm)."""
    from ptl_mj.physics import model as models

    return load_physics() if model == "arm" else models.load_physics(model)


def motor_model(model: str = "arm") -> mujoco.MjModel:
    """The arm (``model``: ``"arm"``, ``"arm26"`` or an MJCF path) with each muscle replaced by a
    plain motor on its tendon."""
    from ptl_mj.physics import model as models

    spec = mujoco.MjSpec.from_file(str(model_path() if model == "arm" else models.resolve(model)))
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


def bench_step(steps: int, repeats: int, python_callbacks: bool = False, model: str = "arm") -> dict:
    physics = _load(model)
    muscle_m, muscle_d = physics.model.ptr, physics.data.ptr
    motor_m = motor_model(model)  # compiling reinstalls the default callbacks
    if python_callbacks:
        actuation.install(python=True)
    motor_d = mujoco.MjData(motor_m)
    ctrl = np.resize(np.array(CONTROL), muscle_m.nu)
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
    action = np.resize(np.array(CONTROL), env.task.muscles)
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


def _us_per(fn, n: int) -> float:
    """µs of this thread's CPU time per unit of ``fn()`` (``n`` units): steady on a shared machine."""
    t0 = time.thread_time()
    fn()
    return (time.thread_time() - t0) / n * 1e6


def step_breakdown(learner, motor, rounds: int = 3) -> dict:
    """µs of CPU time per learner step of each part, the best of ``rounds``, measured on
    ``learner`` (one ``T``-step episode each):
    the whole compiled loop and the loop without the arm's step and the TD step (what remains is
    the task: target, evaluation, noise, state, excitation); then, on one more learning episode's
    excitations and states replayed, the bare physics step of the muscle arm and of ``motor`` (the
    same arm with motors, :func:`motor_model`), whose difference is the muscle callbacks, and the
    network's forward pass and TD step."""
    from ptl_mj.learn import episode
    from ptl_mj.learn.learner import state_vector
    from ptl_mj.learn.qnet import forward_each, td_steps

    task, physics, up = learner.task, learner.physics, learner.update
    T = task.steps

    def loop(parts, record=False):
        learner.env.reset()
        s = state_vector(*task.observed(), learner.scales)
        up.q_next[:] = up.q(s)  # what the excitation is formed from when the TD step is left out
        u = up.excitation(up.q_next)
        t0 = time.thread_time()
        status, _, _, rec = learner.compiled.run(s, u, record=record, parts=parts)
        dt = (time.thread_time() - t0) / T * 1e6
        if status != episode.OK:
            raise RuntimeError(f"the benchmark episode failed (status {status})")
        return rec if record else dt

    def physics_steps(reset, model, data, controls):
        reset()
        return _us_per(lambda: episode.physics_steps(model, data, controls), len(controls))

    def network(params):
        work, q_next, evaluation = np.zeros_like(up.work), np.zeros(up.outputs), np.full(up.outputs, 0.05)
        return (_us_per(lambda: forward_each(params, up.layout, states, work, up.code), len(states)),
                _us_per(lambda: td_steps(params, up.layout, states, evaluation, up.gamma, up.lr, up.code,
                                         work, q_next), len(states) - 1))

    out = {key: [] for key in ("task", "loop", "mujoco_step", "motor_step", "forward", "td_step")}
    motor_data = mujoco.MjData(motor)
    for _ in range(rounds):
        out["task"].append(loop(0))
        out["loop"].append(loop(episode.ALL))
        excitation = loop(episode.ALL, record=True)[0]  # a learning episode's excitations and states,
        ep = task.episode  # replayed below without the rest of the loop
        states = np.stack([state_vector(a, w, g, gv, learner.scales) for a, w, g, gv in
                           zip(ep.theta, ep.theta_dot, ep.target, ep.target_velocity)])
        controls = np.zeros((T, physics.model.nu))
        controls[:, physics.model_ids.muscles] = excitation[1:]
        out["mujoco_step"].append(physics_steps(physics.reset, physics.model.ptr, physics.data.ptr, controls))
        out["motor_step"].append(physics_steps(lambda: mujoco.mj_resetData(motor, motor_data), motor, motor_data,
                                               controls))
        forward_us, td_us = network(up.params.copy())  # on a copy: the learner is left alone
        out["forward"].append(forward_us)
        out["td_step"].append(td_us)
    return {key: min(values) for key, values in out.items()}


def _torch_update_us(learner, n: int = 300) -> float:
    """CPU µs per TD update by torch autograd (the reference, :func:`ptl_mj.learn.qnet.td_update`)
    on a copy of ``learner``'s network: why the learner runs the compiled twin."""
    import copy

    from ptl_mj.learn.qnet import td_update

    net, rng = copy.deepcopy(learner.net), np.random.default_rng(0)
    s, s1 = rng.normal(size=(2, len(learner.scales))) * 0.5
    e = np.full(learner.update.outputs, 0.05)
    td_update(net, s, s1, e)
    return _us_per(lambda: [td_update(net, s, s1, e) for _ in range(n)], n)


def model_config(config: str, model: str | None):
    """``config`` (a bundled name or path) on ``model``: its method, seed, network and state, with
    ``model``'s task defaults (None or the config's own model: the config unchanged)."""
    from ptl_mj.learn import config as configs

    cfg = configs.load(config)
    if model is None or model == cfg.model:
        return cfg
    raw = {"method": cfg.method, "seed": cfg.seed, "iterations": cfg.iterations, "model": model,
           "task": {"name": cfg.task_name}, "qnet": cfg.qnet, "state": cfg.state}
    return configs.validate(raw, source=f"{config} on {model}", name=f"{cfg.name}-{Path(model).stem}")


def bench_train(steps: int, repeats: int = 5, config: str = "ptl_noise", model: str | None = None) -> dict:
    """Learner steps per second on ``config``, ``repeats`` training runs of ``steps`` steps each
    (whole iterations of T steps, at least one) after a warm-up run that compiles everything:
    best and median of the wall-clock rate, and the best per second of the thread's CPU time
    (steady on a shared machine; it leaves out waiting for the disk and for a core). Interleaved
    with the runs, the per-step breakdown in CPU time (:func:`step_breakdown`, best of the
    repeats per part) on one more learner; and the process's peak resident memory."""
    import resource
    import statistics
    import tempfile

    from ptl_mj.learn import config as configs
    from ptl_mj.learn import train
    from ptl_mj.learn.learner import Learner

    cfg = model_config(config, model)
    T = configs.steps(cfg)
    cfg = configs.with_overrides(cfg, {"iterations": max(1, round(steps / T))}, source=cfg.name)
    n = cfg.iterations * T
    warm = configs.with_overrides(cfg, {"iterations": 1, "task": {"duration": 0.1}}, source="warm-up")
    motor = motor_model(cfg.model)
    learner = Learner(cfg)
    rates, cpu_rates, parts = [], [], []
    try:
        with tempfile.TemporaryDirectory() as out:
            train.train(warm, Path(out) / "warm-up", progress=False)  # JIT caches, imports
            step_breakdown(learner, motor)
            for r in range(repeats):
                start, cpu = time.perf_counter(), time.thread_time()
                rows = train.train(cfg, Path(out) / f"run-{r}", progress=False)
                rates.append(n / (time.perf_counter() - start))
                cpu_rates.append(n / (time.thread_time() - cpu))
                parts.append(step_breakdown(learner, motor))
                print(f"  repeat {r + 1}/{repeats}: {cfg.iterations} iterations x {T} steps, "
                      f"{rates[-1]:,.0f} steps/s ({cpu_rates[-1]:,.0f} per CPU second; last error "
                      f"{rows[-1]['mean_hand_error_cm']:.2f} cm)", flush=True)
        torch_us = _torch_update_us(learner)
    finally:
        learner.close()
    best = {key: min(p[key] for p in parts) for key in parts[0]}
    step_us = 1e6 / max(cpu_rates)
    breakdown = {
        "step": step_us,  # CPU time; the wall clock adds waiting for the disk and for the CPU
        "wall_step": 1e6 / max(rates),
        "mujoco_step": best["mujoco_step"],
        "muscle_callbacks": best["mujoco_step"] - best["motor_step"],
        "task": best["task"],
        "forward": 2 * best["forward"],  # Q(s') and Q(s)
        "backward_update": best["td_step"] - 2 * best["forward"],
        "outside_loop": step_us - best["loop"],  # per iteration: reset, metrics, files; per run: load, trajectory
        "loop": best["loop"],
    }
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"steps_per_s": round(max(rates), 1), "steps_per_s_median": round(statistics.median(rates), 1),
            "cpu_steps_per_s": round(max(cpu_rates), 1), "loop_steps_per_s": round(1e6 / best["loop"], 1),
            "repeats": repeats, "steps": n, "peak_rss_mb": round(peak_mb, 1), "torch_update_us": round(torch_us, 1),
            "breakdown_us": {key: round(value, 3) for key, value in breakdown.items()}}


BREAKDOWN_ROWS = (  # (key, label, indent): the table bench train prints
    ("mujoco_step", "MuJoCo step (mj_step2 + mj_step1)", 0),
    ("muscle_callbacks", "of which muscle callbacks", 1),
    ("task", "task (target, evaluation, noise, state)", 0),
    ("forward", "network forward (Q(s'), Q(s))", 0),
    ("backward_update", "network backward + update (fused)", 0),
    ("outside_loop", "outside the loop (reset, metrics, files)", 0),
)


def breakdown_table(result: dict) -> str:
    """The breakdown as lines of µs (CPU time) and share of the step."""
    b = result["breakdown_us"]
    step = b["step"]
    lines = [f"  {'part (CPU time per step)':<44}{'us':>7}{'share':>8}"]
    for key, label, indent in BREAKDOWN_ROWS:
        lines.append(f"  {'  ' * indent + label:<44}{b[key]:7.2f}{b[key] / step:8.1%}")
    parts = sum(b[key] for key, _, indent in BREAKDOWN_ROWS if not indent)
    lines.append(f"  {'rest (loop glue; parts timed apart)':<44}{step - parts:7.2f}{(step - parts) / step:8.1%}")
    lines.append(f"  {'learner step (best run)':<44}{step:7.2f}{1:8.1%}")
    lines.append(f"  {'  of which the compiled loop':<44}{b['loop']:7.2f}{b['loop'] / step:8.1%}")
    lines.append(f"  {'wall clock per step (best run)':<44}{b['wall_step']:7.2f}  (+ waiting for the disk, a core)")
    lines.append(f"  {'(TD update by torch autograd, the reference)':<44}{result['torch_update_us']:7.1f}")
    return "\n".join(lines)


def bench_runs(runs: int, steps: int, threads: int, config: str = "ptl_noise") -> dict:
    """Learner steps per second of ``runs`` runs (seeds 0..runs-1) trained together on
    ``threads`` threads (the experiment's way) and one after another, in one process."""
    import tempfile

    from ptl_mj.learn import config as configs
    from ptl_mj.learn import experiment

    base = configs.load(config)
    T = configs.steps(base)
    iterations = max(1, round(steps / T))
    exp = {"name": "bench", "configs": [config], "seeds": list(range(runs)), "single": [], "threads": threads,
           "overrides": {}, "grid": {}, "search": None, "checkpoint_every": None}  # as experiment.load makes it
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


def bench_render(seconds: float = 10.0, preset="default") -> dict:
    """Render a hand-made ``seconds`` s motion (:mod:`ptl_mj.control.open_loop`) to a scratch MP4; time it.

    ``frames_per_s`` counts everything from opening the output to the finished file (GL context,
    drawing, overlays, encoding: :func:`ptl_mj.viz.render.render`); the rollout that makes the
    motion is not timed.
    """
    import tempfile

    from ptl_mj.control.open_loop import trajectory
    from ptl_mj.viz import presets
    from ptl_mj.viz.render import render

    preset = preset if isinstance(preset, presets.Preset) else presets.load(preset)
    traj = trajectory(duration=seconds)
    with tempfile.TemporaryDirectory(prefix="ptl_mj_bench_") as scratch:
        out = Path(scratch) / "bench.mp4"
        stats = render([(traj, "open loop")], out, preset, progress=False)
        size = out.stat().st_size
    return {"frames_per_s": round(stats["frames"] / stats["wall_s"], 2), "frames": stats["frames"],
            "wall_s": round(stats["wall_s"], 2), "motion_s": seconds, "fps": preset.fps,
            "size": f"{stats['width']}x{stats['height']}", "preset": preset.name, "mp4_bytes": size,
            "gl": os.environ.get("MUJOCO_GL", "auto")}


def _positive(**values) -> None:
    for name, value in values.items():
        if value is not None and not value > 0:
            raise CommandError(f"--{name.replace('_', '-')} must be positive, got {value}")


def _loaded(what: str, load, name):
    """``load(name)``; a name it refuses is one ``error:`` line naming the option."""
    try:
        return load(name)
    except ValueError as err:
        raise CommandError(f"--{what} {name}: {err}") from None


def _run_step(args) -> dict:
    _positive(steps=args.steps, repeats=args.repeats)
    result = bench_step(args.steps, args.repeats, args.python_callbacks, args.model)
    print(f"{args.model}: muscle arm: {result['muscle_us']:.2f} us/step   motor arm: {result['motor_us']:.2f} us/step   "
          f"ratio: {result['ratio']:.2f}")
    return result


def _run_env(args) -> dict:
    _positive(steps=args.steps, repeats=args.repeats)
    result = bench_env(args.steps, args.repeats)
    print(f"env.step: {result['env_step_us']:.2f} us   bare mj_step: {result['physics_step_us']:.2f} us   "
          f"ratio: {result['ratio']:.2f}")
    return result


def _run_train(args) -> dict:
    from ptl_mj.learn import config as configs

    _positive(steps=args.steps, repeats=args.repeats, runs=args.runs, threads=args.threads)
    _loaded("config", configs.load, args.config)
    _loaded("model", lambda m: model_config(args.config, m), args.model)
    if args.runs is not None:
        result = bench_runs(args.runs, args.steps, args.threads, args.config)
        print(f"batched: {result['batched_steps_per_s']:,.0f} steps/s   sequential: "
              f"{result['sequential_steps_per_s']:,.0f} steps/s   speedup: {result['speedup']:.2f}")
        return result
    result = bench_train(args.steps, args.repeats, args.config, args.model)
    result["model"] = args.model or configs.load(args.config).model
    print(breakdown_table(result))
    print(f"learner: {result['steps_per_s']:,.0f} steps/s best, {result['steps_per_s_median']:,.0f} median "
          f"of {result['repeats']}, {result['cpu_steps_per_s']:,.0f} per CPU second (the compiled loop "
          f"alone {result['loop_steps_per_s']:,.0f})   "
          f"peak memory: {result['peak_rss_mb']:.0f} MB   5 M steps: {5e6 / result['steps_per_s']:.0f} s")
    return result


def _run_render(args) -> dict:
    from ptl_mj.viz import presets

    if not math.isfinite(args.seconds):
        raise CommandError(f"--seconds must be finite, got {args.seconds}")
    _positive(seconds=args.seconds)
    result = bench_render(args.seconds, _loaded("preset", presets.load, args.preset))
    print(f"render: {result['frames']} frames ({result['size']}, preset {result['preset']}) in "
          f"{result['wall_s']:.1f} s: {result['frames_per_s']:.1f} frames/s")
    return result


def _args_step(p) -> None:
    p.add_argument("--steps", type=int, default=5000, help="steps per timing (default 5000)")
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the best is kept (default 5)")
    p.add_argument("--python-callbacks", action="store_true", help="time the Python fallback callbacks instead of "
                   "the C ones")
    p.add_argument("--model", default="arm", help="arm (the paper arm, default), arm26, or an MJCF path")


def _args_env(p) -> None:
    p.add_argument("--steps", type=int, default=5000, help="steps per timing (default 5000)")
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the best is kept (default 5)")


def _args_train(p) -> None:
    p.add_argument("--steps", type=int, default=200_000, help="learner steps per timed run, rounded to "
                   "whole iterations (default 200000: 20 iterations of T = 10,000)")
    p.add_argument("--repeats", type=int, default=5, help="timed runs; best and median are reported (default 5)")
    p.add_argument("--config", default="ptl_noise", help="config to time (default ptl_noise)")
    p.add_argument("--model", help="the model to train it on: arm, arm26, or an MJCF path (default: the config's)")
    p.add_argument("--runs", type=int, help="time RUNS runs trained together (batched, on --threads threads) "
                   "against one after another")
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="threads for --runs (default: the CPU "
                   "count)")


def _args_render(p) -> None:
    p.add_argument("--seconds", type=float, default=10.0, help="length of the motion (default 10)")
    p.add_argument("--preset", default="default", help="render preset name or .toml (default default)")


def _gym_main(argv) -> int:
    from ptl_mj.gym import bench as gym_bench  # the gym extra: its own module and options

    return gym_bench.main(argv) or 0


def _sac_main(argv) -> int:
    from ptl_mj.baselines import throughput  # the gym extra: its own module and options

    return throughput.main(argv)


def _ppo_main(argv) -> int:
    from ptl_mj.baselines import throughput  # the gym extra: its own module and options

    return throughput.main_ppo(argv)


def _vec_main(argv) -> int:
    from ptl_mj.gym import bench as gym_bench  # the gym extra: its own module and options

    return gym_bench.main_vec(argv) or 0



# -- sweep: runs per minute one at a time, on threads, on Ray

def sweep_benchmark(runs: int = 8, iterations: int = 20, steps: int = 10_000, cpus: int | None = None,
              config: str = "ptl_noise") -> dict:
    """Runs per minute of one sweep (``runs`` seeds of ``config``, K = ``iterations``, T = ``steps``)
    trained one at a time, on ``cpus`` threads here, and on a Ray of ``cpus`` CPUs started here; checks
    that the three give the same metrics. Ray's start-up (``ray.init``, then until the first trial
    runs: worker processes started, the training code imported) is timed apart from its runs."""
    from ptl_mj.learn import config as configs
    from ptl_mj.learn import experiment, ray_backend

    ray = ray_backend.require_ray()
    cpus = cpus or os.cpu_count() or 1
    exp = {"name": "bench", "path": "bench sweep", "configs": [config], "seeds": list(range(runs)), "single": [],
           "threads": cpus, "checkpoint_every": None, "overrides": {}, "grid": {}, "search": None}
    overrides = {"iterations": iterations, **configs.step_overrides(steps=steps)}
    result, walls = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        experiment.run({**exp, "seeds": [0, 1]}, tmp / "warm-up", {"iterations": 1, "task": {"duration": 0.1}},
                       threads=2, progress=False)  # compiled code and imports, once
        for label, threads in (("sequential", 1), ("threads", cpus)):
            t0 = time.perf_counter()
            experiment.run(exp, tmp / label, overrides, threads=threads, progress=False)
            walls[label] = time.perf_counter() - t0
            print(f"  {label}: {runs} runs x {iterations} x {steps} steps on {threads} thread(s) in "
                  f"{walls[label]:.1f} s", flush=True)
        os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
        t0 = time.perf_counter()
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False, configure_logging=False,
                 object_store_memory=256 * 2**20)
        result["ray_startup_s"] = round(time.perf_counter() - t0, 2)
        try:
            t0 = time.perf_counter()
            summary = ray_backend.run(exp, tmp / "ray", overrides, progress=False)
            walls["ray"] = time.perf_counter() - t0 - summary["first_trial_s"]
            result["ray_startup_s"] = round(result["ray_startup_s"] + summary["first_trial_s"], 2)
        finally:
            ray.shutdown()
        print(f"  ray: started in {result['ray_startup_s']:.1f} s (ray.init, then workers up and the first trial "
              f"running), then {runs} runs in {walls['ray']:.1f} s on {cpus} CPU(s)", flush=True)
        strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
        same = all(strip(rundir.read_metrics(tmp / label / f"{config}-seed{s}")) ==
                   strip(rundir.read_metrics(tmp / "sequential" / f"{config}-seed{s}"))
                   for label in ("threads", "ray") for s in range(runs))
    for label in ("sequential", "threads", "ray"):
        result[f"{label}_runs_per_min"] = round(runs / walls[label] * 60, 2)
    result["metrics_equal"] = same
    return {k: result[k] for k in ("sequential_runs_per_min", "threads_runs_per_min", "ray_runs_per_min",
                                   "ray_startup_s", "metrics_equal")}


def _sweep_main(argv) -> int:
    """``python -m ptl_mj.bench sweep [--runs N] [-K K] [-T T] [--cpus C]``."""
    from ptl_mj.learn import config as configs
    from ptl_mj.learn import ray_backend  # the ray extra

    parser = argparse.ArgumentParser(prog="python -m ptl_mj.bench sweep", description=sweep_benchmark.__doc__)
    parser.add_argument("--runs", type=int, default=8, help="runs in the sweep (default 8)")
    parser.add_argument("--iterations", "-K", type=int, default=20, help="iterations per run (default 20)")
    parser.add_argument("--steps", "-T", type=int, default=10_000, help="steps per iteration (default 10000)")
    parser.add_argument("--cpus", type=int, default=os.cpu_count() or 1, help="threads, and Ray's CPUs "
                        "(default: the CPU count)")
    parser.add_argument("--config", default="ptl_noise", help="config to sweep over seeds (default ptl_noise)")
    args = parser.parse_args(argv)
    for key in ("runs", "iterations", "steps", "cpus"):
        if getattr(args, key) < 1:
            parser.error(f"--{key} must be >= 1")
    try:
        result = sweep_benchmark(args.runs, args.iterations, args.steps, args.cpus, args.config)
    except (ray_backend.BackendError, configs.ConfigError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"sequential {result['sequential_runs_per_min']:.1f} runs/min   threads {result['threads_runs_per_min']:.1f}"
          f"   ray {result['ray_runs_per_min']:.1f} (start-up {result['ray_startup_s']:.1f} s)   metrics equal: "
          f"{'yes' if result['metrics_equal'] else 'NO'}")
    print(json.dumps(result))
    if not result["metrics_equal"]:  # the same runs gave other metrics on Ray: the measurement does not hold
        print("error: the runs' metrics on Ray differ from those on threads", file=sys.stderr)
        return 1
    return 0


# Sub-commands measured here: name -> (help, add its options, run it; returns the JSON printed last)
MEASURED = {
    "step": ("µs per physics step, muscles vs motors", _args_step, _run_step),
    "env": ("µs per env.step of the ptl_arm task vs per bare physics step", _args_env, _run_env),
    "train": ("learner steps per second, where a step's time goes, peak memory", _args_train, _run_train),
    "render": ("frames per second of an off-screen video", _args_render, _run_render),
}
# Sub-commands with their own module and options: name -> (help, main(argv) -> exit status)
DELEGATED = {
    "gym": ("steps/s of the Gymnasium env vs dm_control env.step vs bare mj_step (ptl_mj.gym.bench)", _gym_main),
    "vec": ("steps/s of the batched env for N arms vs bare mj_step x cores, gym, Sync/Async/SubprocVecEnv "
            "(ptl_mj.gym.bench)", _vec_main),
    "sac": ("samples/s of SAC training on the batched env: SB3 vs SBX, minibatch and gradient steps "
            "(ptl_mj.baselines.throughput)", _sac_main),
    "ppo": ("samples/s of PPO training on the batched env: SB3 vs SBX, rollout, minibatch and epochs "
            "(ptl_mj.baselines.throughput)", _ppo_main),
    "sweep": ("runs/minute of a sweep: one at a time, on threads, on Ray (the ray extra)", _sweep_main),
}


class _Tee:
    """A text stream that writes to ``stream`` and keeps the lines written (the result's JSON line)."""

    def __init__(self, stream):
        self.stream, self.text = stream, []

    def write(self, text):
        self.text.append(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()

    def __getattr__(self, name):  # the rest of a text stream (encoding, isatty, ...): the stream's
        return getattr(self.stream, name)

    def last_json(self):
        """The last line that parses as a JSON object, or None."""
        for line in reversed("".join(self.text).splitlines()):
            if line.startswith("{"):
                try:
                    return json.loads(line)
                except ValueError:
                    continue
        return None


def record(argv, result: dict, load_before: tuple) -> dict:
    """The committed form of one benchmark: the command, when and where it ran (the provenance record:
    versions, commit, lock, CPU), the load average before and after, and its result (the JSON line)."""
    from datetime import datetime, timezone

    from ptl_mj import provenance
    return {"command": "python -m ptl_mj.bench " + " ".join(argv),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "load_average": {"before": list(load_before), "after": list(os.getloadavg())},
            "cpus": os.cpu_count(), "provenance": provenance.record(), "result": result}


def _run(what: str, args, rest) -> int:
    if what in DELEGATED:
        return DELEGATED[what][1](rest)
    print(json.dumps(MEASURED[what][2](args)))
    return 0


@command("bench: interrupted; nothing was written")
def main(argv=None) -> int:
    """``python -m ptl_mj.bench [--record FILE] WHAT [options]``; the exit status: 0 done, 2 bad
    input, 1 a failure of the machine or a measurement that does not hold, 130 Ctrl-C. ``--record``
    also writes :func:`record` of the run to FILE (as JSON) once it succeeds."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--record", metavar="FILE", type=Path,
                        help="also write the command, date, load, provenance and result to FILE (JSON)")
    sub = parser.add_subparsers(dest="what", required=True)
    for name, (help_text, add_arguments, _) in MEASURED.items():
        add_arguments(sub.add_parser(name, help=help_text))
    for name, (help_text, _) in DELEGATED.items():
        sub.add_parser(name, help=help_text, add_help=False)
    args, rest = parser.parse_known_args(argv)
    if args.what not in DELEGATED:
        args = parser.parse_args(argv)
    if args.record is None:
        return _run(args.what, args, rest)
    if args.record.suffix != ".json" or not args.record.parent.is_dir():
        raise CommandError(f"--record {args.record}: give a .json file in an existing folder")
    measured = argv[argv.index(args.what):]
    load_before, tee = os.getloadavg(), _Tee(sys.stdout)
    stdout, sys.stdout = sys.stdout, tee
    try:
        status = _run(args.what, args, rest)
    finally:
        sys.stdout = stdout
    result = tee.last_json()
    if status == 0 and result is not None:
        write_json(args.record, record(measured, result, load_before))
        print(f"recorded in {args.record}")
    return status


if __name__ == "__main__":
    sys.exit(main())
