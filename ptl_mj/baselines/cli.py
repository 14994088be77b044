"""``python -m ptl_mj.baselines --algo ppo|sac|dqn --task reach_stable [--phased] --steps N --seed S --out DIR``.

Trains a Stable-Baselines3 agent on the task's Gymnasium environment (:mod:`ptl_mj.gym`) and writes
a run directory that ``python -m ptl_mj.figures`` and ``python -m ptl_mj.render`` read
(:mod:`ptl_mj.baselines.train`). ``--config FILE`` and ``--set KEY=VALUE`` change the agent's settings
(:mod:`ptl_mj.baselines.config`); the last line printed is the evaluation episode's metrics as JSON.
``--seeds S [S ...]`` trains one run per seed, one after the other, into ``DIR/<name>-seed<S>``
(the learner's experiments name runs so); the last line is then the list of their metrics.

``python -m ptl_mj.baselines --evaluate DIR [DIR ...] [--d D]`` replays each finished run's
trained policy for one deterministic episode at phase D (default 1, the precise trajectory) and
writes ``DIR/evaluation_d<D>.json`` (:func:`ptl_mj.baselines.train.reevaluate`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ptl_mj.baselines import config as configs
from ptl_mj.commands import command
from ptl_mj import commands, rundir
from ptl_mj.files import InputError, parse_toml, read_json, read_toml

INTERRUPTED = ("interrupted: the checkpoint of the last finished episode is intact; continue with the same "
               "command and --resume")


def _settings(pairs) -> dict:
    """``KEY=VALUE`` pairs (VALUE in TOML: 1e-4, [64, 64], "hand", true) as a ``[baselines]`` table."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise configs.ConfigError(f"--set {pair!r}: give KEY=VALUE")
        table = "task" if key.startswith("task.") else "baselines"
        key = key.strip().removeprefix("task.").removeprefix("baselines.")
        try:
            parsed = parse_toml(f"v = {value.strip()}", f"--set {pair}")["v"]
        except InputError:
            parsed = value.strip()  # a bare word: a string
        out.setdefault(table, {})[key] = parsed
    return out


def _runner():
    """:mod:`ptl_mj.baselines.train`; a missing gym extra is bad input (one error line)."""
    try:
        from ptl_mj.baselines import train
    except ModuleNotFoundError as err:
        raise configs.ConfigError(f"the baselines need the gym extra ({err}); pip install 'ptl-mj[gym]'") from None
    return train


def _evaluate(argv) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.baselines --evaluate",
                                     description="replay finished runs' policies at phase D")
    parser.add_argument("--evaluate", nargs="+", type=Path, required=True, metavar="DIR", help="finished runs")
    parser.add_argument("--d", type=int, default=1, help="the phase d of the episode (default 1: the precise trajectory)")
    args = parser.parse_args(argv)
    runner = _runner()
    for run in args.evaluate:
        metrics = runner.reevaluate(run, args.d)
        print(f"{run}: at d = {args.d}, mean hand error {metrics['mean_hand_error_cm']:.3f} cm, "
              f"final {metrics['final_hand_error_cm']:.3f} cm")
    return 0


