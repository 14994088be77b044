"""Thelen muscles inside MuJoCo: the ``mjcb_act_dyn`` / ``mjcb_act_bias`` callbacks.

Each muscle is a ``general`` actuator on a tendon with ``dyntype="user"``, ``actdim="2"``
(``mjData.act = [a, lce]``), ``gaintype="fixed" gainprm="0"`` and ``biastype="user"``; its
parameters are the actuator's ``dynprm``/``biasprm`` (layout in :mod:`ptl_mj.physics.muscle`). The
callbacks are pure functions of ``(model, data, id)``: several models and datas in one process
never share state.

Integration scheme: MuJoCo's Euler integrator advances ``act`` by ``h·act_dot``. The dynamics
callback sets ``act_dot`` to the *step-averaged* derivative ``(x(t+h) − x(t))/h``, where
``x(t+h)`` comes from :func:`ptl_mj.physics.muscle.advance` (stiffness-adaptive RK4 with the tendon
length moving at its current velocity). So the stiff fiber ODE is integrated accurately while
MuJoCo integrates the rigid bodies; the tendon force applied over the step is ``F^T`` at its
start. Each muscle's dynamics callback computes its muscle; its tendon force waits in
``mjData.userdata[4 + id]`` for the bias callback, which MuJoCo calls after all dynamics
callbacks of the same evaluation.

``userdata[0:4]`` records the first invalid muscle state (``id + 1``, ``a``, ``lce``, ``lMT``):
a non-finite value, or a fiber length outside (0, 10·lopt]. That muscle then gets zero force
and rates so MuJoCo stays finite, and :meth:`ptl_mj.physics.arm.Physics.step` raises
:class:`MuscleStateError`.

Speed: the callbacks are Numba ``cfunc``s that read the raw structs at offsets found by
:mod:`ptl_mj.physics.cstruct`, so a step costs no Python calls. Where those offsets cannot be
established, Python callbacks calling the same compiled kernel are used instead
(``backend()`` says which); both give bit-identical results (tested).
"""

from __future__ import annotations

import math

import mujoco
import numba
from numba import carray, types

from ptl_mj.physics import cstruct
from ptl_mj.physics.muscle import advance, rates

USER = int(mujoco.mjtDyn.mjDYN_USER)
ERROR_SLOTS = 4  # userdata[0:4]; tendon forces follow at userdata[4 + id]


class MuscleStateError(FloatingPointError):
    """A muscle state turned NaN or diverged."""


@numba.njit(cache=True)
def _actuate(i, dynprm, biasprm, actadr, act, length, velocity, ctrl, act_dot, userdata, h):
    j = actadr[i]
    a, lce, lmt, v = act[j], act[j + 1], length[i], velocity[i]
    pd, pb = dynprm[i], biasprm[i]
    ok = valid_state(pd[1], a, lce, lmt) and math.isfinite(v) and math.isfinite(ctrl[i])
    if ok:
        a1, lce1, force = advance(pd, pb, a, lce, ctrl[i], h, lmt, v, 0.0)
        ok = math.isfinite(a1) and math.isfinite(lce1) and math.isfinite(force)
    if ok:
        act_dot[j] = (a1 - a) / h
        act_dot[j + 1] = (lce1 - lce) / h
        userdata[ERROR_SLOTS + i] = force
    else:
        act_dot[j] = 0.0
        act_dot[j + 1] = 0.0
        userdata[ERROR_SLOTS + i] = 0.0
        if userdata[0] == 0.0:
            userdata[0] = i + 1
            userdata[1] = a
            userdata[2] = lce
            userdata[3] = lmt


@numba.njit(cache=True)
def valid_state(lopt, a, lce, lmt) -> bool:
    """The state a muscle can be advanced from: finite, fiber length in (0, 10·lopt]."""
    return math.isfinite(a) and math.isfinite(lmt) and 0.0 < lce <= 10.0 * lopt


@numba.njit(cache=True)
def first_invalid(dyntype, dynprm, actadr, act, length):
    """The first user actuator whose state is not :func:`valid_state`, or -1."""
    for i in range(dyntype.shape[0]):
        j = actadr[i]
        if dyntype[i] == USER and not valid_state(dynprm[i, 1], act[j], act[j + 1], length[i]):
            return i
    return -1


@numba.njit(cache=True)
def tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, out):
    """F^T of every user actuator at state (act, length); other entries are left alone."""
    for i in range(dyntype.shape[0]):
        if dyntype[i] == USER:
            j = actadr[i]
            out[i] = rates(dynprm[i], biasprm[i], act[j], act[j + 1], length[i], 0.0)[2]


# -- Python callbacks (fallback)
def _py_act_dyn(m, d, i):
    _actuate(i, m.actuator_dynprm, m.actuator_biasprm, m.actuator_actadr, d.act, d.actuator_length,
             d.actuator_velocity, d.ctrl, d.act_dot, d.userdata, m.opt.timestep)
    return 0.0


def _py_act_bias(m, d, i):
    return -d.userdata[ERROR_SLOTS + i]


