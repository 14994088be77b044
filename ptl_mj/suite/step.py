"""One step of a reach, compiled (Numba): the one arm step of the learner's episode
(:mod:`ptl_mj.learn.episode`) and of the batched environment (:mod:`ptl_mj.gym.vec`).

Step t → t + 1 does what :class:`ptl_mj.suite.reach.Reach` does through ``before_step``,
``Physics.step``, ``after_step``, ``get_reward`` and ``get_observation``:

1. the excitation clipped to [0, 1], execution noise (eq. 30) from the current tendon forces;
2. MuJoCo's ``mj_step2`` + ``mj_step1`` (dm_control's legacy step), called by address in the
   ``libmujoco`` the bindings load, so the Thelen callbacks of :mod:`ptl_mj.physics.actuation` run;
3. a fault read out: the muscle state invalid, a MuJoCo warning, joint angles not finite;
4. the true state θ, θ̇ (each coordinate the sum of its joints) into the episode's rows t + 1;
5. the evaluation (eq. 20-21) of the true error to the phased target's band;
6. the observation: sensor noise (eq. 28-29) on θ, θ̇, then the entries an :data:`Observation`
   layout asks for (scaled, at their offsets);
7. the new state's tendon forces (:func:`ptl_mj.physics.actuation.tendon_forces_at`) when the
   next step's noise or the observation needs them.

Its inputs are typed records read by name (named tuples, which Numba compiles as structs):
:data:`Arm` (the simulation), :data:`Muscles`, :data:`Episode` (the task's per-step arrays,
:class:`ptl_mj.suite.reach.EpisodeArrays`), :data:`Scoring` (the evaluation and the noise) and
:data:`Observation` (the layout); what it writes goes to :data:`Buffers`. The builders below make
the records from a ``Physics`` and a task.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import threading
from collections import namedtuple

import numba
import numpy as np
from numba import carray, types
from numba.core.extending import intrinsic

from ptl_mj.physics.actuation import tendon_forces_at
from ptl_mj.physics.muscle import DYNPRM_FIELDS
from ptl_mj.suite.evaluation import evaluate_directed, posture_directions
from ptl_mj.suite.kinematics import call_model_data, libmujoco
from ptl_mj.suite.observation import OBSERVATION_KEYS

OK, MUSCLE_ERROR, NOT_FINITE, MUJOCO_WARNING = 0, 1, 2, 3
"""A step's status: done, or the fault that ended it."""

(ANGLES, VELOCITIES, TARGET, TARGET_VELOCITY, ERROR, ACTIVATION, EXCITATION,
 TENDON_FORCE) = range(len(OBSERVATION_KEYS))  # an Observation's offsets, by key
_A_MIN = DYNPRM_FIELDS.index("minimum_activation")  # its column of actuator_dynprm

Arm = namedtuple("Arm", "step1 step2 model data qpos qvel ctrl act length userdata warnings qadr dadr ten_J")
"""MuJoCo: the addresses of ``mj_step1``/``mj_step2`` (0: no physics step, for timing the rest of
the step) and of ``mjModel``/``mjData``, ``mjData``'s
arrays (``warnings``: the warning counters ``mjData.warning.number``), and the (M, G) qpos and dof
addresses of each joint coordinate's joints (−1 past its last), and the sparse tendon Jacobian's
values ``mjData.ten_J``."""
Muscles = namedtuple("Muscles", "ids dyntype dynprm biasprm actadr")
"""The N muscles' actuator ids and every actuator's parameters (:func:`~ptl_mj.physics.actuation.tendon_forces_at`)."""
Episode = namedtuple("Episode", "target target_velocity theta theta_dot band_low band_high sensor execution")
"""The task's per-step arrays (:class:`ptl_mj.suite.reach.EpisodeArrays`); a noise that is off: (0, ·)."""
Scoring = namedtuple("Scoring", "directions evaluation v forces kind tables")
"""The muscles' (N, M) fixed directions, the evaluation's (p, m, k, e0, κ), execution noise's v,
the kind of directions (0: the fixed ones; else :data:`ptl_mj.suite.evaluation.POSTURE` or
``STRENGTH``, computed each step from ``tables``, :func:`~ptl_mj.suite.evaluation.direction_tables`), and
``forces``: whether the step computes the new state's tendon forces (needed by the noise or the observation)."""
Buffers = namedtuple("Buffers", "force applied evaluation obs errors directions")
"""What a step writes: ``force`` (nu,) every actuator's tendon force at the current state, then
(with ``Scoring.forces``) at the new one; ``applied`` (N,) the excitation applied (clipped, with
noise); ``evaluation`` (N, 2) eq. 20-21; ``obs`` the observation in its :data:`Observation`
layout; ``errors`` (2, M) scratch (the angle and velocity errors evaluated); ``directions`` (N, M)
the current posture's directions (when ``Scoring.kind`` asks for them)."""
Observation = namedtuple("Observation", "offsets scales")
"""Where each entry of :data:`~ptl_mj.suite.observation.OBSERVATION_KEYS` goes in the flat
observation (−1: left out) and each element's factor (1.0 leaves it unchanged, exactly)."""


