"""Algorithm 1's episode as one compiled (Numba) loop: the task, the arm and the learner.

Per step, exactly what :mod:`ptl_mj.learn.train`'s reference loop does through the task's
``before_step``/``after_step``/``get_reward`` and ``Physics.step``: the arm's step
(:func:`ptl_mj.suite.step.arm_step`, the one the batched environment takes too: execution noise
(eq. 30), MuJoCo's step, the true error evaluated (eq. 20-21), the observed state with sensor
noise (eq. 28-29), scaled as the network's input), then one TD step (eq. 22) and the next
excitation by eq. 18 (:func:`ptl_mj.learn.qnet.td_step`). The two paths share every numerical
kernel, so they agree bit for bit (tested). The ghost target arm is not posed (it has no
dynamics), and MuJoCo's profiling timers are off while the loop runs (:func:`timers_off`).

Why: the Python path's time per step is nearly all interpreter overhead, which this loop does
not have (``python -m ptl_mj.bench train`` prints where a step's time goes; docs/performance.md). It runs without the GIL, so
runs on separate arms train in parallel threads (:mod:`ptl_mj.learn.experiment`).
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from ptl_mj.learn.qnet import choose, conventional_td_step, increment, td_step
from ptl_mj.physics.actuation import tendon_forces_at
from ptl_mj.suite import step as arm
from ptl_mj.suite.kinematics import call_model_data
from ptl_mj.suite.step import (MUJOCO_WARNING, MUSCLE_ERROR, NOT_FINITE, OK, activation,  # noqa: F401 (re-exported)
                               mj_step_addresses, timers_off)

PHYSICS, LEARNER = 1, 2  # the parts of a step that :meth:`CompiledEpisode.run` can leave out
ALL = PHYSICS | LEARNER
STATE_KEYS = ("joint_angles", "joint_velocities", "target", "error", "target_velocity")
"""The network's input (θ, θ̇, θ_T, θ_T − θ[, θ̇_T]) as observation entries, in its order."""

Network = namedtuple("Network", "params layout work q_next gamma lr code u_max u_min conventional step_size "
                                "epsilon explore chosen learn")
"""The Q-network and its update (:class:`ptl_mj.learn.qnet.OnlineUpdate`); ``learn`` False leaves
the TD step out (for timing)."""
Recording = namedtuple("Recording", "s u record excitation activation force")
"""The state and excitation the loop carries, and, when ``record``, excitation, activation and
tendon force per step ((T + 1, N); (0, N) when not)."""


@numba.njit(cache=True, nogil=True)
def _episode(sim, mus, ep, scoring, layout, net, out, buf):
    """Steps 1..T after the task's reset (step 0); returns (status, step, Σu). Arguments: the
    records of :func:`ptl_mj.suite.step.arm_step` (``layout``: the network's scaled input),
    :data:`Network`, :data:`Recording` and the step's :data:`~ptl_mj.suite.step.Buffers`.

    ``net.conventional``: the conventional Q-network (:class:`ptl_mj.learn.qnet.QNetConfig`), its
    actions in ``net.chosen``, row k of ``net.explore`` the uniforms of step k's ε-greedy choice."""
    # views that hold no references: no reference counting in the loop (the caller keeps the arrays)
    sim, mus, ep = arm.borrowed_arm(sim), arm.borrowed_muscles(mus), arm.borrowed_episode(ep)
    scoring, layout, buf = arm.borrowed_scoring(scoring), arm.borrowed_layout(layout), arm.borrowed_buffers(buf)
    s, u, record = out.s, out.u, out.record
    q_next = net.q_next
    n_mus = mus.ids.shape[0]
    steps = ep.theta.shape[0] - 1
    force, s_next = buf.force, buf.obs
    evaluation = buf.evaluation.reshape(2 * n_mus)  # a view: the evaluation writes (N, 2), the TD step reads 2N
    learn = net.learn
    total_u = 0.0
    if scoring.forces:
        tendon_forces_at(mus.dyntype, mus.dynprm, mus.biasprm, mus.actadr, sim.act, sim.length, force)
    if record:
        _record(0, mus, force, sim.act, out.activation, out.force)
    for t in range(steps):
        status = arm.arm_step(sim, mus, ep, scoring, layout, t, u, buf)
        k = t + 1
        if record:
            out.excitation[k, :] = buf.applied
        if status != OK:
            return status, k, total_u
        if net.conventional:
            if learn:
                conventional_td_step(net.params, net.layout, s, s_next, evaluation, net.chosen, net.gamma, net.lr,
                                     net.code, net.work, q_next)
            choose(q_next, net.explore[k], net.epsilon, net.chosen)
            increment(u, net.chosen, net.step_size)
            for i in range(n_mus):
                total_u += u[i]
        else:
            if learn:
                td_step(net.params, net.layout, s, s_next, evaluation, net.gamma, net.lr, net.code, net.work, q_next)
            for i in range(n_mus):
                inc, dec = q_next[2 * i], q_next[2 * i + 1]
                u[i] = (inc * net.u_max + dec * net.u_min) / (inc + dec)
                total_u += u[i]
        s[:] = s_next
        if record:
            _record(k, mus, force, sim.act, out.activation, out.force)
    return OK, steps, total_u


