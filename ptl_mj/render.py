"""``python -m ptl_mj.render``: off-screen videos (:mod:`ptl_mj.viz.render_cli`, drawing in :mod:`ptl_mj.viz.render`)."""

import sys

from ptl_mj.viz.render_cli import main

if __name__ == "__main__":
    sys.exit(main())
