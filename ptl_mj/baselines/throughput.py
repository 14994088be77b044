"""``python -m ptl_mj.bench sac``: samples per second of SAC's training on the batched environment,
Stable-Baselines3's (torch) against SBX's (its JAX port, ``pip install sbx-rl``, measured when it
is installed), at a baseline config's settings with ``--envs``, ``--batch-size`` and
``--gradient-steps`` overriding them. SAC's cost is its gradient step, not the environment: the
question this answers is which settings and which implementation train the most samples per hour.

Each implementation first trains ``--warmup`` agent steps (past ``learning_starts``, and JAX's
compilation), then ``--steps`` more are timed by the wall clock. The last line printed is JSON:
``{impl: {samples_per_s, ms_per_gradient_step, samples_per_hour, ...}}`` for each implementation
measured.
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
BUDGET = 5_000_000  # the sample budget the replay buffer is sized for, as in the committed runs
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "train" / "baselines" / "sac.toml"


def _sbx_agent(cfg: dict, env, seed: int):
    """SBX's SAC with :func:`ptl_mj.baselines.train.agent`'s settings (the ones SBX shares)."""
    from sbx import SAC

    b = cfg["baselines"]
    return SAC("MlpPolicy", env, learning_rate=b["learning_rate"], gamma=b["gamma"], seed=seed,
               buffer_size=min(b["buffer_size"], cfg["steps"] // b["action_repeat"]),
               batch_size=b["batch_size"], learning_starts=b["learning_starts"], tau=b["tau"],
               train_freq=b["train_freq"], gradient_steps=b["gradient_steps"], ent_coef=b["ent_coef"],
               policy_kwargs={"net_arch": list(b["net"])}, verbose=0)


def measure(cfg: dict, impl: str, steps: int, warmup: int) -> dict:
    """Samples/s of ``impl`` training SAC on ``cfg``'s environments: ``steps`` agent steps timed
    after ``warmup`` untimed ones."""
    import torch

    torch.set_num_threads(1)  # as every baseline run
    vec = train.vec_env(cfg)
    try:
        model = train.agent(cfg, vec, cfg["seed"]) if impl == "sb3" else _sbx_agent(cfg, vec, cfg["seed"])
        model.learn(warmup)
        start = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        wall = time.perf_counter() - start
    finally:
        vec.close()
    b = cfg["baselines"]
    samples = steps * b["action_repeat"]
    gradient_steps = steps / (b["envs"] * b["train_freq"]) * b["gradient_steps"]
    return {"impl": impl, "envs": b["envs"], "batch_size": b["batch_size"], "gradient_steps": b["gradient_steps"],
            "wall_s": round(wall, 2), "samples_per_s": round(samples / wall, 1),
            "ms_per_gradient_step": round(1000 * wall / gradient_steps, 3),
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
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.bench sac", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                        help="a SAC baseline config (default train/baselines/sac.toml)")
    parser.add_argument("--envs", type=int, help="arms per step (baselines.envs)")
    parser.add_argument("--batch-size", type=int, help="the minibatch (baselines.batch_size)")
    parser.add_argument("--gradient-steps", type=int, help="gradient steps per step (baselines.gradient_steps)")
    parser.add_argument("--steps", type=int, default=2000, help="agent steps timed (default 2000)")
    parser.add_argument("--warmup", type=int, default=2000, help="agent steps trained first, untimed (default 2000)")
    parser.add_argument("--impl", nargs="+", choices=IMPLEMENTATIONS, default=list(IMPLEMENTATIONS),
                        help="which implementations (default both; SBX only where installed)")
    args = parser.parse_args(argv)
    for name in ("steps", "warmup"):
        if getattr(args, name) < 1:
            raise configs.ConfigError(f"--{name} must be >= 1, got {getattr(args, name)}")
    raw = read_toml(args.config)
    overrides = {"envs": args.envs, "batch_size": args.batch_size, "gradient_steps": args.gradient_steps}
    raw["baselines"] = {**raw.get("baselines", {}), **{k: v for k, v in overrides.items() if v is not None}}
    cfg = configs.build("sac", None, False, BUDGET, None, raw=raw, source=str(args.config))
    if cfg["baselines"]["learning_starts"] >= args.warmup:
        raise configs.ConfigError(f"--warmup must exceed baselines.learning_starts = {cfg['baselines']['learning_starts']}")
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    results = {}  # (JAX on one core, as torch: set before SBX imports it)
    for impl in args.impl:
        if not _installed(impl):
            print(f"{impl}: not installed (pip install sbx-rl); skipped", flush=True)
            continue
        result = measure(cfg, impl, args.steps, args.warmup)
        print(f"{impl}: {result['samples_per_s']:,.0f} samples/s, {result['ms_per_gradient_step']:.1f} ms per gradient "
              f"step of {result['batch_size']}, {result['samples_per_hour'] / 1e6:.2f} M samples per hour", flush=True)
        results[impl] = result
    print(json.dumps(results))
    return 0
