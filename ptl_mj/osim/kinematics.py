"""OpenSim bodies, frames and joints as MuJoCo bodies, hinges, slides and joint equalities.

A joint's child body sits at the joint's parent frame F. OpenSim's ``CustomJoint`` moves the
child frame M relative to F by ``p = sum t_i(q) axis_i`` (translation axes, in F) and
``R = R1(r1(q)) R2(r2(q)) R3(r3(q))`` (rotation axes, each in the frame the previous ones left);
``PinJoint`` is one rotation about F's z, ``SliderJoint`` one translation along its x. In MuJoCo:

- constant axes fold into the body's pose (a constant rotation after a moving one is moved in
  front of it, the moving axis turned by it: ``Rot(a, q) K = K Rot(K^T a, q)``);
- an axis whose function is q itself is the coordinate's hinge or slide, named like the coordinate;
- any other moving axis (a spline, a ``MultiplierFunction``, a coordinate coupled to another by a
  ``CoordinateCouplerConstraint``) is a joint of its own held to the independent coordinate by a
  joint equality, its function composed and fitted by a quartic (:func:`.functions.fit_polynomial`);
  a translation's value at 0 goes into the body's position;
- the child frame C is undone by a ``<frame>`` around the body's content, so that points, wrap
  objects and child joints keep the ``.osim``'s numbers.

``MovingPathPoint``s become small bodies with slides held the same way (:func:`moving_point`).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from ptl_mj.osim import mjcf
from ptl_mj.osim.functions import Function, PolynomialFit, evaluate, fit_polynomial
from ptl_mj.osim.parse import GROUND, ConversionError, OsimModel

MOVING_MASS = 1e-3  # kg of a MovingPathPoint's body (massless in OpenSim; MuJoCo needs a mass)


@dataclasses.dataclass(frozen=True)
class Dependent:
    """A MuJoCo joint held to an independent coordinate's joint: value = fit(q) (what, e.g.
    ``knee_r translation1``)."""

    joint: str
    independent: str
    what: str
    function: object  # q -> exact value (OpenSim's function, composed)
    fit: PolynomialFit


@dataclasses.dataclass
class Layout:
    """What :func:`build` made: the body tree, the coordinates' joints and the fits."""

    world: mjcf.Body
    bodies: dict  # OpenSim body path -> mjcf.Body (ground: the world)
    coordinates: dict  # independent OpenSim coordinate -> its MuJoCo joint name
    dependents: list  # Dependent, one per held joint
    equalities: list
    defaults: dict  # MuJoCo joint -> value at the coordinates' default values


def quat(R: np.ndarray) -> tuple:
    """MuJoCo's (w, x, y, z) quaternion of rotation matrix ``R`` (one more entry than R's rows)."""
    q = np.empty(R.shape[0] + 1)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return tuple(float(v) for v in q)


def axis_angle(a, angle: float) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


class _Coordinates:
    """Independent coordinates and the couplers that tie the others to them."""

    def __init__(self, osim: OsimModel):
        self.osim = osim
        self.coupled: dict[str, tuple[str, Function, float, str]] = {}
        for c in osim.couplers:
            if not c.enforced:
                continue
            if len(c.independent) != 1:
                raise ConversionError(f"{osim.source}: CoordinateCouplerConstraint {c.name!r}: "
                                      f"{len(c.independent)} independent coordinates; MuJoCo's joint equality takes one")
            for name in (c.dependent, *c.independent):
                if name not in osim.coordinates:
                    raise ConversionError(f"{osim.source}: CoordinateCouplerConstraint {c.name!r}: no coordinate {name!r}")
            self.coupled[c.dependent] = (c.independent[0], c.function, c.scale, c.name)
        for dep, (ind, *_rest) in self.coupled.items():
            if ind in self.coupled:
                raise ConversionError(f"{osim.source}: coordinate {ind!r} is coupled to another and drives {dep!r}: "
                                      "chains of couplers are not supported")
        for c in osim.coordinates.values():
            if c.prescribed:
                raise ConversionError(f"{osim.source}: Coordinate {c.name!r} is prescribed; prescribed motion cannot "
                                      "be mapped to MuJoCo")

    def independent(self, name: str) -> str:
        return self.coupled[name][0] if name in self.coupled else name

    def composed(self, name: str, f: Function):
        """(independent coordinate, q_ind -> f(q_name)), the coupler applied."""
        if name not in self.coupled:
            return name, (lambda q: evaluate(f, q))
        ind, g, scale, _ = self.coupled[name]
        return ind, (lambda q: evaluate(f, scale * evaluate(g, q)))

    def range(self, name: str) -> tuple[float, float]:
        return self.osim.coordinates[name].range

    def default(self, name: str) -> float:
        return self.osim.coordinates[name].default


