"""The run directory: the files a run leaves and the one place that reads and writes them.

==================  ==========================================================================
file                contents
==================  ==========================================================================
``config.toml``     the resolved config (:mod:`ptl_mj.learn.config`)
``metrics.csv``     one row per iteration, columns :data:`COLUMNS`
``checkpoint.pt``   the learner's state after the last completed iteration (torch, plain data)
``trajectory.npz``  one recorded episode, arrays :data:`TRAJECTORY_KEYS` (table below)
``provenance.json`` what produced the run (:func:`ptl_mj.provenance.record`); ``resumed_by``
                    lists the records of later processes that differed from it
``.lock``           the lock of the process writing the run (:class:`RunLock`); holds its PID
==================  ==========================================================================

Trajectory arrays, indexed by control step t = 0..T (t = 0 the start), for N muscles and M joints:

=================  =========  =====  =================================================================
key                shape      units  meaning
=================  =========  =====  =================================================================
``t``              (T+1,)     s      time
``theta``          (T+1, M)   rad    actual joint angles θ_R (noise-free)
``theta_target``   (T+1, M)   rad    the phased target θ_T (eq. 13)
``theta_precise``  (T+1, M)   rad    the precise trajectory θ
``excitation``     (T+1, N)   1      excitation applied in the step ending at t (after execution
                                     noise; row 0 is the initial excitation)
``activation``     (T+1, N)   1      activations ā
``tendon_force``   (T+1, N)   N      tendon forces F^T
``d``              ()         steps  the forgetting factor the episode ran with
``task``           ()         -      task name, e.g. ``"reach_stable"``
``iteration``      ()         -      optional: the training iteration the episode is (1..K)
``model``          ()         -      optional: the model, when not the paper arm (``"arm26"``, an MJCF path)
=================  =========  =====  =================================================================

Every write is atomic (:func:`ptl_mj.files.atomic_write`). A checkpoint holds only tensors,
numbers, strings and lists or dicts of them, and is loaded with ``torch.load(weights_only=True)``:
loading one never runs code from it. Nothing here knows the learner; :mod:`ptl_mj.learn.train`
decides what goes in and in which order.
"""

from __future__ import annotations

import collections
import csv
import io
import json
import os
import pickle
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ptl_mj.files import TEMP_PREFIX, InputError, atomic_write, write_json

if TYPE_CHECKING:
    from ptl_mj.typed_config import RunConfig

CONFIG, METRICS, CHECKPOINT, TRAJECTORY = "config.toml", "metrics.csv", "checkpoint.pt", "trajectory.npz"
PROVENANCE = "provenance.json"
LOCK = ".lock"
RUN_FILES = (CONFIG, METRICS, CHECKPOINT, TRAJECTORY, PROVENANCE)
COLUMNS = ("iteration", "d", "allowed_error", "actual_error", "mean_joint_error_rad", "mean_hand_error_cm",
           "final_hand_error_cm", "mean_excitation", "wall_s")
INTEGER_COLUMNS = ("iteration", "d")  # written as integers
TRAJECTORY_KEYS = ("t", "theta", "theta_target", "theta_precise", "excitation", "activation",
                   "tendon_force", "d", "task")
CHECKPOINT_KEYS = {"config", "iteration", "rows", "learner"}  # config TOML text, iterations done, rows, state
_TRAJECTORY_ROWS = ("theta", "theta_target", "theta_precise", "excitation", "activation", "tendon_force")


class RunError(RuntimeError):
    """A run directory that cannot be used as asked; nothing in it was changed."""


def holds_run(out) -> bool:
    """Whether ``out`` holds anything besides the lock and temporary files (a run, or other files)."""
    out = Path(out)
    return out.is_dir() and any(p.name != LOCK and not p.name.startswith(TEMP_PREFIX) for p in out.iterdir())


# -- the protocol every training command keeps (ptl_mj.learn.train, ptl_mj.baselines.train)

def check_out(out, resume: bool, force: bool) -> None:
    """The first checks of a run directory ``out``: ``--resume`` and ``--force`` exclude each other,
    and ``out`` is a directory or does not exist yet; else a :class:`RunError`."""
    if resume and force:
        raise RunError("--resume and --force exclude each other")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")


def refuse_overwrite(out) -> None:
    """A :class:`RunError` where ``out`` already holds a run (a new one needs ``--resume`` or ``--force``)."""
    if holds_run(out):
        raise RunError(f"{out} already holds a run; pass --resume to continue it or --force to overwrite it")


