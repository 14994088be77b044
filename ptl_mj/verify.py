"""``python -m ptl_mj.verify``: retrain the first iterations of committed runs and report drift
(:mod:`ptl_mj.learn.verify`)."""

import sys

from ptl_mj.learn.verify import main

if __name__ == "__main__":
    sys.exit(main())
