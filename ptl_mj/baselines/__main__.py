"""``python -m ptl_mj.baselines``: see :mod:`ptl_mj.baselines.cli`."""

import os
import sys

try:
    from ptl_mj.baselines.cli import main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing has started
    if __name__ != "__main__":
        raise
    print("\ninterrupted while starting; nothing was written", file=sys.stderr, flush=True)
    os._exit(130)  # not sys.exit: a Ctrl-C inside an import makes Python end by SIGINT whatever the exit code

if __name__ == "__main__":
    sys.exit(main())
