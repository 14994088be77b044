"""``python -m ptl_mj.cmc``: computed muscle control (:mod:`ptl_mj.control.cmc`)."""

import sys

from ptl_mj.control.cmc import main

if __name__ == "__main__":
    sys.exit(main())
