"""Algorithm 1's episode as one compiled (Numba) loop: the task, the arm and the learner.

Per step, exactly what :mod:`ptl_mj.learn.train`'s reference loop does through the task's
``before_step``/``after_step``/``get_reward`` and ``Physics.step``: execution noise on the
excitation (eq. 30) from the current tendon forces, ``mj_step2`` + ``mj_step1`` (dm_control's
legacy step), the true error evaluated (eq. 20-21), sensor noise (eq. 28-29), one TD step
(eq. 22) and the next excitation by eq. 18. The loop calls MuJoCo's C functions through their
addresses in ``libmujoco`` (the library the Python bindings use, so the muscle callbacks are
the same), reads ``mjData`` through the numpy views the bindings expose, and shares every
numerical kernel with the Python path (:func:`ptl_mj.suite.evaluation.evaluate`,
:func:`ptl_mj.physics.actuation.tendon_forces_at`, :func:`ptl_mj.learn.qnet.td_step`), so the two
agree bit for bit (tested). The ghost target arm is not posed (it has no dynamics), and MuJoCo's
profiling timers are off while the loop runs (:func:`timers_off`).

Why: the Python path costs ~70-90 µs per step, nearly all interpreter overhead; this loop
about 8 µs (``python -m ptl_mj.bench train`` prints where they go). It runs without the GIL, so
runs on separate arms train in parallel threads (:mod:`ptl_mj.learn.experiment`).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import threading
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core.extending import intrinsic

from ptl_mj.physics.actuation import tendon_forces_at
from ptl_mj.suite.evaluation import evaluate
from ptl_mj.learn.qnet import choose, conventional_td_step, increment, td_step

OK, MUSCLE_ERROR, NOT_FINITE, MUJOCO_WARNING = 0, 1, 2, 3
PHYSICS, LEARNER = 1, 2  # the parts of a step that :meth:`CompiledEpisode.run` can leave out
ALL = PHYSICS | LEARNER


@functools.cache
def _libmujoco() -> ctypes.CDLL:
    """The ``libmujoco`` the bindings load (looked up on first use, not at import)."""
    here = Path(mujoco.__file__).parent
    candidates = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not candidates:
        raise RuntimeError(f"libmujoco not found next to the mujoco package in {here}")
    return ctypes.CDLL(str(candidates[0]))


@functools.cache
def mj_step_addresses() -> tuple[int, int]:
    """Addresses of ``mj_step1`` and ``mj_step2`` in the ``libmujoco`` the bindings load."""
    lib = _libmujoco()
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value, ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


_TIMERS = threading.Lock()
_timers_off = {"loops": 0, "callback": None}


@contextlib.contextmanager
def timers_off():
    """MuJoCo's per-stage timers (``mjData.timer``) off while compiled loops run. The Python
    bindings install a C ``mjcb_time`` (not visible to ``mujoco.get_mjcb_time``) that reads the
    clock twice for each of a step's ~15 stages, about 0.6 µs of the arm's ~4.3 µs step; the
    learner reads none of it. ``mjcb_time`` is process-global, so loops in several threads are
    counted and the last to finish restores it; only the timers of steps taken meanwhile
    elsewhere in the process are lost, never a result."""
    slot = ctypes.c_void_p.in_dll(_libmujoco(), "mjcb_time")
    with _TIMERS:
        if _timers_off["loops"] == 0:
            _timers_off["callback"] = slot.value
            slot.value = None
        _timers_off["loops"] += 1
    try:
        yield
    finally:
        with _TIMERS:
            _timers_off["loops"] -= 1
            if _timers_off["loops"] == 0:
                slot.value = _timers_off["callback"]


@intrinsic
def _call(typingctx, fn, m, d):
    """Call ``void fn(const mjModel*, mjData*)`` given integer addresses."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, nogil=True)
