"""``python -m ptl_mj.study``: the study's table and figures (:mod:`ptl_mj.study.report`)."""

import sys

from ptl_mj.commands import entry_main

main = entry_main("ptl_mj.study.report", standalone=__name__ == "__main__")

if __name__ == "__main__":
    sys.exit(main())
