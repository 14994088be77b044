"""Read a 4.0-format ``.osim`` (``OpenSimDocument Version >= 40000``) into typed records.

Only reading happens here: every element the converter needs becomes a frozen dataclass, and
every element it cannot map (another force or muscle class, a contact geometry, a controller, a
constraint other than ``CoordinateCouplerConstraint``) is listed in :attr:`OsimModel.unsupported`
with its class and name, for :mod:`.convert` to refuse or skip by name.
"""

from __future__ import annotations

import dataclasses
import math
import posixpath
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ptl_mj.files import InputError
from ptl_mj.osim.functions import SUPPORTED, Function

GROUND = "/ground"
JOINTS = ("WeldJoint", "PinJoint", "SliderJoint", "CustomJoint")
WRAPS = ("WrapCylinder", "WrapSphere", "WrapEllipsoid")
POINTS = ("PathPoint", "ConditionalPathPoint", "MovingPathPoint")


class ConversionError(InputError):
    """An ``.osim`` the converter cannot read or map; the message names the element or file."""


@dataclasses.dataclass(frozen=True)
class Frame:
    """A ``PhysicalOffsetFrame`` (or a body, with ``parent`` None): pose in its parent frame."""

    path: str
    parent: str | None
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float] = (0.0, 0.0, 0.0)  # body-fixed X-Y-Z Euler angles (rad)


@dataclasses.dataclass(frozen=True)
class Geometry:
    name: str
    frame: str  # path of the frame it is attached to
    mesh_file: str
    scale: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class WrapObject:
    name: str
    kind: str  # WrapCylinder, WrapSphere, WrapEllipsoid
    body: str  # path of the body (or ground)
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float]  # xyz_body_rotation
    quadrant: str
    active: bool
    radius: float = 0.0
    length: float = 0.0
    dimensions: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Body:
    name: str
    path: str
    mass: float
    mass_center: tuple[float, float, float]
    inertia: tuple[float, ...]  # Ixx Iyy Izz Ixy Ixz Iyz about the mass center


@dataclasses.dataclass(frozen=True)
class Coordinate:
    name: str
    joint: str
    default: float
    range: tuple[float, float]
    clamped: bool
    locked: bool
    prescribed: bool


@dataclasses.dataclass(frozen=True)
class TransformAxis:
    name: str  # rotation1..3, translation1..3
    coordinates: tuple[str, ...]
    axis: tuple[float, float, float]
    function: Function | None


@dataclasses.dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent_frame: str
    child_frame: str
    coordinates: tuple[str, ...]
    axes: tuple[TransformAxis, ...] = ()


@dataclasses.dataclass(frozen=True)
class Coupler:
    """``CoordinateCouplerConstraint``: dependent = scale * f(independent)."""

    name: str
    independent: tuple[str, ...]
    dependent: str
    function: Function
    scale: float
    enforced: bool


@dataclasses.dataclass(frozen=True)
class PathPoint:
    name: str
    kind: str  # PathPoint, ConditionalPathPoint, MovingPathPoint
    frame: str
    location: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coordinate: str | None = None  # ConditionalPathPoint: the coordinate and its active range
    range: tuple[float, float] | None = None
    moving: tuple[tuple[str | None, Function | None], ...] = ()  # MovingPathPoint: (coordinate, function) for x, y, z


@dataclasses.dataclass(frozen=True)
class PathWrap:
    name: str
    wrap_object: str
    range: tuple[int, int]  # 1-based path point indices; (-1, -1): the whole path


@dataclasses.dataclass(frozen=True)
class Muscle:
    name: str
    properties: dict  # the Thelen2003Muscle's numeric properties present in the file, by OpenSim name
    flags: dict  # its boolean properties present in the file
    points: tuple[PathPoint, ...]
    wraps: tuple[PathWrap, ...]


