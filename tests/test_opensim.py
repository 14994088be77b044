"""Our Thelen 2003 muscle against OpenSim 4.6's ``Thelen2003Muscle`` (reference: ``opensim_ref.py``).

Tolerances are hard and in units of the muscle's own max isometric force F0:

1. static equilibrium (``equilibrium`` vs ``opensim_equilibrium``): 0.5 % F0;
2. isometric twitch at lMT = L0 (``simulate`` vs ``run_opensim``): 1 % F0 at every 1 ms sample;
3. sinusoidal lMT (±2 cm, 1 Hz) at constant excitation: 1 % F0 at every sample;
4. the four muscles inside MuJoCo (``ptl_mj.physics.arm``) while the arm moves, each replayed in OpenSim
   with the recorded tendon length and excitation: 1 % F0 at every sample.

L0 = tendon_slack_length + optimal_fiber_length·cos(pennation_angle). Parameter sets: the arm's
four muscles (two pennated) and OpenSim's Arm26 BIClong.

OpenSim is required: CI installs ``opensim==4.6``. If it cannot be imported every test here FAILS
(it is never skipped). Run with ``-s`` to see the maximum errors, which are printed per test and
summarised at the end of the module.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from ptl_mj.physics.arm import MUSCLES, load_physics
from ptl_mj.physics.muscle import MuscleParams, equilibrium, params_from_model, simulate
import validation_record

pytestmark = pytest.mark.slow  # see tests/conftest.py

try:
    from opensim_ref import opensim_equilibrium, run_opensim
except ImportError as err:  # reported as a failure by every test, see _reference()
    _IMPORT_ERROR: ImportError | None = err
else:
    _IMPORT_ERROR = None

EQUILIBRIUM_TOL = 0.005  # of F0
DYNAMIC_TOL = 0.01  # of F0
DT = 1e-3

ARM26_BICLONG = MuscleParams(max_isometric_force=624.3, optimal_fiber_length=0.1157,
                             tendon_slack_length=0.2723, pennation_angle=0.0)
PARAM_SETS = (*MUSCLES, "arm26_BIClong")

ACTIVATIONS = (0.05, 0.2, 0.5, 1.0)
LENGTH_RATIOS = (0.85, 0.95, 1.0, 1.05, 1.15)

ARM_DURATION = 2.0
ARM_EXTRA_STEPS = 10  # recorded beyond ARM_DURATION, so every length the replay asks for is data


def _reference():
    """The OpenSim reference functions; a missing OpenSim fails the calling test."""
    if _IMPORT_ERROR is not None:
        pytest.fail(f"OpenSim 4.6 is required for these tests (pip install opensim==4.6): "
                    f"{_IMPORT_ERROR!r}", pytrace=False)
    return opensim_equilibrium, run_opensim


def _rest_length(p: MuscleParams) -> float:
    return p.tendon_slack_length + p.optimal_fiber_length * math.cos(p.pennation_angle)


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def report():
    """Max errors per test, printed (visible with ``-s``) when the module is done."""
    rows: dict[str, float] = {}
    yield rows
    validation_record.write("opensim_muscle", {"max_tendon_force_error_percent_F0": rows},
                            {"dynamic_percent_F0": 100 * DYNAMIC_TOL})
    if rows:
        width = max(map(len, rows))
        print("\n\nOpenSim comparison, max |tendon force error| in % F0:")
        for name, value in rows.items():
            print(f"  {name:<{width}}  {value:.2e}")


@pytest.fixture(scope="module")
def physics():
    return load_physics()


@pytest.fixture(scope="module")
def param_sets(physics) -> dict[str, MuscleParams]:
    arm = params_from_model(physics.model)
    assert len(arm) == len(MUSCLES) == 4
    sets = dict(zip(MUSCLES, arm))
    sets["arm26_BIClong"] = ARM26_BICLONG
    assert sum(p.pennation_angle > 0 for p in sets.values()) >= 1, "need a pennated muscle"
    return sets


def _compare(name, report, p, ours, ref, tol=DYNAMIC_TOL):
    """Assert |F_ours − F_OpenSim| <= tol·F0 at every sample; record and print the maxima."""
    f0 = p.max_isometric_force
    time = ref["time"]
    assert ours["tendon_force"].shape == ref["tendon_force"].shape == time.shape
    err = np.abs(ours["tendon_force"] - ref["tendon_force"]) / f0
    k = int(np.argmax(err))
    err_a = np.abs(ours["activation"] - ref["activation"])
    err_l = np.abs(ours["fiber_length"] - ref["fiber_length"]) / p.optimal_fiber_length
    report[name] = 100 * err[k]
    print(f"\n{name}: max |ΔF^T| = {100 * err[k]:.5f} % F0 at t = {time[k]:.3f} s; "
          f"max |Δa| = {err_a.max():.2e}, max |Δlce| = {100 * err_l.max():.2e} % lopt")
    assert err[k] <= tol, (
        f"{name}: tendon force differs from OpenSim by {100 * err[k]:.4f} % F0 "
        f"(limit {100 * tol} %) at t = {time[k]:.3f} s: ours {ours['tendon_force'][k]:.4f} N, "
        f"OpenSim {ref['tendon_force'][k]:.4f} N; activation ours {ours['activation'][k]:.6f} / "
        f"OpenSim {ref['activation'][k]:.6f}, fiber length ours {ours['fiber_length'][k]:.7f} m / "
        f"OpenSim {ref['fiber_length'][k]:.7f} m")


# --------------------------------------------------------------------------- 1. static equilibrium
@pytest.mark.parametrize("name", PARAM_SETS)
def test_static_equilibrium(name, param_sets, report):
    ref_equilibrium, _ = _reference()
    p = param_sets[name]
    l0 = _rest_length(p)
    worst = (-1.0, None)
    failures = []
    for a in ACTIVATIONS:
        for ratio in LENGTH_RATIOS:
            _, f_ref = ref_equilibrium(p, a, ratio * l0)
            _, f_ours = equilibrium(p, a, ratio * l0)
            err = abs(f_ours - f_ref) / p.max_isometric_force
            worst = max(worst, (err, (a, ratio)))
            if not err <= EQUILIBRIUM_TOL:
                failures.append(f"a={a}, lMT={ratio}·L0: ours {f_ours:.4f} N, OpenSim {f_ref:.4f} N "
                                f"({100 * err:.4f} % F0)")
    report[f"equilibrium[{name}]"] = 100 * worst[0]
    print(f"\nequilibrium[{name}]: max |ΔF^T| = {100 * worst[0]:.2e} % F0 at (a, lMT/L0) = {worst[1]}")
    assert not failures, (f"{name}: static equilibrium off by more than {100 * EQUILIBRIUM_TOL} % F0:\n"
                          + "\n".join(failures))


# --------------------------------------------------------------------------- 2. isometric twitch
def _twitch(t):
    return 1.0 if 0.1 <= t < 0.6 else 0.0


@pytest.mark.parametrize("name", PARAM_SETS)
def test_isometric_twitch(name, param_sets, report):
    _, ref_run = _reference()
    p = param_sets[name]
    l0 = _rest_length(p)
    length = lambda t: l0  # noqa: E731
    ref = ref_run(p, _twitch, length, 1.0, DT)
    ours = simulate(p, _twitch, length, 1.0, DT)
    assert ref["tendon_force"].max() > 0.5 * p.max_isometric_force  # the twitch did happen
    _compare(f"twitch[{name}]", report, p, ours, ref)


# --------------------------------------------------------------------------- 3. sinusoidal length
@pytest.mark.parametrize("excitation", (0.5, 0.02))
@pytest.mark.parametrize("name", PARAM_SETS)
def test_sinusoidal_length(name, excitation, param_sets, report):
    """lMT = L0 + 2 cm·cos(2π·1 Hz·t): at rest at t = 0, so both start in static equilibrium."""
    _, ref_run = _reference()
    p = param_sets[name]
    l0 = _rest_length(p)
    length = lambda t: l0 + 0.02 * math.cos(2 * math.pi * t)  # noqa: E731
    u = lambda t: excitation  # noqa: E731
    ref = ref_run(p, u, length, 2.0, DT)
    ours = simulate(p, u, length, 2.0, DT)
    _compare(f"sinusoid[{name}, u={excitation}]", report, p, ours, ref)


# --------------------------------------------------------------------------- 4. inside MuJoCo
def _arm_excitation(t: float) -> np.ndarray:
    """Smooth, out-of-phase excitations in [0, 1], ramped up from 0 over the first 0.2 s."""
    w = 2 * math.pi
    u = np.array([
        0.35 + 0.30 * math.sin(w * 0.8 * t - 1.2),
        0.30 + 0.25 * math.sin(w * 0.8 * t + 1.0),
        0.40 + 0.30 * math.sin(w * 1.1 * t - 0.6),
        0.25 + 0.20 * math.sin(w * 1.3 * t + 2.0),
    ])
    return np.clip(u * min(1.0, t / 0.2), 0.0, 1.0)


@pytest.fixture(scope="module")
def arm_run(physics):
    """Drive the arm from rest; record per step the excitation applied on [t_k, t_k+1) and, at
    every sample t_k, the tendon lengths, tendon forces, activations, fiber lengths, angles."""
    ph = physics
    ph.reset()
    m = ph.model.ptr
    ids = [m.actuator(n).id for n in MUSCLES]
    dt = float(m.opt.timestep)
    assert dt == DT
    n = int(round(ARM_DURATION / dt)) + ARM_EXTRA_STEPS
    rec = {key: np.empty((n + 1, 4)) for key in ("length", "force", "activation", "fiber_length")}
    rec["excitation"] = np.empty((n, 4))
    rec["angles"] = np.empty((n + 1, 2))

    def sample(k):
        assert abs(ph.data.time - k * dt) < 1e-9
        rec["length"][k] = ph.data.actuator_length[ids]
        rec["force"][k] = ph.tendon_forces()
        rec["activation"][k] = ph.activations()
        rec["fiber_length"][k] = ph.fiber_lengths()
        rec["angles"][k] = ph.joint_angles()

    assert np.all(ph.data.qvel == 0) and np.allclose(ph.activations(), 0.01)
    sample(0)
    for k in range(n):
        ph.set_excitation(_arm_excitation(k * dt))
        rec["excitation"][k] = ph.data.ctrl[ids]
        ph.step()
        sample(k + 1)
    rec["time"] = np.arange(n + 1) * dt
    return rec


def test_arm_moves(arm_run):
    """The replay below is only meaningful if the arm really moves and the muscles pull."""
    span = np.ptp(arm_run["angles"], axis=0)
    print(f"\narm: shoulder in [{arm_run['angles'][:, 0].min():.3f}, {arm_run['angles'][:, 0].max():.3f}] "
          f"rad, elbow in [{arm_run['angles'][:, 1].min():.3f}, {arm_run['angles'][:, 1].max():.3f}] rad; "
          f"tendon length spans {np.ptp(arm_run['length'], axis=0) * 100} cm")
    assert span[0] > 1.0 and span[1] > 1.0, span
    assert np.all(np.ptp(arm_run["length"], axis=0) > 0.01)
    assert np.all((arm_run["excitation"] >= 0) & (arm_run["excitation"] <= 1))


@pytest.mark.parametrize("index", range(4), ids=MUSCLES)
def test_arm_muscle_replay(index, arm_run, param_sets, report):
    _, ref_run = _reference()
    name = MUSCLES[index]
    p = param_sets[name]
    time = arm_run["time"]
    n = int(round(ARM_DURATION / DT))
    spline = CubicSpline(time, arm_run["length"][:, index], bc_type=((1, 0.0), "not-a-knot"))
    l_start = float(arm_run["length"][0, index])
    u = arm_run["excitation"][:, index]

    def length(t):  # the arm is at rest at t = 0 (held there before)
        return l_start if t <= 0 else float(spline(t))

    def excitation(t):  # piecewise constant, u[k] on [t_k, t_k+1)
        return float(u[int(math.floor(t / DT + 1e-6))])

    ref = ref_run(p, excitation, length, ARM_DURATION, DT, activation=0.01)
    ours = {key: arm_run[key][: n + 1, index] for key in ("activation", "fiber_length")}
    ours["tendon_force"] = arm_run["force"][: n + 1, index]
    assert arm_run["force"][:, index].max() > 0.1 * p.max_isometric_force
    _compare(f"arm[{name}]", report, p, ours, ref)
