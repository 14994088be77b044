"""provenance.json's record: the lock's sha256, and "dirty" counting untracked files but not
ignored ones nor the committed results/."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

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


def _commit(root, text):
    (root / "requirements" / "lock.txt").write_text(text)
    subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "c"],
                   check=True, capture_output=True)
    return provenance.git_state(root)["commit"]


def test_a_record_from_before_the_lock_gets_its_commits_lock_and_a_dirty_one_none(tmp_path):
    root = _repo(tmp_path)
    first = provenance.git_state(root)["commit"]
    second = _commit(root, "numpy==2.4.7 --hash=sha256:01\n")  # the lock moved on after the run
    old = {"recorded": True, "git": {"commit": first, "dirty": False}, "versions": {}, "cpu": {}}
    filled = provenance.with_lock(old, root)
    assert filled["lock"] == {"path": "requirements/lock.txt", "read_from": "commit",
                              "sha256": hashlib.sha256(b"numpy==2.4.6 --hash=sha256:00\n").hexdigest()}
    resumed = {**filled, "resumed_by": [{**old, "git": {"commit": second, "dirty": False}}]}
    later = provenance.with_lock(resumed, root)["resumed_by"][0]["lock"]
    assert later["sha256"] == hashlib.sha256(b"numpy==2.4.7 --hash=sha256:01\n").hexdigest()
    assert provenance.with_lock(filled, root) is None  # a record that names its lock stays as it is
    assert provenance.with_lock({**old, "git": {"commit": first, "dirty": True}}, root) is None
    assert provenance.with_lock({**old, "git": {"commit": "0" * 40, "dirty": False}}, root) is None


def test_the_lock_command_fills_records_in_place_and_names_a_missing_folder(tmp_path, capsys):
    (tmp_path / "repo").mkdir()
    root = _repo(tmp_path / "repo")
    commit = provenance.git_state(root)["commit"]
    run = tmp_path / "results" / "run-seed0"
    run.mkdir(parents=True)
    (run / "provenance.json").write_text(json.dumps({"recorded": True, "git": {"commit": commit, "dirty": False}}))
    assert provenance.main(["--lock", str(tmp_path / "results")]) == 0  # this checkout holds no such commit
    assert "lock" not in json.loads((run / "provenance.json").read_text())
    assert provenance.main(["--lock", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "nowhere" in err


def test_every_committed_run_names_the_lock_it_ran_or_was_reproduced_with():
    root = provenance.git_state()["commit"] and Path(provenance.__file__).resolve().parents[1]
    if not root:
        pytest.skip("not a git checkout")
    listed = subprocess.run(["git", "-C", str(root), "ls-files", "results/**/provenance.json"],
                            capture_output=True, text=True, check=True).stdout.split()
    runs = subprocess.run(["git", "-C", str(root), "ls-files", "results/**/metrics.csv", "results/**/evaluation.json"],
                          capture_output=True, text=True, check=True).stdout.split()
    unrecorded = sorted({str(Path(r).parent) for r in runs} - {str(Path(p).parent) for p in listed})
    assert not unrecorded, f"runs without provenance.json: {unrecorded[:5]}"
    lockless = []
    for name in listed:
        rec = json.loads((root / name).read_text())
        build = rec if rec.get("recorded") else rec.get("reproduced_by") or {}
        if not (build.get("lock") or {}).get("sha256"):
            lockless.append(name)
    assert not lockless, f"{len(lockless)} records without a lock, e.g. {lockless[:3]}"
