"""``python -m ptl_mj.baselines``: see :mod:`ptl_mj.baselines.cli`."""

import sys

from ptl_mj.commands import entry_main

main = entry_main("ptl_mj.baselines.cli", standalone=__name__ == "__main__")

if __name__ == "__main__":
    sys.exit(main())