def _pose_comment(osim: OsimModel, path: str) -> str:
    f = osim.frames[path]
    if f.parent is None:
        return path.rsplit("/", 1)[-1]
    return f"{path.rsplit('/', 1)[-1]} (translation {mjcf.nums(f.translation)}, orientation {mjcf.nums(f.orientation)})"


def build(osim: OsimModel) -> Layout:
    """Bodies, joints and joint equalities of ``osim`` (sites, wraps and meshes are added later)."""
    coords = _Coordinates(osim)
    world = mjcf.Body("world", orient=("euler", (math.pi / 2, 0.0, 0.0)),
                      comment="OpenSim's ground: y up in OpenSim, turned 90 deg about x so that it is MuJoCo's z")
    bodies = {GROUND: world}
    layout = Layout(world, bodies, {}, [], [], {})
    pending = list(osim.joints)
    child_bodies = [osim.frame_in_body(j.child_frame)[0] for j in osim.joints]
    for b in osim.bodies:
        if b.path not in child_bodies:
            raise ConversionError(f"{osim.source}: Body {b.name!r} is the child of no joint")
    while pending:
        progressed = False
        for j in list(pending):
            parent_path = osim.frame_in_body(j.parent_frame)[0]
            if parent_path not in bodies:
                continue
            _joint(osim, coords, layout, j)
            pending.remove(j)
            progressed = True
        if not progressed:
            names = ", ".join(repr(j.name) for j in pending)
            raise ConversionError(f"{osim.source}: joints {names} do not connect to ground (a loop or a missing body)")
    return layout


