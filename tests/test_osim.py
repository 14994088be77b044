"""``python -m ptl_mj.osim convert``: OpenSim models in (ptl_mj.osim).

Quick: the converter's records and writer on tests/data/Tug_of_War.osim (a slider, two Thelen
muscles, meshes found in tests/data/Geometry) and tests/data/leg6dof9musc.osim (spline knee,
coupler, conditional and moving path points), the joints that follow a coordinate, and bad input
(one ``error:`` line, exit 2, nothing written). Slow: against OpenSim 4.6 (its SimmSpline,
kinematics, Arm26's and Tug_of_War's lengths, moment arms and forward dynamics, the ``--check``
report) and a converted model through the tasks, training, Gymnasium, CMC and a video.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from ptl_mj.osim import check, functions
from ptl_mj.osim.cli import main
from ptl_mj.osim.convert import THELEN_PROPERTIES, Options, convert
from ptl_mj.osim.parse import read
from ptl_mj.physics import load_physics
from ptl_mj.physics.muscle import BIASPRM_FIELDS, DYNPRM_FIELDS, MuscleParams

DATA = Path(__file__).parent / "data"
TUG, LEG, ARM26 = DATA / "Tug_of_War.osim", DATA / "leg6dof9musc.osim", DATA / "arm26.osim"
SKIP_MESHES = Options(skip_missing_meshes=True)


@pytest.fixture(scope="module")
def tug_xml(tmp_path_factory):
    path = tmp_path_factory.mktemp("tug") / "tug.xml"
    assert main(["convert", str(TUG), "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def leg_xml(tmp_path_factory):
    path = tmp_path_factory.mktemp("leg") / "leg.xml"
    assert main(["convert", str(LEG), "-o", str(path), "--skip-missing-meshes"]) == 0
    return path


def test_every_thelen_property_maps_to_a_muscle_parameter():
    assert sorted(THELEN_PROPERTIES.values()) == sorted(DYNPRM_FIELDS + BIASPRM_FIELDS)


def test_tug_of_war_keeps_its_names_numbers_and_meshes(tug_xml):
    p = load_physics(tug_xml)
    try:
        assert p.muscle_names() == ("muscle1", "muscle2") and p.joint_names() == ("block_tz",)
        assert np.allclose(p.joint_range(), [[-0.3, 0.3]])
        # every property the file leaves out is OpenSim 4.6's default (MuscleParams' defaults)
        expected = MuscleParams(max_isometric_force=1000, optimal_fiber_length=0.1, tendon_slack_length=0.2)
        m = p.model.ptr
        assert np.array_equal(m.actuator_dynprm[:, :8], np.tile(expected.pack()[0][:8], (2, 1)))
        assert np.array_equal(m.actuator_biasprm[:, :8], np.tile(expected.pack()[1][:8], (2, 1)))
        assert m.nmesh == 3 and (m.geom_type == 7).sum() == 4  # block.vtp, the floor, a scaled block; 4 geoms
        assert np.allclose(m.opt.gravity, [0, 0, -9.80665])
        p.set_joint_angles([0.1])
        # muscle1 runs from z = -0.35 on the ground to the block's -0.05: 0.4 m with the block at +0.1
        assert np.allclose(p.data.ten_length[p.model_ids.tendons], [0.4, 0.2])
        assert np.allclose(p.moment_arms(), [[-1.0], [1.0]])
    finally:
        p.free()
    text = tug_xml.read_text()
    assert "Creative Commons" in text and "OpenSim 4.6's defaults for" in text


def test_the_leg_follows_its_knee_through_joint_equalities(leg_xml):
    p = load_physics(leg_xml)
    try:
        assert p.joint_names() == ("pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_r", "knee_angle_r",
                                   "ankle_angle_r")
        assert len(p.muscle_names()) == 9 and len(p.model_ids.dependents) == 9
        knee = p.joint_names().index("knee_angle_r")
        q = np.array([0.0, 1.0, 0.0, 0.3, -1.0, 0.1])
        p.set_joint_angles(q)
        m, d = p.model.ptr, p.data
        # the tibia sits where OpenSim's knee splines put it in the femur's frame, within the fits' errors
        knee_r = next(j for j in read(LEG).joints if j.name == "knee_r")
        splines = {a.name: a.function for a in knee_r.axes}
        femur, tibia = m.body("femur_r").id, m.body("tibia_r").id
        rel = d.xmat[femur].reshape(3, 3).T @ (d.xpos[tibia] - d.xpos[femur])
        text = leg_xml.read_text()
        for k, axis in enumerate(("translation1", "translation2")):
            err = float(re.search(rf"knee_r {axis} = f\(knee_angle_r\): quartic fit on \S+ \S+ max error (\S+) m",
                                  text).group(1))
            assert err < 5e-4
            assert abs(rel[k] - functions.evaluate(splines[axis], q[knee])) <= err + 1e-12
        assert abs(rel[2]) < 1e-12
        # moment arms are -dL/dq through the joints that follow the knee
        h = 1e-6
        dq = np.zeros(6)
        dq[knee] = h
        p.set_joint_angles(q + dq)
        up = p.data.ten_length[p.model_ids.tendons].copy()
        p.set_joint_angles(q - dq)
        down = p.data.ten_length[p.model_ids.tendons].copy()
        p.set_joint_angles(q)
        assert np.allclose(p.moment_arms()[:, knee], -(up - down) / (2 * h), atol=1e-7)
    finally:
        p.free()


def test_fits_are_exact_for_quartics_and_report_their_error():
    fit = functions.fit_polynomial(lambda q: 1 + 2 * q - q ** 4, -1, 2)
    assert np.allclose(fit.coefficients, [1, 2, 0, 0, -1]) and fit.max_error < 1e-12
    step = functions.fit_polynomial(lambda q: (q > 0).astype(float), -1, 1)
    assert step.max_error > 0.1  # a step is no quartic: the error says so


def test_the_conversion_names_its_choices_and_is_deterministic():
    a, b = convert(LEG, SKIP_MESHES), convert(LEG, SKIP_MESHES)
    assert a.text == b.text
    assert {c.what for c in a.choices} == {"ConditionalPathPoint psoas_r-P3", "ConditionalPathPoint rect_fem_r-P2",
                                           "ConditionalPathPoint vas_int_r-P3", "ConditionalPathPoint med_gas_r-P2"}
    assert "MovingPathPoint rect_fem_r-P3" in a.text and sorted(a.missing_meshes)[0] == "bofoot.vtp"


# --------------------------------------------------------------------------- bad input
def _bad(tmp_path, text: str, *extra):
    src = tmp_path / "bad.osim"
    src.write_text(text)
    out = tmp_path / "out.xml"
    return src, out, main(["convert", str(src), "-o", str(out), *extra])


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("</Model>", "</Modle>"), "malformed XML"),
    (lambda t: t.replace("SliderJoint", "BallJoint"), "BallJoint 'ground_block': this joint type cannot be mapped"),
    (lambda t: t.replace("SliderJoint", "FreeJoint"), "FreeJoint 'ground_block'"),
    (lambda t: t.replace("SliderJoint", "EllipsoidJoint"), "EllipsoidJoint 'ground_block'"),
    (lambda t: t.replace('<Thelen2003Muscle name="muscle2">', '<Millard2012EquilibriumMuscle name="muscle2">', 1)
     .replace("</Thelen2003Muscle>\n\t\t\t</objects>", "</Millard2012EquilibriumMuscle>\n\t\t\t</objects>"),
     "cannot map Millard2012EquilibriumMuscle 'muscle2'"),
    (lambda t: t.replace("block.vtp", "Missing_Block.vtp"), "mesh files not found: Missing_Block.vtp"),
])
def test_bad_input_is_one_line_naming_it(tmp_path, capsys, edit, message):
    text = edit(TUG.read_text())
    src, out, code = _bad(tmp_path, text)
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err


def test_a_mesh_is_found_whatever_its_case_and_a_missing_one_can_be_skipped(tmp_path, capsys):
    (tmp_path / "Geometry").mkdir()
    (tmp_path / "Geometry" / "BLOCK.VTP").write_bytes((DATA / "Geometry" / "block.vtp").read_bytes())
    text = TUG.read_text().replace("checkered_floor.vtp", "no_floor.vtp")
    src, out, code = _bad(tmp_path, text, "--skip-missing-meshes")
    assert code == 0 and out.exists()
    assert "meshes not found (not drawn): no_floor.vtp" in capsys.readouterr().out
    assert '<mesh name="BLOCK"' in out.read_text()


def test_an_unwritable_output_writes_nothing(tmp_path, capsys):
    (tmp_path / "a_file").write_text("")
    (tmp_path / "a_dir.xml").mkdir()
    for out, message in ((tmp_path / "a_file" / "out.xml", "no directory"), (tmp_path / "a_dir.xml", "is a directory"),
                         (tmp_path / "nowhere" / "out.xml", "no directory")):
        assert main(["convert", str(TUG), "-o", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: -o ") and message in err[0], err
    assert main(["convert", str(tmp_path / "absent.osim"), "-o", str(tmp_path / "out.xml")]) == 2
    assert "absent.osim: no such file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_dir.xml", "a_file"]


# --------------------------------------------------------------------------- against OpenSim 4.6
@pytest.mark.slow
def test_simm_spline_is_opensims():
    import opensim

    rng = np.random.default_rng(1)
    for n in (2, 3, 4, 7, 17):
        x, y = np.sort(rng.uniform(-2, 2, n)), rng.normal(size=n)
        ref = opensim.SimmSpline()
        for a, b in zip(x, y):
            ref.addPoint(float(a), float(b))
        q = np.linspace(-3, 3, 121)
        ours = functions.evaluate(functions.Function("SimmSpline", x=tuple(x), y=tuple(y)), q)
        theirs = [ref.calcValue(opensim.Vector(1, float(v))) for v in q]
        assert np.allclose(ours, theirs, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_the_leg_moves_like_opensims(leg_xml):
    """Bodies follow OpenSim's (CustomJoint axes, constant rotations, spline knee) within the knee
    fits' error; muscles without conditional or moving points have OpenSim's lengths."""
    from ptl_mj.osim.reference import OpenSimModel

    p = load_physics(leg_xml)
    try:
        ref = OpenSimModel(LEG, coordinates=p.joint_names())
        turn = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # OpenSim's y up -> MuJoCo's z up
        rng = np.random.default_rng(0)
        lo, hi = p.joint_range().T
        plain = [i for i, n in enumerate(ref.names) if n in ("glut_max2_r", "soleus_r", "tib_ant_r", "bifemlh_r", "bifemsh_r")]
        for _ in range(20):
            q = rng.uniform(lo, hi)
            p.set_joint_angles(q)
            L = ref.lengths(q)
            assert np.abs(L[plain] - p.data.ten_length[p.model_ids.tendons][plain]).max() < 5e-4
            for name in ("femur_r", "tibia_r", "calcn_r"):
                body = ref.model.getBodySet().get(name)
                theirs = turn @ np.array(body.getPositionInGround(ref.state).to_numpy())
                assert np.abs(theirs - p.data.xpos[p.model.ptr.body(name).id]).max() < 1e-3
    finally:
        p.free()


@pytest.fixture(scope="module")
def arm26_conversion():
    return convert(ARM26, SKIP_MESHES)


@pytest.mark.slow
def test_arm26_converts_and_matches_opensim(arm26_conversion, tmp_path):
    """No hand edit: models/arm26.xml's figures where both wrap alike (1 mm, 1.5 mm) and in forward
    dynamics with the substituted wraps off on both sides (0.5 deg, 1 % F0)."""
    conv = arm26_conversion
    assert conv.seconds < 11
    chosen = {c.muscle: c.chosen for c in conv.choices}
    assert chosen["TRIlat"] == "TRI cylinder, no side site in segment 4-5"
    path = tmp_path / "arm26.xml"
    path.write_text(conv.text)
    from ptl_mj.osim.reference import OpenSimModel

    p = load_physics(path)
    try:
        ref = OpenSimModel(ARM26, muscles=p.muscle_names(), coordinates=p.joint_names())
        geo, jumps, _ = check.geometry(p, ref)
    finally:
        p.free()
    for muscle in ("TRIlat", "TRImed", "BICshort", "BRA"):
        assert geo[muscle]["all"]["max_abs_dL_mm"] <= 1.0 and geo[muscle]["all"]["max_abs_dr_mm"] <= 1.5, geo[muscle]
    assert any(j["muscle"] == "TRIlong" for j in jumps)  # OpenSim's own switches are found and listed
    dyn = check.dynamics(conv.text, ARM26, inactive=("TRIlongglen", "TRIlonghh", "BIClonghh"),
                         patterns=("co-contraction 0.3",), duration=0.5)
    v = dyn["patterns"]["co-contraction 0.3"]
    assert max(v["max_abs_dq"].values()) <= 0.5 and max(v["max_abs_dF_percent_F0"].values()) <= 1.0, v


@pytest.mark.slow
def test_tug_of_war_check_matches_opensim_to_the_muscles_tolerance(tmp_path, capsys):
    """The whole --check: report.json, a figure per muscle, the worst figures printed; the muscles'
    own tolerance against OpenSim is 0.013 % F0 (docs/model.md)."""
    out = tmp_path / "tug.xml"
    assert main(["convert", str(TUG), "-o", str(out), "--check", str(tmp_path / "check")]) == 0
    printed = capsys.readouterr().out
    assert "worst length" in printed and "max |dF|" in printed
    report = json.loads((tmp_path / "check" / "report.json").read_text())
    assert sorted(report["figures"]) == ["muscle1.png", "muscle2.png"]
    assert all((tmp_path / "check" / f).stat().st_size > 0 for f in report["figures"])
    for g in report["geometry"].values():
        assert g["all"]["max_abs_dL_mm"] < 1e-6 and g["all"]["max_abs_dr_mm"] < 0.01
    for v in report["dynamics"]["patterns"].values():
        assert max(v["max_abs_dF_percent_F0"].values()) <= 0.013 and v["opensim_failed_at_s"] is None


# --------------------------------------------------------------------------- through every tool
@pytest.mark.slow
@pytest.mark.parametrize("which", ["tug", "arm26"])
def test_a_converted_model_goes_through_every_tool(which, tug_xml, arm26_conversion, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "osmesa"))
    import gymnasium

    import ptl_mj.gym  # noqa: F401 (registers the ids)
    from ptl_mj import suite
    from ptl_mj.control.cmc import main as cmc_main
    from ptl_mj.learn import config as configs
    from ptl_mj.learn import train
    from ptl_mj.viz import presets, render

    if which == "tug":
        model, goal = str(tug_xml), [0.05]
    else:
        model, goal = str(tmp_path / "arm26.xml"), [0.5, 1.0]
        Path(model).write_text(arm26_conversion.text)
    env = suite.load(model, "reach_stable", task_kwargs={"goal_joint_angles": goal, "duration": 0.02})
    try:
        ts = env.reset()
        n = len(env.physics.muscle_names())
        while not ts.last():
            ts = env.step(np.full(n, 0.2))
        assert np.isfinite(ts.reward).all()
    finally:
        env.physics.free()
    cfg = configs.validate({"method": "ptl_noise", "model": model, "iterations": 1,
                            "task": {"name": "reach_stable", "duration": 0.1, "initial_d": 20, "goal_joint_angles": goal}},
                           name="small")
    rows = train.train(cfg, tmp_path / "run", progress=False)
    assert len(rows) == 1 and np.isfinite(rows[0]["mean_hand_error_cm"])
    genv = gymnasium.make("ptl_mj/ReachStable-v0", model=model, goal_joint_angles=goal, duration=0.02)
    try:
        obs, _ = genv.reset(seed=0)
        assert genv.action_space.shape == (n,)
    finally:
        genv.close()
    assert cmc_main(["--model", model, "--goal", *map(str, goal), "--duration", "0.05", "--quiet"]) == 0
    preset = presets.from_dict({"width": 160, "height": 120, "fps": 30, "samples": 0, "overlay": "panel",
                                "panel_width": 160}, name="tiny")
    stats = render.render([tmp_path / "run"], tmp_path / "run.mp4", preset=preset, progress=False)
    assert stats["frames"] > 0 and (tmp_path / "run.mp4").stat().st_size > 0
