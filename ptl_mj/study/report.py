"""``python -m ptl_mj.study EXPERIMENT_DIR ... --out DIR``: the "Does PTL help?" table and figures.

Each EXPERIMENT_DIR is an experiment's output (``results/paper``, ``results/study/readings``, ...):
run directories named ``<cell>-seed<s>``. For every cell (a method under one reading) this
writes, from the last iteration of each seed's ``metrics.csv``:

- ``table.md``: mean and final hand error (median [min, max] over seeds), d, the number of seeds,
  and what produced the runs (:func:`ptl_mj.provenance.builds`);
- ``cells.png``: the mean hand error of every cell, each seed a dot;
- ``d.png``: the phase d against the iteration for every phased cell (median over seeds);
- ``analysis.json``: :func:`ptl_mj.study.analysis.analyse` of each cell's seed-0 trajectory,
  when its ``trajectory.npz`` is there.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ptl_mj import files, provenance, rundir
from ptl_mj.commands import command
from ptl_mj.study import analysis


def cells(directories) -> dict[str, list[Path]]:
    """Cell name -> its run directories (seeds), over every experiment directory, in order; a run
    name seen in an earlier directory is not counted again (a rerun, kept for its trajectory)."""
    out: dict[str, list[Path]] = {}
    seen = set()
    for directory in map(Path, directories):
        if not directory.is_dir():
            raise files.InputError(f"experiment directory not found: {directory}")
        for run in sorted(p for p in directory.iterdir() if (p / rundir.METRICS).is_file()):
            if run.name not in seen:
                seen.add(run.name)
                out.setdefault(run.name.rsplit("-seed", 1)[0], []).append(run)
    if not out:
        raise files.InputError(f"no runs (no metrics.csv) in {', '.join(map(str, directories))}")
    return out


def summarise(groups: dict[str, list[Path]]) -> dict:
    """Per cell: the last rows' values over seeds and the d curve (median over seeds)."""
    table = {}
    for name, runs in groups.items():
        metrics = [_metrics(r) for r in runs]
        last = [m[-1] for m in metrics]
        n = min(len(m) for m in metrics)
        table[name] = {
            "seeds": len(runs), "iterations": int(last[0]["iteration"]),
            **{key: [row[key] for row in last] for key in ("mean_hand_error_cm", "final_hand_error_cm", "d")},
            "d_curve": np.median([[row["d"] for row in m[:n]] for m in metrics], axis=0).tolist(),
        }
    return table


_COLUMNS = ("iteration", "mean_hand_error_cm", "final_hand_error_cm", "d")


def _metrics(run: Path) -> list[dict]:
    """A run's ``metrics.csv``; empty, or lacking a column the table needs, is an
    :class:`~ptl_mj.files.InputError` naming the file."""
    rows = rundir.read_metrics(run)
    path = run / rundir.METRICS
    if not rows:
        raise files.InputError(f"{path}: no iteration recorded")
    missing = [c for c in _COLUMNS if c not in rows[0]]
    if missing:
        raise files.InputError(f"{path}: no column {', '.join(missing)}")
    return rows


def _spread(values, digits=3) -> str:
    v = np.asarray(values)
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{np.median(v):.{digits}f} [{v.min():.{digits}f}, {v.max():.{digits}f}]"


def markdown(table: dict) -> str:
    lines = ["| cell | seeds | K | mean hand error (cm) | final-posture error (cm) | d reached |",
             "|---|---|---|---|---|---|"]
    for name, row in table.items():
        lines.append(f"| `{name}` | {row['seeds']} | {row['iterations']} | {_spread(row['mean_hand_error_cm'])} | "
                     f"{_spread(row['final_hand_error_cm'])} | {_spread(row['d'], 0)} |")
    return "\n".join(lines) + "\n"


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def figures(table: dict, out: Path) -> list[Path]:
    """Write :func:`draw`'s figures into ``out``."""
    return [files.atomic_write(out / name, data) for name, data in draw(table).items()]


