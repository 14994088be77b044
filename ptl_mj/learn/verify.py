"""Drift check: retrain the first iterations of committed runs and compare them with a measured tolerance.

A run reproduces bit for bit only on the machine and with the versions that wrote it
(:mod:`ptl_mj.provenance` records both). Elsewhere its metrics differ from the first iteration
on in the last bits, and the learner amplifies that (the measured growth: docs/reproducibility.md).
So the first :data:`MAX_ITERATIONS` iterations of a rerun must lie within :data:`RELATIVE` of the
committed rows, with ``d`` equal: far above the measured cross-build difference there, and far
below the smallest change of behaviour tested (``tests/test_results.py``). A longer run can only
be compared statistically, over seeds (README, "Reproducibility").

:data:`SUBSET` is what ``python -m ptl_mj.verify`` retrains by default: the four methods' seed
0 of ``results/paper``, :data:`DEFAULT_ITERATIONS` iterations each (about a minute for the four).
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ptl_mj import commands, files, provenance, rundir
from ptl_mj.learn import config as configs
from ptl_mj.learn import train

RELATIVE = 1e-9
MAX_ITERATIONS = 200
DEFAULT_ITERATIONS = 100
SUBSET = tuple(f"results/paper/{m}-seed0" for m in ("qnet", "qnet_noise", "ptl", "ptl_noise"))
METRICS = tuple(c for c in rundir.COLUMNS if c not in ("iteration", "d", "wall_s"))


@dataclass(frozen=True)
class Check:
    """One committed run against its rerun: per metric the largest relative difference."""

    run: str
    iterations: int
    differences: dict[str, float]  # metric -> largest relative difference (inf: d or the rows differ)

    @property
    def within(self) -> bool:
        return all(v <= RELATIVE for v in self.differences.values())


def compare(rows, committed) -> dict[str, float]:
    """Per metric the largest relative difference of ``rows`` from ``committed``; every metric inf
    where the rows' count, an iteration number or ``d`` differ."""
    if len(rows) != len(committed) or any(
            int(a["iteration"]) != int(b["iteration"]) or int(a["d"]) != int(b["d"]) for a, b in zip(rows, committed)):
        return {m: math.inf for m in METRICS}
    return {m: max(abs(float(a[m]) - float(b[m])) / max(abs(float(b[m])), 1e-300) for a, b in zip(rows, committed))
            for m in METRICS}


def check(run_dir: Path, iterations: int, scratch: Path) -> Check:
    """Retrain the first ``iterations`` of the committed run in ``run_dir`` from its own config."""
    committed = rundir.read_metrics(run_dir)
    if len(committed) < iterations:
        raise commands.CommandError(f"{run_dir / rundir.METRICS}: holds {len(committed)} iterations, "
                                    f"fewer than the {iterations} to verify")
    source = str(run_dir / rundir.CONFIG)
    cfg = configs.loads(files.read_text(run_dir / rundir.CONFIG), source=source)
    cfg = configs.with_overrides(cfg, {"iterations": iterations}, source=source)
    rows = train.train(cfg, scratch / run_dir.name, progress=False)
    return Check(str(run_dir), iterations, compare(rows, committed[:iterations]))