def _episode(step1, step2, mptr, dptr, qpos, qvel, ctrl, act, length, userdata, warnings,
             dyntype, dynprm, biasprm, actadr, qadr, dadr, muscles,
             target, target_velocity, band_low, band_high, sensor, execution, v, eval_params, scales,
             params, layout, work, q_next, gamma, lr, code, u_max, u_min,
             conventional, step_size, epsilon, explore, chosen,
             theta, theta_dot, s, u, record, rec_excitation, rec_activation, rec_force, parts):
    """Steps 1..T after the task's reset (step 0); returns (status, step, Σu).

    Tendon forces are computed once per state, when execution noise or the recording needs them.
    ``parts`` (:data:`ALL` in training) leaves out the arm's step (no :data:`PHYSICS` bit) or the
    TD step (no :data:`LEARNER` bit), so that a benchmark can time each part inside the loop.
    ``conventional``: the conventional Q-network (:class:`ptl_mj.learn.qnet.QNetConfig`), its
    actions in ``chosen``, row k of ``explore`` the uniforms of step k's ε-greedy choice."""
    steps = theta.shape[0] - 1
    noisy = execution.shape[0] > 0
    force_all = np.zeros(dyntype.shape[0])
    reward, s_next = np.zeros((4, 2)), np.zeros(scales.shape[0])
    evaluation = reward.reshape(8)  # a view: evaluate() writes (4, 2), the TD step reads 8
    angle_err, velocity_err = np.zeros(2), np.zeros(2)
    warned = warnings.sum()
    total_u = 0.0
    if noisy or record:
        tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, force_all)
    if record:
        _record(0, muscles, force_all, act, actadr, dynprm, rec_activation, rec_force)
    for t in range(steps):
        # before_step: clip, execution noise (eq. 30) from the current tendon forces
        for i in range(4):
            x = min(max(u[i], 0.0), 1.0)
            if noisy:
                x = min(max(x + v * force_all[muscles[i]] * execution[t, i], 0.0), 1.0)
            ctrl[muscles[i]] = x
            if record:
                rec_excitation[t + 1, i] = x
        if parts & PHYSICS:
            _call(step2, mptr, dptr)
            _call(step1, mptr, dptr)
        if userdata[0] != 0.0:
            return MUSCLE_ERROR, t + 1, total_u
        if warnings.sum() != warned:
            return MUJOCO_WARNING, t + 1, total_u
        # after_step: the true state
        k = t + 1
        theta[k, 0] = qpos[qadr[0]]
        theta[k, 1] = qpos[qadr[1]] + qpos[qadr[2]]
        theta_dot[k, 0] = qvel[dadr[0]]
        theta_dot[k, 1] = qvel[dadr[1]] + qvel[dadr[2]]
        if not (math.isfinite(theta[k, 0]) and math.isfinite(theta[k, 1])):
            return NOT_FINITE, k, total_u
        # get_reward: eq. 20-21 on the true error, to the band [band_low, band_high] (= θ_T by default)
        for j in range(2):
            angle_err[j] = min(max(theta[k, j], band_low[k, j]), band_high[k, j]) - theta[k, j]
            velocity_err[j] = target_velocity[k, j] - theta_dot[k, j]
        evaluate(angle_err, velocity_err, eval_params, reward)
        # the observed state (eq. 28-29) and the learner (eq. 22, 18)
        for j in range(2):
            a = theta[k, j] + sensor[k, j] if sensor.shape[0] > 0 else theta[k, j]
            w = theta_dot[k, j] + sensor[k, 2 + j] if sensor.shape[0] > 0 else theta_dot[k, j]
            s_next[j] = a * scales[j]
            s_next[2 + j] = w * scales[2 + j]
            s_next[4 + j] = target[k, j] * scales[4 + j]
            s_next[6 + j] = (target[k, j] - a) * scales[6 + j]
            if scales.shape[0] == 10:
                s_next[8 + j] = target_velocity[k, j] * scales[8 + j]
        if conventional:
            if parts & LEARNER:
                conventional_td_step(params, layout, s, s_next, evaluation, chosen, gamma, lr, code, work, q_next)
            choose(q_next, explore[k], epsilon, chosen)
            increment(u, chosen, step_size)
            for i in range(4):
                total_u += u[i]
        else:
            if parts & LEARNER:
                td_step(params, layout, s, s_next, evaluation, gamma, lr, code, work, q_next)
            for i in range(4):
                inc, dec = q_next[2 * i], q_next[2 * i + 1]
                u[i] = (inc * u_max + dec * u_min) / (inc + dec)
                total_u += u[i]
        s[:] = s_next
        if noisy or record:  # the new state's forces: the next step's noise, the recording
            tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, force_all)
        if record:
            _record(k, muscles, force_all, act, actadr, dynprm, rec_activation, rec_force)
    return OK, steps, total_u


