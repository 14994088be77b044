"""``models/arm26.xml`` against OpenSim 4.6 running ``tests/data/arm26.osim`` (``opensim_arm26_ref.py``).

1. Geometry, on a grid over both joints' ranges: each muscle's musculotendon length and its moment
   arms about both joints (MuJoCo's tendon Jacobian against OpenSim's −∂L/∂q, central differences;
   OpenSim's ``computeMomentArm`` departs from that slope on wrapping muscles, TRIlong's by mm). Bar: 1 mm and
   1.5 mm. Excluded: windows around the shoulder angles where OpenSim's own wrapping switches on or
   off (:data:`SWITCHES`, found by scanning OpenSim's path lengths; its length jumps there). Where
   MuJoCo's wrapping substitutes differ from OpenSim's ellipsoids and finite cylinder
   (:data:`SUBSTITUTES`, docs/arm26.md), the difference is asserted against its documented cost.
2. Forward dynamics from rest with the muscles in equilibrium, 1 s under each excitation pattern of
   :data:`PATTERNS`: joint angles within 0.5°, tendon forces within 1 % of F0, at every 1 ms sample.
   The motions cross OpenSim's TRIlong switch at −0.289 rad, where its path length jumps 8.5 mm and
   its tendon force by more than F0, and the substitutes' geometry differs (check 1), so this check
   runs with the wraps that MuJoCo substitutes (TRIlongglen, TRIlonghh, BIClonghh) off on both
   sides: it checks the muscles, bodies, joints, gravity and the TRI cylinder.

Run with ``-s`` to see the figures; docs/arm26.md tabulates them. ``-m slow`` runs a denser grid.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from ptl_mj.physics import load_physics
import validation_record

pytestmark = pytest.mark.slow  # see tests/conftest.py

try:
    from opensim_arm26_ref import Arm26
except ImportError as err:  # reported as a failure by every test
    _IMPORT_ERROR: ImportError | None = err
else:
    _IMPORT_ERROR = None

LENGTH_BAR = 1e-3  # m
ARM_BAR = 1.5e-3  # m
ANGLE_BAR = 0.5  # deg
FORCE_BAR = 0.01  # of F0
DURATION = 1.0  # s per pattern
FIGURES: dict = {}  # the maxima, for validation_record (PTL_MJ_VALIDATION_OUT)

# Shoulder angles (rad) where OpenSim 4.6's wrapping of the unmodified .osim switches, with its
# length jump (scanned in steps of 2e-4 rad at two elbow angles; none depends on the elbow):
SWITCHES = {
    "TRIlong": ((-0.2900, -0.2880),  # 8.5 mm, TRIlongglen off/on again, right beside gravity's rest
                (0.7260, 0.7266),    # 2.0 mm, TRIlongglen engages
                (1.2358, 1.2364),    # 2.7 mm, TRIlonghh engages
                (1.8846, 2.0710),    # steps of 0.01-0.9 mm, TRIlonghh's "hybrid" ellipsoid wrap
                (2.5232, 2.5238)),   # 8.0 mm, TRIlonghh lets go
    "BIClong": ((-1.3724, -1.3658),  # 0.9 mm
                (0.5146, 0.5176),    # 87 mm, BIClonghh lets go and engages again
                (0.5454, 0.5460),    # 1.7 mm
                (1.5904, 1.5910)),   # 0.13 mm
}
SWITCH_MARGIN = 0.01  # rad excluded on either side of a switch

# Where MuJoCo's substitute differs from OpenSim's wrap (docs/arm26.md): (muscle, shoulder
# interval, what, bound on |ΔL| in m, on |Δr| in m).
SUBSTITUTES = (
    ("TRIlong", (-0.2880, 0.7260), "TRIlonghh sphere for TRIlongglen + TRIlonghh, OpenSim wrapping neither", 1.0e-3, 4.5e-3),
    ("TRIlong", (0.7266, 1.0800), "TRIlonghh sphere for TRIlongglen + TRIlonghh, OpenSim wrapping the glen only", 1.0e-3, 8e-3),
    ("TRIlong", (1.0800, 2.5232), "TRIlonghh sphere for TRIlongglen + TRIlonghh, OpenSim wrapping both", 7e-3, 26e-3),
    ("TRIlong", (2.5238, np.pi), "TRIlonghh sphere for TRIlongglen + TRIlonghh, OpenSim wrapping the glen only", 1.0e-3, 8e-3),
    ("BIClong", (0.5460, 1.5904), "BIClonghh: MuJoCo's sphere touches where OpenSim's ellipsoid does not", 1.3e-3, 3e-3),
    ("BIClong", (-np.pi, 0.5146), "BIClonghh: sphere for the ellipsoid, both touching", 0.5e-3, 4e-3),
    ("BIClong", (1.5910, np.pi), "BIClonghh: sphere for the ellipsoid, both touching", 0.5e-3, 4e-3),
)


def _reference():
    if _IMPORT_ERROR is not None:
        pytest.fail(f"OpenSim 4.6 is required for these tests (pip install opensim==4.6): {_IMPORT_ERROR!r}",
                    pytrace=False)
    return Arm26


@pytest.fixture(scope="module")
def report():
    rows: list[str] = []
    yield rows
    if "geometry" in FIGURES and "dynamics" in FIGURES:
        alike = [v for grid in FIGURES["geometry"].values() for v in grid["alike"].values()]
        FIGURES["summary"] = {"geometry_max_dL_mm": max(v["max_dL_mm"] for v in alike),
                              "geometry_max_dr_mm": max(v["max_dr_mm"] for v in alike),
                              "max_dq_deg": max(v["max_dq_deg"] for v in FIGURES["dynamics"].values()),
                              "max_dF_percent_F0": max(v["max_dF_percent_F0"] for v in FIGURES["dynamics"].values())}
    validation_record.write("opensim_arm26", FIGURES, {"length_mm": LENGTH_BAR * 1e3, "moment_arm_mm": ARM_BAR * 1e3,
                                                       "angle_deg": ANGLE_BAR, "force_percent_F0": 100 * FORCE_BAR})
    if rows:
        print("\n\nArm26 against OpenSim 4.6:\n  " + "\n  ".join(rows))


@pytest.fixture(scope="module")
def physics():
    p = load_physics("arm26")
    yield p
    p.free()


def _near_switch(muscle, q1):
    return any(lo - SWITCH_MARGIN <= q1 <= hi + SWITCH_MARGIN for lo, hi in SWITCHES.get(muscle, ()))


def _substitute(muscle, q1):
    for name, (lo, hi), what, dl, dr in SUBSTITUTES:
        if name == muscle and lo < q1 < hi:
            return what, dl, dr
    return None


def _geometry(physics, report, n1, n2):
    osim = _reference()(physics.muscle_names())
    (lo1, hi1), (lo2, hi2) = physics.joint_range()
    names = physics.muscle_names()
    exact = {n: [0.0, 0.0, 0] for n in names}  # worst |ΔL|, |Δr|, postures, where both wrap alike
    substituted = {s[2]: [0.0, 0.0, 0] for s in SUBSTITUTES}
    checked = 0
    for q1 in np.linspace(lo1, hi1, n1):
        for q2 in np.linspace(lo2, hi2, n2):
            physics.set_joint_angles((q1, q2))
            dl = np.abs(physics.data.ten_length[physics.model_ids.tendons] - osim.lengths((q1, q2)))
            dr = np.abs(physics.moment_arms() - osim.slopes((q1, q2))).max(axis=1)
            for i, n in enumerate(names):
                if _near_switch(n, q1):
                    continue
                checked += 1
                sub = _substitute(n, q1)
                worst = substituted[sub[0]] if sub else exact[n]
                worst[:] = max(worst[0], dl[i]), max(worst[1], dr[i]), worst[2] + 1
    report.append(f"geometry, {n1} x {n2} grid, {checked} muscle-postures away from OpenSim's switches:")
    grid = FIGURES.setdefault("geometry", {}).setdefault(f"{n1}x{n2}", {})
    for part, worst in (("alike", exact), ("substituted", substituted)):
        grid[part] = {what: {"max_dL_mm": l * 1e3, "max_dr_mm": r * 1e3, "postures": count}
                      for what, (l, r, count) in worst.items() if count}
    for n, (l, r, count) in exact.items():
        if count:
            report.append(f"  {n:<9} max |dL| {l * 1e3:.4f} mm, max |dr| {r * 1e3:.4f} mm ({count} postures, wrapping alike)")
    for what, (l, r, count) in substituted.items():
        report.append(f"  {what}: max |dL| {l * 1e3:.2f} mm, max |dr| {r * 1e3:.2f} mm ({count} postures)")
    for n, (l, r, _) in exact.items():
        assert l <= LENGTH_BAR, f"{n}: length differs from OpenSim's by {l * 1e3:.3f} mm"
        assert r <= ARM_BAR, f"{n}: moment arm differs from OpenSim's slope by {r * 1e3:.3f} mm"
    for name, _, what, bl, br in SUBSTITUTES:
        l, r, _ = substituted[what]
        assert l <= bl and r <= br, f"{name}, {what}: |dL| {l * 1e3:.2f} mm, |dr| {r * 1e3:.2f} mm exceed the documented cost"


def test_lengths_and_moment_arms_match_opensim(physics, report):
    _geometry(physics, report, 41, 11)


@pytest.mark.soak
def test_lengths_and_moment_arms_match_opensim_dense(physics, report):
    """The long variant (``-m soak``, about 30 s): a 191 x 31 grid."""
    _geometry(physics, report, 191, 31)


def test_switch_points_are_where_listed(physics):
    """OpenSim's path length jumps inside each listed window, in the scan's steps of 2e-4 rad
    (a second difference above 2 µm, where the smooth path gives a few nm), so the list stays true."""
    osim = _reference()(tuple(SWITCHES))
    for i, (muscle, windows) in enumerate(SWITCHES.items()):
        for lo, hi in windows:
            q = np.arange(lo - 4e-4, hi + 4e-4, 2e-4)
            lengths = np.array([osim.lengths((v, 1.0))[i] for v in q])
            assert np.abs(np.diff(lengths, 2)).max() > 2e-6, f"{muscle}: no wrapping switch in [{lo}, {hi}] rad"
            outside = np.array([osim.lengths((v, 1.0))[i] for v in (lo - SWITCH_MARGIN - 4e-4, lo - SWITCH_MARGIN - 2e-4,
                                                                    lo - SWITCH_MARGIN)])
            assert abs(np.diff(outside, 2)[0]) < 2e-6, f"{muscle}: a switch just below {lo} rad"


# --------------------------------------------------------------------------- forward dynamics
def _is_flexor(names):
    return np.array([n.startswith("BIC") or n == "BRA" for n in names])


def _patterns(names):
    flexor = _is_flexor(names)

    def groups(f, e):
        return np.where(flexor, f, e)

    return {
        "constant 0.1": lambda t: np.full(len(names), 0.1),
        "co-contraction 0.3": lambda t: np.full(len(names), 0.3),
        "steps": lambda t: groups(0.05 + 0.08 * (t >= 0.3), 0.05 + 0.1 * (t >= 0.6)),
        "bursts": lambda t: groups(0.05 + 0.2 * ((t % 0.4) < 0.1), 0.05 + 0.2 * (0.2 <= (t % 0.4) < 0.3)),
        "sinusoids out of phase": lambda t: groups(0.12 + 0.06 * np.sin(2 * np.pi * t),
                                                   0.12 - 0.06 * np.sin(2 * np.pi * t)),
    }


PATTERNS = tuple(_patterns(("BIClong",)))
START = (0.2, 1.2)  # rad: shoulder, elbow at rest


def without_substitutes(directory):
    """models/arm26.xml with TRIlonghh and BIClonghh out of the tendon paths (TRIlongglen is in none),
    written into ``directory``: its path."""
    from ptl_mj.physics.model import model_path

    text = model_path("arm26.xml").read_text()
    text, n = re.subn(r'\s*<geom geom="(TRIlonghh|BIClonghh)"[^>]*/>', "", text)
    assert n == 2
    path = directory / "arm26_without_substitutes.xml"
    path.write_text(text)
    return path


INACTIVE = ("TRIlongglen", "TRIlonghh", "BIClonghh")  # the wraps off on OpenSim's side to match


@pytest.fixture(scope="module")
def physics_without_substitutes(tmp_path_factory):
    p = load_physics(without_substitutes(tmp_path_factory.mktemp("arm26")))
    yield p
    p.free()


@pytest.mark.parametrize("pattern", PATTERNS)
def test_forward_dynamics_match_opensim(physics_without_substitutes, report, pattern):
    p = physics_without_substitutes
    names = p.muscle_names()
    excitation = _patterns(names)[pattern]
    ref = _reference()(names, inactive=INACTIVE).simulate(START, excitation, DURATION)
    p.set_joint_angles(START)
    p.set_excitation(excitation(0.0))
    p.equilibrate_muscles()
    n = ref["time"].size
    angles, force = np.empty((n, len(START))), np.empty((n, len(names)))
    angles[0], force[0] = p.joint_angles(), p.tendon_forces()
    for k in range(1, n):
        p.set_excitation(excitation(ref["time"][k - 1]))
        p.step()
        angles[k], force[k] = p.joint_angles(), p.tendon_forces()
    lo, hi = p.joint_range().T
    assert (angles > lo).all() and (angles < hi).all(), "the motion must stay inside the joint range (OpenSim has no limits)"
    f0 = p.model.ptr.actuator_dynprm[p.model_ids.muscles, 0]
    d_angle = np.degrees(np.abs(angles - ref["angles"]).max())
    d_force = (np.abs(force - ref["tendon_force"]) / f0).max()
    FIGURES.setdefault("dynamics", {})[pattern] = {"max_dq_deg": d_angle, "max_dF_percent_F0": 100 * d_force}
    report.append(f"dynamics, {pattern:<24} max |dq| {d_angle:.4f} deg, max |dF| {100 * d_force:.3f} % F0, "
                  f"elbow {np.degrees(angles[:, 1].min()):.0f}-{np.degrees(angles[:, 1].max()):.0f} deg")
    assert d_angle <= ANGLE_BAR
    assert d_force <= FORCE_BAR
