"""The arm drawn off screen from trajectory samples, one picture per call (no stepping).

:class:`ArmView` poses its own copy of the arm at a sample's joint angles, puts the ghost arm at
the target posture, colours each muscle's tendon by its activation (:func:`activation_rgb`,
blue at 0 to red at 1) and adds the target hand path and the hand's trail as decor lines.
Import this only after :func:`ptl_mj.viz.gl.require_gl`: MuJoCo picks its GL backend on import.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ptl_mj.viz import gl
from ptl_mj.physics import names
from ptl_mj.physics.arm import load_physics
from ptl_mj.physics.names import MUSCLES
from ptl_mj.suite.ptl_arm import Physics

LOW_RGB = np.array([0.12, 0.32, 0.88])  # activation 0
HIGH_RGB = np.array([0.90, 0.10, 0.08])  # activation 1
PATH_RGBA = np.array([0.15, 0.65, 0.25, 0.9], np.float32)
TRAIL_RGBA = np.array([0.10, 0.25, 0.75, 0.9], np.float32)
_GHOST = ("target_upper_arm", "target_forearm")
_MAX_TRAIL = 120  # line segments per path (each costs render time)


def activation_rgb(a) -> np.ndarray:
    """RGB in [0, 1] for activations ``a`` (..., clipped to [0, 1]): blue → red, linearly."""
    a = np.clip(np.asarray(a, float), 0.0, 1.0)[..., None]
    return (1 - a) * LOW_RGB + a * HIGH_RGB


class ArmView:
    """Off-screen pictures of the arm, ``height`` × ``width`` pixels, as the preset asks."""

    def __init__(self, preset, height: int, width: int):
        self.preset = preset
        self.physics = load_physics(cls=Physics)
        m = self.physics.model.ptr
        try:
            self.camera = m.camera(preset.camera).id
        except KeyError:
            cameras = [m.camera(i).name for i in range(m.ncam)]
            self.physics.free()
            raise ValueError(f"preset {preset.name!r}: camera {preset.camera!r} is not in the model; "
                             f"cameras: {', '.join(cameras)}") from None
        self.tendons = np.array([m.actuator_trnid[m.actuator(n).id, 0] for n in MUSCLES])
        m.tendon_width[self.tendons] = preset.tendon_width
        m.vis.quality.offsamples = preset.samples
        m.vis.global_.offwidth, m.vis.global_.offheight = width, height  # no larger: each frame clears it all
        if not preset.ghost:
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
        """Hand (x, z) in m at joint angles (..., 2)."""
        return self.physics.hand_at(theta)

    def draw(self, theta, theta_target, activation, path=None, trail=None) -> np.ndarray:
        """The picture (uint8, H × W × 3) of one sample: joint angles, target posture, four activations.

        ``path`` and ``trail``: hand positions (n, 2) in m drawn as green and blue lines.
        """
        p, m = self.physics, self.physics.model.ptr
        m.tendon_rgba[self.tendons, :3] = activation_rgb(activation)
        m.tendon_rgba[self.tendons, 3] = 1.0
        p.show_target(np.asarray(theta_target, float))
        p.set_joint_angles(theta)  # recomputes kinematics, the ghost's included
        self.renderer.update_scene(p.data.ptr, self.camera, self._option)
        scene = self.renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.preset.shadows
        if path is not None and self.preset.target_path:
            self._add_line(scene, path, PATH_RGBA)
        if trail is not None and self.preset.hand_trail:
            self._add_line(scene, trail, TRAIL_RGBA)
        return self.renderer.render()

    @staticmethod
    def _add_line(scene, xz, rgba) -> None:
        xz = np.asarray(xz, float)
        if len(xz) > _MAX_TRAIL + 1:
            xz = xz[np.linspace(0, len(xz) - 1, _MAX_TRAIL + 1).round().astype(int)]
        points = np.stack([xz[:, 0], np.full(len(xz), -0.01), xz[:, 1]], axis=1)  # just before the arm's plane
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
