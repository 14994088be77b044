"""Batched ``ptl_arm`` reaches: N arms stepped in one compiled call (a Gymnasium ``VectorEnv``).

>>> import gymnasium, ptl_mj.gym
>>> envs = gymnasium.make_vec("ptl_mj/ReachStable-v0", num_envs=64, vectorization_mode="vector_entry_point")
>>> obs, info = envs.reset(seed=0)          # sub-env i seeded with 0 + i
>>> obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

Each sub-env is a :class:`~ptl_mj.gym.env.ReachEnv` of any model the suite has (its own task,
phase schedule and ``MjData``; one shared ``MjModel``); :meth:`ReachVectorEnv.step` steps every arm
with one call of a Numba kernel that runs without the GIL, the arms split into ``num_threads``
contiguous blocks, one per thread (claimed arm by arm, see :func:`_work`). Per arm the kernel
maps and records the action as ``ReachEnv.step`` does, then takes the one compiled arm step that
the learner's episode takes too (:func:`ptl_mj.suite.step.arm_step`: clip, execution noise from
the current tendon forces (eq. 30), MuJoCo's step (so the Thelen callbacks of
:mod:`ptl_mj.physics.actuation` run), the true state into the task's episode arrays, the
evaluation (eq. 20-21), the observation with sensor noise (eq. 28-29) in ``ReachEnv``'s flat
layout, the new tendon forces), then ``ReachEnv``'s reward (another model than the paper arm: its
hand error after the kernel, per arm). Python runs only once per arm per episode: resets (``ReachEnv.reset``) and the
episode's end (``Reach.record_external_steps``: metrics and the phase update, eq. 16-17). So
sub-env i is bit for bit ``ReachEnv`` reset with seed s + i (tested, phased targets and both
noises on, across autoresets); rewards, observation layout, truncation and ``info`` are its,
batched as Gymnasium does (dicts of arrays with ``_key`` masks).

Autoreset: ``metadata["autoreset_mode"]`` is ``NEXT_STEP`` by default (Gymnasium's): the step after
an episode ends resets that sub-env and ignores its action (reward 0). ``autoreset_mode=
"same_step"`` or ``"disabled"`` select Gymnasium's other two modes.

Faults: a sub-env whose muscle state turns invalid (``MuscleStateError`` in the single env), whose
joint angles turn non-finite, or where MuJoCo raises a warning ends that step with
``terminated=True``, reward 0, the previous observation kept and ``info["fault"]``
(``"muscle_state"``, ``"not_finite"`` or ``"mujoco_warning"``) with ``info["fault_message"]``; the
other arms go on, and the faulted one starts a fresh episode at its autoreset (its phase d
unchanged, as after a ``reset()`` in the middle of an episode).
"""

from __future__ import annotations

import ctypes
import math
import os
import threading
import weakref
from collections import namedtuple
from typing import Any

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from llvmlite import ir
from numba import carray, types
from numba.core.extending import intrinsic

from ptl_mj.gym.env import REWARDS, ReachEnv
from ptl_mj.physics import actuation
from ptl_mj.physics.actuation import tendon_forces_at
from ptl_mj.physics.arm import SIMULATION_LOCK
from ptl_mj.suite import step as arm_step
from ptl_mj.suite.step import MUJOCO_WARNING, MUSCLE_ERROR, NOT_FINITE, OK, Arm, Episode, timers_off

FAULTS = {MUSCLE_ERROR: "muscle_state", NOT_FINITE: "not_finite", MUJOCO_WARNING: "mujoco_warning"}
ADDRESSES = np.dtype([(name, np.int64) for name in (
    "model", "data", "qpos", "qvel", "ctrl", "act", "length", "userdata", "warning", "target", "target_velocity",
    "theta", "theta_dot", "band_low", "band_high", "sensor", "execution", "actions", "ten_J")])
"""A row of the per-arm address table: sub-env i's ``mjModel``/``mjData``, its ``mjData`` arrays and
its episode's arrays (:class:`ptl_mj.suite.reach.EpisodeArrays`, a noise that is off: 0), and the
actions it recorded (``ReachEnv.episode_actions``)."""
Sizes = namedtuple("Sizes", "steps nq nv nu na nuserdata nwarning wstride nJten")
"""The arrays' lengths (shared by every arm: one model, one task); ``wstride`` the warning counters' stride."""
Settings = namedtuple("Settings", "symmetric reward repeat two_link upper fore")
"""``ReachEnv``'s: actions in [-1, 1], the reward (an index of :data:`~ptl_mj.gym.env.REWARDS`),
``action_repeat``, whether the hand error is the two-link arm's (link lengths ``upper``, ``fore``)."""
Batch = namedtuple("Batch", "yield_fn active table sizes settings muscles scoring layout step1 step2 qadr dadr "
                            "actions mapped applied errors t force obs reward truncated tracking hand evaluation "
                            "status directions")
"""Everything a step of the batch reads and writes: the helpers' ``sched_yield``, the arms
stepped, the address table (:data:`ADDRESSES`), :data:`Sizes`, :data:`Settings`, the records of
:func:`ptl_mj.suite.step.arm_step` that every arm shares, and the per-arm buffers (row i arm i)."""


