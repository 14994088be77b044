"""The run directory: the files a run leaves and the one place that reads and writes them.

==================  ==========================================================================
file                contents
==================  ==========================================================================
``config.toml``     the resolved config (:mod:`ptl_mj.learn.config`)
``metrics.csv``     one row per iteration, columns :data:`COLUMNS`
``checkpoint.pt``   the learner's state after the last completed iteration (torch)
``trajectory.npz``  one recorded episode, arrays :data:`TRAJECTORY_KEYS` (table below)
==================  ==========================================================================

Trajectory arrays, indexed by control step t = 0..T (t = 0 the start):

=================  =========  =====  =================================================================
key                shape      units  meaning
=================  =========  =====  =================================================================
``t``              (T+1,)     s      time
``theta``          (T+1, 2)   rad    actual joint angles θ_R (noise-free)
``theta_target``   (T+1, 2)   rad    the phased target θ_T (eq. 13)
``theta_precise``  (T+1, 2)   rad    the precise trajectory θ
``excitation``     (T+1, 4)   1      excitation applied in the step ending at t (after execution
                                     noise; row 0 is the initial excitation)
``activation``     (T+1, 4)   1      activations ā
``tendon_force``   (T+1, 4)   N      tendon forces F^T
``d``              ()         steps  the forgetting factor the episode ran with
``task``           ()         -      task name, e.g. ``"reach_stable"``
=================  =========  =====  =================================================================

Every write is atomic (:func:`ptl_mj.files.atomic_output`). Nothing here knows the learner;
:mod:`ptl_mj.learn.train` decides what goes in and in which order.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ptl_mj.files import InputError, atomic_output, atomic_write

CONFIG, METRICS, CHECKPOINT, TRAJECTORY = "config.toml", "metrics.csv", "checkpoint.pt", "trajectory.npz"
COLUMNS = ("iteration", "d", "allowed_error", "actual_error", "mean_joint_error_rad", "mean_hand_error_cm",
           "final_hand_error_cm", "mean_excitation", "wall_s")
TRAJECTORY_KEYS = ("t", "theta", "theta_target", "theta_precise", "excitation", "activation",
                   "tendon_force", "d", "task")
CHECKPOINT_KEYS = {"config", "iteration", "rows", "learner"}  # resolved config, iterations done, metrics rows, state
_TRAJECTORY_ROWS = ("theta", "theta_target", "theta_precise", "excitation", "activation", "tendon_force")


class RunError(RuntimeError):
    """A run directory that cannot be used as asked; nothing in it was changed."""


# -- metrics.csv

def metrics_csv(rows) -> bytes:
    """Rows (dicts with at least :data:`COLUMNS`) as CSV; floats as ``repr`` so they read back exactly."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buf.getvalue().encode()


def write_metrics(path, rows) -> Path:
    return atomic_write(path, metrics_csv(rows))


def read_metrics(path) -> list[dict]:
    """``metrics.csv`` (a file or its run directory) as a list of rows of floats.

    A missing file, a truncated row or a value that is not a number is an
    :class:`~ptl_mj.files.InputError` naming the file and the line."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"metrics file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read it ({err})") from None
    reader = csv.DictReader(io.StringIO(text))
    rows = []
    for line, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise InputError(f"{path}, line {line}: the row has {len(row) - (None in row)} fields, "
                             f"the header {len(reader.fieldnames)}")
        try:
            rows.append({k: float(v) for k, v in row.items()})
        except ValueError:
            bad = next(k for k, v in row.items() if not _is_number(v))
            raise InputError(f"{path}, line {line}: {bad} = {row[bad]!r} is not a number") from None
    return rows


def _is_number(text) -> bool:
    try:
        float(text)
        return True
    except (TypeError, ValueError):
        return False


# -- trajectory.npz

def save_trajectory(path, trajectory: dict) -> Path:
    """Write ``trajectory`` (a dict with :data:`TRAJECTORY_KEYS`) as ``.npz``, atomically."""
    path = Path(path)
    missing = [k for k in TRAJECTORY_KEYS if k not in trajectory]
    if missing:
        raise ValueError(f"trajectory lacks {', '.join(missing)}")
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **{k: np.asarray(trajectory[k]) for k in TRAJECTORY_KEYS})
    return path


def load_trajectory(path) -> dict:
    """Read a trajectory ``.npz``; raises ``FileNotFoundError`` or ``ValueError`` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except Exception as err:
        raise ValueError(f"{path} is not a readable trajectory .npz: {err}") from err
    missing = [k for k in TRAJECTORY_KEYS if k not in out]
    if missing:
        raise ValueError(f"{path} is not a trajectory file: it lacks {', '.join(missing)}")
    n = len(out["t"])
    for k in _TRAJECTORY_ROWS:
        if len(out[k]) != n:
            raise ValueError(f"{path}: {k} has {len(out[k])} rows, t has {n}")
    out["d"], out["task"] = int(out["d"]), str(out["task"])
    return out


# -- checkpoint.pt

def write_checkpoint(path, state: dict) -> Path:
    import torch

    return atomic_write(path, write=lambda f: torch.save(state, f))


def read_checkpoint(path) -> dict:
    """The dict saved by :func:`write_checkpoint` (keys :data:`CHECKPOINT_KEYS`); an unreadable
    file or another kind of file is a :class:`RunError`."""
    import torch

    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:
        raise RunError(f"checkpoint {path} is corrupt or unreadable ({type(err).__name__}: {err})") from err
    if not isinstance(ckpt, dict) or not CHECKPOINT_KEYS <= set(ckpt):
        raise RunError(f"checkpoint {path} is not a ptl_mj.train checkpoint")
    return ckpt
