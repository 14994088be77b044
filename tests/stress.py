"""Adversarial excitations for the muscle tests (``tests/test_stability.py``): seeded generators of
the inputs a learner explores, the starts the tasks and tools use, and a compiled episode loop.

Kinds of excitation (:data:`KINDS`), each a (T, N) array in [0, 1] from one seed:

- ``bang_bang``: every muscle 0 or 1, switched together every 5-200 ms;
- ``noise``: independent uniform excitations every step;
- ``dwell``: a random group of muscles fully on, the rest off, for 0.5 s, then another group;
- ``limp_then_full``: all off, then all fully on from a random moment.

Starts: the model's rest (``Physics.reset``), or a random posture inside the joint ranges, at rest,
with the muscles in equilibrium at a random activation per muscle (``equilibrate_muscles``).

:func:`run_episode` steps MuJoCo (``mj_step2`` + ``mj_step1``, as ``Physics.step``) in compiled code
and checks every step: no recorded muscle error, finite joint state, and each tendon force at most
the fiber's largest active force plus its passive force at its length,
F0·(max(Flen, f_v(1, ṽ_MT)) + f_pe(l̃)): Flen, or more where the musculotendon unit lengthens
fast, ṽ_MT = max(l̇_MT, 0)/(vmax·lopt), because Thelen's force–velocity curve continues linearly
past 0.95·Flen (as OpenSim's does; an active fiber stretched at 0.6 vmax, as bang-bang excitations
do to the paper arm's elbow flexor, carries 1.44 F0 in the exact solution).
"""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numba
import numpy as np

from ptl_mj.learn.episode import mj_step_addresses, timers_off
from ptl_mj.physics.actuation import ERROR_SLOTS, tendon_forces_at
from ptl_mj.physics.muscle import force_velocity, passive_force_length, pennation
from ptl_mj.suite.kinematics import call_model_data

KINDS = ("bang_bang", "noise", "dwell", "limp_then_full")
OK, MUSCLE_ERROR, NOT_FINITE, ABOVE_BOUND = 0, 1, 2, 3
STATUS = {OK: "ok", MUSCLE_ERROR: "muscle error", NOT_FINITE: "non-finite state", ABOVE_BOUND: "force above bound"}
BOUND_SLACK = 1e-9  # relative: rounding in the force bound


def excitations(kind: str, rng: np.random.Generator, muscles: int, steps: int) -> np.ndarray:
    """(steps, muscles) excitations of one kind (module docstring)."""
    u = np.zeros((steps, muscles))
    if kind == "bang_bang":
        t = 0
        while t < steps:
            hold = int(rng.integers(5, 201))
            u[t:t + hold] = rng.integers(0, 2, muscles)
            t += hold
    elif kind == "noise":
        u = rng.uniform(0.0, 1.0, (steps, muscles))
    elif kind == "dwell":
        for t in range(0, steps, 500):
            u[t:t + 500] = rng.random(muscles) < 0.5
    elif kind == "limp_then_full":
        u[int(rng.integers(1, steps)):] = 1.0
    else:
        raise ValueError(f"unknown excitation kind {kind!r}; one of {KINDS}")
    return u


def start(physics, rng: np.random.Generator, posture: bool) -> None:
    """Rest, or (``posture``) a random pose inside the ranges with the muscles in equilibrium at
    random activations."""
    if not posture:
        physics.reset()
        return
    lo, hi = physics.joint_range().T
    physics.set_joint_angles(rng.uniform(lo, hi))
    physics.data.ctrl[physics.model_ids.muscles] = rng.uniform(0.0, 1.0, physics.model_ids.muscles.size)
    physics.equilibrate_muscles()