# -- compiled helpers
@intrinsic
def _f64(typingctx, address):
    """An integer address as a ``double*``."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))

    return types.CPointer(types.float64)(types.int64), codegen


@intrinsic
def _i32(typingctx, address):
    """An integer address as an ``int*``."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.IntType(32)))

    return types.CPointer(types.int32)(types.int64), codegen


@numba.njit(cache=True, nogil=True)
def _two_product(x, y):
    """(x·y rounded, its exact error) by Veltkamp-Dekker splitting (no overflow here: |x|, |y| < 1)."""
    p = x * y
    c = 134217729.0 * x
    xh = c - (c - x)
    xl = x - xh
    c = 134217729.0 * y
    yh = c - (c - y)
    yl = y - yh
    return p, ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


@numba.njit(cache=True, nogil=True)
def vector_norm(x):
    """‖x‖₂ exactly as CPython's ``math.hypot(*x)`` computes it (its ``vector_norm``: scaling by a
    power of two, error-free squares, compensated sum, one Newton correction of the square root),
    so the compiled rewards equal ``ReachEnv``'s bit for bit; libm's ``hypot`` differs in the last
    bit for about 1 input in 200."""
    n = x.shape[0]
    top = 0.0
    for i in range(n):
        a = abs(x[i])
        if math.isnan(a):
            for j in range(n):
                if math.isinf(x[j]):
                    return math.inf
            return math.nan
        top = max(top, a)
    if math.isinf(top):
        return math.inf
    if top == 0.0 or n <= 1:
        return top
    exponent = math.frexp(top)[1]
    if exponent < -1023:  # subnormal: scale up first, as CPython does
        y = np.empty(n)
        for i in range(n):
            y[i] = x[i] / 2.2250738585072014e-308
        return 2.2250738585072014e-308 * vector_norm(y)
    scale = math.ldexp(1.0, -exponent)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for i in range(n):
        v = x[i] * scale
        hi, lo = _two_product(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale


@numba.njit(cache=True, nogil=True)
def pairwise_sum(x):
    """Σx in NumPy's order (``np.sum`` of a contiguous float64 array: pairwise, 8 accumulators),
    so the ``"evaluation"`` reward equals ``-ReachEnv``'s ``reward.sum()`` bit for bit."""
    n = x.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += x[i]
        return 0.0 + res
    if n <= 128:
        r = np.empty(8)
        for j in range(8):
            r[j] = x[j]
        i = 8
        while i < n - n % 8:
            for j in range(8):
                r[j] += x[i + j]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += x[i]
            i += 1
        return 0.0 + res
    half = n // 2
    half -= half % 8
    return pairwise_sum(x[:half]) + pairwise_sum(x[half:])


@numba.njit(cache=True, nogil=True)
def hand_distance(l1, l2, a1, a2, b1, b2):
    """‖h(a) − h(b)‖ in m for postures a, b (rad): ``ptl_mj.suite.kinematics.TwoLink.distance``, compiled."""
    dx = l1 * (math.sin(a1) - math.sin(b1)) + l2 * (math.sin(a1 + a2) - math.sin(b1 + b2))
    dz = l1 * (math.cos(b1) - math.cos(a1)) + l2 * (math.cos(b1 + b2) - math.cos(a1 + a2))
    d = np.empty(2)
    d[0], d[1] = dx, dz
    return vector_norm(d)


@numba.njit(cache=True, nogil=True)
def _step_env(i, b):
    """One ``ReachEnv.step`` of arm i of the :data:`Batch` ``b``: its actions mapped and recorded,
    :func:`ptl_mj.suite.step.arm_step` on its arrays (address row ``b.table[i]``), then
    ``ReachEnv``'s reward and errors."""
    sz, row = b.sizes, b.table[i]
    nj, nm = b.qadr.shape[0], b.muscles.ids.shape[0]
    steps = sz.steps
    arm = Arm(b.step1, b.step2, row.model, row.data, carray(_f64(row.qpos), (sz.nq,)),
              carray(_f64(row.qvel), (sz.nv,)), carray(_f64(row.ctrl), (sz.nu,)), carray(_f64(row.act), (sz.na,)),
              carray(_f64(row.length), (sz.nu,)), carray(_f64(row.userdata), (sz.nuserdata,)),
              carray(_i32(row.warning), (sz.nwarning * sz.wstride,))[::sz.wstride], b.qadr, b.dadr,
              carray(_f64(row.ten_J), (sz.nJten,)))
    ep = Episode(carray(_f64(row.target), (steps + 1, nj)), carray(_f64(row.target_velocity), (steps + 1, nj)),
                 carray(_f64(row.theta), (steps + 1, nj)), carray(_f64(row.theta_dot), (steps + 1, nj)),
                 carray(_f64(row.band_low), (steps + 1, nj)), carray(_f64(row.band_high), (steps + 1, nj)),
                 carray(_f64(row.sensor), (steps + 1 if row.sensor != 0 else 0, 2 * nj)),
                 carray(_f64(row.execution), (steps if row.execution != 0 else 0, nm)))
    recorded = carray(_f64(row.actions), (steps, nm))
    t = b.t[i]
    u = b.mapped[i]
    for k in range(nm):  # ReachEnv.step: map, record (then the step clips)
        a = b.actions[i, k]
        if b.settings.symmetric:
            a = (a + 1.0) * 0.5
        recorded[t, k] = a
        u[k] = a
    out = arm_step.Buffers(b.force[i], b.applied[i], b.evaluation[i], b.obs[i], b.errors[i], b.directions[i])
    status = arm_step.arm_step(arm, b.muscles, ep, b.scoring, b.layout, t, u, out)
    t += 1
    b.t[i] = t
    if status != OK:
        b.status[i] = status
        return
    # ReachEnv's reward and errors
    diff = np.empty(nj)
    for j in range(nj):
        diff[j] = ep.target[t, j] - ep.theta[t, j]
    b.tracking[i] = vector_norm(diff)
    st = b.settings
    if st.two_link:
        b.hand[i] = hand_distance(st.upper, st.fore, ep.target[t, 0], ep.target[t, 1], ep.theta[t, 0],
                                  ep.theta[t, 1])
    else:  # another model's hand: ReachVectorEnv._hands computes it after the kernel
        b.hand[i] = 0.0
    if st.reward == 0:
        b.reward[i] = -b.tracking[i]
    elif st.reward == 1:
        b.reward[i] = -b.hand[i]
    else:
        e = b.evaluation[i]
        b.reward[i] = -pairwise_sum(e.reshape(e.size))
    b.truncated[i] = t == steps


@intrinsic
def _fetch_add(typingctx, address, value):
    """Atomically add ``value`` to the int64 at ``address``; returns the value before."""
    def codegen(context, builder, signature, args):
        ptr = builder.inttoptr(args[0], ir.PointerType(ir.IntType(64)))
        return builder.atomic_rmw("add", ptr, args[1], "seq_cst")

    return types.int64(types.int64, types.int64), codegen


@intrinsic
def _load(typingctx, address):
    """Atomically load the int64 at ``address``."""
    def codegen(context, builder, signature, args):
        ptr = builder.inttoptr(args[0], ir.PointerType(ir.IntType(64)))
        return builder.load_atomic(ptr, "seq_cst", 8)

    return types.int64(types.int64), codegen


@intrinsic
def _store(typingctx, address, value):
    """Atomically store ``value`` into the int64 at ``address``."""
    def codegen(context, builder, signature, args):
        ptr = builder.inttoptr(args[0], ir.PointerType(ir.IntType(64)))
        builder.store_atomic(args[1], ptr, "seq_cst", 8)
        return context.get_dummy_value()

    return types.void(types.int64, types.int64), codegen


@intrinsic
def _call_int(typingctx, fn):
    """Call ``int fn(void)`` given its integer address (``sched_yield``)."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [])

    return types.int32(types.int64), codegen


# the batch's counters, int64 words of its ``_control`` array: arms done, episodes ended, steps
# begun, the helpers' stop flag, then for each thread's block b the next arm of it to claim
# (blocks: arms bounds[b]..bounds[b+1]-1)
_DONE, _ENDED, _STEP, _STOP, _NEXT = 0, 1, 2, 3, 4
HELPER_POLLS = 2000  # polls (each yielding the core) a helper waits for the next step before it sleeps


@numba.njit(cache=True, nogil=True)
def _begin(control, bounds):
    """Open a new step: no arm done, no episode ended, every block's first arm claimable, then
    the step counter the waiting helpers poll."""
    base = control.ctypes.data
    _store(base + 8 * _DONE, 0)
    _store(base + 8 * _ENDED, 0)
    for b in range(bounds.shape[0] - 1):
        _store(base + 8 * (_NEXT + b), bounds[b])
    _fetch_add(base + 8 * _STEP, 1)


@numba.njit(cache=True, nogil=True)
def _borrowed(b):
    """The :data:`Batch` ``b`` with views that hold no references (:func:`ptl_mj.suite.step.borrowed`):
    no reference counting per arm-step; the env keeps the arrays."""
    v = arm_step.borrowed
    return Batch(b.yield_fn, v(b.active), b.table, b.sizes, b.settings, arm_step.borrowed_muscles(b.muscles),
                 arm_step.borrowed_scoring(b.scoring), arm_step.borrowed_layout(b.layout), b.step1, b.step2,
                 v(b.qadr), v(b.dadr), v(b.actions), v(b.mapped), v(b.applied), v(b.errors), v(b.t), v(b.force),
                 v(b.obs), v(b.reward), v(b.truncated), v(b.tracking), v(b.hand), v(b.evaluation), v(b.status),
                 v(b.directions))


@numba.njit(cache=True, nogil=True)
def _work(control, bounds, block, lead, batch):
    """Step the arms of this thread's ``block``, claimed one at a time (atomic counters), then
    those left in the other blocks; the lead (the caller of ``step``) then waits for the arms
    other threads still hold and returns how many episodes ended. Each arm stays with its
    thread's core (its data in that core's cache) as long as the threads keep up; a thread the
    OS has not scheduled yet finds its arms taken by the others and returns at once, so it
    never holds a step up."""
    base = control.ctypes.data
    blocks = bounds.shape[0] - 1
    n = bounds[blocks]
    batch = _borrowed(batch)
    status, truncated, reward = batch.status, batch.truncated, batch.reward
    for k in range(blocks):
        b = (block + k) % blocks
        end = bounds[b + 1]
        while True:
            i = _fetch_add(base + 8 * (_NEXT + b), 1)
            if i >= end:
                break
            if batch.active[i]:
                repeat = batch.settings.repeat
                total = 0.0
                for _ in range(repeat):  # action_repeat: the same action, the rewards summed from 0.0
                    _step_env(i, batch)
                    if status[i] != OK:
                        break
                    total += reward[i]
                    if truncated[i]:
                        break
                if repeat > 1:
                    reward[i] = total
                if truncated[i] or status[i] != OK:
                    _fetch_add(base + 8 * _ENDED, 1)
            _fetch_add(base + 8 * _DONE, 1)
    if not lead:
        return 0
    spins = 0
    while _load(base + 8 * _DONE) < n:  # at most one arm per other thread is still being stepped
        spins += 1
        if spins > 64 and batch.yield_fn != 0:
            _call_int(batch.yield_fn)
    return _load(base + 8 * _ENDED)


@numba.njit(cache=True, nogil=True)
def _serve(control, bounds, block, seen, polls, batch):
    """A helper thread's steps, without the GIL: wait for a step after step number ``seen``
    (polling the step counter, yielding the core between polls), take its share of it
    (:func:`_work`), and again. Returns the last step it joined once ``polls`` polls found no new
    one (its thread then sleeps until woken), or -1 when the batch stops. So steps that come back
    to back find their helpers awake: waking a sleeping thread costs tens of microseconds, more on
    a virtual machine whose idle CPU has halted."""
    base = control.ctypes.data
    yield_fn = batch.yield_fn
    while True:
        waited = 0
        while _load(base + 8 * _STEP) == seen:
            if _load(base + 8 * _STOP) != 0:
                return -1
            waited += 1
            if waited > polls:
                return seen
            if yield_fn != 0:
                _call_int(yield_fn)
        seen = _load(base + 8 * _STEP)
        _work(control, bounds, block, False, batch)


class _Helpers:
    """``count`` daemon threads (blocks 1..count) that join each step of a batch (see
    :func:`_work`): each polls for the next step for a while (:func:`_serve`), then sleeps on
    its lock until :meth:`wake`."""

    def __init__(self, count: int, control, bounds, batch: Batch, polls: int):
        self._stop = False
        self._control = control
        self._go = [threading.Lock() for _ in range(count)]  # held while its thread is to sleep
        for go in self._go:
            go.acquire()
        self._threads = [threading.Thread(target=self._loop, args=(go, (control, bounds, k + 1), polls, batch),
                                          name=f"ptl_mj-vec-{k + 1}", daemon=True) for k, go in enumerate(self._go)]
        for thread in self._threads:
            thread.start()

    def _loop(self, go, where, polls, batch) -> None:
        seen = 0
        while True:
            # hold the lock again, then look once more: a step begun after this look is followed
            # by a wake() that finds the lock held, so no wake-up is lost
            go.acquire(blocking=False)
            if self._control[_STEP] == seen and not self._stop:
                go.acquire()
            if self._stop:
                return
            seen = _serve(*where, seen, polls, batch)
            if seen < 0:
                return

    def wake(self) -> None:
        """Release each sleeping thread (a polling one sees the step counter move first)."""
        for go in self._go:
            if go.locked():
                go.release()

    def stop(self) -> None:
        self._stop = True
        self._control[_STOP] = 1
        self.wake()
        for thread in self._threads:
            thread.join()


def _sched_yield_address() -> int:
    try:
        return ctypes.cast(ctypes.CDLL(None).sched_yield, ctypes.c_void_p).value
    except (OSError, AttributeError):  # no sched_yield: spin
        return 0


def _share_model(env: ReachEnv, owner) -> None:
    """Give ``env`` a fresh ``MjData`` on ``owner``'s ``MjModel`` (the same compiled file): the
    batch's working set then holds one model, not one per arm (with 256 arms, a model per arm
    costs about as much again as the step itself in cache misses). Nothing of the model changes
    while stepping, and ``ReachEnv.reset`` sets every state the episode depends on."""
    env.use_physics(owner.copy(share_model=True))


def available_cores() -> int:
    """Cores this process may run on (``os.sched_getaffinity``; ``os.cpu_count()`` without it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _positive_int(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


ARMS_PER_THREAD = 4  # the default num_threads: the cores, at most one thread per this many arms


def _check_threads(num_threads, num_envs) -> int:
    cores = available_cores()
    if num_threads is None:  # with fewer arms a second thread gains little and keeps a core polling
        return max(1, min(cores, num_envs // ARMS_PER_THREAD))
    num_threads = _positive_int("num_threads", num_threads)
    if num_threads > num_envs:
        raise ValueError(f"num_threads={num_threads} is more than num_envs={num_envs}: each thread steps "
                         f"at least one arm; use num_threads <= {num_envs}")
    if num_threads > cores:
        raise ValueError(f"num_threads={num_threads} is more than the {cores} cores this process may use "
                         f"(os.sched_getaffinity): threads beyond the cores only take turns on them")
    return num_threads


def _autoreset_mode(value) -> AutoresetMode:
    """An ``AutoresetMode``, its value (``"NextStep"``) or its name in any case (``"next_step"``)."""
    if isinstance(value, AutoresetMode):
        return value
    for mode in AutoresetMode:
        if isinstance(value, str) and value in (mode.value, mode.name, mode.name.lower()):
            return mode
    raise ValueError(f"autoreset_mode must be one of {', '.join(repr(m.name.lower()) for m in AutoresetMode)} "
                     f"(or an AutoresetMode), got {value!r}")


class ReachVectorEnv(VectorEnv):
    """``num_envs`` ``ReachEnv`` arms stepped together in compiled code; see the module doc.

    ``gymnasium.make_vec("ptl_mj/ReachStable-v0", num_envs=N, vectorization_mode="vector_entry_point",
    num_threads=None, autoreset_mode="next_step", **kwargs)``: every keyword of ``ReachEnv`` (reward,
    symmetric_actions, render_mode, …, and every task keyword) applies to each sub-env; ``random=s``
    (an int) gives sub-env i ``random=s + i``. ``num_threads`` (default: the cores available, at most
    one per :data:`ARMS_PER_THREAD` arms) threads step contiguous blocks of arms. ``action_repeat=k`` holds each action for
    k steps inside the kernel (fewer at the episode's end), the reward their sum and the rest the
    last step's: ``ptl_mj.baselines.train.ActionRepeat`` over each arm, bit for bit. ``envs`` lists
    the sub-envs (read their ``d``, ``task``; call ``set_phase``), kept in step with the batch when
    read through :meth:`call`, :meth:`get_attr` and :meth:`set_attr`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "reach_stable", *, num_threads: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 action_repeat: int = 1, **kwargs: Any):
        self.num_envs = _positive_int("num_envs", num_envs)
        self.action_repeat = _positive_int("action_repeat", action_repeat)
        self.num_threads = _check_threads(num_threads, self.num_envs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode)
        self.render_mode = render_mode
        random = kwargs.pop("random", None)
        if random is not None and not (isinstance(random, (int, np.integer)) and not isinstance(random, bool)):
            if self.num_envs > 1:
                raise ValueError(f"random must be an int seed (sub-env i gets seed + i) or None for "
                                 f"num_envs > 1, got {random!r}")
        self.envs: list[ReachEnv] = []
        self._helpers = None
        try:
            for i in range(self.num_envs):
                seed = random + i if isinstance(random, (int, np.integer)) and not isinstance(random, bool) else random
                self.envs.append(ReachEnv(task, render_mode=render_mode, random=seed, **kwargs))
            first = self.envs[0]
            for env in self.envs[1:]:
                _share_model(env, first.physics)
            self.single_observation_space = first.observation_space
            self.single_action_space = first.action_space
            self.observation_space = batch_space(self.single_observation_space, self.num_envs)
            self.action_space = batch_space(self.single_action_space, self.num_envs)
            self._setup(first)
        except BaseException:
            for env in self.envs:
                env.close()
            raise
        self.closed = False

    # -- construction
    def _setup(self, first: ReachEnv) -> None:
        physics = first.physics
        m, d = physics.model.ptr, physics.data.ptr
        ids = physics.model_ids  # the muscles (actuator order of the actions) and the coordinates
        self._steps = first.task.steps
        nm = len(ids.muscles)
        if self.single_action_space.shape != (nm,):
            raise RuntimeError(f"the sub-env's action space {self.single_action_space.shape} is not one "
                               f"excitation per muscle ({nm})")
        # θ_j as Physics.joint_angles sums them, in order: the joints of each coordinate (the paper
        # arm: the shoulder alone, the elbow's two halves)
        self._qadr, self._dadr = arm_step.coordinate_addresses(physics)
        nj = self._qadr.shape[0]
        if first.task.start.shape != (nj,):
            raise RuntimeError("the arm's joint angles do not match the task's")
        step1, step2 = arm_step.mj_step_addresses()
        warnings = d.warning.number
        two_link = first.link_lengths is not None  # the paper arm: its hand distance in the kernel
        self._hands_in_python = not two_link
        if not two_link and first.reward_name == "hand" and self.action_repeat > 1:
            raise ValueError("reward='hand' with action_repeat > 1 needs a two-link arm (the paper arm's): "
                             "this model's hand is computed outside the compiled step")
        self._sizes = Sizes(self._steps, m.nq, m.nv, m.nu, m.na, m.nuserdata, warnings.shape[0],
                            warnings.strides[0] // warnings.itemsize, physics.data.ptr.ten_J.shape[0])
        self._settings = Settings(bool(first.symmetric_actions), REWARDS.index(first.reward_name),
                                  self.action_repeat, two_link, *(first.link_lengths if two_link else (0.0, 0.0)))
        self._muscles = arm_step.muscles_record(physics)
        self._scoring = arm_step.scoring_record(first.task, forces=True)  # the observation holds them
        for env in self.envs[1:]:  # one file, one task: the arrays the kernel shares must agree
            other = arm_step.muscles_record(env.physics)
            if not all(np.array_equal(x, y) for x, y in zip(self._muscles, other)):
                raise RuntimeError("sub-envs compiled different muscle models")
        self._slices = first.observation_slices
        self._layout = arm_step.observation_layout({key: s.stop - s.start for key, s in self._slices.items()})
        n, nobs = self.num_envs, self.single_observation_space.shape[0]
        self._table = np.zeros(n, dtype=ADDRESSES)
        self._refs: list[tuple] = [()] * n  # the arrays whose addresses the table holds, kept alive
        self._t = np.zeros(n, dtype=np.int64)
        self._force = np.zeros((n, m.nu))
        self._obs = np.zeros((n, nobs))
        self._reward = np.zeros(n)
        self._truncated = np.zeros(n, dtype=bool)
        self._tracking, self._hand = np.zeros(n), np.zeros(n)
        self._evaluation = np.zeros((n, nm, 2))
        self._status = np.zeros(n, dtype=np.int64)
        self._d = np.array([env.d for env in self.envs], dtype=np.int64)
        self._everyone = np.ones(n, dtype=bool)  # (never written)
        self._every = self._everyone.view()
        self._every.flags.writeable = False
        self._all_active = False
        self.last_final_infos: dict[int, dict] = {}  # SAME_STEP: sub-env → its info at its last step
        self._all_started = self._any_done = False
        self._started = np.zeros(n, dtype=bool)  # reset at least once
        self._done = np.zeros(n, dtype=bool)  # episode over: needs a reset before the next step
        self._u = np.zeros((n, nm))
        self._active = np.zeros(n, dtype=bool)
        self._bounds = np.array([b * n // self.num_threads for b in range(self.num_threads + 1)], dtype=np.int64)
        self._control = np.zeros(_NEXT + self.num_threads, dtype=np.int64)
        self._control[_NEXT:] = self._bounds[1:]  # nothing to claim until a step begins
        self._batch = Batch(_sched_yield_address(), self._active, self._table, self._sizes, self._settings,
                            self._muscles, self._scoring, self._layout, step1, step2, self._qadr, self._dadr, self._u,
                            np.zeros((n, nm)), np.zeros((n, nm)), np.zeros((n, 2, nj)), self._t, self._force,
                            self._obs, self._reward,
                            self._truncated, self._tracking, self._hand, self._evaluation, self._status,
                            np.zeros((n, nm, nj)))
        self._helpers = None
        if self.num_threads > 1:
            self._helpers = _Helpers(self.num_threads - 1, self._control, self._bounds, self._batch, HELPER_POLLS)
            weakref.finalize(self, self._helpers.stop)
        self._synced = True

    def _bind(self, i: int) -> None:
        """Point row i of the address table at sub-env i's current episode (after its reset)."""
        env = self.envs[i]
        m, d = env.physics.model.ptr, env.physics.data.ptr
        ep = env.task.episode
        arrays = (d.qpos, d.qvel, d.ctrl, d.act, d.actuator_length, d.userdata, ep.target, ep.target_velocity,
                  ep.theta, ep.theta_dot, ep.band_low, ep.band_high, env.episode_actions)
        for a in arrays[6:]:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise RuntimeError("an episode array is not contiguous float64")
        row = self._table[i]
        row["model"], row["data"] = m._address, d._address
        for name, a in zip(("qpos", "qvel", "ctrl", "act", "length", "userdata", "target", "target_velocity", "theta",
                            "theta_dot", "band_low", "band_high", "actions"), arrays):
            row[name] = a.ctypes.data
        row["warning"] = d.warning.number.ctypes.data
        row["ten_J"] = d.ten_J.ctypes.data
        noise = []
        for name, a in (("sensor", ep.sensor), ("execution", ep.execution)):
            if a is None:
                row[name] = 0
            else:
                a = np.ascontiguousarray(a, dtype=np.float64)
                noise.append(a)
                row[name] = a.ctypes.data
        self._refs[i] = (env.physics, ep, env.episode_actions, *noise)
        self._force[i] = 0.0
        mus = self._muscles
        tendon_forces_at(mus.dyntype, mus.dynprm, mus.biasprm, mus.actadr, d.act, d.actuator_length,
                         self._force[i])
        self._t[i] = env.task.step_count
        self._d[i] = env.d

    # -- Gymnasium API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every sub-env (sub-env i with ``seed + i``, or ``seed[i]`` from a list), or only
        those of ``options["reset_mask"]``; returns the observations and the infos (``d``)."""
        self._require_open()
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: a list of seeds needs one per sub-env ({self.num_envs}), got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with "
                                 f"at least one True, got {mask!r}")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            infos = self._reset_one(int(i), infos, seed=seeds[i], options=options or None)
        return self._obs.copy(), infos

    def step(self, actions):
        """Step every arm (one compiled call); ``actions`` of shape (num_envs, muscles)."""
        self._require_open()
        if not self._all_started:
            if not self._started.all():
                raise RuntimeError(f"sub-env {np.flatnonzero(~self._started)[0]} has not been reset: call reset() "
                                   f"before step()")
            self._all_started = True
        autoreset = None
        if self._any_done:
            if self.autoreset_mode == AutoresetMode.DISABLED:
                raise RuntimeError(f"sub-env {np.flatnonzero(self._done)[0]}'s episode has ended: with autoreset_mode="
                                   f"'disabled' reset it (options={{'reset_mask': ...}}) before step()")
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                autoreset = self._done.copy()
        active = self._everyone if autoreset is None else ~autoreset
        self._check_actions(actions, active)
        infos: dict[str, Any] = {}
        if autoreset is not None:
            for i in np.flatnonzero(autoreset):
                infos = self._reset_one(int(i), infos)
            self._reward[autoreset] = 0.0
            self._truncated[autoreset] = False
        ended = self._run(active)
        self._synced = False
        if self._hands_in_python:
            self._hands(active)
        if not ended and autoreset is None:  # the common step: no episode begins or ends
            self._any_done = False
            every = self._every  # the all-True masks: one read-only array
            infos = {"tracking_error": self._tracking.copy(), "_tracking_error": every,
                     "hand_error": self._hand.copy(), "_hand_error": every,
                     "evaluation": self._evaluation.copy(), "_evaluation": every, "d": self._d.copy(), "_d": every}
            return (self._obs.copy(), self._reward.copy(), np.zeros(self.num_envs, dtype=bool),
                    self._truncated.copy(), infos)
        return self._step_ends(active, infos)

    def _step_ends(self, active, infos):
        """The rest of a step in which episodes end or begin (in Python, once per arm per episode)."""
        faulted = self._status != OK
        terminated = faulted.copy()
        self._truncated &= ~faulted
        self._reward[faulted] = 0.0
        finished = terminated | self._truncated
        self._done[:] = finished
        self._any_done = bool(finished.any())
        stepped = active & ~faulted
        extra = {int(i): self._finish(int(i)) for i in np.flatnonzero(finished)}
        self._status[faulted] = OK
        if self.autoreset_mode == AutoresetMode.SAME_STEP and self._any_done:
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_infos: dict[str, Any] = {}
            self.last_final_infos = {}
            for i, more in extra.items():
                final_obs[i] = self._obs[i].copy()
                self.last_final_infos[i] = self._env_info(i, more)
                final_infos = self._add_info(final_infos, self.last_final_infos[i], i)
            for i in extra:
                infos = self._reset_one(i, infos)
            self._any_done = False
            stepped &= ~finished
            infos["final_obs"], infos["_final_obs"] = final_obs, finished.copy()
            infos["final_info"], infos["_final_info"] = final_infos, finished.copy()
        if stepped.any():
            for key, value in (("tracking_error", self._tracking), ("hand_error", self._hand),
                               ("evaluation", self._evaluation)):
                array = value.copy()
                array[~stepped] = 0.0
                infos[key], infos["_" + key] = array, stepped.copy()
        infos["d"], infos["_d"] = self._d.copy(), self._everyone.copy()  # every sub-env has a phase
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            for i, more in extra.items():
                infos = self._add_info(infos, more, i)
        return self._obs.copy(), self._reward.copy(), terminated, self._truncated.copy(), infos

    def render(self):
        """Each sub-env's picture (a tuple of H × W × 3 uint8), with ``render_mode="rgb_array"``."""
        self._require_open()
        self._sync_to_envs()
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs) -> None:
        helpers = getattr(self, "_helpers", None)
        if helpers is not None:
            helpers.stop()
            self._helpers = None
        for env in getattr(self, "envs", ()):
            env.close()

    # -- the sub-envs
    def call(self, name: str, *args, **kwargs) -> tuple:
        """``getattr(sub_env, name)(*args, **kwargs)`` for every sub-env (a tuple of the results;
        for an attribute that is not callable, its value), e.g. ``call("set_phase", 100)``."""
        return tuple(self.call_at(range(self.num_envs), name, *args, **kwargs))

    def get_attr(self, name: str) -> tuple:
        """Sub-env attribute ``name`` of every sub-env, as a tuple."""
        return tuple(self.get_attr_at(range(self.num_envs), name))

    def set_attr(self, name: str, values) -> None:
        """Set attribute ``name`` of every sub-env: ``values`` a list with one per sub-env, or one value for all."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"values: needs one per sub-env ({self.num_envs}), got {len(values)}")
        self.set_attr_at(range(self.num_envs), name, values)

    def call_at(self, indices, name: str, *args, **kwargs) -> list:
        """:meth:`call` on the sub-envs ``indices`` only."""
        envs = self._targets(indices)
        self._sync_to_envs()
        try:
            results = []
            for env in envs:
                value = getattr(env, name)
                results.append(value(*args, **kwargs) if callable(value) else value)
            return results
        finally:
            self._sync_from_envs()

    def get_attr_at(self, indices, name: str) -> list:
        """:meth:`get_attr` of the sub-envs ``indices`` only."""
        envs = self._targets(indices)
        self._sync_to_envs()
        return [getattr(env, name) for env in envs]

    def set_attr_at(self, indices, name: str, values) -> None:
        """:meth:`set_attr` on the sub-envs ``indices`` only, one value each."""
        envs = self._targets(indices)
        self._sync_to_envs()
        try:
            for env, value in zip(envs, values, strict=True):
                setattr(env, name, value)
        finally:
            self._sync_from_envs()

    def _targets(self, indices) -> list[ReachEnv]:
        self._require_open()
        out = []
        for i in indices:
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
                raise IndexError(f"sub-env index {i!r} out of range(0, {self.num_envs})")
            out.append(self.envs[int(i)])
        return out

    @property
    def d(self) -> np.ndarray:
        """Each sub-env's phase d (its curriculum, eq. 16-17)."""
        return self._d.copy()

    # -- internals
    def _require_open(self) -> None:
        if self.closed:
            raise RuntimeError("this vector env is closed")

    def _check_actions(self, actions, active) -> None:
        """Check ``actions`` and copy them into the buffer the threads read (float64, exactly)."""
        a = np.asarray(actions)
        if a.shape != self._u.shape:
            raise ValueError(f"actions must have shape {self._u.shape} (one row of {self._u.shape[1]} excitations "
                             f"per arm), got {a.shape}")
        if a.dtype.kind not in "biuf":
            raise ValueError(f"actions must be real excitations, got {a.dtype} values")
        np.copyto(self._u, a)
        if np.isnan(self._u).any():
            bad = np.isnan(self._u).any(axis=1) & active
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                more = f" (and {int(bad.sum()) - 1} other rows)" if bad.sum() > 1 else ""
                raise ValueError(f"actions row {row} (sub-env {row}) contains NaN{more}: {a[row].tolist()}")

    def _run(self, active) -> int:
        """Step the active arms (their actions in ``_u``); returns how many episodes ended
        (truncated or faulted). The threads read the step's inputs from buffers that outlive it."""
        if active is not self._everyone or not self._all_active:
            np.copyto(self._active, active)
            self._all_active = active is self._everyone
        with SIMULATION_LOCK.shared(), timers_off():
            _begin(self._control, self._bounds)
            if self._helpers is not None:
                self._helpers.wake()
            return _work(self._control, self._bounds, 0, True, self._batch)

    def _hands(self, active) -> None:
        """The hand error (and the "hand" reward) of a model without the paper arm's two-link formula,
        as ``ReachEnv.step`` computes it: in Python, per arm (the rest of the step stays compiled)."""
        hand_reward = self.envs[0].reward_name == "hand"
        for i in np.flatnonzero(active & (self._status == OK)):
            env = self.envs[i]
            t, ep = int(self._t[i]), env.task.episode
            self._hand[i] = float(np.linalg.norm(env.physics.hand_at(ep.target[t]) - env.physics.hand_at(ep.theta[t])))
            if hand_reward:
                self._reward[i] = -self._hand[i]

    def _reset_one(self, i: int, infos: dict, seed=None, options=None) -> dict:
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=options)
        self._obs[i] = obs
        self._bind(i)
        self._started[i] = True
        self._done[i] = False
        self._any_done = bool(self._done.any())
        return self._add_info(infos, info, i)

    def _finish(self, i: int) -> dict:
        """Sub-env i's episode is over: the info it adds beside the per-step keys (its metrics at
        the end of an episode, as ``ReachEnv.step`` builds them; its fault)."""
        env = self.envs[i]
        status = int(self._status[i])
        if status != OK:
            message = FAULTS[status]
            if status == MUSCLE_ERROR:
                physics = env.physics
                try:
                    actuation.raise_if_invalid(physics.model.ptr, physics.data.ptr)
                except actuation.MuscleStateError as err:
                    message = str(err)
            else:
                message = {NOT_FINITE: "the joint angles turned non-finite",
                           MUJOCO_WARNING: "MuJoCo raised a warning (e.g. unstable accelerations)"}[status]
            env.end_batch_episode(completed=False)
            return {"fault": FAULTS[status], "fault_message": message}
        metrics = env.end_batch_episode()  # metrics, d ← eq. 16-17
        self._d[i] = metrics["next_d"]
        return {"episode_metrics": metrics}

    def _env_info(self, i: int, extra: dict) -> dict:
        """Sub-env i's info of this step as ``ReachEnv.step`` returns it."""
        if "fault" in extra:
            return dict(extra)
        info = {"tracking_error": float(self._tracking[i]), "hand_error": float(self._hand[i]),
                "evaluation": self._evaluation[i].copy(), "d": int(self._d[i])}
        info.update(extra)
        return info

    def _sync_to_envs(self) -> None:
        """Bring the sub-envs' own bookkeeping up to the batch's (before Python code reads them)."""
        if self._synced:
            return
        for i, env in enumerate(self.envs):
            if not self._started[i]:
                continue
            env.sync_from_batch(int(self._t[i]), self._obs[i], bool(self._done[i]))
        self._synced = True

    def _sync_from_envs(self) -> None:
        """Re-read what Python code may have changed in the sub-envs (a reset, a step, the phase d)."""
        for i, env in enumerate(self.envs):
            self._d[i] = env.d
            if env.needs_reset and not self._started[i]:
                continue
            if (not self._started[i] or env.task.episode.theta.ctypes.data != self._table["theta"][i]
                    or env.task.step_count != self._t[i]):
                self._bind(i)
                self._started[i] = True
                self._done[i] = env.needs_reset
        self._all_started = bool(self._started.all())
        self._any_done = bool(self._done.any())
