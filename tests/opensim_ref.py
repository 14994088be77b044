"""OpenSim 4.6 reference simulation of a single Thelen2003Muscle.

Test-support module: builds (with OpenSim's Python API only, no stored
numbers) a one-muscle model whose musculotendon length is prescribed, and
integrates it with OpenSim's own Manager.  It is the reference our own
numpy/MuJoCo Thelen muscle is validated against.

Model
-----
* gravity off; one body (1 kg) on a SliderJoint (translation along ground x);
  its coordinate ``q`` is prescribed (``setPrescribedFunction`` +
  ``setDefaultIsPrescribed``) by a natural cubic ``SimmSpline`` through the
  samples ``mtu_length(k*dt)`` (plus a few padding samples beyond both ends so
  that the spline's end conditions do not distort the velocity at t=0 and at
  t=duration).  A constant length uses an ``osim.Constant`` instead.
* the muscle path goes from the ground origin to the body origin, so the path
  length is exactly ``q`` (= ``mtu_length(t_k)`` at every sample, up to
  round-off; checked at run time, see ``_LENGTH_TOL``).

Excitation
----------
The excitation is piecewise constant: ``u(t_k)`` applies on ``[t_k, t_k+1)``.
It is represented exactly: a ``PrescribedController`` drives the muscle with
an ``osim.Constant`` function whose value is set to ``u(t_k)`` before the
Manager integrates the chunk ``[t_k, t_k+1]``.  For every chunk the integrator
final time is set to ``t_k+1`` (so no internal step crosses a sample time and
no state is interpolated) and the Manager is re-initialised (so the
integrator does not reuse the state derivative computed with the previous
excitation).  Hence every derivative evaluation inside chunk k, including the
ones at its two end points, sees exactly ``u(t_k)``.  (Verified: after a step
0.01 -> 1 at t=0.1 s, a(0.101) matches the closed-form solution of OpenSim's
activation ODE over exactly 1 ms to ~2e-11.)

OpenSim 4.6 behaviour worth knowing when comparing against it
-------------------------------------------------------------
* Activation ODE (MuscleFirstOrderActivationDynamicModel):
  ``da/dt = (u - ah)/(tau_a*(0.5 + 1.5*ah))`` if ``u > ah`` else
  ``(u - ah)*(0.5 + 1.5*ah)/tau_d``, with ``ah = clamp(a, amin, 1)`` and the
  excitation ``u`` NOT clamped.  ``getActivation`` (reported here) returns the
  clamped ``ah``, but the activation *state* keeps integrating: with
  ``u < amin`` it drifts below ``amin`` (e.g. -0.103 /s for u=0, amin=0.01,
  tau_d=0.05), and a later rising edge is delayed until the state climbs
  back to ``amin``.  Use excitations >= minimum_activation to avoid this.
* ``equilibrateMuscles`` uses the path lengthening speed at t=0, so with a
  moving initial length the initial fiber length is not the static
  equilibrium (``opensim_equilibrium`` is the zero-velocity one).
"""


import numpy as np
import opensim as osim

from ptl_mj.osim.reference import quiet_manager

osim.Logger.setLevelString("error")

#: Integrator (Runge-Kutta-Merson, OpenSim's default) relative accuracy.
ACCURACY = 1e-10
#: Maximum allowed |muscle path length - mtu_length(t_k)| at the samples [m].
_LENGTH_TOL = 1e-9
#: Number of extra spline knots on each side of [0, duration].
_PAD = 4

_PARAM_SETTERS = (
    ("max_isometric_force", "set_max_isometric_force"),
    ("optimal_fiber_length", "set_optimal_fiber_length"),
    ("tendon_slack_length", "set_tendon_slack_length"),
    ("pennation_angle", "set_pennation_angle_at_optimal"),
    ("max_contraction_velocity", "set_max_contraction_velocity"),
    ("activation_time_constant", "set_activation_time_constant"),
    ("deactivation_time_constant", "set_deactivation_time_constant"),
    ("tendon_strain_at_max_force", "set_FmaxTendonStrain"),
    ("muscle_strain_at_max_force", "set_FmaxMuscleStrain"),
    ("active_shape", "set_KshapeActive"),
    ("passive_shape", "set_KshapePassive"),
    ("force_velocity_shape", "set_Af"),
    ("max_lengthening_force", "set_Flen"),
    ("fv_linear_threshold", "set_fv_linear_extrap_threshold"),
    ("max_pennation_angle", "set_maximum_pennation_angle"),
    ("minimum_activation", "set_minimum_activation"),
)


def _make_muscle(params):
    muscle = osim.Thelen2003Muscle()
    muscle.setName("muscle")
    for attr, setter in _PARAM_SETTERS:
        getattr(muscle, setter)(float(getattr(params, attr)))
    muscle.set_ignore_tendon_compliance(False)
    muscle.set_ignore_activation_dynamics(False)
    return muscle


def _length_function(times, lengths):
    """Natural cubic spline through (times, lengths); Constant if constant."""
    if np.all(lengths == lengths[0]):
        return osim.Constant(float(lengths[0]))
    spline = osim.SimmSpline()
    for t, y in zip(times, lengths):
        spline.addPoint(float(t), float(y))
    return spline


