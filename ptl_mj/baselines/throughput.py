"""``python -m ptl_mj.bench sac`` and ``bench ppo``: samples per second of an agent's training on
the batched environment, Stable-Baselines3's (torch) against SBX's (its JAX port, ``pip install
sbx-rl``, measured when it is installed), at a baseline config's settings with ``--envs``,
``--batch-size`` and ``--gradient-steps`` (SAC) or ``--n-steps`` and ``--n-epochs`` (PPO)
overriding them. The question this answers is which settings and which implementation train the
most samples per hour, and what a gradient step costs beside the environment.

Each implementation first trains ``--warmup`` agent steps (past ``learning_starts``, a first PPO
update, and JAX's compilation), then ``--steps`` more are timed (PPO: whole rollouts, at least
``--steps``), by the wall clock and by the process's CPU time (which other jobs on a shared
machine do not inflate). The last line printed is JSON: ``{impl: {samples_per_s,
ms_per_gradient_step, samples_per_hour, cpu_s, ...}}`` for each implementation measured.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from ptl_mj.commands import command
from ptl_mj.baselines import config as configs
from ptl_mj.baselines import train
from ptl_mj.files import read_toml

IMPLEMENTATIONS = ("sb3", "sbx")
ALGOS = ("sac", "ppo")
BUDGET = 5_000_000  # the sample budget the replay buffer and schedules are sized for, as in the committed runs
CONFIGS = Path(__file__).resolve().parents[2] / "train" / "baselines"  # the default config: {algo}.toml
# the options that override [baselines] settings, per algorithm: option -> key
OVERRIDES = {"sac": {"envs": "envs", "batch_size": "batch_size", "gradient_steps": "gradient_steps"},
             "ppo": {"envs": "envs", "batch_size": "batch_size", "n_steps": "n_steps", "n_epochs": "n_epochs"}}


def _sbx_agent(cfg: configs.BaselineConfig, env, seed: int):
    """SBX's agent with :func:`ptl_mj.baselines.train.agent`'s settings (the ones SBX shares)."""
    b = cfg.baselines
    if b["algo"] == "ppo":
        from sbx import PPO

        return PPO("MlpPolicy", env, learning_rate=b["learning_rate"], gamma=b["gamma"], seed=seed,
                   n_steps=b["n_steps"], batch_size=b["batch_size"], n_epochs=b["n_epochs"],
                   gae_lambda=b["gae_lambda"], clip_range=b["clip_range"], ent_coef=b["ent_coef"],
                   policy_kwargs={"net_arch": list(b["net"])}, verbose=0)
    from sbx import SAC

    return SAC("MlpPolicy", env, learning_rate=b["learning_rate"], gamma=b["gamma"], seed=seed,
               buffer_size=min(b["buffer_size"], cfg.steps // b["action_repeat"]),
               batch_size=b["batch_size"], learning_starts=b["learning_starts"], tau=b["tau"],
               train_freq=b["train_freq"], gradient_steps=b["gradient_steps"], ent_coef=b["ent_coef"],
               policy_kwargs={"net_arch": list(b["net"])}, verbose=0)


def gradient_steps(b: dict, steps: int) -> float:
    """The gradient steps ``steps`` agent steps of the ``[baselines]`` table ``b`` take."""
    if b["algo"] == "ppo":
        rollout = b["envs"] * b["n_steps"]
        return steps / rollout * b["n_epochs"] * -(-rollout // b["batch_size"])
    return steps / (b["envs"] * b["train_freq"]) * b["gradient_steps"]


def measure(cfg: configs.BaselineConfig, impl: str, steps: int, warmup: int) -> dict:
    """Samples/s of ``impl`` training ``cfg``'s agent on its environments: ``steps`` agent steps
    (PPO: whole rollouts) timed after ``warmup`` untimed ones."""
    import torch

    torch.set_num_threads(1)  # as every baseline run
    vec = train.vec_env(cfg)
    try:
        model = train.agent(cfg, vec, cfg.seed) if impl == "sb3" else _sbx_agent(cfg, vec, cfg.seed)
        model.learn(warmup)
        before = model.num_timesteps
        start, cpu = time.perf_counter(), time.process_time()
        model.learn(steps, reset_num_timesteps=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        steps = model.num_timesteps - before
    finally:
        vec.close()
    b = cfg.baselines
    samples = steps * b["action_repeat"]
    settings = {key: b[key] for key in OVERRIDES[b["algo"]].values()}
    return {"impl": impl, "algo": b["algo"], **settings, "agent_steps": steps, "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2), "samples_per_s": round(samples / wall, 1),
            "ms_per_gradient_step": round(1000 * wall / gradient_steps(b, steps), 3),
            "samples_per_hour": round(3600 * samples / wall)}


def _installed(impl: str) -> bool:
    if impl == "sb3":
        return True
    try:
        import sbx  # noqa: F401
    except ImportError:
        return False
    return True


@command("bench sac: interrupted; nothing was written")
def main(argv=None) -> int:
    """``bench sac``; the exit status: 0 done, 2 bad input."""
    return _main(argv, "sac")


@command("bench ppo: interrupted; nothing was written")
def main_ppo(argv=None) -> int:
    """``bench ppo``; the exit status: 0 done, 2 bad input."""
    return _main(argv, "ppo")


def _main(argv, algo: str) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m ptl_mj.bench {algo}", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=CONFIGS / f"{algo}.toml",
                        help=f"a {algo.upper()} baseline config (default train/baselines/{algo}.toml)")
    parser.add_argument("--envs", type=int, help="arms per step (baselines.envs)")
    parser.add_argument("--batch-size", type=int, help="the minibatch (baselines.batch_size)")
    if algo == "sac":
        parser.add_argument("--gradient-steps", type=int, help="gradient steps per step (baselines.gradient_steps)")
    else:
        parser.add_argument("--n-steps", type=int, help="agent steps per arm per rollout (baselines.n_steps)")
        parser.add_argument("--n-epochs", type=int, help="passes over each rollout (baselines.n_epochs)")
    parser.add_argument("--steps", type=int, default=2000, help="agent steps timed (default 2000)")
    parser.add_argument("--warmup", type=int, default=2000, help="agent steps trained first, untimed (default 2000)")
    parser.add_argument("--impl", nargs="+", choices=IMPLEMENTATIONS, default=list(IMPLEMENTATIONS),
                        help="which implementations (default both; SBX only where installed)")
    args = parser.parse_args(argv)
    for name in ("steps", "warmup"):
        if getattr(args, name) < 1:
            raise configs.ConfigError(f"--{name} must be >= 1, got {getattr(args, name)}")
    raw = read_toml(args.config)
    overrides = {key: getattr(args, option) for option, key in OVERRIDES[algo].items()}
    raw["baselines"] = {**raw.get("baselines", {}), **{k: v for k, v in overrides.items() if v is not None}}
    cfg = configs.build(algo, None, False, BUDGET, None, raw=raw, source=str(args.config))
    if algo == "sac" and cfg.baselines["learning_starts"] >= args.warmup:
        raise configs.ConfigError(f"--warmup must exceed baselines.learning_starts = {cfg.baselines['learning_starts']}")
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    results = {}  # (JAX on one core, as torch: set before SBX imports it)
    for impl in args.impl:
        if not _installed(impl):
            print(f"{impl}: not installed (pip install sbx-rl); skipped", flush=True)
            continue
        result = measure(cfg, impl, args.steps, args.warmup)
        print(f"{impl}: {result['samples_per_s']:,.0f} samples/s, {result['ms_per_gradient_step']:.2f} ms per gradient "
              f"step of {result['batch_size']}, {result['samples_per_hour'] / 1e6:.2f} M samples per hour "
              f"({result['cpu_s']:.1f} s CPU, {result['wall_s']:.1f} s wall)", flush=True)
        results[impl] = result
    print(json.dumps(results))
    return 0
