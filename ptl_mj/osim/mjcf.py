"""Typed records of an MJCF in the layout of ``docs/own_arm.md``, and the one writer of its text.

Every element carries a ``comment`` naming where its numbers come from; :func:`write` puts
it beside the element. Numbers are written as Python's shortest round-trip decimal, so a number
copied from the ``.osim`` reads the same in the MJCF.
"""

from __future__ import annotations

import dataclasses
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ptl_mj.physics.actuation import ERROR_SLOTS
from ptl_mj.physics.muscle import BIASPRM_FIELDS, DYNPRM_FIELDS, MuscleParams


EQUALITY_SOLREF = "0.002 1"  # s, damping ratio: the stiffest MuJoCo keeps stable at 1 ms steps
EQUALITY_SOLIMP = "0.9999 0.9999 0.001 0.5 2"


def num(x) -> str:
    s = repr(float(x))
    if s == "-0.0":
        return "0"
    return s[:-2] if s.endswith(".0") else s


def nums(values) -> str:
    return " ".join(num(v) for v in values)


@dataclasses.dataclass
class Site:
    name: str
    pos: tuple
    comment: str = ""
    cls: str | None = None


@dataclasses.dataclass
class Geom:
    name: str
    type: str
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    orient: tuple | None = None  # ("euler", xyz) or ("quat", wxyz)
    comment: str = ""
    cls: str | None = None
    mesh: str | None = None


@dataclasses.dataclass
class Joint:
    name: str
    type: str  # hinge or slide
    axis: tuple
    range: tuple | None
    comment: str = ""


@dataclasses.dataclass
class Inertial:
    pos: tuple
    mass: float
    fullinertia: tuple  # Ixx Iyy Izz Ixy Ixz Iyz
    comment: str = ""


@dataclasses.dataclass
class Body:
    """A MuJoCo body; ``content`` (pos, orient) wraps its sites, geoms and children in a ``<frame>``
    (OpenSim's child frame undone, so that their numbers stay the ``.osim``'s)."""

    name: str
    pos: tuple = (0.0, 0.0, 0.0)
    orient: tuple | None = None
    comment: str = ""
    joints: list = dataclasses.field(default_factory=list)
    inertial: Inertial | None = None
    content: tuple | None = None
    content_comment: str = ""
    sites: list = dataclasses.field(default_factory=list)
    geoms: list = dataclasses.field(default_factory=list)
    bodies: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Equality:
    joint1: str
    joint2: str
    polycoef: tuple
    comment: str = ""


@dataclasses.dataclass
class Tendon:
    name: str
    elements: list  # ("site", name) or ("geom", name, sidesite or None)
    comment: str = ""


@dataclasses.dataclass
class Muscle:
    name: str
    tendon: str
    params: MuscleParams
    comment: str = ""


@dataclasses.dataclass
class Mesh:
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    scale: tuple
    comment: str = ""


@dataclasses.dataclass
class Model:
    name: str
    header: str
    gravity: tuple
    gravity_comment: str
    world: Body  # its content: OpenSim's ground (turned y-up -> z-up)
    equalities: list
    tendons: list
    muscles: list
    meshes: list
    keyframe: tuple | None = None  # ("name", qpos) of the coordinates' default values
    camera: tuple | None = None  # (pos, xyaxes) of the "side" camera


def _orient(orient) -> str:
    if orient is None:
        return ""
    kind, values = orient
    return f" {kind}=\"{nums(values)}\""


def _comment(text: str, indent: str) -> str:
    return f"{indent}<!-- {escape(text).replace('--', '- -')} -->\n" if text else ""


