"""Baseline run configs: what ``python -m ptl_mj.baselines`` trains, as one TOML document.

========================  ================================================================
key                       meaning
========================  ================================================================
``name``                  the run's group (``figures`` groups runs by it): ``ppo``, ``sac_phased``, …
``seed``                  seeds SB3 (torch, NumPy, action sampling) and the environments' noise
``steps``                 the sample budget: environment steps of 1 ms (agent steps × action_repeat)
``[task]``                ``name`` (``reach_stable`` or ``reach_unstable``) and any keyword of the
                          task (``ptl_mj.suite.ptl_arm.reach_stable``): only those given here are
                          passed, the rest keep the task's defaults; ``false`` for a noise is off
``[baselines]``           ``algo`` (``ppo`` or ``sac``) and the agent's settings, :data:`COMMON`
                          plus :data:`PPO` or :data:`SAC` (SB3's names where SB3 has them)
========================  ================================================================

Every key has a default; an unknown key, or a value of the wrong type, is a :class:`ConfigError`
naming it.
"""

from __future__ import annotations

import copy
import math

from ptl_mj.files import InputError, parse_toml

ALGOS = ("ppo", "sac")
TASKS = ("reach_stable", "reach_unstable")
# SB3's defaults except where a trial on reach_stable (seed 0, 100k samples; results/baselines/TUNING.md)
# did better: action_repeat 10 (both), PPO's actions in [0, 1] and n_steps 512 agent steps
COMMON = {
    "reward": "tracking",  # ptl_mj.gym.ReachEnv's reward=: tracking (rad), hand (m), evaluation
    "symmetric_actions": True,  # actions in [-1, 1] (SB3's advice), mapped to u = (a + 1) / 2
    "action_repeat": 10,  # each agent action is held this many 1 ms steps (1: the task's control rate)
    "envs": 1,  # environments stepped together (SB3 DummyVecEnv; each has its own phase d)
    "normalize_obs": True,  # VecNormalize running mean/std of the observation (tendon forces are ~100 N)
    "normalize_reward": False,  # VecNormalize of the return
    "net": [64, 64],  # hidden layers of the policy and value (or Q) networks
    "learning_rate": 3e-4,
    "gamma": 0.99,  # discount per agent step
}
PPO = {"symmetric_actions": False, "n_steps": 512, "batch_size": 64, "n_epochs": 10, "gae_lambda": 0.95,
       "clip_range": 0.2, "ent_coef": 0.0, "log_std_init": 0.0}
SAC = {"buffer_size": 1_000_000, "batch_size": 256, "learning_starts": 1000, "tau": 0.005, "train_freq": 1,
       "gradient_steps": 1, "ent_coef": "auto", "net": [256, 256]}
AGENT = {"ppo": PPO, "sac": SAC}


class ConfigError(InputError):
    """A baseline config that cannot be used; the message names the key."""