@numba.njit(cache=True, nogil=True)
def _record(k, mus, force, act, rec_activation, rec_force):
    """Row k: tendon forces and activations ā = clamp(a, a_min, 1) (as ``Physics.activations``)."""
    for i in range(mus.ids.shape[0]):
        rec_force[k, i] = force[mus.ids[i]]
        rec_activation[k, i] = activation(mus, act, i)


@numba.njit(cache=True, nogil=True)
def _physics_steps(step1, step2, mptr, dptr, ctrl, controls):
    for t in range(controls.shape[0]):
        ctrl[:] = controls[t]
        call_model_data(step2, mptr, dptr)
        call_model_data(step1, mptr, dptr)


def physics_steps(model, data, controls: np.ndarray) -> None:
    """One of the loop's physics steps (``mj_step2`` + ``mj_step1``) per row of ``controls``
    (``(n, nu)``, the row is ``data.ctrl`` for that step) on ``model``/``data`` (``mujoco.MjModel``/
    ``MjData``), in compiled code as the episode takes them: for timing."""
    controls = np.ascontiguousarray(controls, dtype=float)
    if controls.ndim != 2 or controls.shape[1] != model.nu:
        raise ValueError(f"controls must have shape (n, {model.nu}), got {controls.shape}")
    with timers_off():
        _physics_steps(*mj_step_addresses(), model._address, data._address, data.ctrl, controls)


class CompiledEpisode:
    """Binds one learner (its physics, task and network) to :func:`_episode`."""

    def __init__(self, physics, task, update, scales):
        self.physics, self.task, self.update = physics, task, update
        self._arm = arm.arm_record(physics)
        self._still = self._arm._replace(step1=0, step2=0)  # the arm left out (for timing)
        self._muscles = arm.muscles_record(physics)
        joints = task.joints
        keys = STATE_KEYS if len(scales) == 5 * joints else STATE_KEYS[:4]
        self._layout = arm.observation_layout({key: joints for key in keys}, scales)
        self.muscles = int(self._muscles.ids.size)

    def run(self, s0, u0, record=False, parts=ALL, explore=None):
        """Steps 1..T after ``env.reset()``; returns (status, step, Σu, recordings or None): the
        recordings are excitation, activation and tendon force, rows t = 0..T. ``parts`` other than
        :data:`ALL` is for timing only (the arm or the network then stands still). ``explore``:
        the conventional network's uniforms, (T + 1, N)."""
        task, up = self.task, self.update
        steps, n = task.steps, self.muscles
        empty = np.zeros((0, n))
        rec = tuple(np.zeros((steps + 1, n)) for _ in range(3)) if record else (empty, empty, empty)
        ep = arm.episode_record(task.episode)
        scoring = arm.scoring_record(task, forces=ep.execution.shape[0] > 0 or record)
        net = Network(up.params, up.layout, up.work, up.q_next, up.gamma, up.lr, up.code, up.u_max, up.u_min,
                      up.conventional, up.step_size, up.epsilon, empty if explore is None else explore, up.chosen,
                      bool(parts & LEARNER))
        out = Recording(np.array(s0, float), np.array(u0, float), record, *rec)
        sim = self._arm if parts & PHYSICS else self._still
        buf = arm.new_buffers(self.physics.model.ptr.nu, n, task.joints, len(self._layout.scales))
        with timers_off():
            status, step, total = _episode(sim, self._muscles, ep, scoring, self._layout, net, out, buf)
        return status, step, total, (rec if record else None)
