"""ptl-mj: phased target learning (Zhou et al. 2019) for a Thelen-muscle arm in MuJoCo."""

import os as _os

# Off-screen rendering by default on machines without a display; must precede any
# mujoco/dm_control import. An explicit MUJOCO_GL choice always wins.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "osmesa"
if _os.environ.get("MUJOCO_GL") in ("osmesa", "egl"):
    _os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
