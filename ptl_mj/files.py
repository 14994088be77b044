"""Files that are either whole or absent: the one atomic writer, JSON and TOML I/O.

Every file ptl-mj writes (configs, metrics, checkpoints, trajectories, summaries, videos) goes
through :func:`atomic_output`: the bytes go to a temporary file beside the target, are flushed
to disk and renamed over it, so a reader (or a crash) sees the old file or the new one, never
half of one. A temporary file names the process that writes it (``.ptl-tmp-PID_HOST_...``); one
left by a process that was killed (kill -9, a power cut) is removed by the next write into
that directory. Every TOML file is read through :func:`read_toml`, so a malformed or non-UTF-8
file is the same clear error everywhere.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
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


def _host() -> str:
    return socket.gethostname().replace("_", "-") or "localhost"  # "_" separates the name's fields


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(directory) -> list[Path]:
    """Remove the temporary files in ``directory`` whose writer (a process on this host) has
    died; returns them. A live writer's file is never touched."""
    removed, host = [], _host()
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(TEMP_PREFIX):
            continue
        pid, _, rest = entry.name[len(TEMP_PREFIX):].partition("_")
        owner_host = rest.partition("_")[0]
        if pid.isdigit() and owner_host == host and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def atomic_output(path, suffixes=None):
    """Yield a temporary path beside ``path``; on success fsync it and rename it to ``path``,
    on failure remove it.

    Raises :class:`OutputError` at once if ``path`` cannot be written (no directory, not writable,
    a directory itself, or a suffix not in ``suffixes``), and if the flush or the rename fails.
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
    remove_stale_temporaries(parent)
    try:
        fd, name = tempfile.mkstemp(dir=parent, prefix=f"{TEMP_PREFIX}{os.getpid()}_{_host()}_{path.stem}.",
                                    suffix=path.suffix)
    except OSError as err:
        raise OutputError(f"cannot write {path}: {err.strerror or err} in {parent}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except OSError as err:
            raise OutputError(f"cannot write {path}: {err.strerror or err}") from None
        _fsync_directory(parent)
    finally:
        tmp.unlink(missing_ok=True)


def _fsync_directory(directory) -> None:
    """Make a rename durable (best effort: not every file system can open a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path, data: bytes | str | None = None, write=None) -> Path:
    """Write ``data`` (or call ``write(binary_file)``) to ``path`` atomically.

    A failed write (a full disk, an I/O error) is an :class:`OutputError` naming ``path``; the
    old file, if any, is kept."""
    with atomic_output(path) as tmp:
        try:
            with open(tmp, "wb") as f:
                if write is not None:
                    write(f)
                else:
                    f.write(data.encode() if isinstance(data, str) else data)
        except OutputError:
            raise
        except OSError as err:
            raise OutputError(f"cannot write {path}: {err.strerror or err}") from None
    return Path(path)


def write_json(path, data) -> Path:
    """``data`` as indented JSON, atomically."""
    return atomic_write(path, json.dumps(data, indent=2) + "\n")


def parse_toml(text: str, source: str) -> dict:
    """TOML text as a dict; malformed TOML is an :class:`InputError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except ValueError as err:  # TOMLDecodeError, or a number too long to convert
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


def read_json(path, numbers=()) -> dict:
    """A JSON object from a file (:func:`read_text`); malformed JSON, another type than an object,
    or a key of ``numbers`` missing or not a finite number is an :class:`InputError` naming the
    file (and the key)."""
    text = read_text(path)
    try:
        data = json.loads(text)
    except ValueError as err:  # JSONDecodeError, or a number too long to convert
        raise InputError(f"{path}: malformed JSON: {err}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a JSON object")
    for key in numbers:
        if key not in data:
            raise InputError(f"{path}: no {key!r}")
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value or value in (
                float("inf"), float("-inf")):
            raise InputError(f"{path}: {key} = {value!r} is not a finite number")
    return data


def read_toml(path) -> dict:
    """A TOML file as a dict (:func:`read_text`, then :func:`parse_toml`)."""
    return parse_toml(read_text(path), str(path))