@numba.njit(cache=True, nogil=True)
def _episode(step1, step2, mptr, dptr, ctrl, muscles, u, dyntype, dynprm, biasprm, actadr, act, length, velocity,
             userdata, qpos):
    force = np.zeros(dyntype.shape[0])
    worst = 0.0
    for t in range(u.shape[0]):
        for i in range(muscles.shape[0]):
            ctrl[muscles[i]] = u[t, i]
        call_model_data(step2, mptr, dptr)
        call_model_data(step1, mptr, dptr)
        if userdata[0] != 0.0:
            return MUSCLE_ERROR, t + 1, worst
        for k in range(qpos.shape[0]):
            if not np.isfinite(qpos[k]):
                return NOT_FINITE, t + 1, worst
        tendon_forces_at(dyntype, dynprm, biasprm, actadr, act, length, force)
        for i in range(muscles.shape[0]):
            m = muscles[i]
            pd, pb = dynprm[m], biasprm[m]
            lce = pennation(pd[1], pd[3], pb[7], act[actadr[m] + 1])[0]
            stretch = max(velocity[m], 0.0) / (pd[4] * pd[1])
            active = max(pb[5], force_velocity(1.0, stretch, pb[4], pb[5], pb[6]))
            bound = pd[0] * (active + passive_force_length(lce / pd[1], pb[3], pb[1]))
            ratio = force[m] / bound
            if not np.isfinite(force[m]):
                return NOT_FINITE, t + 1, worst
            worst = max(worst, ratio)
            if ratio > 1.0 + BOUND_SLACK:
                return ABOVE_BOUND, t + 1, worst
    return OK, u.shape[0], worst


@dataclasses.dataclass(frozen=True)
class Outcome:
    """One episode: ``status`` (:data:`STATUS`), the step it ended at, the largest F^T/bound seen."""

    status: int
    step: int
    worst: float

    def __str__(self) -> str:
        return f"{STATUS[self.status]} at step {self.step}, largest F/bound {self.worst:.3f}"


def run_controls(physics, u: np.ndarray) -> Outcome:
    """Step from the current state under the excitations ``u`` (T, N), checking every step."""
    ids = physics.model_ids.muscles
    m, d = physics.model.ptr, physics.data.ptr
    with timers_off():
        status, step, worst = _episode(*mj_step_addresses(), m._address, d._address, d.ctrl, ids.astype(np.int64),
                                       np.ascontiguousarray(u, dtype=float), m.actuator_dyntype, m.actuator_dynprm,
                                       m.actuator_biasprm, m.actuator_actadr, d.act, d.actuator_length,
                                       d.actuator_velocity, d.userdata[:ERROR_SLOTS], d.qpos)
    return Outcome(int(status), int(step), float(worst))


def run_episode(physics, kind: str, seed: int, posture: bool, steps: int = 2000) -> Outcome:
    """One seeded episode of ``kind`` from rest or a random posture (module docstring)."""
    rng = np.random.default_rng(seed)
    start(physics, rng, posture)
    return run_controls(physics, excitations(kind, rng, physics.model_ids.muscles.size, steps))


# --------------------------------------------------------------------------- stiffer small arms
SMALL_ARM = Path(__file__).parent / "data" / "one_joint_three_muscles.xml"


def stiff_small_arm(directory: Path, rng: np.random.Generator, physics_of) -> Path:
    """A stiffer variant of ``tests/data/one_joint_three_muscles.xml`` written into ``directory``: a 0.4 kg
    forearm, each muscle 1-2 kN with a tendon of 50-85 % of its shortest path and a fiber at 1.1-1.4
    optimal lengths at its longest (so that no tendon is slack anywhere in the range).
    ``physics_of(path)`` loads a model (to read the path lengths over the joint range)."""
    tree = ET.parse(SMALL_ARM)
    root = tree.getroot()
    inertial = root.find(".//body[@name='forearm']/inertial")
    inertial.set("mass", "0.4")
    inertial.set("diaginertia", "0.003 0.003 0.0001")
    base = directory / "small_arm_light.xml"
    tree.write(base)
    physics = physics_of(base)
    lo, hi = physics.joint_range()[0]
    lengths = []
    for q in np.linspace(lo, hi, 41):
        physics.set_joint_angles([q])
        lengths.append(physics.data.actuator_length[physics.model_ids.muscles].copy())
    physics.free()
    shortest, longest = np.min(lengths, axis=0), np.max(lengths, axis=0)
    for k, actuator in enumerate(root.find("actuator").iter("general")):
        dyn = actuator.get("dynprm").split()
        slack = rng.uniform(0.5, 0.85) * shortest[k]
        dyn[0] = f"{rng.uniform(1000.0, 2000.0):.1f}"
        dyn[1] = f"{(longest[k] - slack) / rng.uniform(1.1, 1.4):.5f}"
        dyn[2] = f"{slack:.5f}"
        actuator.set("dynprm", " ".join(dyn))
    path = directory / f"small_arm_stiff_{re.sub(r'[^0-9]', '', str(rng.integers(1 << 30)))}.xml"
    tree.write(path)
    return path
