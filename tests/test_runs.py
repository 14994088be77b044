"""Run directories: one writer, iterations that commit whole, checkpoints that run no code, and
resume after a crash at any point (kill -9 included) equal to the uninterrupted run."""

import builtins
import errno
import io
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from ptl_mj import files, rundir
from ptl_mj.learn import cli
from ptl_mj.learn import config as configs
from ptl_mj.learn import learner, train
from ptl_mj.rundir import CHECKPOINT, CONFIG, METRICS, TRAJECTORY, RunError
from ptl_mj.viz import viewer

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]
RUN_FILES = rundir.RUN_FILES


def small(iterations=3, duration=0.02, seed=0, name="ptl_noise"):
    raw = configs.load(name).table()
    raw.update(iterations=iterations, seed=seed)
    raw["task"]["duration"] = duration
    return configs.validate(raw, name=name)


def rows_of(run):
    """metrics.csv without the one measured column."""
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rundir.read_metrics(run)]


def run_files(run):
    return {name: (run / name).read_bytes() for name in RUN_FILES if (run / name).is_file()}


def same_trajectory(a, b):
    ta, tb = rundir.load_trajectory(a / TRAJECTORY), rundir.load_trajectory(b / TRAJECTORY)
    assert ta.keys() == tb.keys()
    for key in ta:
        np.testing.assert_array_equal(ta[key], tb[key], err_msg=key)


