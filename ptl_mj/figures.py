"""``python -m ptl_mj.figures``: the paper's figures (:mod:`ptl_mj.viz.figures`)."""

import sys

from ptl_mj.commands import command
from ptl_mj.viz.figures import main as _main

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
