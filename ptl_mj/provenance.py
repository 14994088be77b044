"""What produced a result: the package, its git commit, the dependency versions and the CPU.

:func:`record` returns a plain dict (JSON-ready) that every run directory keeps as
``provenance.json`` and every ``summary.json`` carries under ``"provenance"``. The same seed,
the same locked versions (``requirements/lock.txt``) and the same CPU reproduce a run bit for
bit; on another CPU or other versions the floating point differs in the last bits and the
learner amplifies it (README, "Reproducibility"), so this record is what tells which case a
comparison is in. :func:`describe` is its one-line form for reports and figures.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.metadata
import json
import platform
import subprocess
import sys
from pathlib import Path

from ptl_mj.commands import command
from ptl_mj.files import InputError, write_json

PACKAGES = ("ptl-mj", "mujoco", "dm-control", "numpy", "numba", "torch", "scipy", "gymnasium",
            "stable-baselines3")
NOT_RECORDED = {"recorded": False, "note": "the versions and CPU that produced this result were not recorded"}
_SIMD_LEVELS = ("AVX512_SKX", "AVX512F", "AVX2", "AVX", "SSE42")  # numpy's names, best first
_ROOT = Path(__file__).resolve().parents[1]
RESULTS = "results"  # the committed outputs, left out of "dirty"
LOCK = "requirements/lock.txt"  # the exact versions `make` installs (docs/reproducibility.md)


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def git_state(root: Path = _ROOT) -> dict:
    """The commit of the checkout ``root`` (the package's own, by default), and whether it has uncommitted changes
    outside ``results/`` (the committed outputs, which the documented commands regenerate in
    place: a run writing there does not make the code that produced it differ from the commit).
    An untracked file that git does not ignore counts as a change: a new module or config the run
    may have used is not in the commit."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != Path(root).resolve():
            raise ValueError
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=normal", "--", ".", f":(exclude){RESULTS}"))
    except (OSError, ValueError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _simd() -> dict:
    """The best SIMD level numpy dispatches to here, and the CPU LLVM (so numba) compiles for."""
    import numpy as np
    features = getattr(np, "__cpu_features__", None)
    if features is None:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    level = next((name for name in _SIMD_LEVELS if features.get(name)), "baseline")
    try:
        import llvmlite.binding as llvm
        host = llvm.get_host_cpu_name()
    except Exception:  # llvmlite missing or too old: the record says so
        host = None
    return {"simd": level, "llvm_cpu": host}


def lock_state(root: Path = _ROOT) -> dict:
    """The lock file of the checkout ``root``: its path and sha256 (None where there is no lock,
    e.g. an installed wheel). Equal hashes mean the same locked versions were meant to be installed."""
    path = Path(root) / LOCK
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = None
    return {"path": LOCK, "sha256": digest}


def lock_at(commit: str, root: Path = _ROOT) -> dict | None:
    """The lock file as the repository ``root`` held it at ``commit``: its path and sha256, marked
    ``"read_from": "commit"``; None where git or the commit is not at hand."""
    try:
        text = subprocess.run(["git", "-C", str(root), "show", f"{commit}:{LOCK}"], capture_output=True,
                              timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"path": LOCK, "sha256": hashlib.sha256(text).hexdigest(), "read_from": "commit"}


def with_lock(rec: dict, root: Path = _ROOT) -> dict | None:
    """``rec`` (and each build under its ``resumed_by``) with the lock of its commit where it was
    recorded before records named their lock and the checkout was clean; None where nothing
    changes. A dirty checkout's lock may have differed from its commit's, so it gets none."""
    def fill(one: dict) -> dict:
        git = one.get("git") or {}
        if not one.get("recorded") or one.get("lock") or git.get("dirty") is not False or not git.get("commit"):
            return one
        lock = lock_at(git["commit"], root)
        return {**one, "lock": lock} if lock else one

    filled = fill(rec)
    if isinstance(rec.get("resumed_by"), list):
        filled = {**filled, "resumed_by": [fill(later) for later in rec["resumed_by"]]}
    return filled if filled != rec else None


@command()
def main(argv=None) -> int:
    """``python -m ptl_mj.provenance --lock FOLDER ...``: add to each ``provenance.json`` under the
    folders the lock of its recorded commit where the record predates the lock's (:func:`with_lock`)."""
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.provenance", description=main.__doc__)
    parser.add_argument("--lock", nargs="+", type=Path, required=True, metavar="FOLDER")
    args = parser.parse_args(argv)
    for folder in args.lock:
        if not folder.is_dir():
            raise InputError(f"{folder}: no such folder")
    changed = 0
    for path in sorted(p for folder in args.lock for p in folder.rglob("provenance.json")):
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as err:
            raise InputError(f"{path}: not JSON ({err})") from None
        filled = with_lock(rec) if isinstance(rec, dict) else None
        if filled is not None:
            write_json(path, filled)
            changed += 1
    print(f"{changed} records given their commit's lock")
    return 0


@functools.cache
def record() -> dict:
    """This process's provenance: package version and commit, Python and dependency versions, the
    lock's sha256, CPU."""
    return {
        "recorded": True,
        "versions": {"python": platform.python_version(), **{name: _version(name) for name in PACKAGES}},
        "git": git_state(),
        "lock": lock_state(),
        "cpu": {"model": cpu_model(), "machine": platform.machine(), **_simd()},
        "platform": platform.platform(),
    }


def same_build(a: dict, b: dict) -> bool:
    """Whether two records promise bit-for-bit equal results: same versions, same CPU."""
    return bool(a.get("recorded") and b.get("recorded") and a["versions"] == b["versions"]
                and a["cpu"] == b["cpu"])


def describe(rec: dict | None) -> str:
    """One line: ``ptl-mj 0.1.0 @ 1a2b3c4 (dirty), mujoco 4.1.0, ...; lock 9f8e7d6c5b; AMD EPYC (AVX2)``."""
    if not rec or not rec.get("recorded"):
        return (rec or NOT_RECORDED)["note"] if rec else NOT_RECORDED["note"]
    v, git, cpu = rec["versions"], rec.get("git", {}), rec["cpu"]
    commit = git.get("commit")
    where = f" @ {commit[:10]}{' (dirty)' if git.get('dirty') else ''}" if commit else ""
    deps = ", ".join(f"{k} {v[k]}" for k in PACKAGES[1:] if v.get(k))
    lock = (rec.get("lock") or {}).get("sha256")
    locked = f"; lock {lock[:10]}" if lock else ""
    return f"ptl-mj {v.get('ptl-mj')}{where}; Python {v['python']}, {deps}{locked}; {cpu['model']} ({cpu['simd']})"


def builds(named_records) -> str:
    """Markdown lines naming each distinct build (:func:`describe`) and the results it produced,
    from ``(name, record)`` pairs; a later build that resumed a run (``resumed_by``) is not split out."""
    by_build: dict[str, list[str]] = {}
    for name, rec in named_records:
        rec = {k: v for k, v in rec.items() if k != "resumed_by"}
        by_build.setdefault(describe(rec), []).append(name)
    return "\n".join(f"- {build}: {_runs(names)}" for build, names in by_build.items())


def _runs(names) -> str:
    """``a-seed0, a-seed1, b-seed0`` as ``a (seeds 0, 1), b (seed 0)``; other names as they are."""
    seeds: dict[str, list[str]] = {}
    for name in sorted(names):
        stem, _, seed = name.rpartition("-seed")
        key = stem if stem and seed.isdigit() else name
        seeds.setdefault(key, []).extend([seed] if key == stem else [])
    return ", ".join(f"{k} (seed{'s' if len(v) > 1 else ''} {', '.join(sorted(v, key=int))})" if v else k
                     for k, v in seeds.items())


if __name__ == "__main__":
    sys.exit(main())
