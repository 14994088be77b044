"""``python -m ptl_mj.osim``: see :mod:`ptl_mj.osim.cli`."""

import sys

from ptl_mj.commands import entry_main

main = entry_main("ptl_mj.osim.cli", standalone=__name__ == "__main__")

if __name__ == "__main__":
    sys.exit(main())