def reproduction(c: Check) -> dict:
    """The ``provenance.json`` of a run whose own build was not recorded, once this build has retrained
    its first iterations within :data:`RELATIVE` (``c.within``): this build's record, the
    iterations compared and the largest relative difference, under ``"reproduced_by"``."""
    from datetime import datetime, timezone

    return {"recorded": False,
            "note": f"the build that produced this run was not recorded; the build in reproduced_by retrained "
                    f"its first {c.iterations} iterations within {RELATIVE:.0e} (python -m ptl_mj.verify --provenance)",
            "reproduced_by": {**provenance.record(), "iterations": c.iterations,
                              "largest_relative_difference": max(c.differences.values()),
                              "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}}


def run_dirs(paths) -> list[Path]:
    """Each path that is a run directory (its config and metrics), or the run directories below it."""
    out = []
    for path in map(Path, paths):
        if (path / rundir.CONFIG).is_file() or not path.is_dir():
            out.append(path)
            continue
        below = sorted(p.parent for p in path.rglob(rundir.CONFIG) if (p.parent / rundir.METRICS).is_file())
        if not below:
            raise commands.CommandError(f"{path}: neither a run directory nor a folder of run directories")
        out += below
    return out


SPREAD_KEYS = ("mean_hand_error_cm", "final_hand_error_cm")


def summary_spread(a: dict, b: dict) -> list[dict]:
    """Per method of two experiment summaries (``summary.json``) and per metric of
    :data:`SPREAD_KEYS`: both medians, their difference and ``b``'s interquartile range over seeds,
    and whether the difference lies within that range's width — what reproduces across builds
    (None for a method of one seed, which has no spread)."""
    out = []
    for method in sorted(set(a["methods"]) & set(b["methods"])):
        for key in SPREAD_KEYS:
            ma, mb = a["methods"][method][key]["median"], b["methods"][method][key]["median"]
            q1, q3 = b["methods"][method][key]["iqr"]
            seeds = int(b["methods"][method]["runs"])
            out.append({"method": method, "metric": key, "a": ma, "b": mb, "difference": mb - ma, "iqr": [q1, q3],
                        "within": abs(mb - ma) <= q3 - q1 if seeds > 1 else None})
    return out


def _verdict(within) -> str:
    return "one seed: no spread" if within is None else "yes" if within else "no"


def spread_table(rows) -> str:
    lines = ["| method | metric | A median | B median | B − A | B's IQR over seeds | within the IQR's width |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['method']} | {r['metric']} | {r['a']:.3f} | {r['b']:.3f} | {r['difference']:+.3f} | "
              f"[{r['iqr'][0]:.3f}, {r['iqr'][1]:.3f}] | {_verdict(r['within'])} |" for r in rows]
    return "\n".join(lines)


def table(checks) -> str:
    """The report: one line per run and metric."""
    lines = [f"{'run':<34} {'metric':<22} {'rel. difference':>15}  within {RELATIVE:.0e}"]
    for c in checks:
        for metric, diff in c.differences.items():
            lines.append(f"{c.run:<34} {metric:<22} {diff:>15.2e}  {'yes' if diff <= RELATIVE else 'NO'}")
    return "\n".join(lines)


@commands.command(interrupted="interrupted; nothing was written")
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.verify", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="*", type=Path, default=[Path(p) for p in SUBSET],
                        help=f"committed run directories, or folders of them (default: {', '.join(SUBSET)})")
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS,
                        help=f"iterations to retrain per run, 1..{MAX_ITERATIONS} (default {DEFAULT_ITERATIONS})")
    parser.add_argument("--provenance", action="store_true",
                        help="for each run that did not record its build: write provenance.json naming this build "
                             "where it reproduces the run within the tolerance (runs that recorded theirs are skipped)")
    parser.add_argument("--summaries", nargs=2, type=Path, metavar=("A", "B"),
                        help="instead: compare two experiments' summary.json per method (medians against B's "
                             "spread over seeds) and print the table; exit 1 where a median moved more than that")
    args = parser.parse_args(argv)
    if args.summaries:
        summaries = [files.read_json(path) for path in args.summaries]
        for path, summary in zip(args.summaries, summaries):
            if not isinstance(summary.get("methods"), dict):
                raise commands.CommandError(f"{path}: no 'methods' table (not an experiment's summary.json)")
        try:
            rows = summary_spread(*summaries)
        except (KeyError, TypeError, ValueError) as err:
            raise commands.CommandError(f"{args.summaries[0]} or {args.summaries[1]}: a method lacks {err}") from None
        if not rows:
            raise commands.CommandError(f"{args.summaries[0]} and {args.summaries[1]} share no method")
        print(spread_table(rows))
        return 0 if all(r["within"] is not False for r in rows) else 1
    if not 1 <= args.iterations <= MAX_ITERATIONS:
        raise commands.CommandError(f"--iterations {args.iterations}: the tolerance is measured for 1..{MAX_ITERATIONS}")
    args.runs = run_dirs(args.runs)
    if args.provenance:  # a run that recorded its own build needs no reproduction
        held = [run for run in args.runs if rundir.read_provenance(run).get("recorded")]
        args.runs = [run for run in args.runs if run not in held]
        print(f"{len(held)} of {len(held) + len(args.runs)} runs recorded their build; retraining the other "
              f"{len(args.runs)}", flush=True)
    for run in args.runs:
        for name in (rundir.CONFIG, rundir.METRICS):
            if not (run / name).is_file():
                raise commands.CommandError(f"{run / name}: not found (a committed run directory holds both "
                                            f"{rundir.CONFIG} and {rundir.METRICS})")
    checks = []
    with tempfile.TemporaryDirectory(prefix="ptl_mj-verify-") as scratch:
        for run in args.runs:
            checks.append(check(run, args.iterations, Path(scratch)))
            print(f"[{len(checks)}/{len(args.runs)}] {run}: {'within' if checks[-1].within else 'OUTSIDE'} the "
                  f"tolerance", flush=True)
            if args.provenance and checks[-1].within:
                files.write_json(run / rundir.PROVENANCE, reproduction(checks[-1]))
    print(table(checks))
    bad = [c.run for c in checks if not c.within]
    if bad:
        print(f"drift: {', '.join(bad)} differ from the committed results by more than {RELATIVE:.0e}")
        return 1
    print(f"all {len(checks)} runs within {RELATIVE:.0e} of the committed results over {args.iterations} iterations")
    return 0
