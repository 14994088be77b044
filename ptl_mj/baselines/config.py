"""Baseline run configs: what ``python -m ptl_mj.baselines`` trains, as one TOML document.

========================  ================================================================
key                       meaning
========================  ================================================================
``name``                  the run's group (``figures`` groups runs by it): ``ppo``, ``sac_phased``, …
``seed``                  seeds SB3 (torch, NumPy, action sampling) and the environments' noise
``steps``                 the sample budget: environment steps of 1 ms (agent steps × action_repeat)
``model``                 ``"arm"`` (the paper arm, the default), ``"arm26"`` or the path of an MJCF
                          file: named here, at the top, as in the learner's configs
``[task]``                ``name`` (``reach_stable`` or ``reach_unstable``) and any keyword of the
                          task (``ptl_mj.suite.ptl_arm.reach_stable``): only those given here are
                          passed, the rest keep the task's defaults; ``false`` for a noise is off
``[baselines]``           ``algo`` (``ppo``, ``sac`` or ``dqn``) and the agent's settings, :data:`COMMON`
                          plus :data:`PPO`, :data:`SAC` or :data:`DQN` (SB3's names where SB3 has them)
========================  ================================================================

Every key has a default; an unknown key, or a value of the wrong type, is a :class:`ConfigError`
naming it. A resolved config is a :class:`BaselineConfig`, the baselines'
:class:`ptl_mj.typed_config.RunConfig`. The type check, the ``[task]`` table as keywords, the reading back of a run's config and
:class:`ConfigError` are :mod:`ptl_mj.typed_config`'s, shared with the learner's configs
(:mod:`ptl_mj.learn.config`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re

from ptl_mj import typed_config
from ptl_mj.suite.task_config import SEEDS
from ptl_mj.typed_config import ConfigError, RunConfig, typed

ALGOS = ("ppo", "sac", "dqn")
OFF_POLICY = ("sac", "dqn")  # the algorithms with a replay buffer
OFF_POLICY_CHECKPOINT_EVERY = 25  # episodes between SAC's and DQN's checkpoints, which write the replay buffer
NAME = re.compile(r"(?!\.+$)[A-Za-z0-9_.-]{1,64}")  # a run group's name: a path component everywhere
TASKS = ("reach_stable", "reach_unstable")
LR_SCHEDULES = ("constant", "linear")  # SB3's learning_rate as a function of the budget's fraction left
# SB3's defaults except where a trial on reach_stable (seed 0, 100k samples; results/baselines/TUNING.md)
# did better: action_repeat 10 (both), PPO's actions in [0, 1] and n_steps 512 agent steps
COMMON = {
    "reward": "tracking",  # ptl_mj.gym.ReachEnv's reward=: tracking (rad), hand (m), evaluation
    "symmetric_actions": True,  # actions in [-1, 1] (SB3's advice), mapped to u = (a + 1) / 2
    "action_repeat": 10,  # each agent action is held this many 1 ms steps (1: the task's control rate)
    "envs": 1,  # environments stepped together (SB3 DummyVecEnv; each has its own phase d)
    "stagger": False,  # arm i's first reach cut after (N - i) / N of it, so the arms' reaches are not in lockstep
    "normalize_obs": True,  # VecNormalize running mean/std of the observation (tendon forces are ~100 N)
    "normalize_reward": False,  # VecNormalize of the return
    "net": [64, 64],  # hidden layers of the policy and value (or Q) networks
    "learning_rate": 3e-4,
    "lr_schedule": "constant",  # or "linear": learning_rate × the budget's fraction left, to 0 at the end
    "gamma": 0.99,  # discount per agent step
}
PPO = {"symmetric_actions": False, "n_steps": 512, "batch_size": 64, "n_epochs": 10, "gae_lambda": 0.95,
       "clip_range": 0.2, "ent_coef": 0.0, "log_std_init": 0.0}
SAC = {"buffer_size": 1_000_000, "batch_size": 256, "learning_starts": 1000, "tau": 0.005, "train_freq": 1,
       "gradient_steps": 1, "ent_coef": "auto", "net": [256, 256]}
# DQN (Mnih et al. 2015) as SB3 has it, over discrete excitation increments (ptl_mj.gym.increments):
# SB3's defaults, and an increment of 0.1 per agent step of action_repeat = 10 ms, the slew rate of
# the paper's Q-network (±0.01 per 1 ms step)
DQN = {"symmetric_actions": False, "increment": 0.1, "learning_rate": 1e-4, "buffer_size": 1_000_000,
       "learning_starts": 100, "batch_size": 32, "tau": 1.0, "train_freq": 4, "gradient_steps": 1,
       "target_update_interval": 10_000, "exploration_fraction": 0.1, "exploration_initial_eps": 1.0,
       "exploration_final_eps": 0.05, "max_grad_norm": 10.0}
AGENT = {"ppo": PPO, "sac": SAC, "dqn": DQN}


@dataclasses.dataclass(frozen=True)
class BaselineConfig(RunConfig):
    """A baseline's resolved config (:func:`build`): the top-level keys, the ``[task]`` table (the
    keywords given, ``name`` and ``phased``) and the ``[baselines]`` table (the agent's settings,
    every one), in the order a run directory's ``config.toml`` has them."""

    name: str
    seed: int
    steps: int
    model: str
    task: dict
    baselines: dict

    @property
    def algo(self) -> str:
        return self.baselines["algo"]


