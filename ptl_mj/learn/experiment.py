"""Several training runs: the paper's experiment (docs/method.md#methods), grids and searches over any config keys.

An experiment config (``train/paper.toml``, ``train/sweep_kappa.toml``, ``train/search_lr.toml``)
holds one ``[experiment]`` table::

    configs = ["qnet", "qnet_noise", "ptl", "ptl_noise"]  # run over every seed (and grid point)
    seeds = [0, 1, 2, 3, 4]
    single = ["p2p_stable", "p2p_unstable"]               # run once, with the first seed
    threads = 2                                           # runs trained at the same time
    checkpoint_every = 100                                # Ray backend: iterations between checkpoints

    [experiment.overrides]                                # set in every run
    iterations = 100

    [experiment.grid]                                     # every combination, for every config and seed
    task.kappa = [0, 0.03, 0.1]

    [experiment.search]                                   # or a search (Ray Tune; exclusive with grid)
    metric = "mean_hand_error_cm"                         # of the last iteration, median over the seeds
    budget = 16                                           # trials
    algorithm = "optuna"                                  # Optuna's TPE, or "random"
    scheduler = "asha"                                    # optional: ASHA on the iteration count
    [experiment.search.space]
    "qnet.lr" = { loguniform = [0.05, 1.0] }              # also uniform, randint (inclusive), choice

Each run is an ordinary :func:`ptl_mj.learn.train.train` run in ``OUT/<name>``: ``<config>-seed<seed>``,
with the grid values between (``ptl_noise-kappa=0.03-seed0``); a search trial's runs are
``<config>-trial-<id>-seed<seed>``. A run's config is, in order of precedence: the command line's
K and T, the grid point (or the trial's parameters), ``overrides``, the config file.

Every run's resolved config is validated, its task built once, and repeated runs (names or
configs) refused before the first run starts. Here (the local backend) ``threads`` runs train at
once in one process, each on its own arm: the compiled episode loop (:mod:`ptl_mj.learn.episode`)
releases the GIL, and a run's result does not depend on what runs beside it (tested). The Ray
backend (:mod:`ptl_mj.learn.ray_backend`) runs the same plan, and searches, on Ray Tune.
``OUT/summary.json`` (:func:`summarise`) gets per config (or grid point, or trial) the median and
interquartile range over seeds of the last iteration's errors and d.
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ptl_mj import rundir
from ptl_mj.files import write_json
from ptl_mj.learn import config as configs
from ptl_mj.learn import train

EXPERIMENT_KEYS = {"configs": list, "seeds": list, "single": list, "threads": int, "checkpoint_every": int,
                   "overrides": dict, "grid": dict, "search": dict}
SEARCH_KEYS = {"metric": str, "mode": str, "budget": int, "algorithm": str, "scheduler": str, "grace_period": int,
               "reduction_factor": int, "seed": int, "max_concurrent": int, "space": dict}
ALGORITHMS = ("optuna", "random")
SCHEDULERS = ("none", "asha")
DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
METRICS = tuple(c for c in rundir.COLUMNS if c not in ("iteration", "wall_s"))  # what a search may optimise
SUMMARY_KEYS = ("mean_hand_error_cm", "final_hand_error_cm", "mean_joint_error_rad", "d")
SEED_RANGE = configs.SEEDS  # numpy's RandomState takes seeds in [0, 2**32)


def is_experiment(name_or_path) -> bool:
    return "experiment" in configs.read_toml(name_or_path)[1]


def _check_type(where: str, value, kind) -> None:
    if not isinstance(value, kind) or isinstance(value, bool):
        raise configs.ConfigError(f"{where} must be {'a table' if kind is dict else kind.__name__}, got {value!r}")


def load(name_or_path) -> dict:
    """Read and validate an experiment config; every referenced run config, grid key and search
    dimension is validated too (the runs themselves by :func:`runs`)."""
    path, raw = configs.read_toml(name_or_path)
    extra = sorted(set(raw) - {"experiment"})
    if extra:
        raise configs.ConfigError(f"{path}: an experiment config holds only [experiment], found {', '.join(extra)}")
    exp = raw["experiment"]
    for key, value in exp.items():
        if key not in EXPERIMENT_KEYS:
            raise configs.ConfigError(f"{path}: unknown key experiment.{key!r}; valid: {', '.join(EXPERIMENT_KEYS)}")
        _check_type(f"{path}: experiment.{key}", value, EXPERIMENT_KEYS[key])
    out = {"name": path.stem, "path": str(path), "configs": list(exp.get("configs", [])),
           "seeds": list(exp.get("seeds", [0])), "single": list(exp.get("single", [])),
           "threads": int(exp.get("threads", os.cpu_count() or 1)), "checkpoint_every": exp.get("checkpoint_every"),
           "overrides": {}, "grid": {}, "search": None}
    if not out["seeds"] or not all(isinstance(s, int) and not isinstance(s, bool) for s in out["seeds"]):
        raise configs.ConfigError(f"{path}: experiment.seeds must be a non-empty list of integers")
    bad = [s for s in out["seeds"] if not 0 <= s < SEED_RANGE]
    if bad:
        raise configs.ConfigError(f"{path}: experiment.seeds: {bad[0]} is outside [0, 2**32)")
    if not all(isinstance(c, str) for c in out["configs"] + out["single"]):
        raise configs.ConfigError(f"{path}: experiment.configs and experiment.single must list config names")
    if not out["configs"] and not out["single"]:
        raise configs.ConfigError(f"{path}: the experiment names no configs")
    if out["threads"] < 1:
        raise configs.ConfigError(f"{path}: experiment.threads must be >= 1")
    if out["checkpoint_every"] is not None and out["checkpoint_every"] < 1:
        raise configs.ConfigError(f"{path}: experiment.checkpoint_every must be >= 1 iterations")
    for name in out["configs"] + out["single"]:
        configs.load(name)  # raises naming the bad one
    if "overrides" in exp:
        out["overrides"] = _nest(_flatten(exp["overrides"]))
        for key in _flatten(exp["overrides"]):
            _check_key(path, "overrides", key)
    if "grid" in exp:
        out["grid"] = _load_grid(path, exp["grid"])
    if "search" in exp:
        if out["grid"]:
            raise configs.ConfigError(f"{path}: experiment.grid and experiment.search exclude each other")
        if len(out["configs"]) != 1 or out["single"]:
            raise configs.ConfigError(f"{path}: a search tunes one config: experiment.configs must name exactly "
                                      "one and experiment.single none")
        out["search"] = _load_search(path, exp["search"])
    return out


# -- dotted keys: "task.kappa" is cfg.task["kappa"], "iterations" is cfg.iterations

def _flatten(table: dict, prefix: str = "", leaf=lambda v: not isinstance(v, dict)) -> dict:
    out = {}
    for key, value in table.items():
        if leaf(value):
            out[prefix + key] = value
        else:
            out.update(_flatten(value, f"{prefix}{key}.", leaf))
    return out


def _nest(flat: dict) -> dict:
    """``{"task.kappa": v}`` as the override ``{"task": {"kappa": v}}``."""
    out: dict = {}
    for key, value in flat.items():
        if "." in key:
            table, sub = key.split(".", 1)
            out.setdefault(table, {})[sub] = value
        else:
            out[key] = value
    return out


def _check_key(path, where: str, key: str) -> None:
    parts = key.split(".")
    valid = [k for k in configs.DEFAULTS if k != "seed"]
    if parts[0] == "seed":
        raise configs.ConfigError(f"{path}: experiment.{where}.seed: the seeds are experiment.seeds")
    if parts[0] not in configs.DEFAULTS:
        raise configs.ConfigError(f"{path}: unknown key experiment.{where}.{key!r}; valid: {', '.join(valid)} "
                                  "(table entries as task.kappa)")
    default = configs.DEFAULTS[parts[0]]
    if parts[0] == "task":  # any model's task keys (each run's config is checked against its own model)
        default = configs.any_task_keys()
    if isinstance(default, dict):
        if len(parts) != 2 or parts[1] not in default:
            raise configs.ConfigError(f"{path}: unknown key experiment.{where}.{key!r}; valid in [{parts[0]}]: "
                                      f"{', '.join(default)}")
    elif len(parts) != 1:
        raise configs.ConfigError(f"{path}: unknown key experiment.{where}.{key!r}: {parts[0]} is not a table")


def _load_grid(path, table: dict) -> dict:
    grid = _flatten(table)
    if not grid:
        raise configs.ConfigError(f"{path}: experiment.grid is empty; give each key a list of values")
    for key, values in grid.items():
        _check_key(path, "grid", key)
        if not isinstance(values, list) or not values:
            raise configs.ConfigError(f"{path}: experiment.grid.{key} must be a non-empty list of values, "
                                      f"got {values!r}")
    return grid


def _is_distribution(value) -> bool:
    return isinstance(value, dict) and len(value) == 1 and next(iter(value)) in DISTRIBUTIONS


def _load_search(path, table: dict) -> dict:
    for key, value in table.items():
        if key not in SEARCH_KEYS:
            raise configs.ConfigError(f"{path}: unknown key experiment.search.{key!r}; valid: {', '.join(SEARCH_KEYS)}")
        _check_type(f"{path}: experiment.search.{key}", value, SEARCH_KEYS[key])
    s = {"metric": table.get("metric", "mean_hand_error_cm"), "mode": table.get("mode", "min"),
         "budget": table.get("budget"), "algorithm": table.get("algorithm", "optuna"),
         "scheduler": table.get("scheduler", "none"), "grace_period": table.get("grace_period"),
         "reduction_factor": table.get("reduction_factor", 3), "seed": table.get("seed", 0),
         "max_concurrent": table.get("max_concurrent"), "space": {}}
    where = f"{path}: experiment.search"
    if s["metric"] not in METRICS:
        raise configs.ConfigError(f"{where}.metric {s['metric']!r} is not a metrics column; "
                                  f"valid: {', '.join(METRICS)}")
    if s["mode"] not in ("min", "max"):
        raise configs.ConfigError(f"{where}.mode must be 'min' or 'max', got {s['mode']!r}")
    if s["budget"] is None or s["budget"] < 1:
        raise configs.ConfigError(f"{where}.budget (the number of trials) must be >= 1, got {s['budget']}")
    if s["algorithm"] not in ALGORITHMS:
        raise configs.ConfigError(f"{where}.algorithm must be one of {', '.join(ALGORITHMS)}, got {s['algorithm']!r}")
    if s["scheduler"] not in SCHEDULERS:
        raise configs.ConfigError(f"{where}.scheduler must be one of {', '.join(SCHEDULERS)}, got {s['scheduler']!r}")
    for key in ("grace_period", "max_concurrent"):
        if s[key] is not None and s[key] < 1:
            raise configs.ConfigError(f"{where}.{key} must be >= 1, got {s[key]}")
    if s["reduction_factor"] < 2:
        raise configs.ConfigError(f"{where}.reduction_factor must be >= 2, got {s['reduction_factor']}")
    if not 0 <= s["seed"] < SEED_RANGE:
        raise configs.ConfigError(f"{where}.seed must lie in [0, 2**32), got {s['seed']}")
    space = _flatten(table.get("space", {}),  # a table of plain values is a key's distribution (or a bad one)
                     leaf=lambda v: not isinstance(v, dict) or not any(isinstance(x, dict) for x in v.values()))
    if not space:
        raise configs.ConfigError(f"{where}.space is empty; give at least one key a distribution")
    for key, spec in space.items():
        _check_key(path, "search.space", key)
        if not _is_distribution(spec):
            raise configs.ConfigError(f"{where}.space.{key} must be one of {{ uniform = [low, high] }}, "
                                      "{ loguniform = [low, high] }, { randint = [low, high] }, { choice = [...] }")
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or not args:
            raise configs.ConfigError(f"{where}.space.{key}.{kind} must be a non-empty list")
        if kind != "choice":
            number = int if kind == "randint" else (int, float)
            if len(args) != 2 or not all(isinstance(a, number) and not isinstance(a, bool) for a in args) \
                    or not args[0] < args[1]:
                raise configs.ConfigError(f"{where}.space.{key}.{kind} must be [low, high] with low < high"
                                          f"{' (integers)' if kind == 'randint' else ''}, got {args!r}")
            if kind == "loguniform" and args[0] <= 0:
                raise configs.ConfigError(f"{where}.space.{key}.loguniform needs low > 0, got {args[0]!r}")
        s["space"][key] = (kind, list(args))
    return s


# -- the plan: every run, resolved and checked

def _label(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return ",".join(_label(v) for v in value)
    return (repr(value) if isinstance(value, float) else str(value)).replace("/", "_").replace(os.sep, "_")


def grid_points(exp: dict) -> list[dict]:
    """The grid's points (dotted key: value), in order; one empty point without a grid."""
    keys = list(exp["grid"])
    return [dict(zip(keys, values)) for values in itertools.product(*(exp["grid"][k] for k in keys))]


