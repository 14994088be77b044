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

Why: the Python path's time per step is nearly all interpreter overhead, which this loop does
not have (``python -m ptl_mj.bench train`` prints where a step's time goes; docs/performance.md). It runs without the GIL, so
runs on separate arms train in parallel threads (:mod:`ptl_mj.learn.experiment`).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import threading
from collections import namedtuple
from pathlib import Path

import mujoco
import numba
import numpy as np

from ptl_mj.physics.actuation import tendon_forces_at
from ptl_mj.suite.evaluation import evaluate, evaluate_directed  # noqa: F401 (evaluate: re-exported)
from ptl_mj.suite.kinematics import call_model_data as _call  # noqa: F401 (re-exported)
from ptl_mj.suite.kinematics import libmujoco
from ptl_mj.learn.qnet import choose, conventional_td_step, increment, td_step

OK, MUSCLE_ERROR, NOT_FINITE, MUJOCO_WARNING = 0, 1, 2, 3
PHYSICS, LEARNER = 1, 2  # the parts of a step that :meth:`CompiledEpisode.run` can leave out
ALL = PHYSICS | LEARNER


_libmujoco = libmujoco  # the ``libmujoco`` the bindings load (:func:`ptl_mj.suite.kinematics.libmujoco`)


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
    clock twice for each of a step's ~15 stages, a noticeable share of the arm's step
    (docs/performance.md); the learner reads none of it. ``mjcb_time`` is process-global, so loops in several threads are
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


# The compiled episode's arguments, by what they are (Numba takes named tuples of arrays and numbers).
Simulation = namedtuple("Simulation", "step1 step2 mptr dptr qpos qvel ctrl act length userdata warnings")
"""MuJoCo: the addresses of ``mj_step1``/``mj_step2``, of ``mjModel``/``mjData``, and ``mjData``'s arrays."""
Muscles = namedtuple("Muscles", "dyntype dynprm biasprm actadr ids")
"""The actuators' parameters (all of them, :func:`~ptl_mj.physics.actuation.tendon_forces_at`) and the N muscles' ids."""
Coordinates = namedtuple("Coordinates", "qadr dadr count")
"""The M joint coordinates: (M, G) qpos and dof addresses of each one's joints (the first ``count[j]`` used)."""
TaskArrays = namedtuple("TaskArrays", "target target_velocity band_low band_high sensor execution directions "
                                      "v eval_params scales")
"""The episode's task: :class:`ptl_mj.suite.ptl_arm.EpisodeArrays` (sensor, execution: (0, ·) when off),
the muscles' (N, M) directions, execution noise v, the evaluation's (p, m, k, e0, κ), the input scales."""
Network = namedtuple("Network", "params layout work q_next gamma lr code u_max u_min conventional step_size "
                                "epsilon explore chosen")
"""The Q-network and its update (:class:`ptl_mj.learn.qnet.OnlineUpdate`)."""
Recording = namedtuple("Recording", "theta theta_dot s u record excitation activation force")
"""What the loop writes: θ, θ̇ (the task's arrays), the state and excitation it carries, and, when
``record``, excitation, activation and tendon force per step ((T + 1, N); (0, N) when not)."""


@numba.njit(cache=True, nogil=True)
def _episode(sim, mus, coords, task, net, out, parts):
    """Steps 1..T after the task's reset (step 0); returns (status, step, Σu). Arguments:
    :data:`Simulation`, :data:`Muscles`, :data:`Coordinates`, :data:`TaskArrays`, :data:`Network`,
    :data:`Recording`.

    Tendon forces are computed once per state, when execution noise or the recording needs them.
    ``parts`` (:data:`ALL` in training) leaves out the arm's step (no :data:`PHYSICS` bit) or the
    TD step (no :data:`LEARNER` bit), so that a benchmark can time each part inside the loop.
    ``net.conventional``: the conventional Q-network (:class:`ptl_mj.learn.qnet.QNetConfig`), its
    actions in ``net.chosen``, row k of ``net.explore`` the uniforms of step k's ε-greedy choice."""
    qpos, qvel, ctrl, act, length = sim.qpos, sim.qvel, sim.ctrl, sim.act, sim.length
    dyntype, dynprm, biasprm, actadr, muscles = mus.dyntype, mus.dynprm, mus.biasprm, mus.actadr, mus.ids
    target, target_velocity, sensor, execution = task.target, task.target_velocity, task.sensor, task.execution
    scales, v = task.scales, task.v
    theta, theta_dot, s, u, record = out.theta, out.theta_dot, out.s, out.u, out.record
    q_next = net.q_next
    n_mus, n_jnt = muscles.shape[0], theta.shape[1]
    steps = theta.shape[0] - 1
    noisy = execution.shape[0] > 0
    force_all = np.zeros(dyntype.shape[0])
    reward, s_next = np.zeros((n_mus, 2)), np.zeros(scales.shape[0])
    evaluation = reward.reshape(2 * n_mus)  # a view: the evaluation writes (N, 2), the TD step reads 2N
    angle_err, velocity_err = np.zeros(n_jnt), np.zeros(n_jnt)
    warned = sim.warnings.sum()
    total_u = 0.0
    if noisy or record:
        tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, force_all)
    if record:
        _record(0, muscles, force_all, act, actadr, dynprm, out.activation, out.force)
    for t in range(steps):
        # before_step: clip, execution noise (eq. 30) from the current tendon forces
        for i in range(n_mus):
            x = min(max(u[i], 0.0), 1.0)
            if noisy:
                x = min(max(x + v * force_all[muscles[i]] * execution[t, i], 0.0), 1.0)
            ctrl[muscles[i]] = x
            if record:
                out.excitation[t + 1, i] = x
        if parts & PHYSICS:
            _call(sim.step2, sim.mptr, sim.dptr)
            _call(sim.step1, sim.mptr, sim.dptr)
        if sim.userdata[0] != 0.0:
            return MUSCLE_ERROR, t + 1, total_u
        if sim.warnings.sum() != warned:
            return MUJOCO_WARNING, t + 1, total_u
        # after_step: the true state, each coordinate the sum of its joints
        k = t + 1
        for j in range(n_jnt):
            q, w = qpos[coords.qadr[j, 0]], qvel[coords.dadr[j, 0]]
            for g in range(1, coords.count[j]):
                q += qpos[coords.qadr[j, g]]
                w += qvel[coords.dadr[j, g]]
            theta[k, j], theta_dot[k, j] = q, w
        for j in range(n_jnt):
            if not math.isfinite(theta[k, j]):
                return NOT_FINITE, k, total_u
        # get_reward: eq. 20-21 on the true error, to the band [band_low, band_high] (= θ_T by default)
        for j in range(n_jnt):
            angle_err[j] = min(max(theta[k, j], task.band_low[k, j]), task.band_high[k, j]) - theta[k, j]
            velocity_err[j] = target_velocity[k, j] - theta_dot[k, j]
        evaluate_directed(angle_err, velocity_err, task.directions, task.eval_params, reward)
        # the observed state (eq. 28-29) and the learner (eq. 22, 18)
        for j in range(n_jnt):
            a = theta[k, j] + sensor[k, j] if sensor.shape[0] > 0 else theta[k, j]
            w = theta_dot[k, j] + sensor[k, n_jnt + j] if sensor.shape[0] > 0 else theta_dot[k, j]
            s_next[j] = a * scales[j]
            s_next[n_jnt + j] = w * scales[n_jnt + j]
            s_next[2 * n_jnt + j] = target[k, j] * scales[2 * n_jnt + j]
            s_next[3 * n_jnt + j] = (target[k, j] - a) * scales[3 * n_jnt + j]
            if scales.shape[0] == 5 * n_jnt:
                s_next[4 * n_jnt + j] = target_velocity[k, j] * scales[4 * n_jnt + j]
        if net.conventional:
            if parts & LEARNER:
                conventional_td_step(net.params, net.layout, s, s_next, evaluation, net.chosen, net.gamma, net.lr,
                                     net.code, net.work, q_next)
            choose(q_next, net.explore[k], net.epsilon, net.chosen)
            increment(u, net.chosen, net.step_size)
            for i in range(n_mus):
                total_u += u[i]
        else:
            if parts & LEARNER:
                td_step(net.params, net.layout, s, s_next, evaluation, net.gamma, net.lr, net.code, net.work, q_next)
            for i in range(n_mus):
                inc, dec = q_next[2 * i], q_next[2 * i + 1]
                u[i] = (inc * net.u_max + dec * net.u_min) / (inc + dec)
                total_u += u[i]
        s[:] = s_next
        if noisy or record:  # the new state's forces: the next step's noise, the recording
            tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, force_all)
        if record:
            _record(k, muscles, force_all, act, actadr, dynprm, out.activation, out.force)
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
    for i in range(muscles.shape[0]):
        m = muscles[i]
        rec_force[k, i] = force_all[m]
        rec_activation[k, i] = min(max(act[actadr[m]], dynprm[m, 7]), 1.0)


