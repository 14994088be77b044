"""``python -m ptl_mj.train``: train a config, or run an experiment of several configs.

``python -m ptl_mj.train`` runs ``train/ptl_noise.toml`` at the paper's scale (K = 500 iterations
of T = 10,000 steps) into ``runs/ptl_noise-seed0``; ``--config paper`` runs the paper's
experiment (:mod:`ptl_mj.learn.experiment`) on threads here, ``--backend ray`` or ``--address
HOST:PORT`` on Ray Tune (:mod:`ptl_mj.learn.ray_backend`). Bad input is one ``error:`` line and exit status 2;
Ctrl-C keeps the last completed iteration (exit 130); a failure of the machine (a full disk, too
little memory) is one ``error:`` line naming the file, exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dm_control.rl.control import PhysicsError

from ptl_mj.files import InputError, OutputError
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
    parser.add_argument("--threads", type=int, help="experiments: runs trained at once (default: the config's); "
                        "on a Ray started here, its CPUs")
    parser.add_argument("--backend", choices=("local", "ray"), help="experiments: train on threads here (local, "
                        "the default) or on Ray Tune (ray; the default for a search)")
    parser.add_argument("--address", help="experiments: the Ray cluster to run on, HOST:PORT of its head or auto "
                        "(implies --backend ray)")
    parser.add_argument("--storage", help="experiments on Ray: Ray Tune's storage_path, a path every node sees or "
                        "an object-store URI (default OUT/tune)")
    args = parser.parse_args(argv)
    try:
        if experiment.is_experiment(args.config):
            return _run_experiment(args)
        if args.backend or args.address or args.storage:
            raise configs.ConfigError("--backend, --address and --storage apply to experiment configs; "
                                      f"{args.config} is a single run")
        cfg = build_config(args)
        out = args.out or Path("runs") / f"{cfg.name}-seed{cfg.seed}"
        rows = train(cfg, out, resume=args.resume, force=args.force, progress=not args.quiet)
    except (configs.ConfigError, RunError, InputError, FileNotFoundError, FloatingPointError, PhysicsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except (OSError, MemoryError) as err:  # the machine, not the input: a full disk, too little memory
        print(f"error: {_machine_error(err)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\ninterrupted: the checkpoint of the last finished iteration is intact; "
              "continue with the same command and --resume", file=sys.stderr)
        return 130
    last = rows[-1] if rows else None
    if last:
        print(f"{out}: iteration {last['iteration']}: d = {last['d']}, mean hand error "
              f"{last['mean_hand_error_cm']:.3f} cm, final {last['final_hand_error_cm']:.3f} cm")
    return 0


def _machine_error(err: BaseException) -> str:
    """One line for an ``OSError`` (naming its file) or a ``MemoryError``."""
    if isinstance(err, MemoryError):
        return f"out of memory{f' ({err})' if str(err) else ''}; try fewer --steps or a smaller [qnet] hidden"
    if isinstance(err, OutputError) or not err.filename:
        return str(err)
    return f"{err.filename}: {err.strerror or err}"


def _run_experiment(args) -> int:
    if args.seed is not None:
        raise configs.ConfigError("--seed applies to single runs; an experiment lists its seeds")
    exp = experiment.load(args.config)
    overrides = configs.step_overrides(args.iterations, args.steps)
    if args.threads is not None and args.threads < 1:
        raise configs.ConfigError(f"--threads must be >= 1, got {args.threads}")
    backend = args.backend or ("ray" if args.address or args.storage or exp["search"] else "local")
    if backend == "local" and (args.address or args.storage):
        raise configs.ConfigError("--address and --storage need --backend ray")
    if backend == "local" and exp["search"]:
        raise configs.ConfigError(f"{exp['path']}: a search runs on Ray Tune: drop --backend local")
    if args.address and args.threads is not None:
        raise configs.ConfigError("--threads sets the CPUs of a Ray started here; a cluster at --address has its own")
    out = args.out or Path("results") / exp["name"]
    if backend == "ray":
        from ptl_mj.learn import ray_backend

        try:
            summary = ray_backend.run(exp, out, overrides, resume=args.resume, force=args.force,
                                      address=args.address, cpus=args.threads, storage=args.storage,
                                      progress=not args.quiet)
        except ray_backend.BackendError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    else:
        summary = experiment.run(exp, out, overrides, resume=args.resume, force=args.force, threads=args.threads,
                                 progress=not args.quiet)
    for name, entry in summary["methods"].items():
        e, d = entry["mean_hand_error_cm"], entry["d"]
        print(f"{name:14s} {entry['runs']} run(s): mean hand error median {e['median']:.3f} cm "
              f"(IQR {e['iqr'][0]:.3f}-{e['iqr'][1]:.3f}), d median {d['median']:.0f}")
    if exp["search"]:
        best, metric = summary["search"]["best"], exp["search"]["metric"]
        print(f"best trial: {best['trial']} {best['params']}: {metric} {best[metric]:.4g}" if best
              else "best trial: none finished")
    where = (f"{summary['threads']} thread(s)" if backend == "local" else f"Ray, {summary['cpus']} CPU(s)"
             if summary["cpus"] else "Ray: every run was complete, none ran")
    print(f"{out}/summary.json written; {summary['wall_s']:.0f} s on {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
