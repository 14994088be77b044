"""OpenSim 4.6's side of the Arm26 comparison (``tests/test_arm26_opensim.py``), built with its API
from ``tests/data/arm26.osim`` (no stored numbers): :class:`ptl_mj.osim.reference.OpenSimModel`
on Arm26's two coordinates.

The model is the .osim as published, optionally with some wrap objects made inactive
(``inactive``): the forward-dynamics comparison turns the shoulder's wraps off on both sides
(the test says why). Excitations are piecewise constant, ``u(t_k)`` on ``[t_k, t_k+1)`` (one
Manager chunk per sample, re-initialised).
"""

from __future__ import annotations

from pathlib import Path

from ptl_mj.osim.reference import ACCURACY, OpenSimModel

OSIM = Path(__file__).parent / "data" / "arm26.osim"
COORDINATES = ("r_shoulder_elev", "r_elbow_flex")
__all__ = ["ACCURACY", "Arm26", "COORDINATES", "OSIM"]


class Arm26(OpenSimModel):
    """One OpenSim Arm26 model, its state, and helpers in MuJoCo's muscle and joint order."""

    def __init__(self, muscles, inactive=()):
        super().__init__(OSIM, muscles=muscles, coordinates=COORDINATES, inactive=inactive)
