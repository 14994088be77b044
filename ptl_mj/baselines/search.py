"""``python -m ptl_mj.baselines.search --config FILE --out DIR``: a hyperparameter search of a
Stable-Baselines3 baseline, as the learner's searches are run (``[experiment.search]``,
:mod:`ptl_mj.learn.ray_backend`): Optuna's TPE sampler draws ``trials`` settings from ``[space]``;
each trial trains ``seeds`` runs of ``steps`` samples (``python -m ptl_mj.baselines``), and its
score is the median over the seeds of the deterministic evaluation episode's mean hand error (cm).
With ``grace_steps``, ASHA stops poor trials early as Ray Tune's ``ASHAScheduler`` does: at each
rung a trial pauses (a checkpoint and an evaluation) and goes on only if its score is no worse
than the 1/η quantile of the scores earlier trials had there; a stopped trial's score is its rung's.

The config (TOML):

=================  ==============================================================================
key                meaning
=================  ==============================================================================
``algo``           ``ppo``, ``sac`` or ``dqn``
``steps``          each run's sample budget (1 ms environment steps)
``seeds``          the seeds of each trial (default [0, 1])
``trials``         the number of trials (default 30)
``seed``           the sampler's seed (default 0)
``noise``          sensor and execution noise (default true; false: both off)
``jobs``           runs trained at once (default 1)
``grace_steps``    ASHA's first rung in samples (default: none, every trial runs its whole budget)
``reduction_factor``  ASHA's η (default 3): rungs at grace_steps · η^k below ``steps``
``model``          as in a baseline config (:mod:`ptl_mj.baselines.config`; default the paper arm)
``[task]``         as in a baseline config
``[baselines]``    settings every trial shares
``[space]``        ``key = { loguniform = [lo, hi] }``, ``{ uniform = [lo, hi] }``,
                   ``{ choice = [a, b, …] }``: a ``[baselines]`` key per entry
=================  ==============================================================================

Trials are ``DIR/trial-NNN/seed<S>`` (each a baseline run directory); ``DIR/search.json`` holds
every finished trial's settings and score and names the best; it is rewritten after each trial,
so an interrupted search continues from its finished trials (a trial's finished runs are kept):
the sampler draws the finished trials again, so the trials that follow are those an uninterrupted
search draws.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ptl_mj import provenance
from ptl_mj.baselines import config as configs
from ptl_mj.commands import command
from ptl_mj.files import read_json, read_toml, write_json
from ptl_mj.learn.config import dumps
from ptl_mj.rundir import RunError
from ptl_mj.typed_config import DEFAULT_MODEL

SEARCH = "search.json"
KINDS = ("loguniform", "uniform", "choice")
KEYS = ("algo", "steps", "seeds", "trials", "seed", "noise", "jobs", "grace_steps", "reduction_factor", "model",
        "task", "baselines", "space")
INTERRUPTED = "interrupted: the finished trials are in search.json; run the same command again to continue"


def _distribution(key: str, spec, source: str):
    import optuna

    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in KINDS:
        raise configs.ConfigError(f"{source}: space.{key} must be one of "
                                  f"{', '.join('{ ' + k + ' = [...] }' for k in KINDS)}, got {spec!r}")
    kind, values = next(iter(spec.items()))
    if not isinstance(values, list) or not values:
        raise configs.ConfigError(f"{source}: space.{key}.{kind} must be a non-empty list, got {values!r}")
    if kind == "choice":
        return optuna.distributions.CategoricalDistribution([json.dumps(v) for v in values])
    if len(values) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) \
            or not values[0] < values[1] or (kind == "loguniform" and values[0] <= 0):
        raise configs.ConfigError(f"{source}: space.{key}.{kind} must be [lo, hi] with lo < hi"
                                  f"{' and lo > 0' if kind == 'loguniform' else ''}, got {values!r}")
    return optuna.distributions.FloatDistribution(float(values[0]), float(values[1]), log=kind == "loguniform")


def load(path: Path) -> tuple[dict, dict]:
    """(the search's settings, Optuna distributions per ``[baselines]`` key) of the config at ``path``;
    every trial's config is checked against the space's corners before anything runs."""
    raw, source = read_toml(path), str(path)
    unknown = sorted(set(raw) - set(KEYS))
    if unknown:
        raise configs.ConfigError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; valid: {', '.join(KEYS)}")
    if raw.get("algo") not in configs.ALGOS:
        raise configs.ConfigError(f"{source}: algo must be one of {', '.join(configs.ALGOS)}, got {raw.get('algo')!r}")
    settings = {"algo": raw["algo"], "steps": raw.get("steps"), "seeds": raw.get("seeds", [0, 1]),
                "trials": raw.get("trials", 30), "seed": raw.get("seed", 0), "noise": raw.get("noise", True),
                "jobs": raw.get("jobs", 1), "grace_steps": raw.get("grace_steps", raw.get("steps")),
                "reduction_factor": raw.get("reduction_factor", 3),
                "model": raw.get("model", DEFAULT_MODEL), "task": raw.get("task", {}),
                "baselines": raw.get("baselines", {})}
    for key in ("trials", "jobs", "seed", "grace_steps", "reduction_factor"):
        if isinstance(settings[key], bool) or not isinstance(settings[key], int) or settings[key] < (key != "seed"):
            raise configs.ConfigError(f"{source}: {key} must be an integer >= {int(key != 'seed')}, got {settings[key]!r}")
    seeds = settings["seeds"]
    if not isinstance(seeds, list) or not seeds or len(set(map(str, seeds))) != len(seeds):
        raise configs.ConfigError(f"{source}: seeds must be a non-empty list of distinct seeds, got {seeds!r}")
    if settings["reduction_factor"] < 2:
        raise configs.ConfigError(f"{source}: reduction_factor must be >= 2, got {settings['reduction_factor']}")
    if not isinstance(settings["noise"], bool):
        raise configs.ConfigError(f"{source}: noise must be true or false, got {settings['noise']!r}")
    space = raw.get("space", {})
    if not isinstance(space, dict) or not space:
        raise configs.ConfigError(f"{source}: [space] must be a table of at least one key")
    distributions = {key: _distribution(key, spec, source) for key, spec in space.items()}
    if isinstance(settings["steps"], int) and not 1 <= settings["grace_steps"] <= settings["steps"]:
        raise configs.ConfigError(f"{source}: grace_steps must lie in [1, steps = {settings['steps']}], "
                                  f"got {settings['grace_steps']}")
    for corner in (0, -1):
        for seed in seeds:
            trial_config(settings, {k: _corner(d, corner) for k, d in distributions.items()}, seed, source)
    return settings, distributions


def _corner(distribution, end: int):
    if hasattr(distribution, "choices"):
        return distribution.choices[end]
    return distribution.low if end == 0 else distribution.high


def _value(raw):
    """A sampled value as TOML takes it: a choice is stored as JSON text."""
    return json.loads(raw) if isinstance(raw, str) else raw


def trial_config(settings: dict, params: dict, seed, source: str = "search") -> configs.BaselineConfig:
    """The resolved baseline config of one run of a trial (``params``: the sampled ``[baselines]`` values)."""
    raw = {"model": settings["model"], "task": copy.deepcopy(settings["task"]),
           "baselines": {**copy.deepcopy(settings["baselines"]), **{k: _value(v) for k, v in params.items()}}}
    return configs.build(settings["algo"], None, False, settings["steps"], seed, noise=settings["noise"],
                         raw=raw, source=source)


def rungs(settings: dict) -> list[int]:
    """The sample counts at which a trial is scored: ASHA's rungs, then the whole budget."""
    out, m = [], settings["grace_steps"]
    while m < settings["steps"]:
        out.append(m)
        m *= settings["reduction_factor"]
    return [*out, settings["steps"]]


def _train(cfg: configs.BaselineConfig, out: Path, samples: int) -> float | None:
    """One run in its own process, trained (or resumed) to ``samples`` of its budget; its
    evaluation's mean hand error there, or None if the agent diverged (the trial then fails, as
    Optuna counts it)."""
    evaluation = out / "evaluation.json"
    if not evaluation.is_file() or read_json(evaluation)["samples"] < samples:
        config = out.with_suffix(".toml")
        out.parent.mkdir(parents=True, exist_ok=True)
        config.write_text(dumps({k: v for k, v in cfg.table().items() if k in ("name", "model", "task", "baselines")}))
        resume = ["--resume"] if (out / "policy.pt").is_file() else ["--force"]
        cmd = [sys.executable, "-m", "ptl_mj.baselines", "--algo", cfg.baselines["algo"], "--steps",
               str(cfg.steps), "--seed", str(cfg.seed), "--config", str(config), "--out", str(out),
               "--quiet", "--checkpoint-every", "10", *resume,
               *(["--stop-at", str(samples)] if samples < cfg.steps else [])]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            lines = (done.stderr or done.stdout).strip().splitlines()
            last = lines[-1] if lines else f"exit status {done.returncode}"
            if "diverged" in last:
                return None
            if done.returncode == 130:
                raise KeyboardInterrupt
            raise RunError(f"{out}: {last.removeprefix('error: ')}")
    return float(read_json(evaluation)["mean_hand_error_cm"])


def _same(drawn, recorded) -> bool:
    """A drawn value against its record: a number within a relative 1e-9 (another CPU's SIMD
    may change the sampler's last bits), any other value equal."""
    if isinstance(drawn, float) and isinstance(recorded, (int, float)) and not isinstance(recorded, bool):
        return math.isclose(drawn, recorded, rel_tol=1e-9)
    return drawn == recorded


def replay(study, distributions: dict, done: list[dict]) -> int | None:
    """Draw the finished trials ``done`` (``search.json``'s) again and tell ``study`` their scores,
    so its sampler goes on as an uninterrupted search would; the index of the first trial it
    does not draw (the replay stops there), or None."""
    import optuna

    for index, t in enumerate(done):
        trial = study.ask(distributions)
        drawn = {k: _value(v) for k, v in trial.params.items()}
        if drawn.keys() != t["params"].keys() or not all(_same(drawn[k], t["params"][k]) for k in drawn):
            return index
        if t["score"] is None:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            study.tell(trial, t["score"])
    return None


def search(config: Path, out: Path, progress: bool = True) -> dict:
    """Run (or continue) the search of ``config`` in ``out``; returns ``search.json``'s content."""
    import optuna

    settings, distributions = load(config)
    out.mkdir(parents=True, exist_ok=True)
    record = out / SEARCH
    done = read_json(record)["trials"] if record.is_file() else []
    if len(done) >= settings["trials"]:
        return read_json(record)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=settings["seed"]))
    departs = replay(study, distributions, done)
    if departs is not None:
        raise configs.ConfigError(f"{record}: trial {departs + 1} is not what this config's sampler draws "
                                  "(seed, [space]); it cannot be continued")
    with ThreadPoolExecutor(settings["jobs"]) as pool:
        for number in range(len(done), settings["trials"]):
            trial = study.ask(distributions)
            runs = {seed: trial_config(settings, trial.params, seed) for seed in settings["seeds"]}
            where = out / f"trial-{number:03d}"
            reached = {}
            for rung in rungs(settings):
                scores = list(pool.map(lambda s: _train(runs[s], where / f"seed{s}", rung), settings["seeds"]))
                score = None if None in scores else statistics.median(scores)
                earlier = [t["rungs"][str(rung)] for t in done if t["rungs"].get(str(rung)) is not None]
                reached[str(rung)] = score
                if score is None or (rung < settings["steps"] and earlier and
                                     score > np.percentile(earlier, 100 / settings["reduction_factor"])):
                    break  # ASHA stops it: worse than the best 1/η of the earlier trials at this rung
            if score is None:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
            else:
                study.tell(trial, score)
            done.append({"number": number, "params": {k: _value(v) for k, v in trial.params.items()},
                         "samples": int(rung), "scores": scores, "score": score, "rungs": reached})
            scored = [t for t in done if t["score"] is not None]
            best = min(scored, key=lambda t: t["score"]) if scored else None
            write_json(record, {"config": str(config), "settings": settings, "metric": "median over seeds of "
                                "the evaluation episode's mean hand error (cm)", "trials": done, "best": best,
                                "provenance": provenance.record()})
            if progress:
                told = "diverged" if score is None else f"{score:.3f} cm at {rung:,} samples"
                print(f"trial {number + 1}/{settings['trials']}: {told} {json.dumps(done[-1]['params'])}"
                      + (f"; best {best['score']:.3f} cm (trial {best['number'] + 1})" if best else ""), flush=True)
    return read_json(record)


@command(INTERRUPTED)
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.baselines.search", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, required=True, help="the search's TOML file")
    parser.add_argument("--out", type=Path, required=True, help="the search's directory")
    parser.add_argument("--quiet", action="store_true", help="no line per trial")
    args = parser.parse_args(argv)
    result = search(args.config, args.out, progress=not args.quiet)
    print(json.dumps(result["best"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
