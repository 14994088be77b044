"""``python -m ptl_mj.viewer``: the interactive viewer (:mod:`ptl_mj.viz.viewer`)."""

import sys

from ptl_mj.viz.viewer import main

if __name__ == "__main__":
    sys.exit(main())
