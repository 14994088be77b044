"""``python -m ptl_mj.open_loop``: the open-loop reach (:mod:`ptl_mj.control.open_loop`)."""

import sys

from ptl_mj.commands import command
from ptl_mj.control.open_loop import main as _main

main = command()(_main)  # the standard of every command (ptl_mj.commands)

if __name__ == "__main__":
    sys.exit(main())