@dataclasses.dataclass(frozen=True)
class Marker:
    name: str
    frame: str
    location: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class OsimModel:
    name: str
    source: Path
    gravity: tuple[float, float, float]
    credits: str
    frames: dict  # path -> Frame (bodies, ground and every PhysicalOffsetFrame)
    bodies: tuple[Body, ...]
    geometry: tuple[Geometry, ...]
    wrap_objects: dict  # name -> WrapObject
    joints: tuple[Joint, ...]
    coordinates: dict  # name -> Coordinate, in file order
    couplers: tuple[Coupler, ...]
    muscles: tuple[Muscle, ...]
    markers: tuple[Marker, ...]
    unsupported: tuple[tuple[str, str], ...]  # (class, name) of each element that cannot be mapped

    def frame_in_body(self, path: str) -> tuple[str, np.ndarray, np.ndarray]:
        """(body path, R, p): the frame at ``path`` in its body's (or ground's) coordinates."""
        R, p = np.eye(3), np.zeros(3)
        seen = set()
        while True:
            frame = self.frames.get(path)
            if frame is None:
                raise ConversionError(f"{self.source}: no frame {path!r} (bodies, ground and PhysicalOffsetFrames)")
            if frame.parent is None:
                return path, R, p
            if path in seen:
                raise ConversionError(f"{self.source}: frame {path!r} is its own parent")
            seen.add(path)
            Rf = rotation_xyz(frame.orientation)
            R, p = Rf @ R, Rf @ p + np.asarray(frame.translation)
            path = frame.parent


def rotation_xyz(angles) -> np.ndarray:
    """OpenSim's body-fixed X-Y-Z rotation (MuJoCo's ``euler`` with its default ``eulerseq="xyz"``)."""
    out = np.eye(3)
    for k, a in enumerate(angles):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        out = out @ r
    return out


