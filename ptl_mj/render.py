"""``python -m ptl_mj.render``: off-screen videos (:mod:`ptl_mj.viz.render_cli`, drawing in :mod:`ptl_mj.viz.render`)."""

import sys

from ptl_mj.commands import command, entry_main

main = command()(entry_main("ptl_mj.viz.render_cli", standalone=__name__ == "__main__"))  # the standard of every command

if __name__ == "__main__":
    sys.exit(main())