def _joint(osim: OsimModel, coords: _Coordinates, layout: Layout, j) -> None:
    parent_path, R_F, p_F = osim.frame_in_body(j.parent_frame)
    child_path, R_C, p_C = osim.frame_in_body(j.child_frame)
    if child_path == GROUND or child_path in layout.bodies:
        raise ConversionError(f"{osim.source}: {j.kind} {j.name!r}: its child {child_path!r} already has a joint")
    body_rec = next(b for b in osim.bodies if b.path == child_path)
    C = np.eye(3)  # constant rotation gathered in front of the moving ones
    t0 = np.zeros(3)  # constant translation, in F
    hinges: list[list] = []  # [axis in the frame after C, name, range, comment, fit or None]
    slides: list[list] = []  # [axis in F, name, range, comment, fit or None]
    sources = []

    def primary(name, kind, axis, what):
        c = osim.coordinates[name]
        if name in layout.coordinates:
            raise ConversionError(f"{osim.source}: coordinate {name!r} drives two transform axes as q itself "
                                  f"({what} of {j.kind} {j.name!r}); MuJoCo names one joint per coordinate")
        layout.coordinates[name] = name
        layout.defaults[name] = c.default
        extra = "" if c.clamped else " (not clamped in OpenSim: MuJoCo's soft limits act only outside it)"
        entry = [np.asarray(axis, float), name, c.range, f"{what}: coordinate {name}, range {mjcf.nums(c.range)}{extra}", None]
        (hinges if kind == "hinge" else slides).append(entry)

    if j.kind == "PinJoint":
        if len(j.coordinates) != 1:
            raise ConversionError(f"{osim.source}: PinJoint {j.name!r} needs one coordinate")
        primary(j.coordinates[0], "hinge", (0.0, 0.0, 1.0), "PinJoint: about the frames' common z")
    elif j.kind == "SliderJoint":
        if len(j.coordinates) != 1:
            raise ConversionError(f"{osim.source}: SliderJoint {j.name!r} needs one coordinate")
        primary(j.coordinates[0], "slide", (1.0, 0.0, 0.0), "SliderJoint: along the frames' common x")
    elif j.kind == "CustomJoint":
        for ax in j.axes:
            rotation = ax.name.startswith("rotation")
            what = f"{j.name} {ax.name}"
            f = ax.function or Function("Constant", value=0.0)
            if len(ax.coordinates) > 1:
                raise ConversionError(f"{osim.source}: CustomJoint {j.name!r} {ax.name}: a function of "
                                      f"{len(ax.coordinates)} coordinates cannot be mapped")
            name = ax.coordinates[0] if ax.coordinates else None
            if name is not None and name not in osim.coordinates:
                raise ConversionError(f"{osim.source}: CustomJoint {j.name!r} {ax.name}: no coordinate {name!r}")
            if name is not None and osim.coordinates[name].locked:
                value = float(coords.composed(name, f)[1](np.array([coords.default(name)]))[0])
                sources.append(f"{ax.name} locked at {mjcf.num(value)}")
                f, name = Function("Constant", value=value), None
            if name is None or f.is_constant():
                value = float(evaluate(f, np.zeros(1))[0])
                if value == 0.0:
                    continue
                sources.append(f"{ax.name} constant {mjcf.num(value)}")
                if rotation:
                    K = axis_angle(ax.axis, value)
                    for h in hinges:
                        h[0] = K.T @ h[0]
                    C = C @ K
                else:
                    t0 += value * np.asarray(ax.axis) / np.linalg.norm(ax.axis)
                continue
            if name not in coords.coupled and f.is_identity():
                primary(name, "hinge" if rotation else "slide", ax.axis, what)
                continue
            ind, fn = coords.composed(name, f)
            fit = fit_polynomial(fn, *coords.range(ind))
            a = list(fit.coefficients)
            if name in coords.coupled and f.is_identity():
                jname = name
            else:
                jname = f"{j.name}_{ax.name}"
            if not rotation:
                t0 += a[0] * np.asarray(ax.axis) / np.linalg.norm(ax.axis)
                a[0] = 0.0
                slides.append([np.asarray(ax.axis, float), jname, None, "", (ind, fn, fit, tuple(a), what)])
            else:
                if a[0] != 0.0:  # Rot(a, a0 + p) = Rot(a, a0) Rot(a, p): a0 joins the constant rotations
                    K = axis_angle(ax.axis, a[0])
                    for h in hinges:
                        h[0] = K.T @ h[0]
                    C = C @ K
                    a[0] = 0.0
                hinges.append([np.asarray(ax.axis, float), jname, None, "", (ind, fn, fit, tuple(a), what)])
    elif j.kind != "WeldJoint":
        raise ConversionError(f"{osim.source}: {j.kind} {j.name!r} cannot be mapped")

    R_body = R_F @ C
    p_body = p_F + R_F @ t0
    comment = (f"{body_rec.name}: {j.kind} {j.name!r}, parent frame {_pose_comment(osim, j.parent_frame)}"
               + (f"; {', '.join(sources)}" if sources else ""))
    orient = None
    if not np.allclose(R_body, np.eye(3), atol=0, rtol=0):
        frame = osim.frames[j.parent_frame]
        same = np.array_equal(C, np.eye(3)) and frame.parent is not None and \
            osim.frames[frame.parent].parent is None
        orient = ("euler", frame.orientation) if same else ("quat", quat(R_body))
    body = mjcf.Body(body_rec.name, tuple(float(v) for v in p_body), orient, comment)
    for axis_F, name, rng, text, dep in slides:
        axis = C.T @ axis_F
        body.joints.append(mjcf.Joint(name, "slide", tuple(_clean(axis)), rng, text))
        if dep is not None:
            _dependent(layout, name, dep, coords, body, "slide")
    for axis, name, rng, text, dep in hinges:
        body.joints.append(mjcf.Joint(name, "hinge", tuple(_clean(axis)), rng, text))
        if dep is not None:
            _dependent(layout, name, dep, coords, body, "hinge")
    I = body_rec.inertia
    if body_rec.mass > 0:
        text = "mass, mass_center, inertia (about the mass center)"
        d = sorted(I[:3])
        if not any(I[3:]) and d[0] + d[1] < d[2]:
            text += (f"; its diagonal {mjcf.nums(I[:3])} breaks the triangle inequality, MuJoCo's balanceinertia "
                     f"makes each {mjcf.num(sum(I[:3]) / 3)}")
        body.inertial = mjcf.Inertial(body_rec.mass_center, body_rec.mass, (I[0], I[1], I[2], I[3], I[4], I[5]), text)
    if not (np.array_equal(R_C, np.eye(3)) and not p_C.any()):
        R_inv = R_C.T
        body.content = (tuple(float(v) for v in -R_inv @ p_C), ("quat", quat(R_inv)))
        body.content_comment = f"the joint's child frame {_pose_comment(osim, j.child_frame)} undone"
    parent = layout.bodies[parent_path]
    parent.bodies.append(body)
    layout.bodies[child_path] = body