def _build_model(params, length_function, initial_length):
    """One Thelen2003Muscle between ground and a body on a prescribed slider."""
    model = osim.Model()
    model.setName("thelen_reference")
    model.setGravity(osim.Vec3(0.0, 0.0, 0.0))

    body = osim.Body("slider_body", 1.0, osim.Vec3(0.0), osim.Inertia(1.0, 1.0, 1.0))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), osim.Vec3(0.0), osim.Vec3(0.0),
                             body, osim.Vec3(0.0), osim.Vec3(0.0))
    coord = joint.updCoordinate()
    coord.setName("mtu_length")
    coord.setRangeMin(-100.0)
    coord.setRangeMax(100.0)
    coord.setDefaultValue(float(initial_length))
    coord.setPrescribedFunction(length_function)
    coord.setDefaultIsPrescribed(True)
    model.addJoint(joint)

    muscle = _make_muscle(params)
    # Path from the ground origin to the body origin: length == |q|.
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0.0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0.0))
    model.addForce(muscle)

    controller = osim.PrescribedController()
    controller.setName("excitation_controller")
    controller.addActuator(muscle)
    controller.prescribeControlForActuator("muscle", osim.Constant(0.0))
    model.addController(controller)
    return model


def _initial_activation(params, excitation, activation):
    if activation is not None:
        return float(activation)
    return float(min(max(float(excitation(0.0)), float(params.minimum_activation)), 1.0))


def run_opensim(params, excitation, mtu_length, duration, dt=1e-3, activation=None):
    """Simulate one OpenSim Thelen2003Muscle with prescribed musculotendon length.

    Returns a dict of numpy arrays 'time', 'activation', 'fiber_length',
    'tendon_force', sampled at 0, dt, ..., duration.  ``excitation(t_k)``
    applies on [t_k, t_k + dt).  Initial activation is ``activation`` if given,
    else excitation(0) clamped to [minimum_activation, 1]; initial fiber length
    from ``model.equilibrateMuscles``.
    """
    dt = float(dt)
    n = int(round(float(duration) / dt))
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError("duration must be a positive multiple of dt")
    times = np.arange(n + 1) * dt
    lengths = np.array([float(mtu_length(t)) for t in times])
    u = np.array([float(excitation(t)) for t in times])
    if not (np.all(np.isfinite(lengths)) and np.all(np.isfinite(u))):
        raise ValueError("non-finite excitation or mtu_length")

    pad = np.arange(1, _PAD + 1) * dt
    knot_t = np.concatenate([-pad[::-1], times, times[-1] + pad])
    knot_l = np.concatenate([[float(mtu_length(t)) for t in -pad[::-1]], lengths,
                             [float(mtu_length(t)) for t in times[-1] + pad]])

    model = _build_model(params, _length_function(knot_t, knot_l), lengths[0])
    state = model.initSystem()
    muscle = osim.Thelen2003Muscle.safeDownCast(model.getForceSet().get("muscle"))
    controller = osim.PrescribedController.safeDownCast(
        model.getControllerSet().get("excitation_controller"))
    control = osim.Constant.safeDownCast(controller.get_ControlFunctions().get(0))

    control.setValue(u[0])
    state.setTime(0.0)
    muscle.setActivation(state, _initial_activation(params, excitation, activation))
    model.equilibrateMuscles(state)

    manager = quiet_manager(osim, model, ACCURACY, dt)

    out_a = np.empty(n + 1)
    out_lm = np.empty(n + 1)
    out_ft = np.empty(n + 1)
    path_len = np.empty(n + 1)

    def record(k, s):
        model.realizeDynamics(s)
        out_a[k] = muscle.getActivation(s)
        out_lm[k] = muscle.getFiberLength(s)
        out_ft[k] = muscle.getTendonForce(s)
        path_len[k] = muscle.getLength(s)

    record(0, state)
    for k in range(n):
        # u(t_k) on the whole chunk [t_k, t_k+1]; invalidate cached controls.
        control.setValue(u[k])
        state.setTime(times[k])
        manager.setIntegratorFinalTime(times[k + 1])
        manager.initialize(state)
        # The returned reference is the Manager's own state; it is read before
        # the next initialize() (which copies it).  Bitwise identical to
        # working on an osim.State copy, and ~2x faster.
        state = manager.integrate(times[k + 1])
        if state.getTime() != times[k + 1]:
            raise RuntimeError("OpenSim integration stopped at t=%r, expected %r"
                               % (state.getTime(), times[k + 1]))
        record(k + 1, state)

    err = np.max(np.abs(path_len - lengths))
    if not err < _LENGTH_TOL:
        raise RuntimeError("OpenSim path length differs from mtu_length by %g m" % err)
    return {"time": times, "activation": out_a, "fiber_length": out_lm,
            "tendon_force": out_ft}


def opensim_equilibrium(params, activation, mtu_length):
    """Static equilibrium (zero velocity) of the OpenSim Thelen2003Muscle.

    ``mtu_length`` is a number [m].  Returns (fiber_length, tendon_force).
    """
    length = float(mtu_length)
    model = _build_model(params, osim.Constant(length), length)
    state = model.initSystem()
    muscle = osim.Thelen2003Muscle.safeDownCast(model.getForceSet().get("muscle"))
    controller = osim.PrescribedController.safeDownCast(
        model.getControllerSet().get("excitation_controller"))
    a = float(min(max(float(activation), float(params.minimum_activation)), 1.0))
    osim.Constant.safeDownCast(controller.get_ControlFunctions().get(0)).setValue(a)
    muscle.setActivation(state, a)
    model.equilibrateMuscles(state)
    model.realizeDynamics(state)
    if abs(muscle.getLength(state) - length) >= _LENGTH_TOL:
        raise RuntimeError("OpenSim path length differs from mtu_length")
    return muscle.getFiberLength(state), muscle.getTendonForce(state)
