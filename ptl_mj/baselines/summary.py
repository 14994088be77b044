"""``python -m ptl_mj.baselines.summary DIR``: a folder of baseline runs as ``DIR/summary.json`` and
a Markdown table (stdout).

Per group (config name and task): the runs' seeds, samples and training wall time; of the
deterministic evaluation episode after training, the mean and final hand error against the precise
trajectory (cm) and the phase d; where every run has one, the same of the trained policy at d = 1
(``python -m ptl_mj.baselines --evaluate RUN``); of training, the mean hand error of the last
``--last`` episodes.
Means are over seeds, with every seed's value listed beside them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ptl_mj.baselines import config as configs
from ptl_mj.commands import command
from ptl_mj.files import InputError, read_json, read_text, write_json
from ptl_mj.rundir import CONFIG, read_metrics, runs_provenance

EVALUATION = "evaluation.json"  # the evaluation episode after training (ptl_mj.baselines.train.EVALUATION)
EVALUATION_D1 = "evaluation_d1.json"  # python -m ptl_mj.baselines --evaluate RUN: the policy at d = 1
SUMMARY = "summary.json"
_EVALUATED = ("mean_hand_error_cm", "final_hand_error_cm", "d")
_TRAINED = ("samples", "episodes", "train_wall_s", *_EVALUATED)


def _stats(values) -> dict:
    v = np.asarray(values, float)
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()), "values": v.tolist()}


def summarize(folder, last: int = 10) -> dict:
    """The summary of every run directory in ``folder`` (those with an ``evaluation.json``)."""
    folder = Path(folder)
    runs = sorted(p for p in folder.iterdir() if (p / EVALUATION).is_file()) if folder.is_dir() else []
    if not runs:
        raise InputError(f"{folder} holds no finished baseline run (no */{EVALUATION})")
    if not isinstance(last, int) or isinstance(last, bool) or last < 1:
        raise InputError(f"--last must be an integer >= 1, got {last!r}")
    groups: dict[str, list] = {}
    for run in runs:
        cfg = configs.loads(read_text(run / CONFIG), str(run / CONFIG))
        evaluation = read_json(run / EVALUATION, _TRAINED)
        rows = read_metrics(run)
        if not rows or "mean_hand_error_cm" not in rows[0]:
            raise InputError(f"{run / 'metrics.csv'}: no training episode recorded (or no mean_hand_error_cm)")
        at_d1 = read_json(run / EVALUATION_D1, _EVALUATED) if (run / EVALUATION_D1).is_file() else None
        groups.setdefault(f"{cfg.name}/{cfg.task_name}", []).append((run, cfg, evaluation, rows, at_d1))
    out = {"last_episodes": last, "groups": {}}
    for key, members in sorted(groups.items()):
        members.sort(key=lambda m: m[1].seed)  # by seed, not by folder name (seed10 before seed2)
        name, _, task = key.rpartition("/")
        out["groups"][key] = {
            "name": name, "task": task, "algo": members[0][1].baselines["algo"],
            "phased": members[0][1].task["phased"], "runs": [m[0].name for m in members],
            "seeds": [m[1].seed for m in members],
            "samples": _stats([m[2]["samples"] for m in members]),
            "episodes": _stats([m[2]["episodes"] for m in members]),
            "train_wall_s": _stats([m[2]["train_wall_s"] for m in members]),
            "eval_mean_hand_error_cm": _stats([m[2]["mean_hand_error_cm"] for m in members]),
            "eval_final_hand_error_cm": _stats([m[2]["final_hand_error_cm"] for m in members]),
            "eval_d": _stats([m[2]["d"] for m in members]),
            "train_last_mean_hand_error_cm": _stats([np.mean([r["mean_hand_error_cm"] for r in m[3][-last:]])
                                                     for m in members]),
            **({"eval_d1_mean_hand_error_cm": _stats([m[4]["mean_hand_error_cm"] for m in members]),
                "eval_d1_final_hand_error_cm": _stats([m[4]["final_hand_error_cm"] for m in members])}
               if all(m[4] is not None for m in members) else {}),
            "settings": members[0][1].baselines,
        }
    out["provenance"] = runs_provenance(runs)  # the versions and CPU the runs share (each run's provenance.json)
    return out


def table(summary: dict) -> str:
    """README rows, one per group: the evaluation episode's errors and d, the mean hand error of the
    last ``last_episodes`` training episodes; means over seeds [each seed]."""
    lines = ["| method | task | mean hand error (cm) | final hand error (cm) | d | at d = 1: mean (cm) | "
             "training, last episodes (cm) | samples | wall (min) | seeds |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in summary["groups"].values():
        label = g["algo"].upper() + (", phased targets" if g["phased"] else "")

        def cell(s, fmt="{:.2f}"):
            return f"{fmt.format(s['mean'])} [{', '.join(fmt.format(v) for v in s['values'])}]"

        lines.append(f"| {label} (`{g['name']}`) | `{g['task']}` | {cell(g['eval_mean_hand_error_cm'])} | "
                     f"{cell(g['eval_final_hand_error_cm'])} | {cell(g['eval_d'], '{:.0f}')} | "
                     f"{cell(g['eval_d1_mean_hand_error_cm']) if 'eval_d1_mean_hand_error_cm' in g else '–'} | "
                     f"{cell(g['train_last_mean_hand_error_cm'])} | "
                     f"{g['samples']['mean']:,.0f} | {g['train_wall_s']['mean'] / 60:.1f} | {len(g['seeds'])} |")
    return "\n".join(lines)


@command()
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.baselines.summary", description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="a folder of baseline run directories")
    parser.add_argument("--last", type=int, default=10, help="training episodes averaged at the end (default 10)")
    args = parser.parse_args(argv)
    summary = summarize(args.folder, args.last)  # every file read and checked before anything is written
    rows = table(summary)
    write_json(args.folder / SUMMARY, summary)
    print(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
