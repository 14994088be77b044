"""Training runs: Algorithm 1's K iterations of a config in a run directory (:mod:`ptl_mj.rundir`).

``train(cfg, out)`` owns the run directory while it runs (:class:`ptl_mj.rundir.RunLock`: a
second writer stops at once, naming the holder), checks it before any work (:func:`prepare_run`:
nothing is overwritten without ``force``; ``resume`` continues from the last completed
iteration), then trains with :class:`ptl_mj.learn.learner.Learner`. After every iteration it
writes, each file atomically and in this order:

1. ``checkpoint.pt``: the learner's state, the metrics rows and, at the last iteration, the
   recorded episode. Its rename is the commit: the iteration is complete when it lands.
2. ``metrics.csv`` and, at the last iteration, ``trajectory.npz``: copies of what the checkpoint
   holds, which ``resume`` rewrites from it when a crash or a failed write left them behind.

So a crash at any point (kill -9 included) leaves the checkpoint of the last completed iteration,
``trajectory.npz`` is absent or the final iteration's, and ``resume`` ends with the files the
uninterrupted run writes. ``wall_s`` is the one column that is measured time; every other column
is a deterministic function of the config.
"""

from __future__ import annotations

import time
from pathlib import Path

from ptl_mj import files, provenance, rundir
from ptl_mj.learn import config as configs
from ptl_mj.learn.learner import Learner, load_checkpoint
from ptl_mj.progress import Progress
from ptl_mj.rundir import CHECKPOINT, COLUMNS, CONFIG, LOCK, METRICS, TRAJECTORY, RunError


def prepare_run(out: Path, cfg: configs.LearnerConfig, resume: bool, force: bool, dry_run: bool = False) -> dict | None:
    """Check the run directory before any work; returns the checkpoint to resume from, if any
    (:func:`ptl_mj.learn.learner.load_checkpoint`), else None (start at iteration 1).

    Every refusal is a :class:`RunError` and changes nothing. ``dry_run``: only check, create
    nothing, and refuse a directory another process is writing (an experiment checks all its runs
    before starting any); without it the caller holds the directory's :class:`~ptl_mj.rundir.RunLock`."""
    rundir.check_out(out, resume, force)
    out = Path(out)
    if dry_run:
        rundir.RunLock.check(out)
    ckpt = None
    if resume:
        ckpt = _resume_point(out, cfg)
    elif not force:
        rundir.refuse_overwrite(out)
    if dry_run:
        parent = out
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise RunError(f"cannot write to --out {out}: {parent} is not a directory")
        return ckpt
    if not resume and force:
        for name in rundir.RUN_FILES:
            (out / name).unlink(missing_ok=True)
    return ckpt


def _resume_point(out: Path, cfg: configs.LearnerConfig) -> dict | None:
    """The checkpoint ``resume`` continues from; None when the run completed no iteration."""
    if not (out / CONFIG).is_file():
        if (out / LOCK).is_file() and not rundir.holds_run(out):
            return None  # a run stopped before it wrote its config: nothing was done
        raise RunError(f"nothing to resume: {out} holds no {CONFIG}")
    try:
        saved = configs.loads(files.read_text(out / CONFIG), source=str(out / CONFIG))
    except (files.InputError, configs.ConfigError) as err:
        raise RunError(f"cannot resume {out}: {err}") from None
    rundir.check_same_run(out, saved, cfg, budget="iterations")
    if not (out / CHECKPOINT).is_file():
        done = _rows_in(out / METRICS)
        if done or (out / TRAJECTORY).exists():
            raise RunError(f"cannot resume {out}: it has no {CHECKPOINT} to continue from, but its {METRICS} "
                           f"holds {done} iteration(s); nothing was changed. To train it anew, pass --force "
                           "(its files are replaced) or choose another --out")
        return None  # stopped before its first iteration completed: start at iteration 1
    ckpt = load_checkpoint(out / CHECKPOINT)
    differ = rundir.config_changes(ckpt["config"], cfg, budget="iterations")
    if differ:
        raise RunError(f"checkpoint {out / CHECKPOINT} does not match the config ({', '.join(differ)})")
    if ckpt["iteration"] > cfg.iterations:
        raise RunError(f"cannot resume {out} with K = {cfg.iterations}: it has {ckpt['iteration']} "
                       f"iterations done; give --iterations {ckpt['iteration']} or more (nothing was changed)")
    return ckpt


def _rows_in(path: Path) -> int:
    """Data lines in a metrics file (0 if there is none)."""
    try:
        lines = path.read_bytes().splitlines()
    except FileNotFoundError:
        return 0
    except OSError:
        return 1  # unreadable: assume it holds something
    return sum(1 for line in lines[1:] if line.strip())


def train(cfg: configs.LearnerConfig, out, resume: bool = False, force: bool = False, progress: bool = True) -> list[dict]:
    """Run (or continue) the config's K iterations in ``out``. Returns the metrics rows."""
    out = Path(out)
    prepare_run(out, cfg, resume, force, dry_run=True)  # refuse before creating anything
    with rundir.RunLock(out):
        ckpt = prepare_run(out, cfg, resume, force)  # again: the directory is ours now
        learner = Learner(cfg)
        try:
            return _train(learner, cfg, out, ckpt, progress)
        finally:
            learner.close()


def _train(learner: Learner, cfg: configs.LearnerConfig, out: Path, ckpt: dict | None, progress: bool) -> list[dict]:
    rows, start = [], 0
    if ckpt is not None:
        learner.load_state(ckpt["learner"])
        rows, start = list(ckpt["rows"]), int(ckpt["iteration"])
    config_text = configs.dumps(cfg)
    files.atomic_write(out / CONFIG, config_text)
    rundir.write_provenance(out, provenance.record())
    rundir.write_metrics(out / METRICS, rows)  # the checkpoint's rows: repairs a metrics.csv left behind
    if ckpt is not None and ckpt.get("trajectory") is not None:
        _repair_trajectory(out / TRAJECTORY, ckpt)
    total = cfg.iterations
    bar = Progress(total, what="iteration", rate_unit="steps", per_item=learner.task.steps,
                   enabled=progress, start=start)
    for k in range(start, total):
        t0 = time.perf_counter()
        metrics, traj = learner.iteration(record=(k == total - 1))
        row = {"iteration": k + 1, **{c: metrics[c] for c in COLUMNS[1:-1]},
               "wall_s": round(time.perf_counter() - t0, 3)}
        rows.append(row)
        if traj is not None:
            traj = {**traj, "iteration": k + 1}
        rundir.write_checkpoint(out / CHECKPOINT, {"config": config_text, "iteration": k + 1, "rows": rows,
                                                   "learner": learner.state(), "trajectory": traj})
        rundir.write_metrics(out / METRICS, rows)
        if traj is not None:
            rundir.save_trajectory(out / TRAJECTORY, traj)
        bar.update(k + 1, f"d={row['d']}  ē_T={row['allowed_error']:.4f}  ē_R={row['actual_error']:.4f} rad"
                          f"  err={row['mean_hand_error_cm']:.2f} cm")
    bar.close()
    return rows


def _repair_trajectory(path: Path, ckpt: dict) -> None:
    """Write the checkpoint's recorded episode to ``path`` unless the file there already is it."""
    try:
        if rundir.load_trajectory(path).get("iteration") == ckpt["iteration"]:
            return
    except (FileNotFoundError, ValueError):
        pass
    traj = {k: (v.numpy() if hasattr(v, "numpy") else v) for k, v in ckpt["trajectory"].items()}
    rundir.save_trajectory(path, traj)
