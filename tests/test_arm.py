"""The arm: geometry against eq. 9, the bisector constraint, eq. 8 torques, determinism, bad input."""

import math

import numpy as np
import pytest

from ptl_mj.physics import actuation
from ptl_mj.physics.arm import MUSCLES, Geometry, load_physics, model_path
from ptl_mj.physics.muscle import params_from_model


def _excitation(k):
    """Smooth, varying excitations in [0, 1] that move the arm over much of its range."""
    t = k * 1e-3
    return 0.5 + 0.45 * np.sin(np.array([1.3, 0.7, 1.9, 1.1]) * t + np.array([0.0, 2.0, 1.0, 3.0]))


def test_model_numbers_match_the_paper(physics):
    m = physics.model.ptr
    assert m.body("upper_arm").mass[0] == pytest.approx(2.0)
    assert m.body("forearm").mass[0] == pytest.approx(1.8)
    assert m.body("elbow_bisector").mass[0] < 0.01
    assert np.linalg.norm(m.body("elbow_bisector").pos) == pytest.approx(0.30)
    assert np.linalg.norm(m.site("hand").pos) == pytest.approx(0.30)
    assert m.opt.gravity[2] == pytest.approx(-9.81)
    assert m.opt.timestep == pytest.approx(1e-3)
    assert [m.actuator(i).name for i in range(m.nu)] == list(MUSCLES)
    physics.set_joint_angles((0.0, 0.0))
    np.testing.assert_allclose(physics.hand_position(), [0.0, -0.6], atol=1e-12)
    physics.set_joint_angles((math.pi / 2, 0.0))
    np.testing.assert_allclose(physics.hand_position(), [0.6, 0.0], atol=1e-12)


def _eq8(physics):
    """r1..r4 of eq. 8, each muscle about its own joint: the non-zero entries of the (4, 2) matrix."""
    r, spans = physics.moment_arms(), physics.muscle_spans()
    assert r.shape == spans.shape == (len(MUSCLES), 2) and (spans.sum(axis=1) == 1).all()
    assert (r[~spans] == 0).all()  # each muscle crosses its own joint only
    return r[spans]


def test_moment_arms_equal_eq9_over_the_joint_range(physics):
    geometry = Geometry.from_model(physics.model)
    worst_r = worst_len = 0.0
    for th1 in np.linspace(-0.3, 1.5, 13):
        for th2 in np.linspace(0.0, 2.5, 13):
            physics.set_joint_angles((th1, th2))
            worst_r = max(worst_r, np.abs(_eq8(physics) - geometry.moment_arms(th1, th2)).max())
            tendons = [physics.model.ptr.actuator_trnid[physics.model.ptr.actuator(n).id, 0] for n in MUSCLES]
            worst_len = max(worst_len, np.abs(physics.data.ten_length[tendons] - geometry.lengths(th1, th2)).max())
    assert worst_r < 1e-9
    assert worst_len < 1e-9


def test_moment_arm_signs(physics):
    physics.set_joint_angles((0.6, 1.0))
    r = _eq8(physics)
    assert r[0] > 0 and r[1] < 0 and r[2] > 0 and r[3] < 0  # flexors positive, extensors negative


def test_bisector_constraint_holds_during_a_10s_motion(physics):
    worst, span = 0.0, [np.inf, -np.inf]
    for k in range(10_000):
        physics.set_excitation(_excitation(k))
        physics.step()
        worst = max(worst, physics.bisector_violation())
        th2 = physics.joint_angles()[1]
        span = [min(span[0], th2), max(span[1], th2)]
    assert worst < 1e-4
    assert span[1] - span[0] > 0.5  # the elbow really moved


