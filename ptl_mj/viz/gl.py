"""The OpenGL backend for off-screen rendering: OSMesa unless the user chose one.

MuJoCo and dm_control pick their backend from ``MUJOCO_GL`` when they are first imported, so
:func:`prefer_osmesa` must run before either is. :func:`require_gl` then checks that the
backend's library loads and turns a failure into an error that says what to install.
"""

from __future__ import annotations

import os
import sys

DEBIAN_PACKAGE = "libosmesa6"


class GLUnavailable(RuntimeError):
    """No usable OpenGL for off-screen rendering; the message says what to install."""


def prefer_osmesa() -> str:
    """Set ``MUJOCO_GL=osmesa`` (and ``PYOPENGL_PLATFORM``) unless a backend was chosen; return it.

    Once MuJoCo is imported its backend is fixed; then this only reports it.
    """
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "osmesa")
    backend = os.environ.get("MUJOCO_GL", "").lower().strip()
    if backend in ("osmesa", "egl") and "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def missing(err: BaseException) -> GLUnavailable:
    """The error to raise when the GL backend failed with ``err``."""
    backend = os.environ.get("MUJOCO_GL", "") or "automatic"
    if backend == "osmesa":
        return GLUnavailable(
            f"off-screen rendering needs OSMesa, which failed to load ({type(err).__name__}: {err}); "
            f"install the Debian package {DEBIAN_PACKAGE} (apt-get install {DEBIAN_PACKAGE}), "
            "or choose another backend with MUJOCO_GL=egl")
    return GLUnavailable(
        f"the OpenGL backend MUJOCO_GL={backend} failed ({type(err).__name__}: {err}); for software "
        f"rendering set MUJOCO_GL=osmesa and install the Debian package {DEBIAN_PACKAGE}")


def require_gl() -> None:
    """Load the backend's OpenGL library (and MuJoCo with it) or raise :class:`GLUnavailable`."""
    backend = prefer_osmesa()
    try:
        if backend == "osmesa":
            from OpenGL import GL, osmesa  # noqa: F401  (loads libOSMesa)
        import mujoco  # noqa: F401  (imports the backend; fails if its library is missing)
        import dm_control.mujoco  # noqa: F401  (imports its own copy of the backend)
    except (ImportError, OSError, AttributeError) as err:
        raise missing(err) from None