def _body(b: Body, indent: str, out: list, world: bool = False) -> None:
    inner = indent + "  "
    if not world:
        out.append(_comment(b.comment, indent))
        out.append(f"{indent}<body name={quoteattr(b.name)} pos=\"{nums(b.pos)}\"{_orient(b.orient)}>\n")
        for j in b.joints:
            out.append(_comment(j.comment, inner))
            rng = f" range=\"{nums(j.range)}\"" if j.range is not None else ' limited="false"'
            out.append(f"{inner}<joint name={quoteattr(j.name)} type=\"{j.type}\" axis=\"{nums(j.axis)}\"{rng}/>\n")
        if b.inertial is not None:
            out.append(_comment(b.inertial.comment, inner))
            I = b.inertial.fullinertia
            kind, values = ("diaginertia", I[:3]) if not any(I[3:]) else ("fullinertia", I)
            out.append(f"{inner}<inertial pos=\"{nums(b.inertial.pos)}\" mass=\"{num(b.inertial.mass)}\" "
                       f"{kind}=\"{nums(values)}\"/>\n")
    holder = inner
    if b.content is not None:
        out.append(_comment(b.content_comment, inner))
        out.append(f"{inner}<frame pos=\"{nums(b.content[0])}\"{_orient(b.content[1])}>\n")
        holder = inner + "  "
    for g in b.geoms:
        out.append(_comment(g.comment, holder))
        cls = f" class=\"{g.cls}\"" if g.cls else ""
        mesh = f" mesh={quoteattr(g.mesh)}" if g.mesh else ""
        size = f" size=\"{nums(g.size)}\"" if g.size else ""
        out.append(f"{holder}<geom name={quoteattr(g.name)}{cls} type=\"{g.type}\"{mesh}{size} "
                   f"pos=\"{nums(g.pos)}\"{_orient(g.orient)}/>\n")
    for s in b.sites:
        out.append(_comment(s.comment, holder))
        cls = f" class=\"{s.cls}\"" if s.cls else ""
        out.append(f"{holder}<site name={quoteattr(s.name)}{cls} pos=\"{nums(s.pos)}\"/>\n")
    for child in b.bodies:
        _body(child, holder, out)
    if b.content is not None:
        out.append(f"{inner}</frame>\n")
    if not world:
        out.append(f"{indent}</body>\n")


