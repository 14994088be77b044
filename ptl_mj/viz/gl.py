"""Which OpenGL MuJoCo renders with, and a clear error when its library is missing.

MuJoCo and dm_control read ``MUJOCO_GL`` once, when first imported. :func:`choose_backend` sets
ptl-mj's default (OSMesa, software rendering off screen, on a machine without a display; an
explicit ``MUJOCO_GL`` always wins); ``import ptl_mj`` calls it, before anything can import
MuJoCo, and that is the package's only side effect on import. This module imports nothing of
ptl_mj, so the package root can call it first.

At run time the renderer asks for OSMesa even with a display (:func:`prefer_osmesa`: a no-op
once MuJoCo is loaded) and :func:`require_gl` checks that the backend's library loads, turning a
failure into :class:`GLUnavailable`, whose message says what to install (:func:`missing`). The
interactive viewer asks for GLFW instead (:func:`ptl_mj.viz.viewer.select_backend`).
"""

from __future__ import annotations

import os
import sys

DEBIAN_PACKAGE = "libosmesa6"


class GLUnavailable(RuntimeError):
    """No usable OpenGL for off-screen rendering; the message says what to install."""


# What both MuJoCo's and dm_control's renderers accept (either refuses any other value at import).
BACKENDS = ("osmesa", "egl", "glfw", "off", "disable", "disabled", "false", "0")


class InvalidBackend(ValueError):
    """``MUJOCO_GL`` names no backend: MuJoCo itself would refuse to import."""


def choose_backend() -> str:
    """``MUJOCO_GL=osmesa`` when it is unset and there is no ``DISPLAY``; ``PYOPENGL_PLATFORM``
    to match for OSMesa and EGL. Returns ``MUJOCO_GL`` ("" when MuJoCo will choose). Raises
    :class:`InvalidBackend` for a value that is none of :data:`BACKENDS` (nor empty)."""
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value.lower().strip() not in BACKENDS + ("",):
        raise InvalidBackend(f"MUJOCO_GL={value!r} is not a rendering backend (one of {', '.join(BACKENDS)}); "
                             "MuJoCo refuses to import with it. Unset it (training and the other commands "
                             "need no display) or choose one")
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "osmesa"
    if os.environ.get("MUJOCO_GL") in ("osmesa", "egl"):
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    return os.environ.get("MUJOCO_GL", "")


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
