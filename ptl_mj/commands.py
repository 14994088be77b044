"""The one standard every ``python -m ptl_mj.*`` command keeps, in one place.

:func:`command` wraps a command's ``main(argv) -> int``:

- bad input (:class:`~ptl_mj.files.InputError`, :class:`~ptl_mj.rundir.RunError`, a missing
  input file, a run that diverged) is one ``error: ...`` line naming the key or file, exit status 2;
- a failure of the machine (a failed write, a full disk, too little memory) is one ``error:``
  line naming the file, exit status 1;
- Ctrl-C is one line saying what was kept, exit status 130, no traceback.

A command checks its input before it creates anything, writes every file through
:func:`ptl_mj.files.atomic_output` (old files stay whole when a write fails) and reports a run
that diverged as failed; :func:`command` only turns what escapes into the line and the status.
Entry modules end with ``sys.exit(main())``.
"""

from __future__ import annotations

import functools
import sys

from ptl_mj.files import InputError, OutputError

BAD_INPUT, FAILED, INTERRUPTED = 2, 1, 130  # exit statuses (0: done)


class CommandError(InputError):
    """Bad input found by a command itself; the message names the key or file."""


def _bad_input() -> tuple[type[BaseException], ...]:
    from ptl_mj.rundir import RunError

    kinds = [InputError, RunError, FileNotFoundError, IsADirectoryError, NotADirectoryError, FloatingPointError]
    try:
        from dm_control.rl.control import PhysicsError
    except ImportError:  # pragma: no cover
        pass
    else:
        kinds.append(PhysicsError)
    return tuple(kinds)


def machine_error(err: BaseException) -> str:
    """One line for an ``OSError`` (naming its file) or a ``MemoryError``."""
    if isinstance(err, MemoryError):
        return f"out of memory{f' ({err})' if str(err) else ''}; try a smaller budget or network"
    if isinstance(err, OutputError) or not getattr(err, "filename", None):
        return str(err) or type(err).__name__
    return f"{err.filename}: {err.strerror or err}"


def error(message: str) -> None:
    """Print the one ``error:`` line."""
    print(f"error: {message}", file=sys.stderr, flush=True)


def run(main, argv=None, interrupted: str = "interrupted; nothing half-written was left") -> int:
    """``main(argv)``'s exit status (None counts as 0), with the standard above applied to what escapes."""
    try:
        code = main(argv)
    except KeyboardInterrupt:
        print(f"\n{interrupted}", file=sys.stderr, flush=True)
        return INTERRUPTED
    except _bad_input() as err:
        error(str(err) or type(err).__name__)
        return BAD_INPUT
    except (OSError, MemoryError) as err:
        error(machine_error(err))
        return FAILED
    return 0 if code is None else int(code)


def command(interrupted: str = "interrupted; nothing half-written was left"):
    """Decorator: ``main(argv=None) -> int`` keeping the standard (see :func:`run`)."""

    def wrap(main):
        @functools.wraps(main)
        def wrapped(argv=None):
            return run(main, argv, interrupted)

        wrapped.unwrapped = main
        return wrapped

    return wrap


def entry_main(module: str, name: str = "main", standalone: bool = True):
    """``module.name``, imported for a ``python -m`` entry. Ctrl-C while the libraries load (nothing
    has started) ends the process at once with one line and exit status 130 when ``standalone``
    (the entry runs as ``__main__``): ``os._exit``, since a Ctrl-C inside an import makes Python end
    by SIGINT whatever the exit code; imported from elsewhere, the interrupt propagates."""
    import importlib
    import os

    try:
        return getattr(importlib.import_module(module), name)
    except KeyboardInterrupt:
        if not standalone:
            raise
        print("\ninterrupted while starting; nothing was written", file=sys.stderr, flush=True)
        os._exit(INTERRUPTED)
