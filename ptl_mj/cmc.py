"""``python -m ptl_mj.cmc``: computed muscle control (:mod:`ptl_mj.control.cmc`)."""

import sys

from ptl_mj.commands import command
from ptl_mj.control.cmc import main as _main

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