@numba.njit(cache=True, nogil=True, inline="always")  # inlined into its callers: no call with ~40 arrays
def arm_step(arm, mus, ep, scoring, layout, t, u, out):
    """Step t → t + 1 (see the module doc) with the excitation ``u`` (N,) asked for, into the
    :data:`Buffers` ``out``; returns its status (:data:`OK` or a fault)."""
    force, applied, obs = out.force, out.applied, out.obs
    qpos, qvel, act = arm.qpos, arm.qvel, arm.act
    ids, actadr = mus.ids, mus.actadr
    n_mus, n_jnt = ids.shape[0], arm.qadr.shape[0]
    noisy = ep.execution.shape[0] > 0
    for i in range(n_mus):
        x = min(max(u[i], 0.0), 1.0)
        if noisy:
            x = min(max(x + scoring.v * force[ids[i]] * ep.execution[t, i], 0.0), 1.0)
        applied[i] = x
        arm.ctrl[ids[i]] = x
    warned = arm.warnings.sum()
    if arm.step1 != 0:  # (0: the arm stands still, for timing the rest)
        call_model_data(arm.step2, arm.model, arm.data)
        call_model_data(arm.step1, arm.model, arm.data)
    if arm.userdata[0] != 0.0:
        return MUSCLE_ERROR
    if arm.warnings.sum() != warned:
        return MUJOCO_WARNING
    k = t + 1
    theta, theta_dot = ep.theta, ep.theta_dot
    for j in range(n_jnt):
        q, w = qpos[arm.qadr[j, 0]], qvel[arm.dadr[j, 0]]
        for g in range(1, arm.qadr.shape[1]):
            if arm.qadr[j, g] >= 0:
                q += qpos[arm.qadr[j, g]]
                w += qvel[arm.dadr[j, g]]
        theta[k, j], theta_dot[k, j] = q, w
    for j in range(n_jnt):
        if not math.isfinite(theta[k, j]):
            return NOT_FINITE
    angle_err, velocity_err = out.errors[0], out.errors[1]
    for j in range(n_jnt):
        angle_err[j] = min(max(theta[k, j], ep.band_low[k, j]), ep.band_high[k, j]) - theta[k, j]
        velocity_err[j] = ep.target_velocity[k, j] - theta_dot[k, j]
    if scoring.kind != 0:
        posture_directions(scoring.kind, arm.ten_J, scoring.tables, out.directions)
        evaluate_directed(angle_err, velocity_err, out.directions, scoring.evaluation, out.evaluation)
    else:
        evaluate_directed(angle_err, velocity_err, scoring.directions, scoring.evaluation, out.evaluation)
    off, sc = layout.offsets, layout.scales
    sensed = ep.sensor.shape[0] > 0
    for j in range(n_jnt):
        a, w = theta[k, j], theta_dot[k, j]
        if sensed:
            a += ep.sensor[k, j]
            w += ep.sensor[k, n_jnt + j]
        target = ep.target[k, j]
        _put(obs, sc, off[ANGLES], j, a)
        _put(obs, sc, off[VELOCITIES], j, w)
        _put(obs, sc, off[TARGET], j, target)
        _put(obs, sc, off[TARGET_VELOCITY], j, ep.target_velocity[k, j])
        _put(obs, sc, off[ERROR], j, target - a)
    if scoring.forces:
        tendon_forces_at(mus.dyntype, mus.dynprm, mus.biasprm, actadr, act, arm.length, force)
    if off[ACTIVATION] >= 0 or off[EXCITATION] >= 0 or off[TENDON_FORCE] >= 0:
        for i in range(n_mus):
            _put(obs, sc, off[ACTIVATION], i, activation(mus, act, i))
            _put(obs, sc, off[EXCITATION], i, applied[i])
            _put(obs, sc, off[TENDON_FORCE], i, force[ids[i]])
    return OK


