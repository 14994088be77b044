"""Training runs: Algorithm 1's K iterations of a config in a run directory (:mod:`ptl_mj.rundir`).

``train(cfg, out)`` checks the run directory first (:func:`prepare_run`: nothing is overwritten
without ``force``, ``resume`` continues from the checkpoint of the last completed iteration),
then trains with :class:`ptl_mj.learn.learner.Learner`, writing after every iteration the
checkpoint, then ``metrics.csv`` (and at the last iteration ``trajectory.npz``). ``wall_s`` is the
one column that is measured time; every other column is a deterministic function of the config.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from ptl_mj import rundir
from ptl_mj.files import atomic_write
from ptl_mj.learn import config as configs
from ptl_mj.learn.learner import Learner
from ptl_mj.progress import Progress
from ptl_mj.rundir import CHECKPOINT, COLUMNS, CONFIG, METRICS, TRAJECTORY, RunError

def _same_run(a: dict, b: dict) -> list[str]:
    """Keys whose values differ between two resolved configs, ignoring K (a run may be extended)."""
    out = []
    for key in sorted(set(a) | set(b)):
        if key == "iterations":
            continue
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [f"{key}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k) != vb.get(k)]
        elif va != vb:
            out.append(key)
    return out


def prepare_run(out: Path, cfg: dict, resume: bool, force: bool, dry_run: bool = False) -> dict | None:
    """Check the run directory before any work; returns the checkpoint to resume from, if any.

    ``dry_run``: only check (an experiment checks all its runs before starting any)."""
    if resume and force:
        raise RunError("--resume and --force exclude each other")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")
    existing = out.is_dir() and any(out.iterdir())
    ckpt = None
    if resume:
        if not (out / CONFIG).is_file():
            raise RunError(f"nothing to resume: {out} holds no {CONFIG}")
        saved = configs.loads((out / CONFIG).read_text(), source=str(out / CONFIG))
        differ = _same_run(saved, cfg)
        if differ:
            raise RunError(f"cannot resume {out}: its config differs in {', '.join(differ)}")
        if (out / CHECKPOINT).is_file():
            ckpt = rundir.read_checkpoint(out / CHECKPOINT)
            differ = _same_run(ckpt["config"], cfg)
            if differ:
                raise RunError(f"checkpoint {out / CHECKPOINT} does not match the config ({', '.join(differ)})")
    elif existing and not force:
        raise RunError(f"{out} already holds a run; pass --resume to continue it or --force to overwrite it")
    if dry_run:
        parent = out
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise RunError(f"cannot write to --out {out}: {parent} is not a directory")
        return ckpt
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-")
        probe.close()
    except OSError as err:
        raise RunError(f"cannot write to --out {out}: {err.strerror or err}") from err
    if not resume and force:
        for name in (CHECKPOINT, METRICS, TRAJECTORY):
            (out / name).unlink(missing_ok=True)
    return ckpt


def train(cfg: dict, out, resume: bool = False, force: bool = False, progress: bool = True) -> list[dict]:
    """Run (or continue) the config's K iterations in ``out``. Returns the metrics rows."""
    out = Path(out)
    ckpt = prepare_run(out, cfg, resume, force)
    learner = Learner(cfg)
    try:
        rows, start = [], 0
        if ckpt is not None:
            learner.load_state(ckpt["learner"])
            rows, start = list(ckpt["rows"]), int(ckpt["iteration"])
        atomic_write(out / CONFIG, configs.dumps(cfg))
        rundir.write_metrics(out / METRICS, rows)
        total = cfg["iterations"]
        bar = Progress(total, what="iteration", rate_unit="steps", per_item=learner.task.steps,
                       enabled=progress, start=start)
        for k in range(start, total):
            t0 = time.perf_counter()
            metrics, traj = learner.iteration(record=(k == total - 1))
            row = {"iteration": k + 1, **{c: metrics[c] for c in COLUMNS[1:-1]},
                   "wall_s": round(time.perf_counter() - t0, 3)}
            rows.append(row)
            state = {"config": cfg, "iteration": k + 1, "rows": rows, "learner": learner.state()}
            rundir.write_checkpoint(out / CHECKPOINT, state)
            rundir.write_metrics(out / METRICS, rows)
            if traj is not None:
                rundir.save_trajectory(out / TRAJECTORY, traj)
            bar.update(k + 1, f"d={row['d']}  ē_T={row['allowed_error']:.4f}  ē_R={row['actual_error']:.4f} rad"
                              f"  err={row['mean_hand_error_cm']:.2f} cm")
        bar.close()
        return rows
    finally:
        learner.close()
