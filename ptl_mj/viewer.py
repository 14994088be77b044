"""``python -m ptl_mj.viewer``: the interactive viewer (:mod:`ptl_mj.viz.viewer`)."""

import sys

from ptl_mj.commands import command
from ptl_mj.viz.viewer import main as _main

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
