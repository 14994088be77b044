"""OpenSim 4.6's side of a converted model, built with its API from the ``.osim`` (no stored numbers).

:class:`OpenSimModel` poses the model on its independent coordinates (coordinates coupled by a
``CoordinateCouplerConstraint`` follow through the constraint's own function) and gives each
muscle's musculotendon length, its moment arms as the central-difference slope −∂L/∂q (the
quantity a MuJoCo tendon's Jacobian is), the path segments where each wrap object wraps, and
forward dynamics from rest with the muscles in equilibrium. Excitations are piecewise constant,
``u(t_k)`` on ``[t_k, t_k+1)`` (one Manager chunk per 1 ms sample, re-initialised), as MuJoCo's
1 ms steps hold them. Some wrap objects may be made inactive (``inactive``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ACCURACY = 1e-9  # the integrator's accuracy


def quiet_manager(osim, model, accuracy: float, dt: float):
    """An OpenSim ``Manager`` that stores and analyses nothing, integrating with Runge-Kutta-Merson
    to ``accuracy`` in steps of at most ``dt`` (the excitation's sample: no step crosses one)."""
    manager = osim.Manager(model)
    manager.setWriteToStorage(False)
    manager.setPerformAnalyses(False)
    manager.setRecordStatesTrajectory(False)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.setIntegratorMaximumStepSize(dt)
    return manager


def _opensim():
    try:
        import opensim
    except ImportError as err:
        from ptl_mj.osim.parse import ConversionError

        raise ConversionError(f"OpenSim 4.6 is needed here (pip install opensim==4.6): {err}") from None
    opensim.Logger.setLevelString("error")
    return opensim


class OpenSimModel:
    """One OpenSim model and its state; arrays in the order of ``muscles`` and ``coordinates``
    (default: every muscle, every independent coordinate, in the file's order)."""

    def __init__(self, path, muscles=None, coordinates=None, inactive=()):
        self.osim = _opensim()
        self.path, self.inactive = Path(path), tuple(inactive)
        self.model = self._build()
        self.state = self.model.initSystem()
        self.couplers = self._couplers(self.model)
        dependent = {c[1] for c in self.couplers}
        cs = self.model.getCoordinateSet()
        all_coords = [cs.get(i).getName() for i in range(cs.getSize())]
        self.coordinate_names = tuple(coordinates if coordinates is not None else
                                      [c for c in all_coords if c not in dependent])
        ms = self.model.getMuscles()
        self.names = tuple(muscles if muscles is not None else [ms.get(i).getName() for i in range(ms.getSize())])
        self.coords = [cs.get(n) for n in self.coordinate_names]
        self.muscles = [ms.get(n) for n in self.names]

    def _build(self):
        model = self.osim.Model(str(self.path))
        found = set()
        for b in range(model.getBodySet().getSize()):
            wraps = model.updBodySet().get(b).upd_WrapObjectSet()
            for w in range(wraps.getSize()):
                if wraps.get(w).getName() in self.inactive:
                    wraps.get(w).set_active(False)
                    found.add(wraps.get(w).getName())
        if found != set(self.inactive):
            raise KeyError(f"no wrap objects {sorted(set(self.inactive) - found)} in {self.path}")
        return model

    def _couplers(self, model):
        out = []
        cons = model.getConstraintSet()
        for i in range(cons.getSize()):
            c = self.osim.CoordinateCouplerConstraint.safeDownCast(cons.get(i))
            if c is not None and c.get_isEnforced():
                ind = c.getIndependentCoordinateNames()
                out.append(([ind.get(k) for k in range(ind.getSize())], c.getDependentCoordinateName(),
                            c.getFunction(), self.osim.PropertyHelper.getValueDouble(c.getPropertyByName("scale_factor"))))
        return out

    def _set(self, model, state, names, q) -> None:
        cs = model.getCoordinateSet()
        for n, v in zip(names, q):
            cs.get(n).setValue(state, float(v), False)
        for ind, dep, f, scale in self.couplers:
            x = self.osim.Vector(len(ind), 0.0)
            for k, n in enumerate(ind):
                x.set(k, cs.get(n).getValue(state))
            cs.get(dep).setValue(state, scale * f.calcValue(x), False)

    def pose(self, q) -> None:
        self._set(self.model, self.state, self.coordinate_names, q)
        self.model.realizePosition(self.state)

    def lengths(self, q) -> np.ndarray:
        """Musculotendon lengths (m) at the coordinates ``q``."""
        self.pose(q)
        return np.array([m.getLength(self.state) for m in self.muscles])

    def slopes(self, q, h: float = 1e-6, columns=None) -> np.ndarray:
        """(N, M) −∂L/∂q_j (m per rad or m/m), central differences; only ``columns`` (default all) computed."""
        q = np.asarray(q, float)
        out = np.zeros((len(self.muscles), len(q)))
        for j in (range(len(q)) if columns is None else columns):
            dq = np.zeros_like(q)
            dq[j] = h
            out[:, j] = -(self.lengths(q + dq) - self.lengths(q - dq)) / (2 * h)
        return out

    def wrapped_segments(self, q) -> list[list[tuple[str, int]]]:
        """Per muscle, (wrap object, k) for each wrap OpenSim applies at ``q`` between its path
        points k and k+1 (0-based, the path's own points)."""
        self.pose(q)
        out = []
        for m in self.muscles:
            path = m.getGeometryPath()
            own = [path.getPathPointSet().get(i).getName() for i in range(path.getPathPointSet().getSize())]
            current = path.getCurrentPath(self.state)
            found, last = [], -1
            for i in range(current.getSize()):
                p = current.get(i)
                wp = self.osim.PathWrapPoint.safeDownCast(p)
                if wp is None:
                    name = p.getName()
                    last = own.index(name) if name in own else last
                else:
                    w = wp.getWrapObject().getName()
                    if not found or found[-1] != (w, last):
                        found.append((w, last))
            out.append(found)
        return out

    def simulate(self, q0, excitation, duration: float, dt: float = 1e-3, locked=(),
                 activation=None) -> dict[str, np.ndarray]:
        """Forward dynamics from rest at ``q0`` with muscles in equilibrium at activation
        clamp(u(0), a_min, 1) (or at ``activation``, (N,), where given), the coordinates named in
        ``locked`` held at their ``q0``.
        ``excitation(t)`` → (N,) held on [t_k, t_k+1). Returns ``time``, ``angles`` (n+1, M),
        ``tendon_force`` (n+1, N) N."""
        osim = self.osim
        model = self._build()
        controller = osim.PrescribedController()
        controller.setName("excitations")
        for name in self.names:
            controller.addActuator(model.getMuscles().get(name))
            controller.prescribeControlForActuator(name, osim.Constant(0.0))
        model.addController(controller)
        state = model.initSystem()
        muscles = [osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(n)) for n in self.names]
        coords = [model.getCoordinateSet().get(n) for n in self.coordinate_names]
        ctrl = osim.PrescribedController.safeDownCast(model.getControllerSet().get("excitations"))
        controls = [osim.Constant.safeDownCast(ctrl.get_ControlFunctions().get(i)) for i in range(len(muscles))]
        n = int(round(duration / dt))
        times = np.arange(n + 1) * dt
        u = np.array([np.asarray(excitation(t), float) for t in times])
        self._set(model, state, self.coordinate_names, q0)
        cs = model.getCoordinateSet()
        for i in range(cs.getSize()):
            cs.get(i).setSpeedValue(state, 0.0)
        for name in locked:
            cs.get(name).setLocked(state, True)
        start = u[0] if activation is None else np.asarray(activation, float)
        for i, (m, c) in enumerate(zip(muscles, controls)):
            c.setValue(float(u[0, i]))
            m.setActivation(state, float(min(max(start[i], m.get_minimum_activation()), 1.0)))
        state.setTime(0.0)
        model.equilibrateMuscles(state)
        manager = quiet_manager(osim, model, ACCURACY, dt)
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
