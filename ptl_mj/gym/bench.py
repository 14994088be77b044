"""``python -m ptl_mj.bench gym``: steps per second of ``env.step`` through the Gymnasium wrapper
(made by ``gymnasium.make``, with its default checker and order wrappers), of the dm_control
``env.step`` it wraps and of a bare ``mj_step`` of the same arm, interleaved in one run; the best
of ``repeats`` is kept, each rate counted in the process's CPU time. The last line printed is JSON
``{"gym_steps_per_s": ..., "dm_control_steps_per_s": ..., "mj_step_steps_per_s": ..., "overhead": ...}``,
``overhead`` = dm_control steps/s ÷ Gymnasium steps/s − 1 (the wrapper's added cost per step).
"""

from __future__ import annotations

import json
import os
import threading
import time

import gymnasium
import mujoco
import numpy as np

import ptl_mj.gym  # noqa: F401  (registers the ids)
from ptl_mj import suite

_EXCITATIONS = (0.3, 0.1, 0.2, 0.1)  # cycled over the model's muscles (action())


def action(muscles: int) -> np.ndarray:
    """The benchmark's constant excitations for N ``muscles``: :data:`_EXCITATIONS` repeated to N."""
    return np.resize(np.array(_EXCITATIONS), muscles)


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
    excitation = action(denv.task.muscles)
    action32 = excitation.astype(np.float32)
    try:
        timings = {"gym": [], "dm_control": [], "mj_step": []}
        for r in range(repeats + 1):  # the first round warms up (JIT, caches) and is not kept
            n = 200 if r == 0 else steps
            genv.reset(seed=0)
            gym_rate = _time(lambda: genv.step(action32), n)
            denv.reset()
            dm_rate = _time(lambda: denv.step(excitation), n)
            denv.reset()
            data.ctrl[denv.physics.model_ids.muscles] = excitation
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


# -- python -m ptl_mj.bench vec
VEC_ENVS = (1, 8, 64, 256)


def _vec_rate(step, actions, steps: int) -> tuple[float, float]:
    """(arm-steps per wall second, per CPU second of this process) of ``steps`` calls of ``step``
    on ``actions[k % len]``: the wall rate is what a learner sees, the CPU rate what the cores
    cost, whatever else runs on the machine."""
    n = actions.shape[1]
    wall, cpu = time.perf_counter(), time.process_time()
    for k in range(steps):
        step(actions[k % actions.shape[0]])
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return steps * n / wall, steps * n / max(cpu, 1e-9)