def config_changes(saved: RunConfig, cfg: RunConfig, budget: str) -> list[str]:
    """Keys (``table.key`` inside a table) whose values differ between two resolved configs,
    ignoring ``budget`` (the run's length, which a resumed run may extend)."""
    out = []
    saved, cfg = saved.table(), cfg.table()
    for key in sorted(set(saved) | set(cfg)):
        if key == budget:
            continue
        va, vb = saved.get(key), cfg.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [f"{key}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k) != vb.get(k)]
        elif va != vb:
            out.append(key)
    return out


def check_same_run(out, saved: RunConfig, cfg: RunConfig, budget: str) -> None:
    """A :class:`RunError` where the config saved in ``out`` is another run's than ``cfg`` (:func:`config_changes`)."""
    differ = config_changes(saved, cfg, budget)
    if differ:
        raise RunError(f"cannot resume {out}: its config differs in {', '.join(differ)}")


# -- one writer per run directory

class RunLock:
    """An exclusive OS lock (``flock``) on ``OUT/.lock``, held while a process writes the run in ``OUT``.

    The kernel releases it when the process ends, however it ends (kill -9 included), so a lock is
    never stale; the file stays and holds the PID of its last holder. ``acquire`` creates ``OUT`` if
    needed and raises :class:`RunError` at once, naming the directory and the holder's PID, if
    another process (or another thread of this one) holds the lock. A context manager.
    """

    def __init__(self, out):
        self.out = Path(out)
        self.path = self.out / LOCK
        self._fd = None

    def acquire(self) -> "RunLock":
        import fcntl

        try:
            self.out.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as err:
            raise RunError(f"cannot write to --out {self.out}: {err.strerror or err}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _pid_in(fd)
            os.close(fd)
            raise _in_use(self.out, holder) from None
        except OSError as err:  # a file system without locks
            os.close(fd)
            raise RunError(f"cannot lock {self.path}: {err.strerror or err}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor releases the lock
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()

    @staticmethod
    def holder(out) -> int | None:
        """The PID holding ``out``'s lock (0 if unknown), or None if no process holds it. Creates nothing."""
        import fcntl

        try:
            fd = os.open(Path(out) / LOCK, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _pid_in(fd)
        except OSError:
            return None
        finally:
            os.close(fd)
        return None

    @classmethod
    def check(cls, out) -> None:
        """Raise the :class:`RunError` that :meth:`acquire` would if another holds ``out``'s lock; creates nothing."""
        holder = cls.holder(out)
        if holder is not None:
            raise _in_use(Path(out), holder)


def _in_use(out: Path, pid: int) -> RunError:
    who = f"process {pid}" + (" (this process)" if pid == os.getpid() else "") if pid else "another process"
    return RunError(f"{out} is in use: {who} is writing a run there (it holds {out / LOCK}); wait for it to "
                    "end or choose another --out")


def _pid_in(fd) -> int:
    try:
        return int(os.pread(fd, 32, 0).decode().strip() or 0)
    except (OSError, ValueError):
        return 0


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
            fields = sum(v is not None for k, v in row.items() if k is not None) + len(row.get(None, ()))
            raise InputError(f"{path}, line {line}: the row has {fields} fields, "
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
    """Write ``trajectory`` (a dict with :data:`TRAJECTORY_KEYS`, optionally ``iteration``) as
    ``.npz``, atomically."""
    path = Path(path)
    missing = [k for k in TRAJECTORY_KEYS if k not in trajectory]
    if missing:
        raise ValueError(f"trajectory lacks {', '.join(missing)}")
    keys = TRAJECTORY_KEYS + tuple(k for k in ("iteration", "model") if trajectory.get(k) is not None)
    arrays = {k: np.asarray(trajectory[k]) for k in keys}
    return atomic_write(path, write=lambda f: np.savez_compressed(f, **arrays))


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
    if "iteration" in out:
        out["iteration"] = int(out["iteration"])
    if "model" in out:  # absent for the paper arm; else "arm26" or an MJCF path
        out["model"] = str(out["model"])
    return out


# -- checkpoint.pt

def write_checkpoint(path, state: dict) -> Path:
    """Save ``state`` (keys :data:`CHECKPOINT_KEYS`) atomically. Numpy arrays and scalars become
    tensors and Python numbers; anything that ``torch.load(weights_only=True)`` would refuse
    (any other object) is a ``TypeError`` here, before anything is written."""
    import torch

    buffer = io.BytesIO()  # torch's writer turns a failed file write into a RuntimeError: write bytes
    torch.save(_plain(state, "checkpoint"), buffer)
    return atomic_write(path, buffer.getbuffer())


def _plain(value, where):
    import torch

    if isinstance(value, np.generic):  # numpy scalars (np.float64 is a float, np.str_ a str) as Python's
        value = value.item()
    if value is None or type(value) in (bool, int, float, str) or isinstance(value, torch.Tensor):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise TypeError(f"{where}: cannot store a {value.dtype} array in a checkpoint")
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, dict):
        if not all(type(k) is str for k in value):
            raise TypeError(f"{where}: checkpoint dict keys must be strings")
        kind = collections.OrderedDict if isinstance(value, collections.OrderedDict) else dict
        return kind((k, _plain(v, f"{where}.{k}")) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return (list if isinstance(value, list) else tuple)(_plain(v, f"{where}[{i}]") for i, v in enumerate(value))
    raise TypeError(f"{where}: a checkpoint holds tensors, numbers and strings, not {type(value).__name__}")


def read_checkpoint(path) -> dict:
    """The dict saved by :func:`write_checkpoint`, loaded with ``torch.load(weights_only=True)``
    (and, for an earlier version's checkpoint, numpy arrays of numbers allowed too).

    A file that is unreadable, holds other objects (whose loading could run code) or lacks
    :data:`CHECKPOINT_KEYS` is a :class:`RunError` naming it; nothing in it is executed."""
    import torch

    try:
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError:  # perhaps an earlier version's, with numpy arrays of numbers in it
            with torch.serialization.safe_globals(_numeric_array_globals()):
                ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        found = re.search(r"GLOBAL ([\w.]+)", str(err))
        what = f"a {found.group(1)} object" if found else "objects of other kinds"
        raise RunError(f"refusing to load checkpoint {path}: it holds {what}, and only tensors, numbers and "
                       "strings are loaded (loading other objects could run code)") from None
    except Exception as err:
        raise RunError(f"checkpoint {path} is corrupt or unreadable ({type(err).__name__}: {err})") from None
    if not isinstance(ckpt, dict) or not CHECKPOINT_KEYS <= set(ckpt) or not isinstance(ckpt["config"], (str, dict)):
        raise RunError(f"checkpoint {path} is not a ptl_mj.train checkpoint")
    return ckpt


def _numeric_array_globals() -> list:
    """What unpickling a numpy array of numbers needs (checkpoints of earlier ptl_mj versions held the
    noise generator's state as one); arrays of other objects stay refused."""
    import numpy.dtypes

    numeric = []
    for name in numpy.dtypes.__all__:
        try:
            if getattr(numpy.dtypes, name)().kind in "biuf":
                numeric.append(getattr(numpy.dtypes, name))
        except (TypeError, ValueError):
            pass
    reconstruct = np.zeros(1).__reduce__()[0]  # numpy's array rebuilder, by whatever module path it has
    return [reconstruct, np.ndarray, np.dtype, *numeric]


# -- what produced the run

def write_provenance(out, record: dict) -> None:
    """Record ``record`` in ``OUT/provenance.json``: the first process's record stays, and each later
    one that differs from it and from the last listed (other versions, CPU or commit) is appended
    under ``resumed_by``, so a run continued elsewhere says so."""
    path = Path(out) / PROVENANCE
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(held, dict) or not held.get("recorded"):
            raise ValueError
    except (OSError, ValueError):
        write_json(path, record)
        return
    later = held.get("resumed_by", [])
    last = later[-1] if later else {k: v for k, v in held.items() if k != "resumed_by"}
    if last != record:
        write_json(path, {**held, "resumed_by": [*later, record]})


def read_provenance(out) -> dict:
    """The run's provenance record; for a run written before runs recorded it, the record of the
    build that reproduced it where one did (``"recorded": false`` with ``"reproduced_by"``), else
    :data:`ptl_mj.provenance.NOT_RECORDED`'s form (also for an unreadable file)."""
    try:
        held = json.loads((Path(out) / PROVENANCE).read_text(encoding="utf-8"))
        if isinstance(held, dict) and (held.get("recorded") or isinstance(held.get("reproduced_by"), dict)):
            return held  # recorded when it ran, or a later build that reproduced it (python -m ptl_mj.verify --provenance)
    except (OSError, ValueError):
        pass
    return {"recorded": False, "note": "the versions and CPU that produced this run were not recorded"}


def runs_provenance(run_dirs) -> dict:
    """The one provenance record the runs share (each run's first), or, where they differ or some
    were not recorded, ``{"recorded": False, "note": ..., "distinct": [records]}``."""
    distinct = []
    for run_dir in run_dirs:
        rec = {k: v for k, v in read_provenance(run_dir).items() if k != "resumed_by"}
        if rec not in distinct:
            distinct.append(rec)
    if len(distinct) == 1:
        return distinct[0]
    return {"recorded": False, "note": "the runs were produced by different builds or were not all recorded",
            "distinct": distinct}