def defaults(algo: str) -> dict:
    """The defaults of the ``[baselines]`` table for ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    return {"algo": algo, **copy.deepcopy(COMMON), **copy.deepcopy(AGENT[algo])}


def run_name(algo: str, phased: bool) -> str:
    return f"{algo}_phased" if phased else algo


def build(algo: str, task: str, phased: bool, steps: int, seed: int, noise: bool = True,
          raw: dict | None = None, source: str = "config") -> dict:
    """A resolved config from the command line's choices and an optional parsed TOML ``raw``
    (whose ``[baselines]`` and ``[task]`` entries override the defaults; the command line's
    ``algo``, ``task``, ``phased``, ``steps`` and ``seed`` override ``raw``)."""
    raw = copy.deepcopy(raw or {})
    unknown = sorted(set(raw) - {"name", "seed", "steps", "task", "baselines"})
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; "
                          "valid: name, seed, steps, [task], [baselines]")
    agent = defaults(algo)
    for key, value in _table(raw, "baselines", source).items():
        if key == "algo":
            continue
        if key not in agent:
            raise ConfigError(f"{source}: unknown key baselines.{key!r} for {algo}; valid: {', '.join(agent)}")
        agent[key] = _typed(source, f"baselines.{key}", agent[key], value)
    task_table = {k: v for k, v in _table(raw, "task", source).items() if k not in ("name", "phased")}
    if task not in TASKS:
        raise ConfigError(f"unknown task {task!r}; valid: {', '.join(TASKS)}")
    if not noise:
        task_table.update(sensor_noise=False, execution_noise=False)
    cfg = {"name": str(raw.get("name", run_name(algo, phased))), "seed": seed, "steps": steps,
           "task": {"name": task, "phased": bool(phased), **task_table}, "baselines": agent}
    check(cfg, source)
    return cfg


def check(cfg: dict, source: str = "config") -> None:
    """Range checks of the values a type check cannot catch."""
    b = cfg["baselines"]
    if not isinstance(cfg["seed"], int) or cfg["seed"] < 0:
        raise ConfigError(f"seed (--seed) must be an integer >= 0, got {cfg['seed']!r}")
    if not isinstance(cfg["steps"], int) or cfg["steps"] < b["action_repeat"]:
        raise ConfigError(f"steps (--steps) must be an integer >= action_repeat ({b['action_repeat']}), "
                          f"got {cfg['steps']!r}")
    for key in ("action_repeat", "envs", "n_steps", "batch_size", "n_epochs", "buffer_size", "train_freq",
                "gradient_steps"):
        if key in b and b[key] < 1:
            raise ConfigError(f"{source}: baselines.{key} must be >= 1, got {b[key]}")
    if not b["net"] or any(n < 1 for n in b["net"]):
        raise ConfigError(f"{source}: baselines.net must list positive layer widths, got {b['net']}")
    for key in ("learning_rate",):
        if not b[key] > 0:
            raise ConfigError(f"{source}: baselines.{key} must be > 0, got {b[key]}")
    if not 0 < b["gamma"] <= 1:
        raise ConfigError(f"{source}: baselines.gamma must lie in (0, 1], got {b['gamma']}")
    from ptl_mj.gym.env import REWARDS

    if b["reward"] not in REWARDS:
        raise ConfigError(f"{source}: baselines.reward must be one of {', '.join(REWARDS)}, got {b['reward']!r}")
    if b["algo"] == "sac" and isinstance(b["ent_coef"], str) and not b["ent_coef"].startswith("auto"):
        raise ConfigError(f"{source}: baselines.ent_coef must be a number or 'auto' (or 'auto_0.1'), "
                          f"got {b['ent_coef']!r}")


def task_kwargs(cfg: dict) -> dict:
    """Keywords for ``ptl_mj.gym.ReachEnv`` from ``[task]`` (``false`` noises become None)."""
    out = {k: v for k, v in cfg["task"].items() if k != "name"}
    for key in ("sensor_noise", "execution_noise"):
        if out.get(key) is False:
            out[key] = None
    for key in ("goal", "goal_joint_angles", "sensor_noise"):
        if isinstance(out.get(key), list):
            out[key] = tuple(out[key])
    return out


def loads(text: str, source: str) -> dict:
    """A run directory's ``config.toml`` back as the resolved config."""
    raw = parse_toml(text, source)
    try:
        b, t = raw["baselines"], raw["task"]
        return build(b["algo"], t["name"], t.get("phased", True), raw["steps"], raw["seed"], raw=raw,
                     source=source)
    except KeyError as err:
        raise ConfigError(f"{source}: not a baselines config (no {err.args[0]!r})") from None


def _table(raw, key, source) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{source}: [{key}] must be a table")
    return value


def _typed(source, key, default, value):
    if isinstance(default, bool) or isinstance(value, bool):
        if type(value) is not type(default):
            raise ConfigError(f"{source}: {key} must be {type(default).__name__}, got {value!r}")
        return value
    if isinstance(default, float) and isinstance(value, int):
        value = float(value)
    if isinstance(default, list):
        if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise ConfigError(f"{source}: {key} must be a list of integers, got {value!r}")
        return value
    if key.endswith("ent_coef") and isinstance(default, str) and isinstance(value, (int, float)):
        return float(value)  # SAC: a fixed coefficient instead of "auto"
    if not isinstance(value, type(default)):
        raise ConfigError(f"{source}: {key} must be {type(default).__name__}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{source}: {key} must be finite, got {value!r}")
    return value