@numba.njit(cache=True, nogil=True, inline="always")
def _put(obs, scales, offset, i, value):
    """Element i of the observation entry at ``offset`` (−1: not in the observation), scaled."""
    if offset >= 0:
        obs[offset + i] = value * scales[offset + i]


@numba.njit(cache=True, nogil=True, inline="always")
def activation(mus, act, i):
    """Muscle i's activation ā = clamp(a, a_min, 1), as ``Physics.activations``."""
    m = mus.ids[i]
    return min(max(act[mus.actadr[m]], mus.dynprm[m, _A_MIN]), 1.0)


@intrinsic
def _data(typingctx, array):
    """The data pointer of ``array`` (typed as its elements)."""
    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, value=args[0]).data

    return types.CPointer(array.dtype)(array), codegen


@numba.njit(cache=True, nogil=True, inline="always")
def borrowed(a):
    """A view of the C-contiguous ``a`` that holds no reference to it (so no reference counting
    where compiled loops read it per step); the caller keeps ``a`` alive."""
    if not a.flags.c_contiguous:
        raise ValueError("borrowed() needs a C-contiguous array")
    return carray(_data(a), a.shape)


@numba.njit(cache=True, nogil=True)
def borrowed_arm(arm):
    """:data:`Arm` ``arm`` with borrowed views (:func:`borrowed`; the warning counters strided as given)."""
    w = arm.warnings
    stride = w.strides[0] // w.itemsize
    warnings = carray(_data(w), (w.shape[0] * stride,))[::stride]
    return Arm(arm.step1, arm.step2, arm.model, arm.data, borrowed(arm.qpos), borrowed(arm.qvel), borrowed(arm.ctrl),
               borrowed(arm.act), borrowed(arm.length), borrowed(arm.userdata), warnings, borrowed(arm.qadr),
               borrowed(arm.dadr), borrowed(arm.ten_J))


@numba.njit(cache=True, nogil=True)
def borrowed_episode(ep):
    """:data:`Episode` ``ep`` with borrowed views (:func:`borrowed`)."""
    return Episode(borrowed(ep.target), borrowed(ep.target_velocity), borrowed(ep.theta), borrowed(ep.theta_dot),
                   borrowed(ep.band_low), borrowed(ep.band_high), borrowed(ep.sensor), borrowed(ep.execution))


@numba.njit(cache=True, nogil=True)
def borrowed_muscles(mus):
    """:data:`Muscles` ``mus`` with borrowed views (:func:`borrowed`)."""
    return Muscles(borrowed(mus.ids), borrowed(mus.dyntype), borrowed(mus.dynprm), borrowed(mus.biasprm),
                   borrowed(mus.actadr))


@numba.njit(cache=True, nogil=True)
def borrowed_scoring(scoring):
    """:data:`Scoring` ``scoring`` with borrowed views (:func:`borrowed`)."""
    t = scoring.tables
    tables = (borrowed(t[0]), borrowed(t[1]), borrowed(t[2]), borrowed(t[3]), borrowed(t[4]), borrowed(t[5]),
              borrowed(t[6]), borrowed(t[7]))
    return Scoring(borrowed(scoring.directions), borrowed(scoring.evaluation), scoring.v, scoring.forces,
                   scoring.kind, tables)


@numba.njit(cache=True, nogil=True)
def borrowed_layout(layout):
    """:data:`Observation` ``layout`` with borrowed views (:func:`borrowed`)."""
    return Observation(borrowed(layout.offsets), borrowed(layout.scales))


@numba.njit(cache=True, nogil=True)
def borrowed_buffers(out):
    """:data:`Buffers` ``out`` with borrowed views (:func:`borrowed`)."""
    return Buffers(borrowed(out.force), borrowed(out.applied), borrowed(out.evaluation), borrowed(out.obs),
                   borrowed(out.errors), borrowed(out.directions))


def new_buffers(nu: int, muscles: int, joints: int, size: int) -> Buffers:
    """Zeroed :data:`Buffers` for a model of ``nu`` actuators, N ``muscles``, M ``joints`` and an
    observation of ``size`` elements."""
    return Buffers(np.zeros(nu), np.zeros(muscles), np.zeros((muscles, 2)), np.zeros(size), np.zeros((2, joints)),
                   np.zeros((muscles, joints)))


