"""The muscles never break under the excitations a learner tries (docs/model.md, "Integration").

Episodes of 2 s from :mod:`stress`'s seeded generators — bang-bang, noise, long dwells, limp then
full — from rest and from random postures with the muscles in equilibrium at random
activations, on both shipped arms and on stiffer variants of ``tests/data/one_joint_three_muscles.xml``
built here (a 0.4 kg forearm, muscles of 1-2 kN): every step ends with no muscle error, a finite
state, and each tendon force at most the fiber's largest active force plus its passive force,
F0·(max(Flen, f_v(1, ṽ_MT)) + f_pe(l̃)) (:mod:`stress` says why the lengthening speed enters). Before the
implicit fallback, such episodes broke on Arm26 (about 1 in 18 from random postures) and on the
stiff arms. hypothesis adds arbitrary piecewise-constant excitation sequences. ``pytest -m soak``
runs 10⁴ episodes. A truly bad state still fails loudly, as one ``MuscleStateError`` naming the
muscle, never a ``ZeroDivisionError`` or a message printed from inside a callback.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stress
import validation_record
from ptl_mj.physics import actuation, load_physics


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    """The shipped arms and four stiff variants of the small test arm, each loaded once."""
    directory = tmp_path_factory.mktemp("stiff")
    loaded = {name: load_physics(name) for name in ("arm", "arm26")}
    for k in range(4):
        path = stress.stiff_small_arm(directory, np.random.default_rng(k), load_physics)
        loaded[f"stiff{k}"] = load_physics(path)
    yield loaded
    for physics in loaded.values():
        physics.free()


def _episodes(arm: str, count: int, first_seed: int = 0):
    """(arm, kind, seed, posture) for ``count`` episodes: every kind, from rest and from postures."""
    return [(arm, stress.KINDS[s % len(stress.KINDS)], s, (s // len(stress.KINDS)) % 2 == 1)
            for s in range(first_seed, first_seed + count)]


QUICK = _episodes("arm", 8) + _episodes("arm26", 24) + [e for k in range(4) for e in _episodes(f"stiff{k}", 8)]


@pytest.mark.parametrize("arm, kind, seed, posture", QUICK)
def test_adversarial_episode_stays_physical(arms, arm, kind, seed, posture, capfd):
    outcome = stress.run_episode(arms[arm], kind, seed, posture)
    assert outcome.status == stress.OK, f"{arm}, {kind}, seed {seed}, {'posture' if posture else 'rest'}: {outcome}"
    assert "Exception ignored" not in capfd.readouterr().err


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pieces=st.lists(st.tuples(st.integers(1, 400), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8)),
                       min_size=1, max_size=12),
       seed=st.integers(0, 2**31 - 1))
def test_any_piecewise_constant_excitation_on_arm26(arms, pieces, seed):
    """Arbitrary levels held for arbitrary durations, from a random posture (each piece's levels
    repeated over the muscles)."""
    physics = arms["arm26"]
    muscles = physics.model_ids.muscles.size
    u = np.concatenate([np.tile(np.resize(levels, muscles), (steps, 1)) for steps, levels in pieces])
    stress.start(physics, np.random.default_rng(seed), posture=True)
    outcome = stress.run_controls(physics, u)
    assert outcome.status == stress.OK, str(outcome)


@pytest.mark.soak
def test_ten_thousand_adversarial_episodes(tmp_path):
    """10⁴ episodes: 4,000 on Arm26, 3,000 on the paper arm, 3,000 on 300 stiff variants."""
    failures = []
    for name, count in (("arm26", 4000), ("arm", 3000)):
        physics = load_physics(name)
        for arm, kind, seed, posture in _episodes(name, count, first_seed=1000):
            outcome = stress.run_episode(physics, kind, seed, posture)
            if outcome.status != stress.OK:
                failures.append((arm, kind, seed, posture, str(outcome)))
                actuation.clear_error(physics.model.ptr, physics.data.ptr)
        physics.free()
    for k in range(300):
        physics = load_physics(stress.stiff_small_arm(tmp_path, np.random.default_rng(1000 + k), load_physics))
        for arm, kind, seed, posture in _episodes(f"stiff{1000 + k}", 10, first_seed=10 * k):
            outcome = stress.run_episode(physics, kind, seed, posture)
            if outcome.status != stress.OK:
                failures.append((arm, kind, seed, posture, str(outcome)))
                actuation.clear_error(physics.model.ptr, physics.data.ptr)
        physics.free()
    assert not failures, f"{len(failures)} of 10,000 episodes broke; first: {failures[:5]}"


# --------------------------------------------------------------------------- bad states fail loudly
def test_nan_in_qpos_raises_naming_a_muscle(capfd):
    physics = load_physics("arm26")
    try:
        physics.data.qpos[0] = np.nan
        with pytest.raises(actuation.MuscleStateError, match=r"muscle '\w+'"):
            physics.step()
    finally:
        physics.free()
    assert "Exception ignored" not in capfd.readouterr().err


def test_zero_fiber_length_raises_naming_the_muscle(capfd):
    physics = load_physics("arm26")
    try:
        i = physics.muscle_names().index("BICshort")
        physics.data.act[physics.model.ptr.actuator_actadr[physics.model_ids.muscles[i]] + 1] = 0.0
        with pytest.raises(actuation.MuscleStateError, match="BICshort.*fiber length 0 m"):
            physics.step()
    finally:
        physics.free()
    assert "Exception ignored" not in capfd.readouterr().err


def test_tendon_forces_of_a_wild_state_raise_naming_the_muscle():
    """Far outside any valid fiber length, the force is not a ZeroDivisionError but the muscle's error."""
    physics = load_physics("arm26")
    try:
        i = physics.muscle_names().index("TRIlong")
        physics.data.act[physics.model.ptr.actuator_actadr[physics.model_ids.muscles[i]] + 1] = -5669.0
        with pytest.raises(actuation.MuscleStateError, match="TRIlong.*fiber length -5669 m"):
            physics.tendon_forces()
    finally:
        physics.free()