def draw(table: dict) -> dict[str, bytes]:
    """``cells.png`` and ``d.png`` as PNG bytes (drawn in memory: nothing is written)."""
    names = list(table)
    fig = Figure(figsize=(8, 0.32 * len(names) + 1.2))
    ax = fig.subplots()
    for y, name in enumerate(names):
        values = table[name]["mean_hand_error_cm"]
        phased = max(table[name]["d_curve"]) > 1  # PTL: the phase d moved
        ax.plot(values, [y] * len(values), "o", color="tab:red" if phased else "tab:gray", alpha=0.7)
        ax.plot([np.median(values)], [y], "|", color="k", markersize=14)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("mean hand error, last iteration (cm); dots: seeds (red: phased targets), bar: median")
    ax.grid(axis="x", alpha=0.3)
    pngs = {"cells.png": _png(fig)}
    phased = {name: row for name, row in table.items() if max(row["d_curve"]) > 1}
    panels = [("reaches", {n: r for n, r in phased.items() if not n.startswith("p2p")}),
              ("point to point", {n: r for n, r in phased.items() if n.startswith("p2p")})]
    panels = [(title, rows) for title, rows in panels if rows]
    if panels:  # no phased cell: no d curve to draw
        fig = Figure(figsize=(6.5 * len(panels), 6))
        for ax, (title, rows) in zip(np.atleast_1d(fig.subplots(1, len(panels), sharey=True)), panels):
            for i, (name, row) in enumerate(rows.items()):
                ax.plot(np.arange(1, len(row["d_curve"]) + 1), row["d_curve"], label=name, lw=1.2,
                        color=f"C{i % 10}", ls=("-", "--", ":")[i // 10 % 3])
            ax.set_yscale("log")
            ax.set_title(title)
            ax.set_xlabel("iteration")
            ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.12))
        fig.axes[0].set_ylabel("d (steps), median over seeds")
        pngs["d.png"] = _png(fig)
    return pngs


def measured(groups: dict[str, list[Path]], directories) -> dict:
    """:func:`~ptl_mj.study.analysis.analyse` of the first recorded trajectory of each cell's runs
    (in any of ``directories``: a rerun of a run whose trajectory is not committed counts)."""
    from ptl_mj import suite

    env = suite.load("ptl_arm", "reach_stable")
    try:
        out = {}
        for name, runs in groups.items():
            found = [Path(d) / r.name / rundir.TRAJECTORY for r in runs for d in directories]
            path = next((p for p in found if p.is_file()), None)
            if path is not None:
                try:
                    out[name] = {"run": str(path.parent), **analysis.analyse(rundir.load_trajectory(path),
                                                                             env.physics.hand_at)}
                except (ValueError, IndexError, KeyError, TypeError) as err:
                    message = str(err) if str(path) in str(err) else f"{path}: {err}"
                    raise files.InputError(f"{message} (not a usable trajectory)") from None
        return out
    finally:
        env.physics.free()


@command()
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.study", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiments", nargs="+", help="experiment output directories")
    parser.add_argument("--out", type=Path, required=True, help="where table.md, the figures and analysis.json go")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        raise files.InputError(f"--out {args.out} exists and is not a directory")
    # everything is read, checked and drawn before the first file is written
    groups = cells(args.experiments)
    table = summarise(groups)
    text, pngs = markdown(table), draw(table)
    text += "\nProduced by:\n\n" + provenance.builds(
        (run.name, rundir.read_provenance(run)) for runs in groups.values() for run in runs) + "\n"
    measures = measured(groups, args.experiments)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise files.OutputError(f"cannot write to --out {args.out}: {err.strerror or err}") from None
    files.atomic_write(args.out / "table.md", text)
    for name, data in pngs.items():
        files.atomic_write(args.out / name, data)
    files.write_json(args.out / "analysis.json", measures)
    sys.stdout.write(text)
    return 0
