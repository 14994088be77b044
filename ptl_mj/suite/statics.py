"""What the muscles can hold: the least effort that holds an arm at rest against gravity
(static optimisation), and the check that a task's goal can be held."""

from __future__ import annotations

import numpy as np


def holding_activations(physics, theta):
    """The least effort that holds the arm at rest at ``theta`` (rad) against gravity, as static
    optimisation finds it: (activations a (N,), torque shortfall (M,) in N·m, gravity torque (M,)).

    Each muscle's tendon force is linear in activation through its static equilibria at a_min and
    at 1 (the fiber shortens as it pulls); the joints' torques Σ_i r_ij·F_i(a_i) must meet gravity's
    (``qfrc_bias − qfrc_passive`` at rest) for every joint at once (bounded least squares, then
    minimum Σa² among the solutions). Activations range over [0, 1], the line extended below a_min:
    the pull of a muscle at rest where nothing can oppose it (the paper arm's shoulder flexor at
    θ1 = 0, where the extensor has no lever) is not a failure to hold. Computed on a scratch ``MjData``."""
    import mujoco
    from scipy import optimize

    from ptl_mj.physics.muscle import equilibrium, params_from_model

    from ptl_mj.physics.model import moment_arms

    m = physics.model.ptr
    ids = physics.model_ids
    scratch = mujoco.MjData(m)
    for value, qadr in zip(theta, ids.qpos):
        scratch.qpos[qadr] = value / len(qadr)
    mujoco.mj_fwdPosition(m, scratch)
    mujoco.mj_fwdVelocity(m, scratch)
    need = np.array([(scratch.qfrc_bias[d] - scratch.qfrc_passive[d]).sum() / len(d) for d in ids.dof])
    r = np.where(physics.muscle_spans(), moment_arms(m, scratch, ids), 0.0)
    params = params_from_model(m)
    low = np.array([params[k].minimum_activation for k in range(len(ids.muscles))])
    f_low = np.array([equilibrium(params[k], low[k], float(scratch.actuator_length[i]))[1]
                      for k, i in enumerate(ids.muscles)])
    f_high = np.array([equilibrium(params[k], 1.0, float(scratch.actuator_length[i]))[1]
                       for k, i in enumerate(ids.muscles)])
    gain = (f_high - f_low) / (1.0 - low)  # F_i(a) = f_low + gain·(a − a_min)
    A, b = r.T * gain, need - r.T @ (f_low - gain * low)
    low = np.zeros_like(low)
    fit = optimize.lsq_linear(A, b, bounds=(low, np.ones_like(low)), method="bvls", tol=1e-12)
    a = fit.x
    if np.abs(A @ a - b).max() <= 1e-6:  # feasible: the least effort among the solutions
        res = optimize.minimize(lambda x: x @ x, a, jac=lambda x: 2 * x, method="SLSQP",
                                bounds=optimize.Bounds(low, np.ones_like(low)),
                                constraints=[{"type": "eq", "fun": lambda x: A @ x - b, "jac": lambda x: A}])
        if res.success and np.abs(A @ res.x - b).max() <= 1e-6:
            a = np.clip(res.x, low, 1.0)
    return a, b - A @ a, need


def check_can_hold(physics, theta) -> None:
    """``ValueError`` if the muscles cannot hold the arm at rest at ``theta`` (rad) against gravity
    (:func:`holding_activations` leaves a torque shortfall above 1 % of gravity's, or 1e-3 N·m),
    naming the joint that falls short."""
    a, shortfall, need = holding_activations(physics, theta)
    for j, name in enumerate(physics.joint_names()):
        if abs(shortfall[j]) > max(1e-3, 0.01 * np.abs(need).max()):
            raise ValueError(f"the muscles cannot hold the arm at {np.round(theta, 4).tolist()} rad against gravity: "
                             f"joint {name!r} needs {need[j]:.3g} N·m and even at full activation its muscles fall "
                             f"{abs(shortfall[j]):.3g} N·m short (all joints held at once)")
