"""provenance.json's record: the lock's sha256, and "dirty" counting untracked files but not
ignored ones nor the committed results/."""

from __future__ import annotations

import hashlib
import subprocess

from ptl_mj import provenance


def _repo(tmp_path):
    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                       check=True, capture_output=True)

    (tmp_path / "requirements").mkdir()
    (tmp_path / "requirements" / "lock.txt").write_text("numpy==2.4.6 --hash=sha256:00\n")
    (tmp_path / ".gitignore").write_text("runs/\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "c")
    return tmp_path


def test_an_untracked_file_makes_the_checkout_dirty_an_ignored_one_does_not(tmp_path):
    root = _repo(tmp_path)
    assert provenance.git_state(root)["dirty"] is False
    (root / "runs").mkdir()
    (root / "runs" / "metrics.csv").write_text("iteration\n1\n")
    assert provenance.git_state(root)["dirty"] is False
    (root / "results").mkdir()
    (root / "results" / "new.json").write_text("{}")  # a command's output, not code
    assert provenance.git_state(root)["dirty"] is False
    (root / "helper.py").write_text("y = 2\n")  # code the commit does not hold
    assert provenance.git_state(root)["dirty"] is True


def test_the_lock_is_recorded_by_its_sha256(tmp_path):
    root = _repo(tmp_path)
    lock = root / "requirements" / "lock.txt"
    assert provenance.lock_state(root) == {"path": "requirements/lock.txt",
                                           "sha256": hashlib.sha256(lock.read_bytes()).hexdigest()}
    lock.write_text("numpy==2.4.7 --hash=sha256:01\n")
    assert provenance.lock_state(root)["sha256"] == hashlib.sha256(lock.read_bytes()).hexdigest()
    lock.unlink()
    assert provenance.lock_state(root)["sha256"] is None


def test_the_record_names_the_lock_and_describe_shows_it():
    rec = provenance.record()
    assert rec["lock"]["path"] == "requirements/lock.txt" and len(rec["lock"]["sha256"]) == 64
    assert f"lock {rec['lock']['sha256'][:10]}" in provenance.describe(rec)