# -- the records, from a Physics and a task
@functools.cache
def mj_step_addresses() -> tuple[int, int]:
    """Addresses of ``mj_step1`` and ``mj_step2`` in the ``libmujoco`` the bindings load."""
    lib = libmujoco()
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value, ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


def coordinate_addresses(physics) -> tuple[np.ndarray, np.ndarray]:
    """(M, G) qpos and dof addresses of each joint coordinate's joints, −1 past its last."""
    ids = physics.model_ids
    width = max(len(a) for a in ids.qpos)
    qadr = np.full((len(ids.qpos), width), -1, dtype=np.int64)
    dadr = np.full_like(qadr, -1)
    for j, (qa, da) in enumerate(zip(ids.qpos, ids.dof)):
        qadr[j, :len(qa)], dadr[j, :len(da)] = qa, da
    return qadr, dadr


def arm_record(physics) -> Arm:
    """The :data:`Arm` record of ``physics`` (its arrays viewed, not copied)."""
    m, d = physics.model.ptr, physics.data.ptr
    return Arm(*mj_step_addresses(), m._address, d._address, d.qpos, d.qvel, d.ctrl, d.act, d.actuator_length,
               d.userdata, d.warning.number, *coordinate_addresses(physics), d.ten_J)


def muscles_record(physics) -> Muscles:
    """The :data:`Muscles` record of ``physics``' model."""
    m = physics.model.ptr
    return Muscles(np.asarray(physics.model_ids.muscles, dtype=np.int64), m.actuator_dyntype, m.actuator_dynprm,
                   m.actuator_biasprm, m.actuator_actadr)


def scoring_record(task, forces: bool) -> Scoring:
    """The :data:`Scoring` record of a :class:`~ptl_mj.suite.reach.Reach` task."""
    v = task.execution_noise.v if task.execution_noise else 0.0
    tables = task.direction_tables
    if tables is None:  # (fixed directions: never read, typed alike)
        tables = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 0)), np.zeros(0),
                  np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    return Scoring(np.ascontiguousarray(task.directions, dtype=np.float64), task.evaluation.params, float(v),
                   bool(forces), int(task.direction_kind), tables)


def episode_record(episode) -> Episode:
    """The :data:`Episode` record of :class:`~ptl_mj.suite.reach.EpisodeArrays` (a noise that is off as (0, ·))."""
    joints, muscles = episode.target.shape[1], episode.execution.shape[1] if episode.execution is not None else 0
    sensor = episode.sensor if episode.sensor is not None else np.zeros((0, 2 * joints))
    execution = episode.execution if episode.execution is not None else np.zeros((0, max(muscles, 1)))
    return Episode(episode.target, episode.target_velocity, episode.theta, episode.theta_dot, episode.band_low,
                   episode.band_high, np.ascontiguousarray(sensor, dtype=np.float64),
                   np.ascontiguousarray(execution, dtype=np.float64))


def observation_layout(sizes: dict[str, int], scales=None) -> Observation:
    """An :data:`Observation` of the keys in ``sizes`` (key → size, in the flat order), each element
    multiplied by ``scales`` (the flat observation's length; None: by 1.0)."""
    offsets = np.full(len(OBSERVATION_KEYS), -1, dtype=np.int64)
    start = 0
    for key, size in sizes.items():
        offsets[OBSERVATION_KEYS.index(key)] = start
        start += size
    scales = np.ones(start) if scales is None else np.asarray(scales, dtype=np.float64)
    if scales.shape != (start,):
        raise ValueError(f"scales: one per observation element ({start}), got shape {scales.shape}")
    return Observation(offsets, scales)


_TIMERS = threading.Lock()
_timers_off = {"loops": 0, "callback": None}


@contextlib.contextmanager
def timers_off():
    """MuJoCo's per-stage timers (``mjData.timer``) off while compiled loops run. The Python
    bindings install a C ``mjcb_time`` (not visible to ``mujoco.get_mjcb_time``) that reads the
    clock twice for each of a step's ~15 stages, a noticeable share of the arm's step
    (docs/performance.md); the compiled steps read none of it. ``mjcb_time`` is process-global,
    so loops in several threads are counted and the last to finish restores it; only the timers
    of steps taken meanwhile elsewhere in the process are lost, never a result."""
    slot = ctypes.c_void_p.in_dll(libmujoco(), "mjcb_time")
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
