"""Field offsets of MuJoCo's mjModel/mjData structs, found by probing, for C-speed callbacks.

The muscle callbacks run once per muscle per step, so Python call overhead would dominate
the step (``python -m ptl_mj.bench step --python-callbacks`` measures both; docs/performance.md). Numba ``cfunc`` callbacks receive raw
``mjModel*``/``mjData*`` pointers; this module finds where the fields they need sit inside
those structs by compiling a probe model with distinctive values and searching the struct
memory for them (every field must be found at the same place in two different probes). If
that fails for any field, :func:`offsets` returns ``None`` and :mod:`ptl_mj.physics.actuation` falls back to
Python callbacks.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.core.extending import intrinsic

_PROBE = """<mujoco><option timestep="{dt}"/><size nuserdata="{nud}"/>
<worldbody><body><joint name="j"/><geom size="0.1" mass="1"/></body>{extra}</worldbody>
<actuator>{acts}</actuator>{sensors}</mujoco>"""
# The second probe has parts the first lacks, so that zero-sized arrays (whose pointers
# coincide with their neighbours') differ between the two.
_EXTRA = '<body name="mocap" mocap="true"><geom size="0.1" contype="0" conaffinity="0"/></body>'
_SENSORS = '<sensor><jointpos joint="j"/></sensor>'

MODEL_PTRS = ("actuator_dynprm", "actuator_biasprm", "actuator_actadr")
DATA_PTRS = ("act", "act_dot", "actuator_length", "actuator_velocity", "ctrl", "userdata")


def _allocation_words(address: int) -> int:
    """8-byte words in the heap block at ``address`` (glibc ``malloc_usable_size``).

    Scanning stays inside the struct's own allocation: mjData (~160 kB) is mmap-ed, so reading
    past its end could touch unmapped memory. Without glibc this raises and the probe fails.
    """
    size = ctypes.CDLL(None).malloc_usable_size
    size.restype, size.argtypes = ctypes.c_size_t, [ctypes.c_void_p]
    return int(size(address)) // 8


def _probe(nu, na, nud, dt, extra):
    acts = "".join('<general joint="j" dyntype="integrator"/>' if k < na else '<general joint="j"/>'
                   for k in range(nu))
    xml = _PROBE.format(dt=dt, nud=nud, acts=acts, extra=_EXTRA if extra else "",
                        sensors=_SENSORS if extra else "")
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def _hits(base, value, ctype):
    words = np.ctypeslib.as_array((ctype * _allocation_words(base)).from_address(base))
    return {int(k) * ctypes.sizeof(ctype) for k in np.nonzero(words == value)[0]}


def _candidates(m, d):
    found = {}
    for name in MODEL_PTRS:
        found["m." + name] = _hits(m._address, getattr(m, name).ctypes.data, ctypes.c_uint64)
    found["m.timestep"] = _hits(m._address, m.opt.timestep, ctypes.c_double)
    for name in DATA_PTRS:
        found["d." + name] = _hits(d._address, getattr(d, name).ctypes.data, ctypes.c_uint64)
    return found


def offsets() -> dict | None:
    """Byte offsets of the fields the muscle callbacks use, or None if probing is ambiguous."""
    try:
        first = _candidates(*_probe(nu=7, na=3, nud=37, dt=0.00123456789012, extra=False))
        second = _candidates(*_probe(nu=11, na=5, nud=53, dt=0.00098765432109, extra=True))
    except Exception:  # noqa: BLE001 - any failure means: use the Python callbacks
        return None
    result = {}
    for key in first:
        a, b = _first_run(first[key]), _first_run(second[key])
        if a is None or a != b:
            return None
        result[key] = a
    return result


def _first_run(hits):
    """The field's offset among the hits: the end of the first run of adjacent words.

    Arrays are laid out in declaration order, so zero-sized arrays declared just before a field
    share its pointer (adjacent hits ending at the field). Later hits can be memory past the
    struct's end that happens to hold the same value, so only the first run counts.
    """
    if not hits:
        return None
    offset = min(hits)
    while offset + 8 in hits:
        offset += 8
    return offset


def _loader(elem_type, llvm_elem, pointer=True):
    @intrinsic
    def load(typingctx, base, offset):
        ret = types.CPointer(elem_type) if pointer else elem_type
        sig = ret(types.voidptr, types.int64)

        def codegen(context, builder, signature, args):
            addr = builder.add(builder.ptrtoint(args[0], ir.IntType(64)), args[1])
            target = ir.PointerType(llvm_elem) if pointer else llvm_elem
            return builder.load(builder.inttoptr(addr, ir.PointerType(target)))

        return sig, codegen

    return load


load_f64_ptr = _loader(types.float64, ir.DoubleType())
load_i32_ptr = _loader(types.int32, ir.IntType(32))
load_f64 = _loader(types.float64, ir.DoubleType(), pointer=False)
