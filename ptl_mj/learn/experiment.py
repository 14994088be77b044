"""Several training runs in one process: the paper's experiment (SPEC §7).

An experiment config (``train/paper.toml``) has one ``[experiment]`` table::

    configs = ["qnet", "qnet_noise", "ptl", "ptl_noise"]  # run over every seed
    seeds = [0, 1, 2, 3, 4]
    single = ["p2p_stable", "p2p_unstable"]               # run once, with the first seed
    threads = 2                                           # runs trained at the same time

Each run is an ordinary :func:`ptl_mj.learn.train.train` run in ``OUT/<config>-seed<seed>/``. Runs
share the process: ``threads`` of them train at once, each on its own arm, because the
compiled episode loop (:mod:`ptl_mj.learn.episode`) releases the GIL; a run's result does not
depend on what runs beside it (tested). ``OUT/summary.json`` gets, per config, the median and
interquartile range over seeds of the last iteration's errors and d.
"""

from __future__ import annotations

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

EXPERIMENT_KEYS = {"configs": list, "seeds": list, "single": list, "threads": int}
SUMMARY_KEYS = ("mean_hand_error_cm", "final_hand_error_cm", "mean_joint_error_rad", "d")


def is_experiment(name_or_path) -> bool:
    return "experiment" in configs.read_toml(name_or_path)[1]


def load(name_or_path) -> dict:
    """Read and validate an experiment config; every referenced run config is validated too."""
    path, raw = configs.read_toml(name_or_path)
    extra = sorted(set(raw) - {"experiment"})
    if extra:
        raise configs.ConfigError(f"{path}: an experiment config holds only [experiment], found {', '.join(extra)}")
    exp = raw["experiment"]
    for key, value in exp.items():
        if key not in EXPERIMENT_KEYS:
            raise configs.ConfigError(f"{path}: unknown key experiment.{key!r}; valid: {', '.join(EXPERIMENT_KEYS)}")
        if not isinstance(value, EXPERIMENT_KEYS[key]) or isinstance(value, bool):
            raise configs.ConfigError(f"{path}: experiment.{key} must be {EXPERIMENT_KEYS[key].__name__}")
    out = {"name": path.stem, "configs": list(exp.get("configs", [])), "seeds": list(exp.get("seeds", [0])),
           "single": list(exp.get("single", [])), "threads": int(exp.get("threads", os.cpu_count() or 1))}
    if not out["seeds"] or not all(isinstance(s, int) and not isinstance(s, bool) for s in out["seeds"]):
        raise configs.ConfigError(f"{path}: experiment.seeds must be a non-empty list of integers")
    if not out["configs"] and not out["single"]:
        raise configs.ConfigError(f"{path}: the experiment names no configs")
    if out["threads"] < 1:
        raise configs.ConfigError(f"{path}: experiment.threads must be >= 1")
    for name in out["configs"] + out["single"]:
        configs.load(name)  # raises naming the bad one
    return out


def runs(exp: dict, overrides: dict | None = None) -> list[tuple[str, dict]]:
    """(run directory name, resolved config) for every run of the experiment."""
    result = []
    for name in exp["configs"]:
        for seed in exp["seeds"]:
            result.append((f"{Path(name).name}-seed{seed}", _resolved(name, seed, overrides)))
    for name in exp["single"]:
        result.append((f"{Path(name).name}-seed{exp['seeds'][0]}", _resolved(name, exp["seeds"][0], overrides)))
    return result


def _resolved(name, seed, overrides):
    return configs.with_overrides(configs.load(name), {"seed": seed, **(overrides or {})},
                                  source=f"{name} (seed {seed})")


def run(exp: dict, out, overrides=None, resume=False, force=False, threads=None, progress=True) -> dict:
    """Train every run (``threads`` at a time), then write and return the summary."""
    out = Path(out)
    plan = runs(exp, overrides)
    for directory, cfg in plan:  # check every run directory before any work
        train.prepare_run(out / directory, cfg, resume=resume, force=force, dry_run=True)
    threads = threads or exp["threads"]
    start = time.perf_counter()
    done = []

    def one(item):
        directory, cfg = item
        t0 = time.perf_counter()
        rows = train.train(cfg, out / directory, resume=resume, force=force, progress=False)
        done.append(directory)
        if progress:
            last = rows[-1]
            print(f"[{len(done)}/{len(plan)}] {directory}: d = {last['d']}, mean hand error "
                  f"{last['mean_hand_error_cm']:.3f} cm ({time.perf_counter() - t0:.0f} s; "
                  f"{time.perf_counter() - start:.0f} s in all)", file=sys.stderr, flush=True)
        return rows

    if threads <= 1:
        for item in plan:
            one(item)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, plan))
    summary = summarise(out, [d for d, _ in plan])
    summary["wall_s"] = round(time.perf_counter() - start, 1)
    summary["threads"] = threads
    write_json(out / "summary.json", summary)
    return summary


def summarise(out, directories) -> dict:
    """Per config: median and IQR over its runs (seeds) of the last iteration's metrics."""
    groups: dict[str, list[dict]] = {}
    for directory in directories:
        name = directory.rsplit("-seed", 1)[0]
        groups.setdefault(name, []).append(rundir.read_metrics(Path(out) / directory)[-1])
    summary = {"methods": {}}
    for name, lasts in groups.items():
        entry = {"runs": len(lasts), "iterations": int(lasts[0]["iteration"])}
        for key in SUMMARY_KEYS:
            values = np.array([row[key] for row in lasts])
            q1, med, q3 = np.percentile(values, [25, 50, 75])
            entry[key] = {"median": float(med), "iqr": [float(q1), float(q3)],
                          "min": float(values.min()), "max": float(values.max())}
        summary["methods"][name] = entry
    return summary
