"""Files that are either whole or absent: the one atomic writer, JSON and TOML I/O.

Every file ptl-mj writes (configs, metrics, checkpoints, trajectories, summaries, videos) goes
through :func:`atomic_output`: the bytes go to a temporary file beside the target, are flushed
to disk and renamed over it, so a reader (or a crash) sees the old file or the new one, never
half of one. Every TOML file is read through :func:`read_toml`, so a malformed or non-UTF-8
file is the same clear error everywhere.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TEMP_PREFIX = ".ptl-tmp-"  # temporary files beside their targets start with this


class OutputError(OSError):
    """A file cannot be written there; the message names the file."""


class InputError(ValueError):
    """A file that cannot be read as what it should be; the message names the file."""


@contextlib.contextmanager
def atomic_output(path, suffixes=None):
    """Yield a temporary path beside ``path``; on success fsync it and rename it to ``path``,
    on failure remove it.

    Raises :class:`OutputError` at once if ``path`` cannot be written (no directory, not writable,
    a directory itself, or a suffix not in ``suffixes``).
    """
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"cannot write {path}: the file name must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a directory")
    parent = path.parent
    if not parent.is_dir():
        why = "is not a directory" if parent.exists() else "does not exist"
        raise OutputError(f"cannot write {path}: {parent} {why}")
    try:
        fd, name = tempfile.mkstemp(dir=parent, prefix=f"{TEMP_PREFIX}{path.stem}.", suffix=path.suffix)
    except OSError as err:
        raise OutputError(f"cannot write {path}: {err.strerror or err} in {parent}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path, data: bytes | str | None = None, write=None) -> Path:
    """Write ``data`` (or call ``write(binary_file)``) to ``path`` atomically."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            if write is not None:
                write(f)
            else:
                f.write(data.encode() if isinstance(data, str) else data)
    return Path(path)


def write_json(path, data) -> Path:
    """``data`` as indented JSON, atomically."""
    return atomic_write(path, json.dumps(data, indent=2) + "\n")


def parse_toml(text: str, source: str) -> dict:
    """TOML text as a dict; malformed TOML is an :class:`InputError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{source}: malformed TOML: {err}") from None


def read_text(path) -> str:
    """A UTF-8 text file; a missing, unreadable or non-UTF-8 file is an :class:`InputError`."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise InputError(f"file not found: {path}") from None
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read it: {err.strerror or err}") from None


def read_toml(path) -> dict:
    """A TOML file as a dict (:func:`read_text`, then :func:`parse_toml`)."""
    return parse_toml(read_text(path), str(path))