# --------------------------------------------------------------------------- OpenSim where the old step broke
# Episodes of :mod:`stress` (Arm26, random postures, limp then full) in which the previous integration
# (RK4 with its substeps fixed at the step's start) blew up while the arm was at least 0.08 rad
# inside its joint ranges: (seed, the step it broke at). Replayed in OpenSim 4.6 to 3 ms past it.
BROKE = ((47, 204), (159, 241), (315, 184))
REPLAY_ANGLE_BAR = 1.0  # deg: MuJoCo's first-order body step over a 0.2 s fall (docs/model.md)
REPLAY_FORCE_BAR = 0.025  # of F0: the explicit tendon-body coupling during the first fast steps


@pytest.fixture(scope="module")
def replays():
    """Each replay's maxima, written by validation_record (PTL_MJ_VALIDATION_OUT) when all have run."""
    figures: dict = {}
    yield figures
    if len(figures) == len(BROKE):
        validation_record.write("stability_opensim", figures, {"angle_deg": REPLAY_ANGLE_BAR,
                                                               "force_percent_F0": 100 * REPLAY_FORCE_BAR},
                                 "PTL_MJ_VALIDATION_OUT=results/validation python -m pytest tests/test_stability.py -k opensim")


@pytest.mark.slow
@pytest.mark.parametrize("seed, broke", BROKE)
def test_agrees_with_opensim_where_the_old_step_blew_up(seed, broke, tmp_path, replays):
    """As ``tests/test_arm26_opensim.py``'s forward dynamics (the wraps MuJoCo substitutes off on both
    sides), from the episode's posture and activations; ``-s`` prints the figures."""
    from opensim_arm26_ref import Arm26
    from test_arm26_opensim import INACTIVE, without_substitutes

    physics = load_physics(without_substitutes(tmp_path))
    try:
        names = physics.muscle_names()
        rng = np.random.default_rng(seed)
        stress.start(physics, rng, posture=True)
        q0, a0 = physics.joint_angles(), physics.activations()
        u = stress.excitations(stress.KINDS[seed % len(stress.KINDS)], rng, len(names), 2000)  # as the episode
        ref = Arm26(names, inactive=INACTIVE).simulate(q0, lambda t: u[int(round(t / 1e-3))], (broke + 3) * 1e-3,
                                              activation=a0)
        angles, force = [physics.joint_angles()], [physics.tendon_forces()]
        for k in range(broke + 3):
            physics.set_excitation(u[k])
            physics.step()
            angles.append(physics.joint_angles())
            force.append(physics.tendon_forces())
        lo, hi = physics.joint_range().T
        assert (np.array(angles) > lo).all() and (np.array(angles) < hi).all()
        f0 = physics.model.ptr.actuator_dynprm[physics.model_ids.muscles, 0]
        d_angle = np.degrees(np.abs(np.array(angles) - ref["angles"]).max())
        d_force = (np.abs(np.array(force) - ref["tendon_force"]) / f0).max()
        print(f"replay of seed {seed} (old step broke at {broke} ms): max |dq| {d_angle:.3f} deg, "
                      f"max |dF| {100 * d_force:.2f} % F0")
        replays[f"seed{seed}"] = {"broke_at_step": broke, "max_dq_deg": float(d_angle),
                                  "max_dF_percent_F0": float(100 * d_force)}
        assert d_angle <= REPLAY_ANGLE_BAR and d_force <= REPLAY_FORCE_BAR
    finally:
        physics.free()
