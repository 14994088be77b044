"""The evaluation for muscles crossing several joints (docs/evaluation_multijoint.md): the model's
directions, exactly eq. 20-21 on the paper arm."""

import numpy as np

from ptl_mj.physics import load_physics
from ptl_mj.suite.evaluation import Evaluation, evaluate_directed, muscle_directions

PAPER_ARM = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])  # flexors +1, extensors −1, own joint


def test_the_paper_arms_directions_are_its_signs_on_its_own_joints():
    physics = load_physics()
    try:
        w = muscle_directions(physics)
    finally:
        physics.free()
    assert np.array_equal(w, PAPER_ARM)


def test_on_the_paper_arm_the_projection_is_eq_20_21_bit_for_bit():
    """The generalised evaluation against today's formula, compiled both; eq. 20-21 as written to 4 ulp."""
    rng = np.random.default_rng(0)
    params = Evaluation().params
    w = PAPER_ARM
    e_ref = Evaluation()
    signs, joints = np.array([1.0, -1.0, 1.0, -1.0]), np.array([0, 0, 1, 1])
    for _ in range(2000):
        angle, velocity = rng.normal(0, 0.03, 2), rng.normal(0, 0.3, 2)
        angle[rng.random(2) < 0.1] = 0.0
        out, old = np.empty((4, 2)), np.empty((4, 2))
        evaluate_directed(angle, velocity, w, params, out)
        ref = e_ref.rewards(angle, velocity, w)
        e = Evaluation()
        for i in range(4):  # eq. 20-21 as written: one joint, one sign per muscle
            err = angle[joints[i]] + e.kappa * velocity[joints[i]]
            g = min(abs(err), e.e0)
            high = e.p * np.exp(e.m * g * g) + e.k
            old[i] = (high, e.p + e.k) if signs[i] * err > 0 else (e.p + e.k, high)
        assert out.tobytes() == ref.tobytes()  # the compiled kernel and the task's rewards: bit for bit
        # NumPy's exp and the compiled one may differ in the last bit (libm and SIMD differ by machine)
        np.testing.assert_allclose(out, old, rtol=4 * np.finfo(float).eps, atol=0)


def test_arm26s_biarticular_muscles_have_directions_on_both_joints():
    physics = load_physics("arm26")
    try:
        w = muscle_directions(physics)
        names = physics.muscle_names()
        spans = physics.muscle_spans()
    finally:
        physics.free()
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0)
    assert ((w != 0) == spans).all()
    for name in ("TRIlong", "BIClong", "BICshort"):
        assert (w[names.index(name)] != 0).all(), name
    assert w[names.index("BRA"), 1] == 1.0 and w[names.index("TRIlat"), 1] == -1.0


def test_a_muscle_helping_one_joint_and_hurting_the_other_is_weighed_by_its_moment_arms():
    w = np.array([[0.6, 0.8]])
    out = np.empty((1, 2))
    evaluate_directed(np.array([0.01, -0.01]), np.zeros(2), w, Evaluation(kappa=0.0).params, out)
    e = Evaluation(kappa=0.0)
    assert out[0, 1] == e.value(0.6 * 0.01 - 0.8 * 0.01) and out[0, 0] == e.minimum  # e_i < 0: decrease


# -- directions at the current posture (evaluation.DIRECTIONS)
def _short_run(directions, model=None, **task):
    from ptl_mj.learn import config as configs
    from ptl_mj.learn import learner

    raw = {"method": "ptl_noise", "iterations": 1, "task": {"name": "reach_stable", "duration": 0.3,
                                                             "initial_d": 50, "directions": directions, **task}}
    if model:
        raw["model"] = model
    run = learner.Learner(configs.validate(raw, name="small"))
    try:
        metrics, trajectory = run.iteration(record=True)
        return metrics, trajectory
    finally:
        run.close()


def test_on_the_paper_arm_posture_directions_are_the_fixed_ones_to_the_byte():
    """Its muscles each cross one joint and never change the sign of their moment arm."""
    fixed, posture = _short_run("fixed"), _short_run("posture")
    assert fixed[0] == posture[0]
    for key in fixed[1]:
        assert np.asarray(fixed[1][key]).tobytes() == np.asarray(posture[1][key]).tobytes(), key


def test_posture_directions_are_the_unit_moment_arms_at_the_pose_and_follow_bicshort_across_its_flip():
    from ptl_mj.suite.evaluation import POSTURE, STRENGTH, direction_tables, posture_directions

    physics = load_physics("arm26")
    try:
        tables, names = direction_tables(physics), physics.muscle_names()
        out = np.empty((len(names), len(physics.joint_names())))
        shoulder = []
        for pose in ([0.0, 0.0], [0.9, 1.2], [1.4, 0.3]):
            physics.set_joint_angles(pose)
            r = np.where(physics.muscle_spans(), physics.moment_arms(), 0.0)
            posture_directions(POSTURE, physics.data.ptr.ten_J, tables, out)
            np.testing.assert_allclose(out, r / np.linalg.norm(r, axis=1, keepdims=True), rtol=1e-12, atol=1e-15)
            shoulder.append(out[names.index("BICshort"), 0])
            posture_directions(STRENGTH, physics.data.ptr.ten_J, tables, out)
            f0 = physics.model.ptr.actuator_dynprm[physics.model_ids.muscles, 0]
            torque = f0[:, None] * r
            np.testing.assert_allclose(out, torque / np.linalg.norm(torque, axis=1).max(), rtol=1e-12, atol=1e-15)
        fixed = muscle_directions(physics)[names.index("BICshort"), 0]
        assert min(shoulder) * max(shoulder) < 0 or np.sign(shoulder[0]) != np.sign(fixed), (shoulder, fixed)
    finally:
        physics.free()


def test_an_unknown_directions_kind_is_named():
    import pytest

    from ptl_mj import suite

    with pytest.raises(Exception, match="directions must be one of 'fixed', 'posture', 'strength'"):
        suite.load("ptl_arm", "reach_stable", task_kwargs={"directions": "sideways", "random": 0})
