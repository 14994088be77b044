"""What a learned controller does, measured on its recorded episode (``trajectory.npz``).

The README's structural argument says a controller lagging the moving target by τ tracks the
staircase with ē_R ≳ |θ̇|·τ whatever d is. These measure it, per joint:

- ``lag_s``: the pure time shift τ that best superposes θ_R(t) on the precise trajectory θ(t − τ)
  (mean |θ_R(t) − θ(t − τ)| minimised over τ ∈ [−max_lag, max_lag], θ held at its end values
  outside [0, T]). τ > 0: the arm runs behind the trajectory, τ < 0: ahead of it. The reach runs
  at constant velocity, so in its middle a lag τ and an offset −θ̇·τ are the same thing: read
  ``lag_s`` as "the error, in time".
- ``target_lag_s``: the lag at the peak of the cross-correlation of θ̇_R and θ̇_T: how long after
  each step of the staircase (eq. 13) the arm moves. None when d = 1 (θ_T is then the ramp
  itself and its velocity has no feature to correlate with).
- ``signed_error_rad``: the mean of θ_R(t) − θ(t): a steady bias (positive: ahead of the reach,
  which starts at 0 and increases); ``final_bias_rad`` the offset at t = T.
- ``hand_error_cm_per_s``: the mean hand error (against θ(t)) in each second of the episode, so
  one sees where in the 10 s the error accrues.
"""

from __future__ import annotations

import numpy as np


def _shifted(reference: np.ndarray, shift: int) -> np.ndarray:
    """reference(t − shift) for t = 0..T, held at its end values outside."""
    n = len(reference)
    return reference[np.clip(np.arange(n) - shift, 0, n - 1)]


def shift_lag(actual: np.ndarray, reference: np.ndarray, dt: float, max_lag: float = 1.0) -> float:
    """τ in s minimising mean |actual(t) − reference(t − τ)| for one joint."""
    shifts = np.arange(-int(round(max_lag / dt)), int(round(max_lag / dt)) + 1)
    cost = [np.abs(actual - _shifted(reference, s)).mean() for s in shifts]
    return float(shifts[int(np.argmin(cost))] * dt)


def correlation_lag(actual: np.ndarray, reference: np.ndarray, dt: float, max_lag: float = 1.0) -> float:
    """τ in s at the peak of the cross-correlation of the two signals' velocities (mean removed)."""
    a, r = np.diff(actual), np.diff(reference)
    a, r = a - a.mean(), r - r.mean()
    n, width = len(a), int(round(max_lag / dt))
    shifts = np.arange(-width, width + 1)
    corr = [np.dot(a[max(s, 0):n + min(s, 0)], r[max(-s, 0):n - max(s, 0)]) for s in shifts]
    return float(shifts[int(np.argmax(corr))] * dt)


def analyse(trajectory: dict, hand_at, max_lag: float = 1.0) -> dict:
    """The measures above for a trajectory dict (:func:`ptl_mj.rundir.load_trajectory`);
    ``hand_at(theta)`` maps joint angles (..., M) to the hand position in m."""
    t, actual, precise = trajectory["t"], trajectory["theta"], trajectory["theta_precise"]
    target = trajectory.get("theta_target", precise)
    dt = float(t[1] - t[0])
    phased = int(trajectory.get("d", 1)) > 1
    joints = range(actual.shape[1])
    out = {"lag_s": [shift_lag(actual[:, j], precise[:, j], dt, max_lag) for j in joints],
           "target_lag_s": ([correlation_lag(actual[:, j], target[:, j], dt, max_lag) for j in joints]
                            if phased else None),
           "signed_error_rad": [float((actual[1:, j] - precise[1:, j]).mean()) for j in joints],
           "final_bias_rad": [float(actual[-1, j] - precise[-1, j]) for j in joints]}
    error = np.linalg.norm(hand_at(actual) - hand_at(precise), axis=-1) * 100
    seconds = int(np.ceil(t[-1] - 1e-9))
    out["hand_error_cm_per_s"] = [float(error[1:][(t[1:] > s) & (t[1:] <= s + 1)].mean()) for s in range(seconds)]
    out["mean_hand_error_cm"] = float(error[1:].mean())
    return out