@command(INTERRUPTED)
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.baselines", description=__doc__.split("\n\n")[0],
                                     epilog="python -m ptl_mj.baselines --evaluate DIR [DIR ...] [--d D]: replay "
                                            "finished runs' policies for one episode at phase D (default 1)")
    parser.add_argument("--algo", required=True, choices=configs.ALGOS)
    parser.add_argument("--task", choices=configs.TASKS, help="the task (default: the config's, else reach_stable)")
    parser.add_argument("--phased", action="store_true", help="phased targets (eq. 13-17); default d = 1")
    parser.add_argument("--no-noise", action="store_true", help="sensor and execution noise off (default on)")
    parser.add_argument("--steps", type=int, required=True, help="sample budget in 1 ms environment steps")
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, help="the seed (default: the config's, else 0)")
    seeds.add_argument("--seeds", type=int, nargs="+", metavar="S",
                       help="one run per seed, in --out/<name>-seed<S> (the runs of an experiment)")
    parser.add_argument("--out", type=Path, required=True, help="the run directory")
    parser.add_argument("--config", type=Path, help="a TOML file with [baselines] (and [task]) settings")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="one setting, e.g. learning_rate=1e-4, net=[128,128], task.kappa=0.03 (repeatable)")
    parser.add_argument("--checkpoint-every", type=int, metavar="EPISODES",
                        help="training episodes between checkpoints (default 1 for PPO, "
                        f"{configs.OFF_POLICY_CHECKPOINT_EVERY} for SAC and DQN, whose checkpoint writes the replay buffer)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint "
                        "(with --seeds: keep the finished runs, continue the others, start the missing ones)")
    parser.add_argument("--force", action="store_true", help="overwrite a run in --out")
    parser.add_argument("--envs", type=int, metavar="N",
                        help="environments stepped together, batched in one compiled call (baselines.envs)")
    parser.add_argument("--subproc", action="store_true",
                        help="step the envs (baselines.envs) in worker processes (SB3 SubprocVecEnv); same results")
    parser.add_argument("--stop-at", type=int, metavar="SAMPLES",
                        help="pause after this many samples of --steps (checkpoint and evaluation); --resume continues")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    if argv is None:
        argv = sys.argv[1:]
    if "--evaluate" in argv:
        return _evaluate(argv)
    args = parser.parse_args(argv)
    runner = _runner()
    if args.checkpoint_every is not None and args.checkpoint_every < 1:
        raise configs.ConfigError(f"--checkpoint-every must be >= 1, got {args.checkpoint_every}")
    raw = read_toml(args.config) if args.config else {}
    if args.envs is not None and isinstance(raw.get("baselines", {}), dict):
        raw["baselines"] = {**raw.get("baselines", {}), "envs": args.envs}
    for table, values in _settings(args.set).items():
        if not isinstance(raw.get(table, {}), dict):
            raise configs.ConfigError(f"{args.config}: [{table}] must be a table")
        raw[table] = {**raw.get(table, {}), **values}
    plans = []
    for seed in args.seeds or [args.seed]:
        cfg = configs.build(args.algo, args.task, args.phased, args.steps, seed, noise=not args.no_noise,
                            raw=raw, source=str(args.config or "--set"))
        out = args.out / f"{cfg.name}-seed{cfg.seed}" if args.seeds else args.out
        plans.append((cfg, out))
    if args.seeds and len({out for _, out in plans}) != len(plans):
        raise configs.ConfigError(f"--seeds {' '.join(map(str, args.seeds))}: a seed is given twice")
    runner.check_task(plans[0][0], str(args.config or "[task]"))
    if args.subproc and plans[0][0].baselines["stagger"]:
        raise configs.ConfigError("baselines.stagger needs the batched env; --subproc steps single envs")
    if args.stop_at is not None and not plans[0][0].baselines["action_repeat"] <= args.stop_at <= args.steps:
        raise configs.ConfigError(f"--stop-at must lie in [action_repeat, --steps = {args.steps}], got {args.stop_at}")
    results, failed = [], []
    for cfg, out in plans:
        resume = args.resume
        if args.seeds and args.resume:  # an experiment resumed: finished runs are kept, new ones start
            finished = out / runner.EVALUATION
            if finished.is_file() and read_json(finished).get("samples", 0) >= cfg.steps and args.stop_at is None:
                results.append(read_json(finished))
                print(f"{out}: finished, kept", flush=True)
                continue
            resume = rundir.holds_run(out)
        try:
            result = runner.train(cfg, out, resume=resume, force=args.force, progress=not args.quiet,
                                  checkpoint_every=args.checkpoint_every, subproc=args.subproc, stop_at=args.stop_at)
        except FloatingPointError as err:  # this seed diverged (agent or physics): the other seeds go on
            if not args.seeds:
                raise
            commands.error(f"{out}: {err}")
            failed.append(out)
            continue
        print(f"{cfg.name} seed {cfg.seed}: {result['samples']:,} samples, {result['episodes']} episodes in "
              f"{result['train_wall_s']:.0f} s; evaluation: mean hand error {result['mean_hand_error_cm']:.3f} cm, "
              f"final {result['final_hand_error_cm']:.3f} cm, d = {result['d']}", flush=True)
        results.append(result)
    print(json.dumps(results if args.seeds else results[0]))
    if failed:
        commands.error(f"{len(failed)} of {len(plans)} seeds failed: {', '.join(map(str, failed))}")
        return commands.BAD_INPUT
    return 0
