"""The physics accessors of :mod:`ptl_mj.physics.model`: the same names and meanings for every model,
muscles and joints read from the MJCF, and clear errors for a model they cannot drive."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ptl_mj.physics import arm, load_physics
from ptl_mj.physics.model import Physics, model_path

ARM26_MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")


@pytest.fixture(scope="module")
def arm26():
    p = load_physics("arm26")
    yield p
    p.free()


def test_load_physics_names_and_paths(arm26, tmp_path):
    assert type(arm26) is Physics
    assert arm26.muscle_names() == ARM26_MUSCLES
    assert arm26.joint_names() == ("r_shoulder_elev", "r_elbow_flex")
    paper = load_physics()
    assert type(paper) is arm.Physics and paper.joint_names() == ("shoulder", "elbow")
    assert paper.muscle_names() == arm.MUSCLES
    path = tmp_path / "copy.xml"
    path.write_text(model_path("arm26.xml").read_text())
    assert load_physics(path).muscle_names() == ARM26_MUSCLES
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        load_physics("nope.xml")


def test_which_muscle_crosses_which_joint(arm26):
    spans = dict(zip(arm26.muscle_names(), arm26.muscle_spans().tolist()))
    biarticular = {n for n, s in spans.items() if all(s)}
    assert biarticular == {"TRIlong", "BIClong", "BICshort"}
    assert spans["TRIlat"] == spans["TRImed"] == spans["BRA"] == [False, True]
    r = arm26.moment_arms()
    assert r.shape == (6, 2)
    assert (r[~arm26.muscle_spans()] == 0).all()


def test_joint_angles_round_trip_and_range(arm26):
    lo, hi = arm26.joint_range().T
    np.testing.assert_allclose(lo, [-1.57079633, 0.0])
    np.testing.assert_allclose(hi, [3.14159265, 2.26892803])
    arm26.set_joint_angles((0.4, 1.1))
    np.testing.assert_allclose(arm26.joint_angles(), (0.4, 1.1))
    np.testing.assert_array_equal(arm26.joint_velocities(), 0.0)
    with pytest.raises(ValueError, match="2 finite values"):
        arm26.set_joint_angles((0.4,))


def test_moment_arms_are_minus_the_length_slope(arm26):
    q, h = np.array([-0.6, 0.9]), 1e-6
    arm26.set_joint_angles(q)
    r = arm26.moment_arms()
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = h
        arm26.set_joint_angles(q + dq)
        up = arm26.data.ten_length[arm26.model_ids.tendons].copy()
        arm26.set_joint_angles(q - dq)
        down = arm26.data.ten_length[arm26.model_ids.tendons].copy()
        np.testing.assert_allclose(r[:, j], -(up - down) / (2 * h), atol=1e-8)


def test_elbow_flexors_flex_and_extensors_extend(arm26):
    arm26.set_joint_angles((0.0, 1.0))
    r = dict(zip(arm26.muscle_names(), arm26.moment_arms()[:, 1]))
    assert r["BIClong"] > 0 and r["BICshort"] > 0 and r["BRA"] > 0
    assert r["TRIlong"] < 0 and r["TRIlat"] < 0 and r["TRImed"] < 0


def test_equilibrium_excitation_and_forces(arm26):
    arm26.set_joint_angles((0.2, 1.2))
    u = np.linspace(0.1, 0.6, 6)
    arm26.set_excitation(u)
    arm26.equilibrate_muscles()
    np.testing.assert_allclose(arm26.activations(), u)
    force = arm26.tendon_forces()
    assert force.shape == (6,) and (force > 0).all()
    arm26.step(5)  # in equilibrium: the forces barely move in 5 ms
    with pytest.raises(ValueError, match="6 values"):
        arm26.set_excitation(np.zeros(4))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        arm26.set_excitation(np.full(6, 1.5))


def test_joint_torques_are_moment_arms_times_forces(arm26):
    arm26.set_joint_angles((0.3, 0.8))
    arm26.set_excitation(np.full(6, 0.3))
    arm26.equilibrate_muscles()
    expected = arm26.moment_arms().T @ arm26.tendon_forces()
    np.testing.assert_allclose(arm26.joint_torques(), expected, rtol=1e-9, atol=1e-9)


def test_paper_arm_moment_arms_are_the_matrix_of_every_model():
    """moment_arms() means the same for every model: (N, M), muscle i about coordinate j; the paper
    arm's eq. 8 r1..r4 are the entries where a muscle crosses a joint (test_arm.py checks them)."""
    paper = load_physics()
    paper.set_joint_angles((0.5, 1.0))
    r = paper.moment_arms()
    assert r.shape == (len(paper.muscle_names()), len(paper.joint_names()))
    np.testing.assert_array_equal(r, paper.moment_arm_matrix())
    assert (r[~paper.muscle_spans()] == 0).all() and (r[paper.muscle_spans()] != 0).all()


def _broken(tmp_path, old, new):
    text = model_path("arm26.xml").read_text()
    changed = re.sub(old, new, text, count=1, flags=re.S)
    assert changed != text
    path = tmp_path / "broken.xml"
    path.write_text(changed)
    return path


def test_a_tendon_without_a_muscle_is_refused(tmp_path):
    path = _broken(tmp_path, r'<general name="BRA".*?/>', "")
    with pytest.raises(ValueError, match="tendon 'BRA' has no muscle"):
        load_physics(path)


def test_a_muscle_on_no_joint_is_refused(tmp_path):
    path = _broken(tmp_path, r'<spatial name="BRA">.*?</spatial>',
                   '<spatial name="BRA"><site site="BRA-P1"/><site site="TRIlat-P1"/></spatial>')
    with pytest.raises(ValueError, match="muscle 'BRA' spans no joint"):
        load_physics(path)
