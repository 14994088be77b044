"""OpenSim models in: ``python -m ptl_mj.osim convert IN.osim -o OUT.xml [--check REPORT_DIR]``.

One job per module: :mod:`.parse` reads a 4.0-format ``.osim`` into typed records,
:mod:`.functions` evaluates OpenSim's functions and fits the polynomials of MuJoCo's joint
equalities, :mod:`.kinematics` maps bodies, joints and frames, :mod:`.paths` chooses the
substitutes for what MuJoCo cannot express (wrap ellipsoids, conditional path points),
:mod:`.mjcf` writes the MJCF of ``docs/own_arm.md``, :mod:`.convert` ties them together,
:mod:`.reference` is OpenSim 4.6's side through its API and :mod:`.check` compares the two.
"""

from ptl_mj.osim.convert import ConversionError, convert

__all__ = ["ConversionError", "convert"]