def point_label(point: dict) -> str:
    """``kappa=0.03-lr=0.5``: each key by its last part, or in full where two share it."""
    leaves = [k.rsplit(".", 1)[-1] for k in point]
    return "-".join(f"{leaf if leaves.count(leaf) == 1 else key}={_label(v)}"
                    for key, leaf, v in zip(point, leaves, point.values()))


def resolve(exp: dict, name: str, seed: int, point: dict | None = None, overrides: dict | None = None,
            source: str | None = None) -> configs.LearnerConfig:
    """One run's config: the file, ``overrides`` of the experiment, the point, the command line's."""
    merged: dict = {}
    for layer in (exp.get("overrides") or {}, _nest(point or {}), overrides or {}, {"seed": seed}):
        for key, value in layer.items():
            merged[key] = {**merged.get(key, {}), **value} if isinstance(value, dict) else value
    where = source or f"{exp.get('path', exp['name'])}: {name} (seed {seed})"
    return configs.with_overrides(configs.load(name), merged, source=where)


def runs(exp: dict, overrides: dict | None = None) -> list[tuple[str, configs.LearnerConfig]]:
    """(run directory name, resolved config) for every run of a grid experiment (or the paper's).

    Raises :class:`~ptl_mj.learn.config.ConfigError` for a run whose config does not validate,
    and for runs repeated (the same name, or the same resolved config under two names)."""
    if exp.get("search"):
        raise configs.ConfigError(f"{exp['name']}: a search's runs follow from its trials; it runs on Ray Tune "
                                  "(--backend ray)")
    _check_overrides(exp, overrides)
    result = []
    for name in exp["configs"]:
        for point in grid_points(exp):
            label = f"-{point_label(point)}" if point else ""
            for seed in exp["seeds"]:
                result.append((f"{Path(name).name}{label}-seed{seed}", resolve(exp, name, seed, point, overrides)))
    for name in exp["single"]:
        seed = exp["seeds"][0]
        result.append((f"{Path(name).name}-seed{seed}", resolve(exp, name, seed, None, overrides)))
    _refuse_repeats(exp, result)
    return result


