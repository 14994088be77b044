"""OpenSim 4.6's side of the Arm26 comparison (``tests/test_arm26_opensim.py``), built with its API
from ``tests/data/arm26.osim`` (no stored numbers).

Two OpenSim models:

* ``original``: the .osim as published.
* ``matched``: the .osim with the three changes that ``models/arm26.xml`` makes to its wrapping
  (docs/arm26.md), with the numbers read from the compiled MJCF: the ellipsoid BIClonghh becomes a
  sphere of the MJCF geom's radius; the ellipsoid TRIlonghh is inactive (it is not in TRIlong's
  MuJoCo path); the cylinder TRIlongglen is made long (MuJoCo's cylinders are infinite). Against
  ``matched``, MuJoCo checks the translation itself; against ``original``, the cost of the changes.

Forward dynamics: excitations are piecewise constant, ``u(t_k)`` on ``[t_k, t_k+1)``, exactly as in
``tests/opensim_ref.py`` (one Manager chunk per sample, re-initialised).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import opensim as osim

osim.Logger.setLevelString("error")

OSIM = Path(__file__).parent / "data" / "arm26.osim"
COORDINATES = ("r_shoulder_elev", "r_elbow_flex")
ACCURACY = 1e-9
LONG_CYLINDER = 10.0  # m: a finite OpenSim cylinder long enough to act as MuJoCo's infinite one


def _build(matched_sphere_radius):
    """The .osim as an OpenSim Model; with a radius, ``matched`` (see the module docstring)."""
    model = osim.Model(str(OSIM))
    if matched_sphere_radius is not None:
        humerus = model.updBodySet().get("r_humerus")
        wraps = humerus.upd_WrapObjectSet()
        old = wraps.get("BIClonghh")
        sphere = osim.WrapSphere()
        sphere.setName("BIClonghh")
        sphere.set_radius(float(matched_sphere_radius))
        sphere.set_translation(old.get_translation())
        sphere.set_xyz_body_rotation(old.get_xyz_body_rotation())
        sphere.set_quadrant(old.get_quadrant())
        wraps.remove(wraps.getIndex("BIClonghh"))
        humerus.addWrapObject(sphere)
        wraps.get("TRIlonghh").set_active(False)
        glen = osim.WrapCylinder.safeDownCast(model.updBodySet().get("base").upd_WrapObjectSet().get("TRIlongglen"))
        glen.set_length(LONG_CYLINDER)
    return model


class Arm26:
    """One OpenSim Arm26 model, its state, and helpers in MuJoCo's muscle and joint order."""

    def __init__(self, muscles, matched_sphere_radius: float | None = None):
        self.names, self.radius = tuple(muscles), matched_sphere_radius
        model = self.model = _build(matched_sphere_radius)
        self.state = model.initSystem()
        self.coords = [model.getCoordinateSet().get(n) for n in COORDINATES]
        self.muscles = [osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(n)) for n in muscles]

    def pose(self, q) -> None:
        for c, v in zip(self.coords, q):
            c.setValue(self.state, float(v), False)
        self.model.realizePosition(self.state)

    def lengths(self, q) -> np.ndarray:
        """Musculotendon lengths (m) at joint angles ``q`` (rad)."""
        self.pose(q)
        return np.array([m.getLength(self.state) for m in self.muscles])

    def slopes(self, q, h: float = 1e-6) -> np.ndarray:
        """(N, M) −∂L/∂q_j (m), central differences of the path length."""
        q = np.asarray(q, float)
        out = np.empty((len(self.muscles), len(q)))
        for j in range(len(q)):
            dq = np.zeros_like(q)
            dq[j] = h
            out[:, j] = -(self.lengths(q + dq) - self.lengths(q - dq)) / (2 * h)
        return out

    def simulate(self, q0, excitation, duration: float, dt: float = 1e-3) -> dict[str, np.ndarray]:
        """Forward dynamics from rest at ``q0`` with muscles in equilibrium at activation
        clamp(u(0), a_min, 1). ``excitation(t)`` → (N,) held on [t_k, t_k+1). Returns ``time``,
        ``angles`` (n+1, M) rad, ``tendon_force`` (n+1, N) N."""
        model = _build(self.radius)
        controller = osim.PrescribedController()
        controller.setName("excitations")
        for name in self.names:
            controller.addActuator(model.getMuscles().get(name))
            controller.prescribeControlForActuator(name, osim.Constant(0.0))
        model.addController(controller)
        state = model.initSystem()
        muscles = [osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(n)) for n in self.names]
        coords = [model.getCoordinateSet().get(n) for n in COORDINATES]
        ctrl = osim.PrescribedController.safeDownCast(model.getControllerSet().get("excitations"))
        controls = [osim.Constant.safeDownCast(ctrl.get_ControlFunctions().get(i)) for i in range(len(muscles))]
        n = int(round(duration / dt))
        times = np.arange(n + 1) * dt
        u = np.array([np.asarray(excitation(t), float) for t in times])
        for c, v in zip(coords, q0):
            c.setValue(state, float(v), False)
            c.setSpeedValue(state, 0.0)
        for i, (m, c) in enumerate(zip(muscles, controls)):
            c.setValue(float(u[0, i]))
            m.setActivation(state, float(min(max(u[0, i], m.get_minimum_activation()), 1.0)))
        state.setTime(0.0)
        model.equilibrateMuscles(state)
        manager = osim.Manager(model)
        manager.setWriteToStorage(False)
        manager.setPerformAnalyses(False)
        manager.setRecordStatesTrajectory(False)
        manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
        manager.setIntegratorAccuracy(ACCURACY)
        manager.setIntegratorMaximumStepSize(dt)
        angles = np.empty((n + 1, len(coords)))
        force = np.empty((n + 1, len(muscles)))

        def record(k, s):
            model.realizeDynamics(s)
            angles[k] = [c.getValue(s) for c in coords]
            force[k] = [m.getTendonForce(s) for m in muscles]

        record(0, state)
        for k in range(n):
            for i, c in enumerate(controls):
                c.setValue(float(u[k, i]))
            state.setTime(times[k])
            manager.setIntegratorFinalTime(times[k + 1])
            manager.initialize(state)
            state = manager.integrate(times[k + 1])
            record(k + 1, state)
        return {"time": times, "angles": angles, "tendon_force": force}