def defaults(algo: str) -> dict:
    """The defaults of the ``[baselines]`` table for ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    return {"algo": algo, **copy.deepcopy(COMMON), **copy.deepcopy(AGENT[algo])}


def run_name(algo: str, phased: bool) -> str:
    return f"{algo}_phased" if phased else algo


def build(algo: str, task: str, phased: bool, steps: int, seed: int, noise: bool = True,
          raw: dict | None = None, source: str = "config") -> BaselineConfig:
    """A resolved config from the command line's choices and an optional parsed TOML ``raw``
    (whose ``model``, ``[baselines]`` and ``[task]`` entries override the defaults; the command
    line's ``task``, ``steps`` and ``seed`` override ``raw``'s, and ``task`` or ``seed`` None takes
    ``raw``'s or the default; ``raw``'s ``baselines.algo``, if any, must be ``algo``)."""
    raw = copy.deepcopy(raw or {})
    if task is None:
        task = _table(raw, "task", source).get("name", "reach_stable")
    if seed is None:
        seed = raw.get("seed", typed_config.DEFAULT_SEED)
    if "model" in _table(raw, "task", source):
        raise ConfigError(f"{source}: task.model: the model is named at the top of the config "
                          f"(model = {raw['task']['model']!r}), not in [task]")
    from ptl_mj.learn.config import checked_model

    model = checked_model(source, raw.get("model", typed_config.DEFAULT_MODEL))
    if "algo" in _table(raw, "baselines", source) and raw["baselines"]["algo"] != algo:
        raise ConfigError(f"{source}: baselines.algo = {raw['baselines']['algo']!r} but --algo is {algo}")
    name = raw.get("name", run_name(algo, bool(phased) or _table(raw, "task", source).get("phased") is True))
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ConfigError(f"{source}: name must be letters, digits, '_', '-' or '.' (not only dots), got {name!r}")
    unknown = sorted(set(raw) - {"name", "seed", "steps", "model", "task", "baselines"})
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; "
                          "valid: name, seed, steps, model, [task], [baselines]")
    agent = defaults(algo)
    for key, value in _table(raw, "baselines", source).items():
        if key == "algo":
            continue
        if key not in agent:
            raise ConfigError(f"{source}: unknown key baselines.{key!r} for {algo}; valid: {', '.join(agent)}")
        if key == "ent_coef" and isinstance(agent[key], str) and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            agent[key] = float(value)  # SAC: a fixed coefficient instead of "auto"
        else:
            agent[key] = typed(source, f"baselines.{key}", agent[key], value, items="integers")
    task_raw = _table(raw, "task", source)
    if "phased" in task_raw and not isinstance(task_raw["phased"], bool):
        raise ConfigError(f"{source}: task.phased must be true or false, got {task_raw['phased']!r}")
    phased = bool(phased) or task_raw.get("phased", False)
    task_table = {k: v for k, v in task_raw.items() if k not in ("name", "phased")}
    if not isinstance(task, str) or task not in TASKS:
        raise ConfigError(f"{source}: unknown task {task!r} (task.name, --task); valid: {', '.join(TASKS)}")
    if not noise:
        task_table.update(sensor_noise=False, execution_noise=False)
    cfg = BaselineConfig(name=name, seed=seed, steps=steps, model=model,
                         task={"name": task, "phased": bool(phased), **task_table}, baselines=agent)
    check(cfg, source)
    return cfg


SEED_LIMIT = SEEDS  # SB3 seeds NumPy's legacy generator, which takes seeds in [0, 2³²)
STEPS_LIMIT = 2**53  # sample budgets beyond this are not exact in SB3's float arithmetic
MAX_ENVS = 4096


def _range(source, key, value, lo, hi, lo_open=False, hi_open=False, what="a number"):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and (
        (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi))
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ConfigError(f"{source}: baselines.{key} must be {what} in {interval}, got {value!r}")


def _check_run(seed, steps, b: dict) -> None:
    """The seed and the sample budget (the command line's ``--seed`` and ``--steps``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise ConfigError(f"seed (--seed) must be an integer in [0, 2**32), got {seed!r}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not b["action_repeat"] <= steps <= STEPS_LIMIT:
        raise ConfigError(f"steps (--steps) must be an integer in [action_repeat ({b['action_repeat']}), 2**53], "
                          f"got {steps!r}")


def check(cfg: BaselineConfig, source: str = "config") -> None:
    """Range checks of the values a type check cannot catch, every one SB3 leaves unchecked
    included (a bad value would train into NaN or fail deep inside SB3), and the memory the
    networks and buffers need against what the machine has."""
    b = cfg.baselines
    _check_run(cfg.seed, cfg.steps, b)
    for key in ("action_repeat", "envs", "n_steps", "batch_size", "n_epochs", "buffer_size", "train_freq",
                "gradient_steps", "target_update_interval"):
        if key in b and not 1 <= b[key] <= STEPS_LIMIT:
            raise ConfigError(f"{source}: baselines.{key} must be an integer in [1, 2**53], got {b[key]}")
    if b["envs"] > MAX_ENVS:
        raise ConfigError(f"{source}: baselines.envs must be at most {MAX_ENVS}, got {b['envs']}")
    if not b["net"] or any(not 1 <= n <= 2**31 for n in b["net"]):
        raise ConfigError(f"{source}: baselines.net must list layer widths in [1, 2**31], got {b['net']}")
    _range(source, "learning_rate", b["learning_rate"], 0, 1, lo_open=True)
    _range(source, "gamma", b["gamma"], 0, 1, lo_open=True)
    if b["lr_schedule"] not in LR_SCHEDULES:
        raise ConfigError(f"{source}: baselines.lr_schedule must be one of {', '.join(LR_SCHEDULES)}, "
                          f"got {b['lr_schedule']!r}")
    from ptl_mj.gym.env import REWARDS

    if b["reward"] not in REWARDS:
        raise ConfigError(f"{source}: baselines.reward must be one of {', '.join(REWARDS)}, got {b['reward']!r}")
    if b["algo"] == "ppo":
        _range(source, "clip_range", b["clip_range"], 0, 1, lo_open=True)
        _range(source, "gae_lambda", b["gae_lambda"], 0, 1)
        _range(source, "ent_coef", b["ent_coef"], 0, 1e6)
        _range(source, "log_std_init", b["log_std_init"], -20, 20)
        rollout = b["n_steps"] * b["envs"]
        if rollout < 2:
            raise ConfigError(f"{source}: baselines.n_steps × envs must be at least 2 (one rollout), got {rollout}")
        if not 2 <= b["batch_size"] <= rollout:
            raise ConfigError(f"{source}: baselines.batch_size must lie in [2, n_steps × envs = {rollout}] "
                              f"(its advantages are normalised over the batch), got {b['batch_size']}")
    elif b["algo"] == "dqn":
        _range(source, "tau", b["tau"], 0, 1, lo_open=True)
        _range(source, "increment", b["increment"], 0, 1, lo_open=True)
        _range(source, "max_grad_norm", b["max_grad_norm"], 0, 1e6, lo_open=True)
        for key in ("exploration_fraction", "exploration_initial_eps", "exploration_final_eps"):
            _range(source, key, b[key], 0, 1)
        if b["learning_starts"] < 0:
            raise ConfigError(f"{source}: baselines.learning_starts must be >= 0, got {b['learning_starts']}")
    else:
        _range(source, "tau", b["tau"], 0, 1, lo_open=True)
        if b["learning_starts"] < 0:
            raise ConfigError(f"{source}: baselines.learning_starts must be >= 0, got {b['learning_starts']}")
        coef = b["ent_coef"]
        if isinstance(coef, str):
            head, _, init = coef.partition("_")
            try:
                ok = head == "auto" and (not init or (math.isfinite(float(init)) and float(init) > 0))
            except ValueError:
                ok = False
            if not ok:
                raise ConfigError(f"{source}: baselines.ent_coef must be a number > 0, 'auto' or 'auto_X' with "
                                  f"X > 0 (the initial value), got {coef!r}")
        else:
            _range(source, "ent_coef", coef, 0, 1e6, lo_open=True)
    _check_memory(cfg, source)


def spaces(cfg: BaselineConfig) -> tuple[int, int]:
    """(observation size, action size) of the config's model: its N muscles and M joints in the
    observation's entries (:func:`ptl_mj.suite.observation.observation_sizes`), N excitations."""
    from ptl_mj.learn.config import model_shape
    from ptl_mj.suite.observation import observation_sizes

    muscles, joints = model_shape(cfg.model)
    return sum(size for _, size in observation_sizes(muscles, joints)), muscles


def buffer_bytes(cfg: BaselineConfig) -> int:
    """Bytes of the agent's buffer, every entry counted as float64 (an upper bound: SB3 keeps
    actions, rewards and flags as float32): PPO's rollout (observation, action and 6 numbers per
    step and arm), SAC's and DQN's replay buffer of at most ``steps`` transitions (observation,
    next observation, action and 3 numbers each)."""
    b = cfg.baselines
    n_obs, n_act = spaces(cfg)
    if b["algo"] == "ppo":
        return b["n_steps"] * b["envs"] * (n_obs + n_act + 6) * 8
    transitions = min(b["buffer_size"], max(1, cfg.steps // b["action_repeat"]))
    return transitions * (2 * n_obs + n_act + 3) * 8


def memory_needed(cfg: BaselineConfig) -> int:
    """Bytes the agent allocates at least: its networks (float32 weights, gradients, Adam's two
    moments; PPO: policy and value, SAC: actor, two critics and their targets, DQN: the Q-network
    and its target; each as wide as the observation at both ends, an upper bound), its buffer
    (:func:`buffer_bytes`) and four batches of a replay buffer's transitions."""
    b = cfg.baselines
    n_obs, n_act = spaces(cfg)
    widths = [n_obs + n_act, *b["net"], max(n_obs, n_act)]
    params = sum(a * c + c for a, c in zip(widths, widths[1:]))
    networks = {"ppo": 2, "sac": 5, "dqn": 2}[b["algo"]]
    total = networks * params * 4 * 4 + buffer_bytes(cfg)
    if b["algo"] != "ppo":
        total += b["batch_size"] * (2 * n_obs + n_act + 3) * 8 * 4
    return int(total)


def _check_memory(cfg: BaselineConfig, source: str) -> None:
    from ptl_mj.resources import available_memory

    need, have = memory_needed(cfg), available_memory()
    if have is not None and need > have:
        key = "buffer_size" if cfg.algo in OFF_POLICY else "net"
        raise ConfigError(f"{source}: baselines.net, baselines.{key} and baselines.batch_size need at least "
                          f"{need / 2**30:,.1f} GiB of memory; {have / 2**30:,.1f} GiB is available")


def task_kwargs(cfg: BaselineConfig) -> dict:
    """The task's keywords for ``ptl_mj.gym.ReachEnv`` (beside ``model=cfg.model``) from ``[task]``
    (``false`` noises become None, lists tuples)."""
    return typed_config.task_keywords(cfg.task)


def loads(text: str, source: str) -> BaselineConfig:
    """A run directory's ``config.toml`` back as the resolved config."""
    return typed_config.loads(text, source, _rebuild)


def _rebuild(raw: dict, source: str) -> BaselineConfig:
    """:func:`build` of a resolved config's TOML (what :func:`loads` reads back; a run directory
    written before the model moved to the top has it in ``[task]``)."""
    try:
        b, t = raw["baselines"], raw["task"]
        if isinstance(t, dict) and "model" in t and "model" not in raw:
            raw = {**raw, "model": t["model"], "task": {k: v for k, v in t.items() if k != "model"}}
            t = raw["task"]
        return build(b["algo"], t["name"], t.get("phased", True), raw["steps"], raw["seed"], raw=raw,
                     source=source)
    except KeyError as err:
        raise ConfigError(f"{source}: not a baselines config (no {err.args[0]!r})") from None
    except (TypeError, AttributeError) as err:
        raise ConfigError(f"{source}: not a baselines config ({err})") from None


def _table(raw, key, source) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{source}: [{key}] must be a table")
    return value