def _check_overrides(exp, overrides):
    clash = sorted(k for k in _flatten(overrides or {}) if k in exp.get("grid", {})
                   or (exp.get("search") and k in exp["search"]["space"]))
    if clash:
        raise configs.ConfigError(f"{exp['name']}: the command line sets {', '.join(clash)}, which the experiment "
                                  "varies")


def _refuse_repeats(exp, plan) -> None:
    names: dict[str, int] = {}
    seen: dict[str, str] = {}
    for directory, cfg in plan:
        if directory in names:
            raise configs.ConfigError(f"{exp['name']}: the experiment has run {directory} twice (a repeated seed "
                                      "or config?); every run needs its own directory")
        names[directory] = 1
        key = configs.dumps(cfg)
        if key in seen:
            raise configs.ConfigError(f"{exp['name']}: runs {seen[key]} and {directory} have the same config")
        seen[key] = directory


def search_base(exp: dict, overrides: dict | None = None) -> list[tuple[int, configs.LearnerConfig]]:
    """A search's (seed, config) before the trial's parameters; every dimension of the space is
    checked at its ends (or at each choice), its task built by :func:`ptl_mj.learn.config.validate`."""
    _check_overrides(exp, overrides)
    name = exp["configs"][0]
    base = [(seed, resolve(exp, name, seed, None, overrides)) for seed in exp["seeds"]]
    _refuse_repeats(exp, [(f"seed{s}", c) for s, c in base])
    for key, (kind, args) in exp["search"]["space"].items():
        for value in args:  # a resolved config has had its task built (config.validate)
            trial_config(base[0][1], {key: value},
                         source=f"{exp.get('path', exp['name'])}: experiment.search.space.{key} = {value!r}")
    return base


