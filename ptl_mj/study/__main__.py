"""``python -m ptl_mj.study``: the study's table and figures (:mod:`ptl_mj.study.report`)."""

import os
import sys

try:
    from ptl_mj.study.report import main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing has started
    if __name__ != "__main__":
        raise
    print("\ninterrupted while starting; nothing was written", file=sys.stderr, flush=True)
    os._exit(130)  # not sys.exit: a Ctrl-C inside an import makes Python end by SIGINT whatever the exit code

if __name__ == "__main__":
    sys.exit(main())
