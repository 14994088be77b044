"""``python -m ptl_mj.open_loop``: the open-loop reach (:mod:`ptl_mj.control.open_loop`)."""

import sys

from ptl_mj.control.open_loop import main

if __name__ == "__main__":
    sys.exit(main())
