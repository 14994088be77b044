"""ptl-mj: phased target learning (Zhou et al. 2019) for a Thelen-muscle arm in MuJoCo.

Importing ptl_mj has one side effect, and no module below it has any: it picks MuJoCo's OpenGL
backend (:func:`ptl_mj.viz.gl.choose_backend`), which must happen before anything imports
mujoco or dm_control. Without a display that is OSMesa, for off-screen rendering; an explicit
``MUJOCO_GL`` always wins.
"""

from ptl_mj.viz import gl as _gl

_gl.choose_backend()
del _gl

__version__ = "0.1.0"
