"""The arm drawn off screen from trajectory samples, one picture per call (no stepping).

:class:`ArmView` poses its own copy of the arm (any model: the paper arm, ``"arm26"`` or an MJCF
path) at a sample's joint angles, puts the ghost arm at the target posture (a model without the
paper arm's ghost gets a green marker at the target posture's hand instead), colours every
muscle's tendon by its activation (:func:`activation_rgb`, blue at 0 to red at 1; wrapped paths
as MuJoCo draws them) and adds the target hand path and the hand's trail as decor lines.
Import this only after :func:`ptl_mj.viz.gl.require_gl`: MuJoCo picks its GL backend on import.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ptl_mj.viz import gl
from ptl_mj.physics import model as models
from ptl_mj.physics import names
from ptl_mj.physics.arm import load_physics
from ptl_mj.suite.ptl_arm import ModelPhysics, Physics

LOW_RGB = np.array([0.12, 0.32, 0.88])  # activation 0
HIGH_RGB = np.array([0.90, 0.10, 0.08])  # activation 1
PATH_RGBA = np.array([0.15, 0.65, 0.25, 0.9], np.float32)
TRAIL_RGBA = np.array([0.10, 0.25, 0.75, 0.9], np.float32)
_GHOST = (names.TARGET_UPPER_ARM, names.TARGET_FOREARM)  # the paper arm's ghost: its geoms (and bodies)
_MAX_TRAIL = 120  # line segments per path (each costs render time)


def _has(table, name) -> bool:
    try:
        table(name)
        return True
    except KeyError:
        return False


def activation_rgb(a) -> np.ndarray:
    """RGB in [0, 1] for activations ``a`` (..., clipped to [0, 1]): blue → red, linearly."""
    a = np.clip(np.asarray(a, float), 0.0, 1.0)[..., None]
    return (1 - a) * LOW_RGB + a * HIGH_RGB


class ArmView:
    """Off-screen pictures of the arm, ``height`` × ``width`` pixels, as the preset asks."""

    def __init__(self, preset, height: int, width: int, model: str = "arm"):
        self.preset = preset
        self.physics = (load_physics(cls=Physics) if model in (None, "arm")
                        else models.load_physics(model, cls=ModelPhysics))
        m = self.physics.model.ptr
        # the ghost arm, where the physics can pose it (the paper arm's); else a marker at the target hand
        self.ghost = (isinstance(self.physics, Physics) and all(_has(m.geom, n) for n in _GHOST)
                      and _has(m.site, names.TARGET_HAND))
        try:
            self.camera = m.camera(preset.camera).id
        except KeyError:
            cameras = [m.camera(i).name for i in range(m.ncam)]
            self.physics.free()
            raise ValueError(f"preset {preset.name!r}: camera {preset.camera!r} is not in the model; "
                             f"cameras: {', '.join(cameras)}") from None
        self.tendons = self.physics.model_ids.tendons  # every muscle's, in muscle order
        m.tendon_width[self.tendons] = preset.tendon_width
        m.vis.quality.offsamples = preset.samples
        m.vis.global_.offwidth, m.vis.global_.offheight = width, height  # no larger: each frame clears it all
        if self.ghost and not preset.ghost:
            for name in _GHOST:
                m.geom_rgba[m.geom(name).id, 3] = 0.0
            m.site_rgba[m.site(names.TARGET_HAND).id, 3] = 0.0
        self._option = mujoco.MjvOption()
        try:
            self.renderer = mujoco.Renderer(m, height, width)
        except Exception as err:  # the GL context: OSMesa, EGL or GLFW failing to start
            self.physics.free()
            raise gl.missing(err) from err

    def hand_at(self, theta) -> np.ndarray:
        """Hand in m at joint angles (..., M): (x, z) for the paper arm, (x, y, z) for another model."""
        return self.physics.hand_at(theta)

    def muscle_names(self) -> tuple[str, ...]:
        return self.physics.muscle_names()

    def joint_names(self) -> tuple[str, ...]:
        return self.physics.joint_names()

    def draw(self, theta, theta_target, activation, path=None, trail=None) -> np.ndarray:
        """The picture (uint8, H × W × 3) of one sample: joint angles, target posture, N activations.

        ``path`` and ``trail``: hand positions (n, 2) or (n, 3) in m (:meth:`hand_at`'s) drawn as
        green and blue lines.
        """
        p, m = self.physics, self.physics.model.ptr
        m.tendon_rgba[self.tendons, :3] = activation_rgb(activation)
        m.tendon_rgba[self.tendons, 3] = 1.0
        p.show_target(np.asarray(theta_target, float))
        p.set_joint_angles(theta)  # recomputes kinematics, the ghost's included
        self.renderer.update_scene(p.data.ptr, self.camera, self._option)
        scene = self.renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.preset.shadows
        if not self.ghost and self.preset.ghost:
            self._add_marker(scene, np.asarray(self.hand_at(np.asarray(theta_target, float)), float))
        if path is not None and self.preset.target_path:
            self._add_line(scene, path, PATH_RGBA)
        if trail is not None and self.preset.hand_trail:
            self._add_line(scene, trail, TRAIL_RGBA)
        return self.renderer.render()

    @staticmethod
    def _add_marker(scene, xyz) -> None:
        """A green sphere at the target posture's hand (models without the paper arm's ghost)."""
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, 0.012), xyz, np.eye(3).ravel(),
                            np.array([0.2, 0.75, 0.3, 0.6], np.float32))
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1

    @staticmethod
    def _add_line(scene, xz, rgba) -> None:
        xz = np.asarray(xz, float)
        if len(xz) > _MAX_TRAIL + 1:
            xz = xz[np.linspace(0, len(xz) - 1, _MAX_TRAIL + 1).round().astype(int)]
        if xz.shape[1] == 3:  # world positions (a model's hand site)
            points = xz
        else:  # the paper arm's (x, z), drawn just before the arm's plane
            points = np.stack([xz[:, 0], np.full(len(xz), -0.01), xz[:, 1]], axis=1)
        moved = np.abs(np.diff(points, axis=0)).max(axis=1, initial=0.0) > 1e-6
        eye, size = np.eye(3).ravel(), np.zeros(3)
        for a, b in zip(points[:-1][moved], points[1:][moved]):
            if scene.ngeom >= scene.maxgeom:
                break
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, size, size, eye, rgba)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 2.0, a, b)
            g.category = mujoco.mjtCatBit.mjCAT_DECOR
            scene.ngeom += 1

    def close(self) -> None:
        """Free the GL context and the physics (idempotent)."""
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None
        if getattr(self, "physics", None) is not None:
            self.physics.free()
            self.physics = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