def write(model: Model) -> str:
    """The MJCF text of ``model``."""
    out = [f"<!--\n{escape(model.header).replace('--', '- -')}\n-->\n", f"<mujoco model={quoteattr(model.name)}>\n"]
    out.append('  <!-- inertiafromgeom false: only the <inertial> elements give mass (the geoms are for show) -->\n')
    out.append('  <!-- balanceinertia: a principal inertia above the sum of the other two (not a rigid body\'s) is\n'
               '       replaced by their mean, as the comment of such a body says -->\n')
    out.append('  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="true"/>\n')
    out.append(_comment(model.gravity_comment + "; timestep and integrator: the Thelen muscles' layout (docs/own_arm.md)", "  "))
    out.append(f'  <option timestep="0.001" integrator="Euler" gravity="{nums(model.gravity)}">\n'
               '    <flag autoreset="disable" contact="disable" island="disable" spring="disable" damper="disable"\n'
               '          frictionloss="disable"/>\n  </option>\n')
    out.append(f"  <!-- userdata: the muscles' {ERROR_SLOTS}-slot error record, then one slot per actuator -->\n")
    out.append(f'  <size nuserdata="{ERROR_SLOTS + len(model.muscles)}"/>\n\n')
    out.append('  <visual>\n    <global offwidth="1280" offheight="960"/>\n'
               '    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>\n  </visual>\n\n')
    out.append('  <asset>\n    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.85 0.9" '
               'width="64" height="64"/>\n')
    for m in model.meshes:
        out.append(_comment(m.comment, "    "))
        out.append(f"    <mesh name={quoteattr(m.name)} inertia=\"shell\" scale=\"{nums(m.scale)}\"\n"
                   f"          vertex=\"{' '.join(f'{v:.7g}' for v in m.vertices.ravel())}\"\n"
                   f"          face=\"{' '.join(str(int(i)) for i in m.faces.ravel())}\"/>\n")
    out.append("  </asset>\n\n")
    out.append('  <default>\n    <!-- soft joint limits as models/arm26.xml -->\n'
               '    <joint solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>\n'
               '    <geom contype="0" conaffinity="0" rgba="0.85 0.78 0.68 0.45"/>\n'
               '    <site size="0.004" rgba="0.2 0.2 0.2 1"/>\n'
               '    <tendon width="0.003" rgba="0.75 0.15 0.15 1"/>\n'
               '    <general ctrlrange="0 1" dyntype="user" actdim="2" gaintype="fixed" gainprm="0" biastype="user"/>\n'
               '    <default class="wrap">\n      <geom rgba="0.3 0.5 0.9 0.35"/>\n'
               '      <site size="0.002" rgba="0.3 0.5 0.9 0.6"/>\n    </default>\n'
               '    <default class="marker">\n      <site size="0.006" rgba="0.1 0.3 0.8 1"/>\n    </default>\n'
               '    <default class="bone">\n      <geom rgba="0.92 0.9 0.85 1"/>\n    </default>\n'
               '  </default>\n\n  <worldbody>\n    <light pos="0.2 -1 1.6" dir="0 1 -1"/>\n')
    if model.camera is not None:
        pos, xyaxes = model.camera
        out.append("    <!-- side: looks along +y at the model's bounding box at its reference pose -->\n")
        out.append(f'    <camera name="side" pos="{" ".join(f"{v:.4g}" for v in pos)}" xyaxes="{nums(xyaxes)}"/>\n')
    out.append(_comment(model.world.comment, "    "))
    out.append(f"    <frame name=\"ground\"{_orient(model.world.orient)}>\n")
    _body(model.world, "    ", out, world=True)
    out.append("    </frame>\n  </worldbody>\n")
    if model.equalities:
        out.append("\n  <!-- joint equalities held near-rigidly (OpenSim's are exact): time constant 2 steps, impedance 0.9999 -->\n"
                   "  <equality>\n")
        for e in model.equalities:
            out.append(_comment(e.comment, "    "))
            out.append(f"    <joint joint1={quoteattr(e.joint1)} joint2={quoteattr(e.joint2)} polycoef=\"{nums(e.polycoef)}\" "
                       f"solref=\"{EQUALITY_SOLREF}\" solimp=\"{EQUALITY_SOLIMP}\"/>\n")
        out.append("  </equality>\n")
    out.append("\n  <!-- OpenSim's GeometryPaths: path points in order, each wrap object in the segment where OpenSim wraps it -->\n"
               "  <tendon>\n")
    for t in model.tendons:
        out.append(_comment(t.comment, "    "))
        out.append(f"    <spatial name={quoteattr(t.name)}>\n")
        for e in t.elements:
            if e[0] == "site":
                out.append(f"      <site site={quoteattr(e[1])}/>\n")
            else:
                side = f" sidesite={quoteattr(e[2])}" if e[2] else ""
                out.append(f"      <geom geom={quoteattr(e[1])}{side}/>\n")
        out.append("    </spatial>\n")
    out.append("  </tendon>\n\n")
    out.append("  <!-- Thelen 2003 muscles, ForceSet order.\n"
               f"       dynprm = {', '.join(DYNPRM_FIELDS)}\n       biasprm = {', '.join(BIASPRM_FIELDS)} -->\n  <actuator>\n")
    for m in model.muscles:
        dyn, bias = m.params.pack()
        out.append(_comment(m.comment, "    "))
        out.append(f"    <general name={quoteattr(m.name)} tendon={quoteattr(m.tendon)}\n"
                   f"             dynprm=\"{nums(dyn[:len(DYNPRM_FIELDS)])}\"\n"
                   f"             biasprm=\"{nums(bias[:len(BIASPRM_FIELDS)])}\"/>\n")
    out.append("  </actuator>\n")
    if model.keyframe is not None:
        name, qpos = model.keyframe
        out.append(f"\n  <!-- the coordinates' default_value (dependent joints from their fits) -->\n"
                   f"  <keyframe>\n    <key name={quoteattr(name)} qpos=\"{nums(qpos)}\"/>\n  </keyframe>\n")
    out.append("</mujoco>\n")
    return "".join(out)
