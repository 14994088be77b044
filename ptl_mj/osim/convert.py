"""``.osim`` -> MJCF: the steps of :mod:`ptl_mj.osim` in order, and the one error type.

:func:`convert` reads the model (:mod:`.parse`), refuses what cannot be mapped (each element by
class and name, in one line; ``skip_unsupported`` leaves them out and lists them), builds the
bodies and joints (:mod:`.kinematics`), places path points, markers, wrap geoms and meshes,
chooses the substitutes MuJoCo needs (:mod:`.paths`), writes the Thelen actuators and returns the
MJCF text with what was measured on the way (:class:`Conversion`).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ptl_mj.osim import kinematics, mjcf, paths
from ptl_mj.osim.parse import ConversionError, OsimModel, read

__all__ = ["ConversionError", "Conversion", "Options", "convert", "THELEN_PROPERTIES"]

# OpenSim Thelen2003Muscle property -> ptl_mj.physics.muscle.MuscleParams field; a property the
# file leaves out takes MuscleParams' default, which is OpenSim 4.6's.
THELEN_PROPERTIES = {
    "max_isometric_force": "max_isometric_force",
    "optimal_fiber_length": "optimal_fiber_length",
    "tendon_slack_length": "tendon_slack_length",
    "pennation_angle_at_optimal": "pennation_angle",
    "max_contraction_velocity": "max_contraction_velocity",
    "activation_time_constant": "activation_time_constant",
    "deactivation_time_constant": "deactivation_time_constant",
    "minimum_activation": "minimum_activation",
    "FmaxTendonStrain": "tendon_strain_at_max_force",
    "FmaxMuscleStrain": "muscle_strain_at_max_force",
    "KshapeActive": "active_shape",
    "KshapePassive": "passive_shape",
    "Af": "force_velocity_shape",
    "Flen": "max_lengthening_force",
    "fv_linear_extrap_threshold": "fv_linear_threshold",
    "maximum_pennation_angle": "max_pennation_angle",
}
# Numeric properties that do not change the muscle's force (the initial state, CMC's scaling, the
# control bounds: excitations are [0, 1] here and activation never falls below minimum_activation).
NOT_FORCE = ("optimal_force", "default_activation", "default_fiber_length", "min_control", "max_control")
MESH_SUFFIXES = (".vtp", ".stl", ".obj")


@dataclasses.dataclass(frozen=True)
class Options:
    """``skip_unsupported``: leave out (and list) elements that cannot be mapped instead of refusing;
    ``skip_missing_meshes``: draw no mesh where a mesh file is not found; ``geometry``: more folders
    to look for meshes in (besides the model's folder and its ``Geometry``); ``hand``: the marker
    that becomes the site ``hand`` (default: the last marker on the deepest body that has one)."""

    skip_unsupported: bool = False
    skip_missing_meshes: bool = False
    geometry: tuple = ()
    hand: str | None = None
    fit_grid: int = 0  # points per coordinate for the substitutes' fits (0: paths.FIT_POINTS)


@dataclasses.dataclass
class Conversion:
    """The MJCF text, the model it came from and what the conversion measured."""

    text: str
    osim: OsimModel
    layout: kinematics.Layout
    skipped: list  # "Class 'name'" left out
    missing_meshes: list
    choices: list  # paths.Choice: wrap substitutes and conditional points, with their costs
    seconds: float

    def report(self) -> dict:
        return {
            "source": str(self.osim.source),
            "seconds": round(self.seconds, 3),
            "skipped": self.skipped,
            "missing_meshes": self.missing_meshes,
            "joint_fits": [{"joint": d.joint, "follows": d.independent, "what": d.what,
                            "polycoef": list(d.fit.coefficients), "range": [d.fit.lo, d.fit.hi],
                            "max_error": d.fit.max_error} for d in self.layout.dependents],
            "choices": [c.as_dict() for c in self.choices],
        }


def _refuse_unsupported(osim: OsimModel, options: Options) -> list[str]:
    items = [f"{kind} {name!r}" for kind, name in osim.unsupported]
    for m in osim.muscles:
        for flag, what in (("ignore_tendon_compliance", "a rigid tendon"), ("ignore_activation_dynamics",
                                                                            "no activation dynamics")):
            if m.flags.get(flag):
                raise ConversionError(f"{osim.source}: Thelen2003Muscle {m.name!r}: {flag} is true ({what}); "
                                      "ptl-mj's Thelen muscle has an elastic tendon and activation dynamics")
        if m.flags.get("appliesForce") is False:
            items.append(f"Thelen2003Muscle {m.name!r} (appliesForce false)")
    if items and not options.skip_unsupported:
        raise ConversionError(f"{osim.source}: cannot map {', '.join(items)} (only Thelen2003Muscle forces, "
                              "CoordinateCouplerConstraints and no contact or controllers); "
                              "--skip-unsupported leaves them out")
    return items


def _params(osim: OsimModel, m) -> tuple:
    from ptl_mj.physics.muscle import MuscleParams

    values = {field: m.properties[prop] for prop, field in THELEN_PROPERTIES.items() if prop in m.properties}
    try:
        params = MuscleParams(**values)
    except (TypeError, ValueError) as err:
        raise ConversionError(f"{osim.source}: Thelen2003Muscle {m.name!r}: {err}") from None
    missing = [p for p in THELEN_PROPERTIES if p not in m.properties]
    other = [f"{p} {mjcf.num(m.properties[p])}" for p in NOT_FORCE if p in m.properties]
    comment = f"Thelen2003Muscle {m.name}"
    if missing:
        comment += f"; OpenSim 4.6's defaults for {', '.join(missing)}"
    if other:
        comment += f"; not forces: {', '.join(other)}"
    return params, comment


def _unique(name: str, taken: set, prefix: str) -> str:
    out = name if name not in taken else f"{prefix}-{name}"
    k = 2
    while out in taken:
        out, k = f"{prefix}-{name}-{k}", k + 1
    taken.add(out)
    return out


def _place(osim: OsimModel, layout, frame: str):
    body, R, p = osim.frame_in_body(frame)
    return layout.bodies[body], R, p


def _depth(osim: OsimModel, body_path: str) -> int:
    parents = {osim.frame_in_body(j.child_frame)[0]: osim.frame_in_body(j.parent_frame)[0] for j in osim.joints}
    d = 0
    while body_path in parents:
        body_path, d = parents[body_path], d + 1
    return d


def _markers(osim: OsimModel, layout, sites: set, options: Options) -> None:
    hand = options.hand
    if hand is None and osim.markers:
        best = max(osim.markers, key=lambda mk: (_depth(osim, osim.frame_in_body(mk.frame)[0]), osim.markers.index(mk)))
        hand = best.name
    if hand is not None and hand not in {mk.name for mk in osim.markers}:
        raise ConversionError(f"{osim.source}: --hand {hand!r}: no such marker (markers: "
                              f"{', '.join(mk.name for mk in osim.markers) or 'none'})")
    for mk in osim.markers:
        body, R, p = _place(osim, layout, mk.frame)
        pos = tuple(float(v) for v in R @ np.asarray(mk.location) + p)
        body.sites.append(mjcf.Site(_unique(mk.name, sites, "marker"), pos, f"Marker {mk.name}", "marker"))
        if mk.name == hand:
            body.sites.append(mjcf.Site(_unique("hand", sites, "site"), pos, f"the hand: Marker {mk.name}"))


def _find_mesh(osim: OsimModel, name: str, options: Options) -> Path | None:
    folder = osim.source.parent
    for d in (folder, folder / "Geometry", *map(Path, options.geometry)):
        try:
            entries = {e.name.lower(): e for e in d.iterdir()}
        except OSError:
            continue
        for candidate in (name, Path(name).name):
            hit = entries.get(candidate.lower())
            if hit is not None and hit.is_file():
                return hit
    return None


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an ASCII VTK PolyData (.vtp) file (polygons fanned)."""
    try:
        root = ET.parse(path).getroot()
        piece = root.find("PolyData/Piece")
        arrays = {}
        for section in ("Points", "Polys"):
            for a in piece.find(section).iter("DataArray"):
                if a.get("format", "ascii") != "ascii":
                    raise ValueError(f"DataArray format {a.get('format')!r} (only ascii is read)")
                arrays[(section, a.get("Name") or "points")] = np.array((a.text or "").split(), dtype=float)
        vertices = arrays[("Points", "points")].reshape(-1, 3) if ("Points", "points") in arrays else \
            next(v for (s, _), v in arrays.items() if s == "Points").reshape(-1, 3)
        conn = arrays[("Polys", "connectivity")].astype(int)
        offsets = arrays[("Polys", "offsets")].astype(int)
    except (ET.ParseError, AttributeError, KeyError, StopIteration, ValueError, OSError) as err:
        raise ConversionError(f"{path}: not a mesh this converter reads (ASCII .vtp): {err}") from None
    faces, start = [], 0
    for end in offsets:
        poly = conn[start:end]
        faces.extend((poly[0], poly[i], poly[i + 1]) for i in range(1, len(poly) - 1))
        start = end
    return vertices, np.array(faces, dtype=int).reshape(-1, 3)


def _meshes(osim: OsimModel, layout, options: Options, geoms: set) -> tuple[list, list]:
    meshes, missing, loaded = [], [], {}
    for g in osim.geometry:
        path = _find_mesh(osim, g.mesh_file, options)
        if path is None:
            missing.append(g.mesh_file)
            continue
        if path.suffix.lower() != ".vtp":
            raise ConversionError(f"{path}: mesh {g.name!r}: only .vtp meshes are converted")
        if path not in loaded:
            v, f = read_mesh(path)
            loaded[path] = _unique(path.stem, {m.name for m in meshes}, "mesh")
            meshes.append(mjcf.Mesh(loaded[path], v, f, (1.0, 1.0, 1.0), f"{path.name}: {len(v)} vertices, {len(f)} triangles"))
        body, R, p = _place(osim, layout, g.frame)
        mesh_name = loaded[path]
        scaled = mesh_name
        if g.scale != (1.0, 1.0, 1.0):
            if (path, g.scale) not in loaded:
                loaded[(path, g.scale)] = _unique(f"{mesh_name}-scaled", {m.name for m in meshes}, "mesh")
                base = next(m for m in meshes if m.name == mesh_name)
                meshes.append(mjcf.Mesh(loaded[(path, g.scale)], base.vertices, base.faces, g.scale,
                                        f"{path.name} scaled {mjcf.nums(g.scale)}"))
            scaled = loaded[(path, g.scale)]
        body.geoms.append(mjcf.Geom(_unique(g.name or mesh_name, geoms, "geom"), "mesh", (), tuple(float(v) for v in p),
                                    ("quat", kinematics.quat(R)), f"Mesh {g.name} ({g.mesh_file}) on {g.frame}", "bone", scaled))
    if missing and not options.skip_missing_meshes:
        folders = [str(osim.source.parent), str(osim.source.parent / "Geometry"), *map(str, options.geometry)]
        raise ConversionError(f"{osim.source}: mesh files not found: {', '.join(sorted(set(missing)))} (looked in "
                              f"{', '.join(folders)}, any case); --geometry DIR adds a folder, --skip-missing-meshes "
                              "draws no mesh for them")
    return meshes, sorted(set(missing))


def convert(path, options: Options = Options()) -> Conversion:
    """Convert the ``.osim`` at ``path``; raises :class:`ConversionError` naming what cannot be mapped."""
    start = time.perf_counter()
    osim = read(path)
    if not osim.muscles:
        raise ConversionError(f"{osim.source}: no Thelen2003Muscle in its ForceSet")
    skipped = _refuse_unsupported(osim, options)
    layout = kinematics.build(osim)
    sites: set[str] = set()
    geoms: set[str] = set()
    routes = []
    for m in osim.muscles:
        if m.flags.get("appliesForce") is False:
            continue
        params, comment = _params(osim, m)
        points, bodies = [], {}
        for pt in m.points:
            body, R, p = _place(osim, layout, pt.frame)
            if pt.kind == "MovingPathPoint":
                holder = kinematics.moving_point(osim, layout, pt, (R, p))
                body.bodies.append(holder)
                pos, text = (0.0, 0.0, 0.0), f"MovingPathPoint {pt.name}: at its body's origin"
            else:
                holder = body
                pos = tuple(float(v) for v in R @ np.asarray(pt.location) + p)
                text = f"{pt.kind} {pt.name}" + (f" on {pt.frame}" if osim.frames[pt.frame].parent is not None else "")
                if pt.kind == "ConditionalPathPoint":
                    text += f", active for {pt.coordinate} in {mjcf.nums(pt.range)}"
            name = _unique(pt.name, sites, m.name)
            holder.sites.append(mjcf.Site(name, pos, text))
            points.append((pt, name))
            bodies[name] = (holder.name, pos)
        routes.append(paths.Route(m, params, comment, points, bodies))
    paths.add_wrap_geoms(osim, layout, routes, geoms)
    _markers(osim, layout, sites, options)
    meshes, missing = _meshes(osim, layout, options, geoms)
    header = _header(osim, skipped)
    gravity = tuple(float(v) for v in kinematics.axis_angle((1, 0, 0), math.pi / 2) @ np.asarray(osim.gravity))
    model = mjcf.Model(osim.name, header, gravity, f"gravity: the .osim's {mjcf.nums(osim.gravity)} (OpenSim's y up), "
                       "turned as the ground", layout.world, layout.equalities, [], [], meshes)
    choices = paths.choose(osim, layout, model, routes, options.fit_grid)
    for route in routes:
        model.tendons.append(mjcf.Tendon(route.muscle.name, route.elements, route.describe()))
        model.muscles.append(mjcf.Muscle(route.muscle.name, route.muscle.name, route.params, route.comment))
    _finish(model, layout)
    return Conversion(mjcf.write(model), osim, layout, skipped, missing, choices, time.perf_counter() - start)


def _header(osim: OsimModel, skipped) -> str:
    lines = [f"  {osim.name}: converted from {osim.source.name} by python -m ptl_mj.osim convert (docs/osim.md).",
             "",
             "  Every number is the .osim's unless its comment says how it was derived. OpenSim's y-up ground is",
             "  turned once (frame \"ground\", 90 deg about x). Joints are named like OpenSim's coordinates; joints that",
             "  follow a coordinate (splines, couplers, moving path points) are held by joint equalities, their",
             "  quartic fits' errors in the comments. Muscles: ptl_mj.physics's Thelen 2003 actuators (docs/own_arm.md)."]
    if osim.credits:
        lines += ["", f"  Credits of the source model: {osim.credits}"]
    if skipped:
        lines += ["", f"  Left out (--skip-unsupported): {', '.join(skipped)}"]
    return "\n".join(lines)


def compile_text(text: str):
    """A compiled ``mujoco.MjModel`` of MJCF ``text`` (in a temporary folder; nothing is left)."""
    import mujoco

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "model.xml"
        p.write_text(text)
        try:
            return mujoco.MjModel.from_xml_path(str(p))
        except ValueError as err:
            raise ConversionError(f"the MJCF written does not compile: {err}") from None


def _finish(model: mjcf.Model, layout) -> None:
    """The ``side`` camera from the bounding box at the reference pose, and the default keyframe."""
    import mujoco

    m = compile_text(mjcf.write(model))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    pts = np.vstack([d.xpos[1:], d.site_xpos]) if m.nsite else d.xpos[1:]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = (lo + hi) / 2
    extent = max(float(np.max(hi - lo)), 0.3)
    model.camera = ((center[0], center[1] - 2.2 * extent, center[2]), (1, 0, 0, 0, 0, 1))
    qpos = m.qpos0.copy()
    for name, value in layout.defaults.items():
        qpos[m.jnt_qposadr[m.joint(name).id]] = value
    model.keyframe = ("default", tuple(float(v) for v in qpos))
