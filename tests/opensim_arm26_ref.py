"""OpenSim 4.6's side of the Arm26 comparison (``tests/test_arm26_opensim.py``), built with its API
from ``tests/data/arm26.osim`` (no stored numbers).

The model is the .osim as published, optionally with some wrap objects made inactive
(``inactive``): the forward-dynamics comparison turns the shoulder's wraps off on both sides
(the test says why).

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


def _build(inactive):
    """The .osim as an OpenSim Model, the wrap objects named in ``inactive`` turned off."""
    model = osim.Model(str(OSIM))
    found = set()
    for b in range(model.getBodySet().getSize()):
        wraps = model.updBodySet().get(b).upd_WrapObjectSet()
        for w in range(wraps.getSize()):
            if wraps.get(w).getName() in inactive:
                wraps.get(w).set_active(False)
                found.add(wraps.get(w).getName())
    if found != set(inactive):
        raise KeyError(f"no wrap objects {sorted(set(inactive) - found)} in {OSIM}")
    return model


class Arm26:
    """One OpenSim Arm26 model, its state, and helpers in MuJoCo's muscle and joint order."""

    def __init__(self, muscles, inactive=()):
        self.names, self.inactive = tuple(muscles), tuple(inactive)
        model = self.model = _build(self.inactive)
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

    def simulate(self, q0, excitation, duration: float, dt: float = 1e-3, activation=None) -> dict[str, np.ndarray]:
        """Forward dynamics from rest at ``q0`` with muscles in equilibrium at activation
        clamp(u(0), a_min, 1), or at ``activation`` (N,) where given. ``excitation(t)`` → (N,) held on
        [t_k, t_k+1). Returns ``time``, ``angles`` (n+1, M) rad, ``tendon_force`` (n+1, N) N."""
        model = _build(self.inactive)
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
        start = u[0] if activation is None else np.asarray(activation, float)
        for i, (m, c) in enumerate(zip(muscles, controls)):
            c.setValue(float(u[0, i]))
            m.setActivation(state, float(min(max(start[i], m.get_minimum_activation()), 1.0)))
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
