"""``python -m ptl_mj.train``: the training CLI (:mod:`ptl_mj.learn.cli`)."""

import os
import sys

try:
    from ptl_mj.commands import command
    from ptl_mj.learn.cli import main as _main
except KeyboardInterrupt:  # Ctrl-C while torch and MuJoCo load: nothing has started
    if __name__ != "__main__":
        raise
    print("\ninterrupted while starting; nothing was written", file=sys.stderr, flush=True)
    os._exit(130)  # not sys.exit: a Ctrl-C inside an import makes Python end by SIGINT whatever the exit code

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
