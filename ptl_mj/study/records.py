"""``python -m ptl_mj.study cmc --out results/validation/cmc.json``: computed muscle control's
figures that the docs quote, as one JSON record.

Runs :func:`ptl_mj.control.cmc.run_episode` (the default gains, 10 s, d = 1) on each model and
task of :data:`CASES`, without and with the task's default noise (seed 0), and writes, per case,
the episode's metrics and the saturation summary, with the date, the command and the provenance
(:func:`ptl_mj.provenance.record`). Each case is ``python -m ptl_mj.cmc --model M --task T [--noise]``.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

from ptl_mj import files, provenance

CASES = (("arm", "reach_stable"), ("arm", "reach_unstable"), ("arm26", "reach_stable"), ("arm26", "reach_unstable"))
COMMAND = "python -m ptl_mj.study cmc --out results/validation/cmc.json"


def cmc_record(cases=CASES) -> dict:
    """The record: ``cases[model][task]["none" | "noise"]`` = metrics, saturation and wall time."""
    from ptl_mj.control.cmc import make_env, run_episode

    out: dict = {}
    for model, task in cases:
        for noise in (False, True):
            env = make_env(task, noise=noise, seed=0, model=model)
            try:
                start = time.perf_counter()
                metrics, _, summary = run_episode(env, task_name=task, model=model)
                wall = time.perf_counter() - start
            finally:
                env.physics.free()
            case = {**metrics, **{k: v for k, v in summary.items() if not isinstance(v, (list, dict))},
                    "wall_s": round(wall, 1),
                    "command": f"python -m ptl_mj.cmc --model {model} --task {task}{' --noise' if noise else ''}"}
            out.setdefault(model, {}).setdefault(task, {})["noise" if noise else "none"] = case
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.study cmc", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    if args.out.is_dir():
        raise files.InputError(f"--out {args.out} is a directory")
    cases = cmc_record()
    record = {"command": COMMAND, "date": datetime.date.today().isoformat(),
              "provenance": provenance.record(), "cases": cases}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    files.write_json(args.out, record)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