def test_generalized_forces_are_tendon_forces_times_moment_arms(physics):
    for k in range(600):
        physics.set_excitation(_excitation(k))
        physics.step()
    physics.forward()  # qfrc_actuator at the current state
    force, r = physics.tendon_forces(), _eq8(physics)
    assert (force > 0).all()
    expected = [force[0] * r[0] + force[1] * r[1], force[2] * r[2] + force[3] * r[3]]
    np.testing.assert_allclose(physics.joint_torques(), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(physics.joint_torques(), physics.moment_arms().T @ force, rtol=1e-12, atol=1e-12)
    qfrc = physics.data.qfrc_actuator
    dofs = [physics.model.ptr.joint(n).dofadr[0] for n in ("elbow_upper", "elbow_lower")]
    # both elbow halves see τ'2 (to within the bisector constraint's tiny violation)
    assert qfrc[dofs[0]] == pytest.approx(qfrc[dofs[1]], rel=1e-4)
    np.testing.assert_allclose(-physics.data.actuator_force, force, rtol=1e-12)


def test_tendon_forces_follow_the_current_state(physics):
    physics.set_excitation([1.0, 0.0, 1.0, 0.0])
    for _ in range(200):
        physics.step()
    before = physics.tendon_forces()
    physics.forward()
    np.testing.assert_array_equal(before, -physics.data.actuator_force)


def test_initial_state_is_static_equilibrium(physics):
    np.testing.assert_allclose(physics.joint_angles(), 0.0)
    np.testing.assert_allclose(physics.activations(), 0.01)
    for _ in range(50):
        physics.step()
    assert np.abs(physics.joint_angles()).max() < 0.01


def test_get_state_set_state_reproduces_bit_for_bit(physics):
    for k in range(300):
        physics.set_excitation(_excitation(k))
        physics.step()
    saved = physics.get_state()

    def run():
        out = []
        for k in range(300, 800):
            physics.set_excitation(_excitation(k))
            physics.step()
            out.append(np.concatenate([physics.data.qpos, physics.data.qvel, physics.data.act]))
        return np.array(out)

    first = run()
    physics.set_state(saved)
    np.testing.assert_array_equal(run(), first)


def test_copy_steps_identically(physics):
    physics.set_excitation([0.5, 0.1, 0.3, 0.1])
    for _ in range(100):
        physics.step()
    twin = physics.copy()
    for _ in range(200):
        physics.step()
        twin.step()
    np.testing.assert_array_equal(twin.get_state(), physics.get_state())
    twin.free()


def test_interleaved_instances_match_each_alone():
    a, b, alone = load_physics(), load_physics(), load_physics()
    ua, ub = np.array([0.6, 0.1, 0.2, 0.3]), np.array([0.1, 0.5, 0.7, 0.0])
    a.set_excitation(ua), b.set_excitation(ub), alone.set_excitation(ua)
    for _ in range(500):
        a.step()
        b.step()
    for _ in range(500):
        alone.step()
    np.testing.assert_array_equal(a.get_state(), alone.get_state())
    assert not np.array_equal(a.data.act, b.data.act)
    for p in (a, b, alone):
        p.free()


def test_c_and_python_callbacks_agree_bit_for_bit():
    def run(python):
        p = load_physics()
        actuation.install(python=python)
        out = []
        for k in range(500):
            p.set_excitation(_excitation(k))
            p.step()
            out.append(p.get_state())
        p.free()
        return np.array(out)

    try:
        assert actuation.backend() == "cfunc"
        np.testing.assert_array_equal(run(False), run(True))
    finally:
        actuation.install()


# -- bad input
@pytest.mark.parametrize("u", [[1.2, 0, 0, 0], [-0.1, 0, 0, 0], [np.nan, 0, 0, 0], [0.5, 0.5]])
def test_bad_excitation_is_rejected(physics, u):
    with pytest.raises(ValueError, match="excitation"):
        physics.set_excitation(u)


def test_nan_state_raises_naming_the_muscle(physics):
    physics.data.act[2 * 2 + 1] = np.nan  # elbow flexor's fiber length
    with pytest.raises(actuation.MuscleStateError, match="elbow_flexor.*fiber length nan"):
        physics.step()


def test_diverged_fiber_raises_naming_the_muscle(physics):
    physics.data.act[1] = 50.0  # shoulder flexor fiber of 50 m
    with pytest.raises(actuation.MuscleStateError, match="shoulder_flexor.*fiber length 50 m"):
        physics.step()


def test_missing_model_file():
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        load_physics("nope.xml")


def test_bad_muscle_number_in_mjcf_names_the_actuator(tmp_path):
    xml = model_path().read_text().replace('dynprm="700 0.12 0.127', 'dynprm="-700 0.12 0.127')
    path = tmp_path / "bad.xml"
    path.write_text(xml)
    with pytest.raises(ValueError, match="elbow_flexor.*max_isometric_force"):
        load_physics(path)


def test_wrong_integrator_is_refused(tmp_path):
    path = tmp_path / "rk4.xml"
    path.write_text(model_path().read_text().replace('integrator="Euler"', 'integrator="RK4"'))
    with pytest.raises(ValueError, match="Euler"):
        load_physics(path)


def test_muscles_hold_the_arm_in_the_workspace(physics):
    """The muscles can hold the arm horizontal-ish at well under full activation."""
    params = params_from_model(physics.model)
    physics.set_joint_angles((1.2, 0.3))
    physics.forward()  # at rest, qfrc_bias is the gravity torque
    tau = physics.data.qfrc_bias[physics.model.ptr.joint("shoulder").dofadr[0]]
    r1 = _eq8(physics)[0]
    assert tau > 5.0  # gravity torque to hold, N·m
    assert tau / r1 < 0.6 * params[0].max_isometric_force