def same_network(a, b):
    na, nb = (learner.load_checkpoint(r / CHECKPOINT)["learner"]["net"] for r in (a, b))
    assert na.keys() == nb.keys() and all(torch.equal(na[k], nb[k]) for k in na)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted 3-iteration run every interrupted one must end equal to."""
    out = tmp_path_factory.mktemp("whole") / "run"
    train.train(small(), out, progress=False)
    return out


class FullDisk:
    """``open`` for :mod:`ptl_mj.files`: writes to the temporary file of ``name`` fail with ENOSPC
    after ``after`` bytes, from its ``nth`` write on (1-based), as on a disk that fills up."""

    def __init__(self, name, after=100, nth=1):
        self.stem, self.after, self.nth, self.seen = Path(name).stem, after, nth, 0

    def __call__(self, path, mode="r", *args, **kwargs):
        f = builtins.open(path, mode, *args, **kwargs)
        if "w" in mode and f"_{self.stem}." in Path(path).name:
            self.seen += 1
            if self.seen >= self.nth:
                return _Tap(f, self.after, self._fail)
        return f

    def _fail(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class _Tap:
    """A binary file that calls ``hook()`` once ``at`` bytes have gone to disk (the bytes before it written)."""

    def __init__(self, f, at, hook):
        self._f, self._at, self._hook, self._n = f, at, hook, 0

    def write(self, data):
        data, total = bytes(data), len(data)
        if self._at is not None and self._n + total >= self._at:
            head = self._at - self._n
            self._f.write(data[:head])
            self._f.flush()
            self._n, self._at = self._n + head, None
            self._hook()
            data = data[head:]
        self._f.write(data)
        self._n += len(data)
        return total

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


# -- one writer (defect 1)

def test_a_second_writer_stops_at_once_naming_the_directory_and_the_holder(whole, tmp_path):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-m", "ptl_mj.train", "--config", "ptl_noise", "--seed", "1",
                               "-K", "100000", "-T", "500", "--quiet", "--out", str(out)],
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        while not (out / METRICS).is_file() or len((out / METRICS).read_text().splitlines()) < 2:
            assert holder.poll() is None and time.time() < deadline, "the first run did not start"
            time.sleep(0.05)
        theirs = (out / CONFIG).read_text()
        other = small(seed=2)
        for how in ({}, {"force": True}, {"resume": True}):
            started = time.perf_counter()
            with pytest.raises(RunError, match=rf"{re.escape(str(out))} is in use: process {holder.pid}\b"):
                train.train(other, out, progress=False, **how)
            assert time.perf_counter() - started < 30  # at once: it does not wait for the lock
        with pytest.raises(RunError, match=f"process {holder.pid}"):
            train.prepare_run(out, other, resume=False, force=True, dry_run=True)  # an experiment's check
        assert (out / CONFIG).read_text() == theirs and holder.poll() is None
    finally:
        holder.kill()  # kill -9: the kernel releases the lock
        holder.wait()
    train.train(small(), out, force=True, progress=False)  # the directory is free again
    assert rows_of(out) == rows_of(whole)


def test_the_lock_excludes_another_holder_in_the_same_process_too(tmp_path):
    with rundir.RunLock(tmp_path / "run"):
        with pytest.raises(RunError, match="this process"):
            train.train(small(), tmp_path / "run", progress=False)
    train.train(small(iterations=1), tmp_path / "run", progress=False)  # released


# -- iterations commit whole (defect 2)

def test_a_failed_final_trajectory_write_is_not_done_and_resume_repairs_it(whole, tmp_path, monkeypatch):
    out = tmp_path / "run"
    train.train(small(iterations=2), out, progress=False)  # leaves iteration 2's trajectory
    with monkeypatch.context() as patch:
        patch.setattr(files, "open", FullDisk(TRAJECTORY, after=300), raising=False)
        with pytest.raises(files.OutputError, match=f"{TRAJECTORY}: No space left"):
            train.train(small(), out, resume=True, progress=False)
    assert rundir.load_trajectory(out / TRAJECTORY)["iteration"] == 2  # the old one, intact
    train.train(small(), out, resume=True, progress=False)  # repairs from the checkpoint
    assert rows_of(out) == rows_of(whole)
    same_trajectory(out, whole)


@pytest.mark.parametrize("name, nth", [(CHECKPOINT, 2), (METRICS, 3), (CHECKPOINT, 3)])
def test_a_write_that_fails_part_way_is_redone_or_repaired_by_resume(whole, tmp_path, monkeypatch, name, nth):
    out = tmp_path / "run"
    with monkeypatch.context() as patch:
        patch.setattr(files, "open", FullDisk(name, after=200, nth=nth), raising=False)
        with pytest.raises(files.OutputError, match="No space left"):
            train.train(small(), out, progress=False)
    assert not list(out.glob(f"{files.TEMP_PREFIX}*")), "the failed write left its temporary file"
    train.train(small(), out, resume=True, progress=False)
    assert rows_of(out) == rows_of(whole)
    same_trajectory(out, whole)
    same_network(out, whole)


# -- checkpoints run no code (defect 3)

class _Plant:
    """Unpickling it creates ``path`` (what a hostile checkpoint could do with any code)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_checkpoint_whose_pickle_would_run_code_is_refused_and_nothing_runs(whole, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(whole, run)
    planted = tmp_path / "planted"
    ckpt = rundir.read_checkpoint(run / CHECKPOINT)
    torch.save({**ckpt, "config": _Plant(planted)}, run / CHECKPOINT)
    before = run_files(run)
    with pytest.raises(RunError, match="refusing to load .*io.open"):
        learner.load_policy(run)  # what render loads
    with pytest.raises(RunError, match="refusing"):
        viewer.make_policy(str(run))
    with pytest.raises(RunError, match="refusing"):
        train.train(small(), run, resume=True, progress=False)
    assert cli.main(["--config", "ptl_noise", "-K", "3", "-T", "20", "--out", str(run), "--resume", "--quiet"]) == 2
    assert "error: refusing to load" in capsys.readouterr().err
    assert not planted.exists() and run_files(run) == before


def test_checkpoints_hold_plain_data_and_resume_bit_for_bit(whole, tmp_path):
    ckpt = torch.load(whole / CHECKPOINT, weights_only=True)  # torch's safe loader takes it
    assert configs.loads(ckpt["config"]) == small() and ckpt["iteration"] == 3
    with pytest.raises(TypeError, match="holds tensors, numbers and strings, not"):
        rundir.write_checkpoint(tmp_path / "x.pt", {**ckpt, "config": Path("x")})
    assert not (tmp_path / "x.pt").exists()
    out = tmp_path / "run"
    train.train(small(iterations=1), out, progress=False)
    train.train(small(iterations=2), out, resume=True, progress=False)
    train.train(small(), out, resume=True, progress=False)
    assert rows_of(out) == rows_of(whole)
    same_trajectory(out, whole)
    same_network(out, whole)


def test_a_checkpoint_of_the_earlier_format_resumes_bit_for_bit(whole, tmp_path):
    """Before plain data, a checkpoint held the config as a dict and numpy's generator state (a numpy
    array): still read (numpy arrays of numbers are allowed), and the run continues exactly."""
    run = tmp_path / "run"
    train.train(small(iterations=2), run, progress=False)
    ckpt = learner.load_checkpoint(run / CHECKPOINT)
    r = ckpt["learner"]["random"]
    earlier = {"config": ckpt["config"].table(), "iteration": 2, "rows": ckpt["rows"], "learner": {
        "net": ckpt["learner"]["net"], "d": ckpt["learner"]["d"],
        "random": (r["bit_generator"], r["keys"].numpy().astype(np.uint32), r["pos"], r["has_gauss"],
                   r["cached_gaussian"])}}
    torch.save(earlier, run / CHECKPOINT)  # as the earlier writer did
    train.train(small(), run, resume=True, progress=False)
    assert rows_of(run) == rows_of(whole)
    same_network(run, whole)
    same_trajectory(run, whole)


def test_a_numpy_array_of_objects_in_a_checkpoint_is_refused_and_nothing_runs(tmp_path):
    planted, path = tmp_path / "planted", tmp_path / CHECKPOINT
    cargo = np.empty(1, dtype=object)
    cargo[0] = _Plant(planted)
    torch.save({"config": {}, "iteration": 0, "rows": [], "learner": {"random": cargo}}, path)
    with pytest.raises(RunError, match=f"refusing to load checkpoint {re.escape(str(path))}"):
        learner.load_checkpoint(path)
    assert not planted.exists()


# -- resume refuses what would lose or fake results (defects 6, 7)

def test_resume_without_a_checkpoint_but_with_results_is_refused_and_changes_nothing(tmp_path):
    run = tmp_path / "run"
    train.train(small(iterations=2), run, progress=False)
    (run / CHECKPOINT).unlink()
    before = run_files(run)
    with pytest.raises(RunError, match=f"no {CHECKPOINT}.*holds 2 iteration"):
        train.train(small(), run, resume=True, progress=False)
    assert run_files(run) == before


def test_resume_of_a_run_that_completed_no_iteration_starts_it(whole, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / CONFIG).write_text(configs.dumps(small()))
    rundir.write_metrics(run / METRICS, [])
    train.train(small(), run, resume=True, progress=False)
    assert rows_of(run) == rows_of(whole)


def test_resume_with_fewer_iterations_than_done_is_refused_and_changes_nothing(tmp_path, capsys):
    run = tmp_path / "run"
    train.train(small(), run, progress=False)
    before = run_files(run)
    with pytest.raises(RunError, match="K = 2: it has 3 iterations done"):
        train.train(small(iterations=2), run, resume=True, progress=False)
    assert cli.main(["--config", "ptl_noise", "-K", "2", "-T", "20", "--out", str(run), "--resume", "--quiet"]) == 2
    assert "error: cannot resume" in capsys.readouterr().err
    assert run_files(run) == before and configs.loads((run / CONFIG).read_text()).iterations == 3


# -- a crash at any point

class Snapshots:
    """``open`` for :mod:`ptl_mj.files` that copies the run directory at every point of every write
    where a kill -9 could land: the temporary file just created, part-written (at a random byte),
    and complete but not yet renamed (a killed process leaves the bytes it wrote)."""

    def __init__(self, run, store, rng):
        self.run, self.store, self.rng, self.taken = run, store, rng, []

    def __call__(self, path, mode="r", *args, **kwargs):
        if "w" not in mode or not Path(path).name.startswith(files.TEMP_PREFIX):
            return builtins.open(path, mode, *args, **kwargs)
        what = Path(path).name.split("_", 2)[2].split(".")[0]
        self.snap(f"{what}: created")
        return _Written(path, what, self)

    def snap(self, what):
        copy_to = self.store / f"{len(self.taken):03d}"
        shutil.copytree(self.run, copy_to)
        self.taken.append((what, copy_to))


class _Written(io.BytesIO):
    """A file that reaches disk when closed: first a random part of it (then a snapshot), then the rest."""

    def __init__(self, path, what, snapshots):
        super().__init__()
        self.path, self.what, self.snapshots = path, what, snapshots

    def close(self):
        if not self.closed:
            data = self.getvalue()
            cut = int(self.snapshots.rng.integers(1, max(len(data), 2)))
            with builtins.open(self.path, "wb") as f:
                f.write(data[:cut])
                f.flush()
                self.snapshots.snap(f"{self.what}: {cut} of {len(data)} bytes written")
                f.write(data[cut:])
            self.snapshots.snap(f"{self.what}: written, not renamed")
        super().close()


def check_consistent(run, whole, what):
    """What a crash may leave: a checkpoint that loads and agrees with the uninterrupted run, a
    metrics.csv at most one iteration behind it (never ahead), no trajectory but the final one."""
    done = 0
    if (run / CHECKPOINT).is_file():
        ckpt = learner.load_checkpoint(run / CHECKPOINT)
        done = ckpt["iteration"]
        assert [{k: v for k, v in r.items() if k != "wall_s"} for r in ckpt["rows"]] == rows_of(whole)[:done], what
    if (run / METRICS).is_file():
        assert done - 1 <= len(rows_of(run)) <= done, what
        assert rows_of(run) == rows_of(whole)[:len(rows_of(run))], what
    if (run / TRAJECTORY).is_file():
        assert done == 3 and rundir.load_trajectory(run / TRAJECTORY)["iteration"] == 3, what


def test_a_crash_at_any_point_of_any_write_resumes_to_the_uninterrupted_run(whole, tmp_path, monkeypatch):
    """Every write of a 3-iteration run (config, provenance, metrics, checkpoints, trajectory), each at three
    points: the directory as kill -9 would leave it, then ``resume``."""
    run = tmp_path / "run"
    snapshots = Snapshots(run, tmp_path / "at", np.random.default_rng(12))
    with monkeypatch.context() as patch:
        patch.setattr(files, "open", snapshots, raising=False)
        train.train(small(), run, progress=False)
    assert rows_of(run) == rows_of(whole)
    assert len(snapshots.taken) == 3 * 10  # config, provenance, metrics, 3 × (checkpoint, metrics), trajectory
    for what, state in snapshots.taken:
        check_consistent(state, whole, what)
        train.train(small(), state, resume=True, progress=False)
        assert rows_of(state) == rows_of(whole), what
        same_trajectory(state, whole)
        same_network(state, whole)


KILLER = textwrap.dedent("""
    import builtins, os, signal, sys
    from pathlib import Path
    from ptl_mj import files
    from ptl_mj.learn import config, train

    out, stem, nth, at = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    seen = [0]

    class Tap:
        def __init__(self, f):
            self.f, self.n = f, 0
        def write(self, data):
            data = bytes(data)
            if self.n + len(data) >= at:
                self.f.write(data[:at - self.n])
                self.f.flush()
                os.kill(os.getpid(), signal.SIGKILL)
            self.f.write(data)
            self.n += len(data)
            return len(data)
        def __getattr__(self, name):
            return getattr(self.f, name)
        def __enter__(self):
            return self
        def __exit__(self, *exc):  # a file shorter than `at`: killed once all of it is written
            self.f.flush()
            os.kill(os.getpid(), signal.SIGKILL)

    def tapped(path, mode="r", *args, **kwargs):
        f = builtins.open(path, mode, *args, **kwargs)
        if "w" in mode and f"_{stem}." in Path(path).name:
            seen[0] += 1
            if seen[0] == nth:
                return Tap(f)
        return f

    files.open = tapped
    train.train(config.loads(Path(sys.argv[5]).read_text()), out, progress=False)
    print("not killed")
""")


def kill_during_write(tmp_path, stem, nth, at):
    """Train ``small()`` in a child process that kill -9s itself ``at`` bytes into the ``nth`` write of
    ``stem`` (or when that write is complete, if it is shorter)."""
    cfg_path = tmp_path / "cfg.toml"
    cfg_path.write_text(configs.dumps(small()))
    out = tmp_path / f"run-{stem}-{nth}-{at}"
    done = subprocess.run([sys.executable, "-c", KILLER, str(out), stem, str(nth), str(at), str(cfg_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == -signal.SIGKILL, done.stderr
    return out


def resume_and_compare(out, whole):
    train.train(small(), out, resume=True, progress=False)
    assert rows_of(out) == rows_of(whole)
    same_trajectory(out, whole)
    same_network(out, whole)
    assert not list(out.glob(f"{files.TEMP_PREFIX}*")), "the killed writer's temporary file was left"


def test_kill_9_in_the_middle_of_a_checkpoint_write_resumes_exactly(whole, tmp_path):
    out = kill_during_write(tmp_path, "checkpoint", nth=2, at=1500)
    assert list(out.glob(f"{files.TEMP_PREFIX}*checkpoint*")), "the kill did not land in the write"
    check_consistent(out, whole, "killed in checkpoint 2")
    resume_and_compare(out, whole)


@pytest.mark.soak
def test_kill_9_at_many_random_points_resumes_exactly(whole, tmp_path):
    """The long variant (``-m soak``): kill -9 in random writes at random bytes, and at random moments."""
    rng = random.Random(int(os.environ.get("PTL_MJ_FAULT_SEED", "20")))
    writes = {"checkpoint": 3, "metrics": 4, "trajectory": 1, "config": 1}
    for _ in range(8):
        stem = rng.choice(sorted(writes))
        out = kill_during_write(tmp_path, stem, rng.randint(1, writes[stem]), rng.randint(1, 20_000))
        check_consistent(out, whole, stem)
        resume_and_compare(out, whole)
    cfg_path = tmp_path / "cfg.toml"
    cfg_path.write_text(configs.dumps(small()))
    for k in range(6):
        out = tmp_path / f"timed-{k}"
        proc = subprocess.Popen([sys.executable, "-m", "ptl_mj.train", "--config", str(cfg_path), "--quiet",
                                 "--out", str(out)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not (out / CONFIG).is_file() and proc.poll() is None:
            time.sleep(0.005)
        time.sleep(rng.uniform(0, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        check_consistent(out, whole, f"timed kill {k}")
        resume_and_compare(out, whole)


def test_provenance_dirty_means_code_changed_not_results_regenerated(tmp_path):
    """A run that rewrites the committed results/ keeps "dirty" false; a changed source file sets it."""
    import subprocess

    from ptl_mj import provenance

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                       check=True, capture_output=True)

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "run.json").write_text("{}")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "c")
    assert provenance.git_state(tmp_path)["dirty"] is False
    (tmp_path / "results" / "run.json").write_text('{"regenerated": true}')
    assert provenance.git_state(tmp_path)["dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    assert provenance.git_state(tmp_path)["dirty"] is True