def bench_vec(envs=VEC_ENVS, arm_steps: int = 16_000, repeats: int = 3, max_processes: int = 8,
              num_threads: int | None = None) -> dict:
    """Steps/s of the batched env for each N in ``envs``, interleaved with its comparisons (a bare
    compiled ``mj_step`` loop, one such loop per core at once, the single Gymnasium env,
    ``SyncVectorEnv``/``AsyncVectorEnv`` of it, SB3's ``SubprocVecEnv`` of it, and the SB3
    adapter); best of ``repeats``. Process-based vectorisers (one process per env) only up to
    ``max_processes`` envs."""
    from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from ptl_mj.gym.env import ReachEnv
    from ptl_mj.gym.sb3 import ReachSB3VecEnv
    from ptl_mj.gym.vec import ReachVectorEnv, available_cores
    from ptl_mj.learn.episode import physics_steps

    cores = available_cores()
    result = {"cores": cores, "arm_steps_per_timing": arm_steps, "n": {}}
    bare_env = suite.load("ptl_arm", "reach_stable", task_kwargs={"random": 0, "duration": 10.0})
    model, data = bare_env.physics.model.ptr, bare_env.physics.data.ptr
    controls = np.full((arm_steps, model.nu), 0.2)
    physics_steps(model, data, controls[:10])
    single = gymnasium.make("ptl_mj/ReachStable-v0", duration=10.0)

    def bare() -> float:
        bare_env.reset()
        start = time.process_time()
        physics_steps(model, data, controls)
        return arm_steps / (time.process_time() - start)

    def single_rate() -> float:
        single.reset(seed=0)
        a = action(bare_env.task.muscles).astype(np.float32)
        n = min(arm_steps, 5000)
        return _time(lambda: single.step(a), n)

    # the limit measured: one bare loop per core, all at once, each on its own arm (the cores'
    # shared caches, memory bandwidth and clock are then what they are under the batch)
    others = [suite.load("ptl_arm", "reach_stable", task_kwargs={"random": 0, "duration": 10.0})
              for _ in range(cores - 1)]

    def bare_all_cores() -> float:
        envs = [bare_env, *others]
        for env in envs:
            env.reset()
        threads = [threading.Thread(target=physics_steps, args=(env.physics.model.ptr, env.physics.data.ptr, controls))
                   for env in envs]
        start = time.perf_counter()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        return len(envs) * arm_steps / (time.perf_counter() - start)

    bare_rates, parallel_rates, single_rates = [], [], []
    try:
        for n in envs:
            steps = max(20, arm_steps // n)
            duration = ((repeats + 1) * steps + 10) * suite.ptl_arm.TIMESTEP  # no episode ends inside
            kw = {"duration": duration}
            rng = np.random.default_rng(0)
            actions = rng.uniform(0.0, 0.4, (min(steps, 64), n, 4)).astype(np.float32)
            makers = {
                "vec": lambda: ReachVectorEnv(n, num_threads=num_threads if num_threads is None else min(num_threads, n), **kw),
                "sync": lambda: SyncVectorEnv([lambda: ReachEnv(**kw) for _ in range(n)]),
                "sb3": lambda: ReachSB3VecEnv("ptl_mj/ReachStable-v0", n, num_threads=num_threads if num_threads is None else min(num_threads, n), **kw),
            }
            if n <= max_processes:
                makers["async"] = lambda: AsyncVectorEnv([lambda: ReachEnv(**kw) for _ in range(n)],
                                                         context="forkserver")
                makers["subproc"] = lambda: SubprocVecEnv([lambda: ReachEnv(**kw) for _ in range(n)],
                                                          start_method="forkserver")
            made = {}
            try:
                for name, make in makers.items():
                    made[name] = make()
                rates = {name: [] for name in made}
                cpu_rates = []
                for r in range(repeats + 1):
                    for name, env in made.items():
                        if name in ("sb3", "subproc"):
                            if r == 0:
                                env.seed(0)
                                env.reset()

                            def step(a, env=env):
                                env.step_async(a)
                                env.step_wait()
                        else:
                            if r == 0:
                                env.reset(seed=0)
                            step = env.step
                        wall, cpu = _vec_rate(step, actions, steps if r else 2)
                        if r:
                            rates[name].append(wall)
                            if name == "vec":
                                cpu_rates.append(cpu)
                    if r:
                        bare_rates.append(bare())
                        parallel_rates.append(bare_all_cores())
                        single_rates.append(single_rate())
                row = {f"{name}_steps_per_s": round(max(v), 1) for name, v in rates.items()}
                row["vec_threads"] = made["vec"].num_threads
                row["vec_cpu_us_per_step"] = round(1e6 / max(cpu_rates), 4)
                result["n"][str(n)] = row
                _print_vec_row(n, row, max(bare_rates), cores, max(single_rates), max(parallel_rates))
            finally:
                for env in made.values():
                    env.close()
    finally:
        single.close()
        for env in (bare_env, *others):
            env.physics.free()
    # the rows printed as they came compare with the bare rates measured so far; the JSON with
    # the best of the whole run
    for row in result["n"].values():
        row.update(_vec_ratios(row, max(bare_rates), cores, max(parallel_rates)))
    result["load_average"] = round(os.getloadavg()[0], 2)  # the other processes' share of the cores
    result["mj_step_steps_per_s"] = round(max(bare_rates), 1)
    result["limit_steps_per_s"] = round(max(bare_rates) * cores, 1)
    result["all_cores_mj_step_steps_per_s"] = round(max(parallel_rates), 1)
    result["gym_steps_per_s"] = round(max(single_rates), 1)
    return result


def _vec_ratios(row, mj, cores, all_cores) -> dict:
    """A row's batched rate against a bare ``mj_step`` (``mj`` steps/s): its CPU cost per arm-step
    in bare steps, its fraction of ``mj`` × the cores and of ``all_cores`` (the bare loops at once)."""
    return {"vec_cost_vs_mj_step": round(mj * row["vec_cpu_us_per_step"] / 1e6, 3),
            "vec_fraction_of_limit": round(row["vec_steps_per_s"] / (mj * cores), 3),
            "vec_fraction_of_all_cores": round(row["vec_steps_per_s"] / all_cores, 3)}


def _print_vec_row(n, row, mj, cores, gym_rate, all_cores) -> None:
    others = "  ".join(f"{name} {row[f'{name}_steps_per_s']:,.0f}" for name in ("sync", "async", "subproc", "sb3")
                       if f"{name}_steps_per_s" in row)
    ratios = _vec_ratios(row, mj, cores, all_cores)
    print(f"N={n:<4} batched {row['vec_steps_per_s']:>11,.0f} steps/s on {row['vec_threads']} threads "
          f"({100 * ratios['vec_fraction_of_limit']:.0f} % of bare mj_step × {cores} = {mj * cores:,.0f}; "
          f"{100 * ratios['vec_fraction_of_all_cores']:.0f} % of {cores} bare loops at once = {all_cores:,.0f}; "
          f"{row['vec_cpu_us_per_step']:.2f} µs CPU per arm-step = {ratios['vec_cost_vs_mj_step']:.2f} × mj_step)   "
          f"single gym {gym_rate:,.0f}  {others}", flush=True)


def main_vec(argv=None) -> int:
    """``python -m ptl_mj.bench vec [--envs 1,8,64,256] [--arm-steps K] [--repeats R] [--max-processes P]
    [--threads T] [--helper-polls P]``."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m ptl_mj.bench vec",
        description="Steps/s of the batched env (ptl_mj.gym.vec) for N arms against a bare compiled mj_step "
                    "loop × the cores, the single Gymnasium env, Gymnasium's SyncVectorEnv/AsyncVectorEnv and "
                    "SB3's SubprocVecEnv of it, and the SB3 adapter; interleaved, best of R. Last line: JSON.")
    parser.add_argument("--envs", default=",".join(map(str, VEC_ENVS)),
                        help="comma-separated numbers of arms (default 1,8,64,256)")
    parser.add_argument("--arm-steps", type=int, default=16_000, help="arm-steps per timing (default 16000)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best is kept (default 3)")
    parser.add_argument("--max-processes", type=int, default=8,
                        help="AsyncVectorEnv/SubprocVecEnv (a process per env) only up to this N (default 8)")
    parser.add_argument("--threads", type=int, default=None, help="the batched env's num_threads (default: the cores)")
    parser.add_argument("--helper-polls", type=int, default=None,
                        help="polls of the step counter before a helper thread sleeps (default "
                             "ptl_mj.gym.vec.HELPER_POLLS; 0: helpers sleep after every step)")
    args = parser.parse_args(argv)
    try:
        envs = tuple(int(x) for x in args.envs.split(","))
    except ValueError:
        parser.error(f"--envs must be comma-separated integers, got {args.envs!r}")
    if any(n <= 0 for n in envs) or args.arm_steps <= 0 or args.repeats <= 0 or args.max_processes < 0:
        parser.error("--envs, --arm-steps and --repeats must be positive, --max-processes >= 0")
    from ptl_mj.gym import vec

    if args.threads is not None and not 0 < args.threads <= vec.available_cores():
        parser.error(f"--threads must lie in [1, {vec.available_cores()}] (the cores this process may use)")
    if args.helper_polls is not None and args.helper_polls < 0:
        parser.error("--helper-polls must be >= 0")
    polls = vec.HELPER_POLLS
    try:
        vec.HELPER_POLLS = polls if args.helper_polls is None else args.helper_polls
        print(f"helper threads poll {vec.HELPER_POLLS} times before they sleep", flush=True)
        result = bench_vec(envs, args.arm_steps, args.repeats, args.max_processes, args.threads)
        result["helper_polls"] = vec.HELPER_POLLS
    finally:
        vec.HELPER_POLLS = polls
    print(json.dumps(result))
    return 0
