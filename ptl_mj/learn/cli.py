"""``python -m ptl_mj.train``: train a config, or run an experiment of several configs.

``python -m ptl_mj.train`` runs ``train/ptl_noise.toml`` at the paper's scale (K = 500 iterations
of T = 10,000 steps) into ``runs/ptl_noise-seed0``; ``--config paper`` runs the paper's
experiment (:mod:`ptl_mj.learn.experiment`). Bad input is one ``error:`` line and exit status 2;
Ctrl-C keeps the last completed iteration (exit 130).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dm_control.rl.control import PhysicsError

from ptl_mj.learn import config as configs
from ptl_mj.learn import experiment
from ptl_mj.learn.train import train
from ptl_mj.rundir import RunError


def build_config(args) -> dict:
    cfg = configs.load(args.config)
    overrides = configs.step_overrides(args.iterations, args.steps)
    if args.seed is not None:
        overrides["seed"] = args.seed
    return configs.with_overrides(cfg, overrides, source=f"{args.config} with command-line options")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.train", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="ptl_noise", help="bundled config name or path to a .toml "
                        f"(bundled: {', '.join(configs.available())}; default ptl_noise)")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--out", type=Path, help="run directory (default runs/CONFIG-seedSEED)")
    parser.add_argument("--iterations", "-K", type=int, help="iterations K (default: the config's)")
    parser.add_argument("--steps", "-T", type=int, help="steps T per iteration (default: duration / 1 ms)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--force", action="store_true", help="overwrite the run in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--threads", type=int, help="experiments: runs trained at once (default: the config's)")
    args = parser.parse_args(argv)
    try:
        if experiment.is_experiment(args.config):
            return _run_experiment(args)
        cfg = build_config(args)
        out = args.out or Path("runs") / f"{cfg['name']}-seed{cfg['seed']}"
        rows = train(cfg, out, resume=args.resume, force=args.force, progress=not args.quiet)
    except (configs.ConfigError, RunError, FileNotFoundError, FloatingPointError, PhysicsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: the checkpoint of the last finished iteration is intact; "
              "continue with the same command and --resume", file=sys.stderr)
        return 130
    last = rows[-1] if rows else None
    if last:
        print(f"{out}: iteration {last['iteration']}: d = {last['d']}, mean hand error "
              f"{last['mean_hand_error_cm']:.3f} cm, final {last['final_hand_error_cm']:.3f} cm")
    return 0


def _run_experiment(args) -> int:
    if args.seed is not None:
        raise configs.ConfigError("--seed applies to single runs; an experiment lists its seeds")
    exp = experiment.load(args.config)
    overrides = configs.step_overrides(args.iterations, args.steps)
    if args.threads is not None and args.threads < 1:
        raise configs.ConfigError(f"--threads must be >= 1, got {args.threads}")
    out = args.out or Path("results") / exp["name"]
    summary = experiment.run(exp, out, overrides, resume=args.resume, force=args.force, threads=args.threads,
                             progress=not args.quiet)
    for name, entry in summary["methods"].items():
        e, d = entry["mean_hand_error_cm"], entry["d"]
        print(f"{name:14s} {entry['runs']} run(s): mean hand error median {e['median']:.3f} cm "
              f"(IQR {e['iqr'][0]:.3f}-{e['iqr'][1]:.3f}), d median {d['median']:.0f}")
    print(f"{out}/summary.json written; {summary['wall_s']:.0f} s on {summary['threads']} thread(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