# --------------------------------------------------------------------------- XML helpers
class _Reader:
    def __init__(self, source: Path):
        self.source = source

    def fail(self, element, what: str):
        name = element.get("name") if element is not None else None
        label = f"{element.tag} {name!r}" if name else (element.tag if element is not None else "")
        raise ConversionError(f"{self.source}: {label}: {what}")

    def text(self, element, tag: str, default: str | None = None) -> str:
        child = element.find(tag)
        if child is None or child.text is None:
            if default is None:
                self.fail(element, f"<{tag}> is missing")
            return default
        return child.text.strip()

    def floats(self, element, tag: str, n: int | None = None, default=None) -> tuple[float, ...]:
        raw = self.text(element, tag, None if default is None else "")
        if raw == "" and default is not None:
            return tuple(default)
        try:
            values = tuple(float(v) for v in raw.split())
        except ValueError:
            self.fail(element, f"<{tag}> must hold numbers, got {raw!r}")
        if n is not None and len(values) != n:
            self.fail(element, f"<{tag}> needs {n} numbers, got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            self.fail(element, f"<{tag}> must be finite, got {raw!r}")
        return values

    def flag(self, element, tag: str, default: bool) -> bool:
        raw = self.text(element, tag, "true" if default else "false").lower()
        if raw not in ("true", "false", "1", "0"):
            self.fail(element, f"<{tag}> must be true or false, got {raw!r}")
        return raw in ("true", "1")

    def function(self, element, owner) -> Function:
        kind = element.tag
        if kind not in SUPPORTED:
            self.fail(owner, f"function {kind} is not supported (supported: {', '.join(SUPPORTED)})")
        if kind == "Constant":
            return Function(kind, value=self.floats(element, "value", 1)[0])
        if kind in ("LinearFunction", "PolynomialFunction"):
            coef = self.floats(element, "coefficients")
            if kind == "LinearFunction" and len(coef) != 2:
                self.fail(owner, "LinearFunction needs 2 coefficients (slope, intercept)")
            return Function(kind, coefficients=coef)
        if kind == "MultiplierFunction":
            holder = element.find("function")
            inner = list(holder) if holder is not None else []
            if len(inner) != 1:
                self.fail(owner, "MultiplierFunction needs one <function>")
            return Function(kind, scale=self.floats(element, "scale", 1, default=(1.0,))[0],
                            inner=self.function(inner[0], owner))
        x, y = self.floats(element, "x"), self.floats(element, "y")
        if len(x) != len(y) or not x or any(b <= a for a, b in zip(x, x[1:])):
            self.fail(owner, f"{kind} needs increasing x and as many y ({len(x)} x, {len(y)} y)")
        return Function(kind, x=x, y=y)


def _resolve(owner: str, socket: str) -> str:
    path = posixpath.normpath(posixpath.join(owner, socket))
    return "/" + path.lstrip("/")


def _objects(element, tag: str):
    holder = element.find(tag) if element is not None else None
    if holder is None:
        return []
    objects = holder.find("objects")
    return list(objects) if objects is not None else []


def read(path) -> OsimModel:
    """Parse ``path``; :class:`ConversionError` names the file and element of anything malformed."""
    source = Path(path)
    try:
        root = ET.parse(source).getroot()
    except FileNotFoundError:
        raise ConversionError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise ConversionError(f"{source}: is a directory, not an .osim file") from None
    except ET.ParseError as err:
        raise ConversionError(f"{source}: malformed XML ({err})") from None
    except OSError as err:
        raise ConversionError(f"{source}: cannot be read ({err.strerror or err})") from None
    r = _Reader(source)
    if root.tag != "OpenSimDocument" or root.find("Model") is None:
        raise ConversionError(f"{source}: not an OpenSim model (no <OpenSimDocument><Model>)")
    version = root.get("Version", "")
    if not version.isdigit() or int(version) < 40000:
        raise ConversionError(f"{source}: OpenSimDocument Version={version!r}: only the 4.0 format "
                              "(Version 40000 and later) is read; open and save it in OpenSim 4 first")
    model = root.find("Model")
    unsupported: list[tuple[str, str]] = []
    frames: dict[str, Frame] = {GROUND: Frame(GROUND, None)}
    geometry: list[Geometry] = []
    wraps: dict[str, WrapObject] = {}

    def offset_frame(element, owner: str) -> None:
        fpath = f"{owner}/{element.get('name')}"
        frames[fpath] = Frame(fpath, _resolve(fpath, r.text(element, "socket_parent")),
                              r.floats(element, "translation", 3, (0, 0, 0)), r.floats(element, "orientation", 3, (0, 0, 0)))
        attached(element, fpath)

    def attached(element, fpath: str) -> None:
        holder = element.find("attached_geometry")
        for g in list(holder) if holder is not None else []:
            if g.tag == "Mesh":
                geometry.append(Geometry(g.get("name", ""), fpath, r.text(g, "mesh_file"),
                                         r.floats(g, "scale_factors", 3, (1, 1, 1))))
        comps = element.find("components")
        for c in list(comps) if comps is not None else []:
            if c.tag == "PhysicalOffsetFrame":
                offset_frame(c, fpath)
            else:
                unsupported.append((c.tag, c.get("name", "")))

    def wrap_set(element, bpath: str) -> None:
        for w in _objects(element, "WrapObjectSet"):
            if w.tag not in WRAPS:
                unsupported.append((w.tag, w.get("name", "")))
                continue
            name = w.get("name", "")
            common = dict(name=name, kind=w.tag, body=bpath, translation=r.floats(w, "translation", 3, (0, 0, 0)),
                          rotation=r.floats(w, "xyz_body_rotation", 3, (0, 0, 0)),
                          quadrant=r.text(w, "quadrant", "all"), active=r.flag(w, "active", True))
            if w.tag == "WrapCylinder":
                wraps[name] = WrapObject(**common, radius=r.floats(w, "radius", 1)[0], length=r.floats(w, "length", 1)[0])
            elif w.tag == "WrapSphere":
                wraps[name] = WrapObject(**common, radius=r.floats(w, "radius", 1)[0])
            else:
                wraps[name] = WrapObject(**common, dimensions=r.floats(w, "dimensions", 3))

    ground = model.find("Ground")
    if ground is not None:
        attached(ground, GROUND)
        wrap_set(ground, GROUND)
    bodies = []
    for b in _objects(model, "BodySet"):
        bpath = f"/bodyset/{b.get('name')}"
        frames[bpath] = Frame(bpath, None)
        bodies.append(Body(b.get("name"), bpath, r.floats(b, "mass", 1)[0], r.floats(b, "mass_center", 3, (0, 0, 0)),
                           r.floats(b, "inertia", 6, (0, 0, 0, 0, 0, 0))))
        attached(b, bpath)
        wrap_set(b, bpath)

    joints, coordinates = [], {}
    for j in _objects(model, "JointSet"):
        jpath = f"/jointset/{j.get('name')}"
        frames_el = j.find("frames")
        for f in list(frames_el) if frames_el is not None else []:
            offset_frame(f, jpath)
        names = []
        for c in list(j.find("coordinates")) if j.find("coordinates") is not None else []:
            rng = r.floats(c, "range", 2, (-math.pi, math.pi))
            if rng[0] > rng[1]:
                r.fail(c, f"<range> {rng[0]} > {rng[1]}")
            coordinates[c.get("name")] = Coordinate(c.get("name"), j.get("name"), r.floats(c, "default_value", 1, (0.0,))[0],
                                                    rng, r.flag(c, "clamped", False), r.flag(c, "locked", False),
                                                    r.flag(c, "prescribed", False))
            names.append(c.get("name"))
        if j.tag not in JOINTS:
            raise ConversionError(f"{source}: {j.tag} {j.get('name')!r}: this joint type cannot be mapped to MuJoCo "
                                  f"hinges and slides (supported: {', '.join(JOINTS)})")
        axes = []
        if j.tag == "CustomJoint":
            st = j.find("SpatialTransform")
            for a in list(st) if st is not None else []:
                fns = [e for e in a if e.tag not in ("coordinates", "axis")]
                coords = tuple(r.text(a, "coordinates", "").split())
                axes.append(TransformAxis(a.get("name"), coords, r.floats(a, "axis", 3),
                                          r.function(fns[0], j) if fns else None))
        joints.append(Joint(j.get("name"), j.tag, _resolve(jpath, r.text(j, "socket_parent_frame")),
                            _resolve(jpath, r.text(j, "socket_child_frame")), tuple(names), tuple(axes)))

    couplers = []
    for c in _objects(model, "ConstraintSet"):
        if c.tag != "CoordinateCouplerConstraint":
            unsupported.append((c.tag, c.get("name", "")))
            continue
        holder = c.find("coupled_coordinates_function")
        fns = list(holder) if holder is not None else []
        if len(fns) != 1:
            r.fail(c, "<coupled_coordinates_function> needs one function")
        couplers.append(Coupler(c.get("name"), tuple(r.text(c, "independent_coordinate_names").split()),
                                r.text(c, "dependent_coordinate_name"), r.function(fns[0], c),
                                r.floats(c, "scale_factor", 1, (1.0,))[0], r.flag(c, "isEnforced", True)))

    muscles = []
    for f in _objects(model, "ForceSet"):
        if f.tag != "Thelen2003Muscle":
            unsupported.append((f.tag, f.get("name", "")))
            continue
        muscles.append(_muscle(r, f))
    markers = []
    for mk in _objects(model, "MarkerSet"):
        owner = f"/markerset/{mk.get('name')}"
        markers.append(Marker(mk.get("name"), _resolve(owner, r.text(mk, "socket_parent_frame")), r.floats(mk, "location", 3)))
    for tag in ("ContactGeometrySet", "ControllerSet", "ComponentSet"):
        unsupported.extend((e.tag, e.get("name", "")) for e in _objects(model, tag))
    gravity = r.floats(model, "gravity", 3, (0, -9.80665, 0))
    return OsimModel(model.get("name", source.stem), source, gravity, r.text(model, "credits", ""), frames,
                     tuple(bodies), tuple(geometry), wraps, tuple(joints), coordinates, tuple(couplers),
                     tuple(muscles), tuple(markers), tuple(unsupported))


def _muscle(r: _Reader, f) -> Muscle:
    name = f.get("name")
    owner = f"/forceset/{name}/geometrypath"
    gp = f.find("GeometryPath")
    if gp is None:
        r.fail(f, "no <GeometryPath> (a function-based path cannot be mapped to a MuJoCo tendon)")
    points = []
    for p in _objects(gp, "PathPointSet"):
        if p.tag not in POINTS:
            r.fail(f, f"path point {p.tag} {p.get('name')!r} is not supported (supported: {', '.join(POINTS)})")
        pname = p.get("name")
        frame = _resolve(f"{owner}/{pname}", r.text(p, "socket_parent_frame"))
        if p.tag == "MovingPathPoint":
            moving = []
            for axis in "xyz":
                holder = p.find(f"{axis}_location")
                coord = p.find(f"socket_{axis}_coordinate")
                fns = list(holder) if holder is not None else []
                moving.append((posixpath.basename(coord.text.strip()) if coord is not None and coord.text else None,
                               r.function(fns[0], p) if fns else None))
            points.append(PathPoint(pname, p.tag, frame, moving=tuple(moving)))
        elif p.tag == "ConditionalPathPoint":
            points.append(PathPoint(pname, p.tag, frame, r.floats(p, "location", 3),
                                    posixpath.basename(r.text(p, "socket_coordinate")), r.floats(p, "range", 2)))
        else:
            points.append(PathPoint(pname, p.tag, frame, r.floats(p, "location", 3)))
    wraps = []
    for w in _objects(gp, "PathWrapSet"):
        rng = r.floats(w, "range", 2, (-1, -1))
        wraps.append(PathWrap(w.get("name", ""), r.text(w, "wrap_object"), (int(rng[0]), int(rng[1]))))
    numeric, flags = {}, {}
    for child in f:
        if child.tag in ("GeometryPath",) or len(child):
            continue
        text = (child.text or "").strip()
        if text.lower() in ("true", "false"):
            flags[child.tag] = text.lower() == "true"
        else:
            try:
                numeric[child.tag] = float(text)
            except ValueError:
                pass
    return Muscle(name, numeric, flags, tuple(points), tuple(wraps))
