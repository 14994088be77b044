"""``python -m ptl_mj.baselines``: see :mod:`ptl_mj.baselines.cli`."""

import sys

from ptl_mj.baselines.cli import main

sys.exit(main())