def trial_config(base: configs.LearnerConfig, params: dict, source: str = "search trial") -> configs.LearnerConfig:
    """A base config with a trial's parameters (dotted key: value)."""
    clean = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in params.items()}
    return configs.with_overrides(base, _nest(clean), source=source)


def trial_prefix(exp: dict) -> str:
    """A search trial's runs are ``<prefix><trial id>-seed<seed>`` (the id Ray Tune gives the trial)."""
    return f"{Path(exp['configs'][0]).name}-trial-"


# -- the local backend

def run(exp: dict, out, overrides=None, resume=False, force=False, threads=None, progress=True) -> dict:
    """Train every run (``threads`` at a time), then write and return the summary.

    ``resume``: runs already complete are kept, runs begun continue from their checkpoints, runs
    not begun start."""
    out = Path(out)
    plan = runs(exp, overrides)
    for directory, cfg in plan:  # check every run directory before any work
        train.prepare_run(out / directory, cfg, resume=resume and begun(out / directory), force=force, dry_run=True)
    threads = threads or exp["threads"]
    start = time.perf_counter()
    done = []

    def one(item):
        directory, cfg = item
        t0 = time.perf_counter()
        rows = train.train(cfg, out / directory, resume=resume and begun(out / directory), force=force,
                           progress=False)
        done.append(directory)
        if progress:
            print(f"[{len(done)}/{len(plan)}] {run_line(directory, rows[-1])} ({time.perf_counter() - t0:.0f} s; "
                  f"{time.perf_counter() - start:.0f} s in all)", file=sys.stderr, flush=True)
        return rows

    if threads <= 1:
        for item in plan:
            one(item)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, plan))
    summary = summarise(out, [d for d, _ in plan], params=plan_params(exp))
    summary.update(backend="local", wall_s=round(time.perf_counter() - start, 1), threads=threads)
    write_json(out / "summary.json", summary)
    return summary