# -- C callbacks
def _compile_cfuncs(off):
    f64p, i32p = cstruct.load_f64_ptr, cstruct.load_i32_ptr
    load_f64 = cstruct.load_f64
    o_dyn, o_bias, o_adr = off["m.actuator_dynprm"], off["m.actuator_biasprm"], off["m.actuator_actadr"]
    o_h = off["m.timestep"]
    o_act, o_dot, o_len = off["d.act"], off["d.act_dot"], off["d.actuator_length"]
    o_vel, o_ctrl, o_ud = off["d.actuator_velocity"], off["d.ctrl"], off["d.userdata"]
    sig = types.float64(types.voidptr, types.voidptr, types.int32)

    @numba.cfunc(sig)
    def act_dyn(m, d, i):
        n = i + 1  # arrays are only indexed up to actuator i (and act up to actadr[i] + 1)
        actadr = carray(i32p(m, o_adr), (n,))
        na = actadr[i] + 2
        _actuate(i, carray(f64p(m, o_dyn), (n, 10)), carray(f64p(m, o_bias), (n, 10)), actadr,
                 carray(f64p(d, o_act), (na,)), carray(f64p(d, o_len), (n,)), carray(f64p(d, o_vel), (n,)),
                 carray(f64p(d, o_ctrl), (n,)), carray(f64p(d, o_dot), (na,)),
                 carray(f64p(d, o_ud), (ERROR_SLOTS + n,)), load_f64(m, o_h))
        return 0.0

    @numba.cfunc(sig)
    def act_bias(m, d, i):
        return -carray(f64p(d, o_ud), (ERROR_SLOTS + i + 1,))[ERROR_SLOTS + i]

    return act_dyn, act_bias


_BACKEND = {}


def backend() -> str:
    """``"cfunc"`` (C-speed callbacks) or ``"python"`` (fallback)."""
    if not _BACKEND:
        off = cstruct.offsets()
        if off is None:
            _BACKEND.update(name="python", dyn=_py_act_dyn, bias=_py_act_bias)
        else:
            dyn, bias = _compile_cfuncs(off)
            _BACKEND.update(name="cfunc", dyn=dyn.ctypes, bias=bias.ctypes, keep=(dyn, bias))
    return _BACKEND["name"]


def install(python: bool = False) -> None:
    """Point MuJoCo's (process-global) actuator callbacks at the Thelen muscles.

    ``python=True`` forces the Python callbacks (for testing the two against each other).
    """
    if python:
        mujoco.set_mjcb_act_dyn(_py_act_dyn)
        mujoco.set_mjcb_act_bias(_py_act_bias)
        return
    backend()
    mujoco.set_mjcb_act_dyn(_BACKEND["dyn"])
    mujoco.set_mjcb_act_bias(_BACKEND["bias"])


def uninstall() -> None:
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_act_bias(None)


def check_model(model) -> None:
    """Raise ``ValueError`` unless the model's user actuators fit this scheme."""
    model = getattr(model, "ptr", model)
    users = [i for i in range(model.nu) if model.actuator_dyntype[i] == USER]
    if not users:
        return
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ValueError("Thelen muscles need <option integrator=\"Euler\"/>: act_dot is a step average")
    if model.nuserdata < model.nu + ERROR_SLOTS:
        raise ValueError(f"Thelen muscles need <size nuserdata=\"{model.nu + ERROR_SLOTS}\"/> or more, "
                         f"got {model.nuserdata}")
    for i in users:
        name = model.actuator(i).name
        if model.actuator_actnum[i] != 2:
            raise ValueError(f"muscle actuator {name!r} needs actdim=\"2\", got {model.actuator_actnum[i]}")
        if model.actuator_gaintype[i] != mujoco.mjtGain.mjGAIN_FIXED or model.actuator_gainprm[i, 0] != 0:
            raise ValueError(f"muscle actuator {name!r} needs gaintype=\"fixed\" gainprm=\"0\"")
        if model.actuator_biastype[i] != mujoco.mjtBias.mjBIAS_USER:
            raise ValueError(f"muscle actuator {name!r} needs biastype=\"user\"")
        if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_TENDON:
            raise ValueError(f"muscle actuator {name!r} must act on a tendon")


def clear_error(model, data) -> None:
    """Forget a recorded invalid state (after the state has been set anew)."""
    data.userdata[:ERROR_SLOTS] = 0.0


def _state_error(model, data, i, a, lce, lmt) -> MuscleStateError:
    return MuscleStateError(
        f"muscle {model.actuator(i).name!r} has an invalid state at t = {data.time:.4f} s: "
        f"activation {a:g}, fiber length {lce:g} m, musculotendon length {lmt:g} m "
        f"(non-finite, or fiber length outside (0, 10 x optimal])")


def raise_if_invalid(model, data, cause=None) -> None:
    """Raise :class:`MuscleStateError` (and clear the record) if a muscle state went bad."""
    if data.userdata[0] != 0.0:
        i = int(data.userdata[0]) - 1
        a, lce, lmt = data.userdata[1:ERROR_SLOTS]
        data.userdata[:ERROR_SLOTS] = 0.0
        raise _state_error(model, data, i, a, lce, lmt) from cause


def check_states(model, data) -> None:
    """Raise :class:`MuscleStateError` naming the first muscle whose current state is not valid."""
    i = first_invalid(model.actuator_dyntype, model.actuator_dynprm, model.actuator_actadr, data.act,
                      data.actuator_length)
    if i >= 0:
        j = model.actuator_actadr[i]
        raise _state_error(model, data, i, data.act[j], data.act[j + 1], data.actuator_length[i])
