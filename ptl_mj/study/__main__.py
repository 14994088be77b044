"""``python -m ptl_mj.study``: the study's table and figures (:mod:`ptl_mj.study.report`);
``python -m ptl_mj.study docs [--check]``: the docs' results tables (:mod:`ptl_mj.study.docs`);
``python -m ptl_mj.study ceiling``: a task's excitation ceiling (:mod:`ptl_mj.study.ceiling`);
``python -m ptl_mj.study cmc --out FILE``: CMC's figures as JSON (:mod:`ptl_mj.study.records`)."""

import sys

from ptl_mj.commands import command, entry_main

SUBCOMMANDS = {"docs": "ptl_mj.study.docs", "ceiling": "ptl_mj.study.ceiling", "cmc": "ptl_mj.study.records"}


def _main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SUBCOMMANDS:
        return entry_main(SUBCOMMANDS[argv[0]], standalone=__name__ == "__main__")(argv[1:])
    return entry_main("ptl_mj.study.report", standalone=__name__ == "__main__")(argv)


main = command()(_main)  # the standard of every command (ptl_mj.commands)


if __name__ == "__main__":
    sys.exit(main())
