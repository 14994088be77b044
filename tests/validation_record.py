"""The OpenSim comparisons' figures as JSON, for the docs (``results/validation/``).

With ``PTL_MJ_VALIDATION_OUT=DIR`` set, the modules that compare against OpenSim 4.6 write their
maxima to ``DIR/<name>.json`` when they finish, with the command, the date and the provenance::

    PTL_MJ_VALIDATION_OUT=results/validation python -m pytest tests/test_opensim.py tests/test_arm26_opensim.py -k "not dense"
    PTL_MJ_VALIDATION_OUT=results/validation python -m pytest tests/test_stability.py -k opensim

Unset, nothing is written: the tests' assertions are what they check.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path

COMMAND = ("PTL_MJ_VALIDATION_OUT=results/validation python -m pytest tests/test_opensim.py "
           "tests/test_arm26_opensim.py -k \"not dense\"")


def write(name: str, figures: dict, tolerances: dict, command: str = COMMAND) -> None:
    """``figures`` (and the ``tolerances`` they are asserted against) to ``$PTL_MJ_VALIDATION_OUT/name.json``,
    with the ``command`` that writes them."""
    out = os.environ.get("PTL_MJ_VALIDATION_OUT")
    if not out or not figures:
        return
    from ptl_mj import files, provenance

    Path(out).mkdir(parents=True, exist_ok=True)
    files.write_json(Path(out) / f"{name}.json", {
        "command": command, "date": datetime.date.today().isoformat(), "provenance": provenance.record(),
        "tolerances": tolerances, "figures": figures})