def _clean(axis):
    return [0.0 if abs(v) < 1e-15 else float(v) for v in axis]


def _dependent(layout: Layout, joint: str, dep, coords: _Coordinates, body, kind) -> None:
    ind, fn, fit, polycoef, what = dep
    if ind not in layout.coordinates:
        raise ConversionError(f"{coords.osim.source}: {what} follows coordinate {ind!r}, which no joint before it "
                              "moves as q itself")
    if tuple(polycoef) == (0.0, 1.0, 0.0, 0.0, 0.0):
        raise ConversionError(f"{coords.osim.source}: {what} equals coordinate {ind!r}: a second joint for one "
                              "coordinate is not supported")
    layout.dependents.append(Dependent(joint, layout.coordinates[ind], what, fn, fit))
    unit = "rad" if kind == "hinge" else "m"
    layout.equalities.append(mjcf.Equality(joint, layout.coordinates[ind], polycoef,
                                           f"{what} = f({ind}): quartic fit on [{fit.lo:.4g}, {fit.hi:.4g}], "
                                           f"max error {fit.max_error:.2e} {unit}"))
    layout.defaults[joint] = float(np.polynomial.polynomial.polyval(coords.default(ind), polycoef))


def moving_point(osim: OsimModel, layout: Layout, point, pos_R_p) -> mjcf.Body:
    """A body for ``MovingPathPoint`` ``point`` in its frame (R, p in the body's content), with
    one slide per moving axis held to its coordinate."""
    coords = _Coordinates(osim)
    R, p = pos_R_p
    a0, slides = np.zeros(3), []
    for k, (cname, f) in enumerate(point.moving):
        if f is None:
            raise ConversionError(f"{osim.source}: MovingPathPoint {point.name!r} has no {'xyz'[k]}_location")
        if cname is None or f.is_constant():
            a0[k] = float(evaluate(f, np.zeros(1))[0])
            continue
        if cname not in osim.coordinates:
            raise ConversionError(f"{osim.source}: MovingPathPoint {point.name!r}: no coordinate {cname!r}")
        ind, fn = coords.composed(cname, f)
        fit = fit_polynomial(fn, *coords.range(ind))
        a = list(fit.coefficients)
        a0[k], a[0] = a[0], 0.0
        slides.append((k, ind, fn, fit, tuple(a)))
    body = mjcf.Body(point.name, tuple(float(v) for v in R @ a0 + p), ("quat", quat(R)) if not np.array_equal(R, np.eye(3)) else None,
                     f"MovingPathPoint {point.name}: its location functions' values at 0, a slide per moving axis")
    body.inertial = mjcf.Inertial((0.0, 0.0, 0.0), MOVING_MASS, (1e-12, 1e-12, 1e-12, 0.0, 0.0, 0.0),
                                  f"{MOVING_MASS} kg: massless in OpenSim, MuJoCo needs a mass on a moving body")
    for k, ind, fn, fit, a in slides:
        name = f"{point.name}_{'xyz'[k]}"
        axis = [0.0, 0.0, 0.0]
        axis[k] = 1.0
        body.joints.append(mjcf.Joint(name, "slide", tuple(axis), None, ""))
        _dependent(layout, name, (ind, fn, fit, a, f"MovingPathPoint {point.name} {'xyz'[k]}_location"), coords, body, "slide")
    return body
