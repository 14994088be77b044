"""``python -m ptl_mj.render``: off-screen videos (:mod:`ptl_mj.viz.render_cli`, drawing in :mod:`ptl_mj.viz.render`)."""

import os
import sys

try:
    from ptl_mj.commands import command
    from ptl_mj.viz.render_cli import main as _main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing has started
    if __name__ != "__main__":
        raise
    print("\nrender: interrupted while starting; nothing written", file=sys.stderr, flush=True)
    os._exit(130)  # not sys.exit: a Ctrl-C inside an import makes Python end by SIGINT whatever the exit code

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
