"""``python -m ptl_mj.study``: the study's table and figures (:mod:`ptl_mj.study.report`)."""

import sys

from ptl_mj.study.report import main

if __name__ == "__main__":
    sys.exit(main())