def begun(run_dir: Path) -> bool:
    """Whether a run directory holds a run (its config), which ``--resume`` continues."""
    return (Path(run_dir) / rundir.CONFIG).is_file()


def run_line(directory: str, last: dict) -> str:
    return f"{directory}: d = {last['d']:g}, mean hand error {last['mean_hand_error_cm']:.3f} cm"


def plan_params(exp: dict) -> dict:
    """Per summary group of a grid experiment, its grid point."""
    return {f"{Path(name).name}-{point_label(p)}": p for name in exp["configs"] for p in grid_points(exp) if p}


def summarise(out, directories, params: dict | None = None) -> dict:
    """Per config (grid point, trial): median and IQR over its runs (seeds) of the last iteration's
    metrics; ``params``: per group, the values it was run with."""
    groups: dict[str, list[dict]] = {}
    for directory in directories:
        name = directory.rsplit("-seed", 1)[0]
        groups.setdefault(name, []).append(rundir.read_metrics(Path(out) / directory)[-1])
    summary = {"methods": {}}
    for name, lasts in groups.items():
        entry = {"runs": len(lasts), "iterations": int(lasts[0]["iteration"])}
        if params and name in params:
            entry["params"] = params[name]
        for key in SUMMARY_KEYS:
            values = np.array([row[key] for row in lasts])
            q1, med, q3 = np.percentile(values, [25, 50, 75])
            entry[key] = {"median": float(med), "iqr": [float(q1), float(q3)],
                          "min": float(values.min()), "max": float(values.max())}
        summary["methods"][name] = entry
    summary["provenance"] = rundir.runs_provenance(Path(out) / d for d in directories)
    return summary

