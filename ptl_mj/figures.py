"""``python -m ptl_mj.figures``: the paper's figures (:mod:`ptl_mj.viz.figures`)."""

import sys

from ptl_mj.viz.figures import main

if __name__ == "__main__":
    sys.exit(main())