class CompiledEpisode:
    """Binds one learner (its physics, task and network) to :func:`_episode`."""

    def __init__(self, physics, task, update, scales):
        m, d = physics.model.ptr, physics.data.ptr
        ids = physics.model_ids
        self.physics, self.task, self.update = physics, task, update
        self._sim = Simulation(*mj_step_addresses(), m._address, d._address, d.qpos, d.qvel, d.ctrl, d.act,
                               d.actuator_length, d.userdata, d.warning.number)
        self._muscles = Muscles(m.actuator_dyntype, m.actuator_dynprm, m.actuator_biasprm, m.actuator_actadr,
                                ids.muscles.astype(np.int64))
        width = max(len(a) for a in ids.qpos)
        qadr, dadr = np.zeros((len(ids.qpos), width), np.int64), np.zeros((len(ids.qpos), width), np.int64)
        for j, (qa, da) in enumerate(zip(ids.qpos, ids.dof)):
            qadr[j, :len(qa)], dadr[j, :len(da)] = qa, da
        self._coords = Coordinates(qadr, dadr, np.array([len(a) for a in ids.qpos], np.int64))
        e = task.evaluation
        self._eval = np.array([e.p, e.m, e.k, e.e0, e.kappa])
        self._directions = np.ascontiguousarray(task.directions, float)
        self._scales = np.asarray(scales, float)
        self._v = task.execution_noise.v if task.execution_noise else 0.0
        self.muscles = int(ids.muscles.size)

    def run(self, s0, u0, record=False, parts=ALL, explore=None):
        """Steps 1..T after ``env.reset()``; returns (status, step, Σu, recordings or None): the
        recordings are excitation, activation and tendon force, rows t = 0..T. ``parts`` other than
        :data:`ALL` is for timing only (the arm or the network then stands still). ``explore``:
        the conventional network's uniforms, (T + 1, N)."""
        task, up = self.task, self.update
        steps, n = task.steps, self.muscles
        empty = np.zeros((0, n))
        rec = tuple(np.zeros((steps + 1, n)) for _ in range(3)) if record else (empty, empty, empty)
        ep = task.episode
        arrays = TaskArrays(ep.target, ep.target_velocity, ep.band_low, ep.band_high,
                            ep.sensor if ep.sensor is not None else np.zeros((0, 2 * task.joints)),
                            ep.execution if ep.execution is not None else empty,
                            self._directions, self._v, self._eval, self._scales)
        net = Network(up.params, up.layout, up.work, up.q_next, up.gamma, up.lr, up.code, up.u_max, up.u_min,
                      up.conventional, up.step_size, up.epsilon, empty if explore is None else explore, up.chosen)
        out = Recording(ep.theta, ep.theta_dot, np.array(s0, float), np.array(u0, float), record, *rec)
        with timers_off():
            status, step, total = _episode(self._sim, self._muscles, self._coords, arrays, net, out, int(parts))
        return status, step, total, (rec if record else None)
