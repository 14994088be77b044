"""``python -m ptl_mj.train``: the training CLI (:mod:`ptl_mj.learn.cli`)."""

import sys

from ptl_mj.learn.cli import main

if __name__ == "__main__":
    sys.exit(main())
