"""ptl-mj: phased target learning (Zhou et al. 2019) for a Thelen-muscle arm in MuJoCo.

Importing ptl_mj has one side effect, and no module below it has any: it picks MuJoCo's OpenGL
backend (:func:`ptl_mj.viz.gl.choose_backend`), which must happen before anything imports
mujoco or dm_control. Without a display that is OSMesa, for off-screen rendering; an explicit
``MUJOCO_GL`` always wins. A ``MUJOCO_GL`` that MuJoCo would refuse raises
:class:`ptl_mj.viz.gl.InvalidBackend`, and a ``python -m ptl_mj.…`` command prints it as its one
``error:`` line and exits with status 2.
"""

import sys as _sys

from ptl_mj.viz import gl as _gl

try:
    _gl.choose_backend()
except _gl.InvalidBackend as _err:
    if _sys.argv[:1] == ["-m"]:  # ``python -m ptl_mj.<command>`` is being started: the commands' one line, exit 2
        print(f"error: {_err}", file=_sys.stderr, flush=True)
        raise SystemExit(2) from None
    raise
del _gl, _sys

__version__ = "0.1.0"