@numba.njit(cache=True, nogil=True)
def _physics_steps(step1, step2, mptr, dptr, ctrl, controls):
    for t in range(controls.shape[0]):
        ctrl[:] = controls[t]
        _call(step2, mptr, dptr)
        _call(step1, mptr, dptr)


def physics_steps(model, data, controls: np.ndarray) -> None:
    """One of the loop's physics steps (``mj_step2`` + ``mj_step1``) per row of ``controls``
    (``(n, nu)``, the row is ``data.ctrl`` for that step) on ``model``/``data`` (``mujoco.MjModel``/
    ``MjData``), in compiled code as the episode takes them: for timing."""
    controls = np.ascontiguousarray(controls, dtype=float)
    if controls.ndim != 2 or controls.shape[1] != model.nu:
        raise ValueError(f"controls must have shape (n, {model.nu}), got {controls.shape}")
    with timers_off():
        _physics_steps(*mj_step_addresses(), model._address, data._address, data.ctrl, controls)


@numba.njit(cache=True, nogil=True)
def _record(k, muscles, force_all, act, actadr, dynprm, rec_activation, rec_force):
    """Row k: tendon forces and activations ā = clamp(a, a_min, 1) (as ``Physics.activations``)."""
    for i in range(4):
        m = muscles[i]
        rec_force[k, i] = force_all[m]
        rec_activation[k, i] = min(max(act[actadr[m]], dynprm[m, 7]), 1.0)


class CompiledEpisode:
    """Binds one learner (its physics, task and network) to :func:`_episode`."""

    def __init__(self, physics, task, update, scales):
        m, d = physics.model.ptr, physics.data.ptr
        ids = physics.ids
        qadr, dadr, muscles = ids.qpos, ids.dof, ids.muscles
        self.physics, self.task, self.update = physics, task, update
        self._static = (*mj_step_addresses(), m._address, d._address, d.qpos, d.qvel, d.ctrl, d.act,
                        d.actuator_length, d.userdata, d.warning.number, m.actuator_dyntype, m.actuator_dynprm,
                        m.actuator_biasprm, m.actuator_actadr, qadr.astype(np.int64), dadr.astype(np.int64),
                        muscles.astype(np.int64))
        e = task.evaluation
        self._eval = np.array([e.p, e.m, e.k, e.e0, e.kappa])
        self._scales = np.asarray(scales, float)
        self._v = task.execution_noise.v if task.execution_noise else 0.0

    def run(self, s0, u0, record=False, parts=ALL, explore=None):
        """Steps 1..T after ``env.reset()``; returns (status, step, Σu, recordings or None): the
        recordings are excitation, activation and tendon force, rows t = 0..T. ``parts`` other than
        :data:`ALL` is for timing only (the arm or the network then stands still). ``explore``:
        the conventional network's uniforms, (T + 1, 4)."""
        task, up = self.task, self.update
        steps = task.steps
        empty = np.zeros((0, 4))
        rec = tuple(np.zeros((steps + 1, 4)) for _ in range(3)) if record else (empty, empty, empty)
        ep = task.episode
        with timers_off():
            status, step, total = _episode(
                *self._static, ep.target, ep.target_velocity, ep.band_low, ep.band_high,
                ep.sensor if ep.sensor is not None else empty,
                ep.execution if ep.execution is not None else empty,
                self._v, self._eval, self._scales, up.params, up.layout, up.work, up.q_next,
                up.gamma, up.lr, up.code, up.u_max, up.u_min,
                up.conventional, up.step_size, up.epsilon, empty if explore is None else explore, up.chosen,
                ep.theta, ep.theta_dot,
                np.array(s0, float), np.array(u0, float), record, *rec, int(parts))
        return status, step, total, (rec if record else None)
