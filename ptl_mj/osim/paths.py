"""Muscle paths as MuJoCo spatial tendons, and the substitutes chosen by fitting the path.

MuJoCo wraps a tendon around spheres and infinite cylinders, one geom between two sites, and
has no conditional or moving sites. What it cannot express is replaced by the candidate whose
path fits best over the coordinates the muscle spans (a grid over their ranges, the others at
their default values; score: mean |ΔL| + mean |Δr| over the grid, r = −∂L/∂q):

- a wrap object goes into the path segment(s) where OpenSim 4.6 wraps it on that grid (from
  OpenSim's current path); a ``WrapEllipsoid`` becomes a sphere of one of its semi-axes or a
  cylinder along one of its axes with the radius of another, a ``WrapCylinder`` (finite in
  OpenSim) and a ``WrapSphere`` stay what they are; each with or without a side site on its
  quadrant; where two wraps fall in one segment, one of them (or none) is kept. Scored against
  OpenSim's path lengths and their slopes (OpenSim 4.6 is needed for a path with wrap objects).
- a ``ConditionalPathPoint`` is kept or left out for good, scored against the exact path (the
  point in where its coordinate is in range, out elsewhere), computed in MuJoCo.

``MovingPathPoint``s are sites on bodies that follow their coordinate (:mod:`.kinematics`).
Each choice is a :class:`Choice` with every candidate's score and the chosen one's cost.
"""

from __future__ import annotations

import dataclasses
import itertools
import tempfile
from pathlib import Path

import numpy as np

from ptl_mj.osim import kinematics, mjcf
from ptl_mj.osim.parse import ConversionError, OsimModel, rotation_xyz

FIT_POINTS = {1: 61, 2: 21, 3: 11}  # grid points per coordinate, by the number of coordinates spanned
FIT_POINTS_MORE = 7
SIDE_OFFSET = 1.5  # a side site sits this many radii from the wrap's centre, on its quadrant


@dataclasses.dataclass
class Route:
    """One muscle's path: its points' sites in order, and the tendon elements once chosen."""

    muscle: object
    params: object
    comment: str
    points: list  # (parse.PathPoint, site name)
    site_bodies: dict = dataclasses.field(default_factory=dict)  # site name -> (MuJoCo body name, pos)
    elements: list = None
    notes: list = dataclasses.field(default_factory=list)

    def describe(self) -> str:
        return f"GeometryPath of {self.muscle.name}" + (f"; {'; '.join(self.notes)}" if self.notes else "")


@dataclasses.dataclass
class Choice:
    """A substitute chosen by fitting: every candidate's score (m) and the chosen one's cost."""

    muscle: str
    what: str
    against: str
    grid: str
    chosen: str
    candidates: list  # (label, mean |dL|, mean |dr|)
    max_dl: float
    max_dr: float

    def as_dict(self) -> dict:
        return {"muscle": self.muscle, "what": self.what, "against": self.against, "grid": self.grid,
                "chosen": self.chosen, "max_abs_dL_m": self.max_dl, "max_abs_dr_m": self.max_dr,
                "candidates": [{"label": c[0], "mean_abs_dL_m": c[1], "mean_abs_dr_m": c[2]} for c in self.candidates]}


@dataclasses.dataclass
class _Variant:
    wrap: str
    label: str
    geom: mjcf.Geom
    side: mjcf.Site | None  # the quadrant's side site, if the quadrant applies to this shape
    body: mjcf.Body


_AXES = {"x": 0, "y": 1, "z": 2}


def _quadrant(q: str):
    """(axis index, sign) of an OpenSim quadrant ('x', '+x', '-y', ...), or None for 'all'."""
    q = q.strip().lower()
    if q in ("", "all"):
        return None
    sign = -1.0 if q.startswith("-") else 1.0
    return _AXES[q.lstrip("+-")], sign


def _variants(osim: OsimModel, layout, wrap) -> list[_Variant]:
    body = layout.bodies[wrap.body]
    R_w = rotation_xyz(wrap.rotation)
    pos = tuple(float(v) for v in wrap.translation)
    quadrant = _quadrant(wrap.quadrant)
    shapes = []  # (label, type, size, rotation of the geom's z in the wrap frame or None, radius)
    if wrap.kind == "WrapCylinder":
        shapes.append(("cylinder", "cylinder", (wrap.radius, wrap.length / 2), None, wrap.radius))
    elif wrap.kind == "WrapSphere":
        shapes.append(("sphere", "sphere", (wrap.radius,), None, wrap.radius))
    else:
        dims = wrap.dimensions
        for r in sorted(set(dims)):
            shapes.append((f"sphere r {mjcf.num(r)}", "sphere", (r,), None, r))
        for k in range(3):
            for r in sorted({dims[i] for i in range(3) if i != k}):
                align = {0: kinematics.axis_angle((0, 1, 0), np.pi / 2), 1: kinematics.axis_angle((1, 0, 0), -np.pi / 2),
                         2: np.eye(3)}[k]
                shapes.append((f"cylinder along {'xyz'[k]}, r {mjcf.num(r)}", "cylinder", (r, dims[k]), (k, align), r))
    out = []
    for label, kind, size, axis, radius in shapes:
        if axis is None:
            orient = ("euler", tuple(wrap.rotation)) if any(wrap.rotation) else None
            along = 2 if kind == "cylinder" else None
        else:
            orient = ("quat", kinematics.quat(R_w @ axis[1]))
            along = axis[0]
        source = (f"{wrap.kind} {wrap.name} (translation {mjcf.nums(wrap.translation)}, xyz_body_rotation "
                  f"{mjcf.nums(wrap.rotation)}, quadrant {wrap.quadrant})")
        if wrap.kind == "WrapCylinder":
            source += f", radius {mjcf.num(wrap.radius)}, length {mjcf.num(wrap.length)} (infinite in MuJoCo)"
        elif wrap.kind == "WrapEllipsoid":
            source += f", semi-axes {mjcf.nums(wrap.dimensions)}: substitute {label}"
        else:
            source += f", radius {mjcf.num(wrap.radius)}"
        geom = mjcf.Geom(f"{wrap.name}~{label}", kind, tuple(size), pos, orient, source, "wrap")
        sides = [None]
        if quadrant is not None and quadrant[0] != along:
            d = np.zeros(3)
            d[quadrant[0]] = quadrant[1] * SIDE_OFFSET * radius
            side_pos = tuple(float(v) for v in R_w @ d + np.asarray(wrap.translation))
            sides.append(mjcf.Site(f"{wrap.name}~{label}~side", side_pos,
                                   f"side site of {wrap.name}: quadrant {wrap.quadrant}, {SIDE_OFFSET} radii out", "wrap"))
        for side in sides:
            out.append(_Variant(wrap.name, label + (f", side {wrap.quadrant}" if side else ", no side site"),
                                geom, side, body))
    return out


def add_wrap_geoms(osim: OsimModel, layout, routes, geoms: set) -> None:
    """Attach every candidate geom (and side site) of the wrap objects the paths use; :func:`choose`
    removes the ones not chosen."""
    for route in routes:
        route.variants = {}
        for pw in route.muscle.wraps:
            w = osim.wrap_objects.get(pw.wrap_object)
            if w is None:
                raise ConversionError(f"{osim.source}: Thelen2003Muscle {route.muscle.name!r}: PathWrap {pw.name!r} "
                                      f"names no wrap object {pw.wrap_object!r}")
            if not w.active:
                route.notes.append(f"{w.kind} {w.name} inactive in the .osim: left out")
                continue
            if any(pt.kind != "PathPoint" for pt, _ in route.points):
                raise ConversionError(f"{osim.source}: Thelen2003Muscle {route.muscle.name!r}: a path with both wrap "
                                      "objects and conditional or moving path points is not supported")
            route.variants[pw.name] = (pw, _variants(osim, layout, w))


@dataclasses.dataclass(frozen=True)
class _Grid:
    """Postures (P, M) on a regular grid over the coordinates ``cols``, the others at their defaults."""

    postures: np.ndarray
    cols: list
    shape: tuple
    steps: tuple
    desc: str

    def slopes(self, lengths: np.ndarray) -> np.ndarray:
        """(P, len(cols)) −∂L/∂q by differences along the grid (central inside, one-sided at the edges)."""
        L = lengths.reshape(self.shape)
        grads = np.gradient(L, *self.steps) if len(self.shape) > 1 else [np.gradient(L, self.steps[0])]
        return -np.stack([g.ravel() for g in grads], axis=1)


def _grid(names, ranges, defaults, spanned, n_fit) -> _Grid:
    cols = [j for j in range(len(names)) if spanned[j]]
    n = n_fit or FIT_POINTS.get(len(cols), FIT_POINTS_MORE)
    axes = [np.linspace(*ranges[j], n) for j in cols]
    grid = []
    for values in itertools.product(*axes):
        q = np.array(defaults, float)
        q[cols] = values
        grid.append(q)
    desc = " x ".join(f"{n} {names[j]}" for j in cols) + (
        ", others at their default values" if len(cols) < len(names) else "") + "; slopes by grid differences"
    return _Grid(np.array(grid), cols, (n,) * len(cols), tuple(float(a[1] - a[0]) for a in axes), desc)


def _evaluate(model: mjcf.Model, tendons: list, params: list, grid_fn):
    """Lengths (P, T) of candidate ``tendons`` over the postures ``grid_fn(physics)`` gives, from a
    model with one muscle per candidate (``params``: each one's MuscleParams; the muscles are not
    simulated: only the kinematics are computed, the muscle callbacks suspended)."""
    from ptl_mj.physics.model import Physics, callbacks_suspended

    trial = dataclasses.replace(model, tendons=list(tendons),
                                muscles=[mjcf.Muscle(t.name, t.name, p) for t, p in zip(tendons, params)], meshes=[])
    with tempfile.TemporaryDirectory() as d, callbacks_suspended():
        path = Path(d) / "candidates.xml"
        path.write_text(mjcf.write(trial))
        try:
            physics = Physics.from_xml_path(str(path))
        except ValueError as err:
            raise ConversionError(f"the candidate paths do not compile: {err}") from None
        try:
            grid = grid_fn(physics)
            lengths = np.empty((len(grid), len(tendons)))
            for k, q in enumerate(grid):
                physics.set_joint_angles(q)
                lengths[k] = physics.data.ten_length[physics.model_ids.tendons]
            return lengths, physics.joint_names()
        finally:
            physics.free()


def _score(dl, dr):
    return float(np.mean(np.abs(dl))), float(np.mean(np.abs(dr)))


def choose(osim: OsimModel, layout, model: mjcf.Model, routes, n_fit: int = 0) -> list[Choice]:
    """Set every route's tendon elements, fitting what needs a substitute; returns the choices."""
    choices: list[Choice] = []
    for route in routes:
        route.elements = [("site", s) for _, s in route.points]
    conditional = [r for r in routes if any(pt.kind == "ConditionalPathPoint" for pt, _ in r.points)]
    wrapped = [r for r in routes if getattr(r, "variants", None)]
    if conditional:
        choices += _choose_conditional(osim, model, conditional, n_fit)
    if wrapped:
        choices += _choose_wraps(osim, layout, model, wrapped, n_fit)
    _prune(layout, routes)
    return choices


def _coordinate_info(osim, names):
    ranges = [osim.coordinates[n].range for n in names]
    defaults = [osim.coordinates[n].default for n in names]
    return ranges, defaults


def _choose_conditional(osim, model, routes, n_fit) -> list[Choice]:
    tendons, index, params = [], [], []
    for r in routes:
        cond = [i for i, (pt, _) in enumerate(r.points) if pt.kind == "ConditionalPathPoint"]
        subsets = list(itertools.product((True, False), repeat=len(cond)))
        for subset in subsets:
            keep = {i for i, on in zip(cond, subset) if on}
            elements = [("site", s) for i, (_, s) in enumerate(r.points) if i not in cond or i in keep]
            tendons.append(mjcf.Tendon(f"{r.muscle.name}~{len(tendons)}", elements))
            index.append((r, cond, subset))
            params.append(r.params)
    spans_of = {}

    def grid_fn(physics):
        names = physics.joint_names()
        ranges, defaults = _coordinate_info(osim, names)
        spans = physics.muscle_spans()
        union = {}
        for t, (r, _, _) in enumerate(index):
            union[r.muscle.name] = union.get(r.muscle.name, np.zeros(len(names), bool)) | spans[t]
        grids = {}
        for name, sp in union.items():
            grids[name] = _grid(names, ranges, defaults, sp, n_fit)
            spans_of[name] = grids[name]
        return np.vstack([g.postures for g in grids.values()])

    L, names = _evaluate(model, tendons, params, grid_fn)
    out, offset = [], 0
    for r in routes:
        grid = spans_of[r.muscle.name]
        g, desc = grid.postures, grid.desc
        rows = slice(offset, offset + len(g))
        offset += len(g)
        ts = [t for t, (rr, _, _) in enumerate(index) if rr is r]
        cond = index[ts[0]][1]
        subsets = [index[t][2] for t in ts]
        active = np.array([[_in_range(q[names.index(r.points[i][0].coordinate)], r.points[i][0].range) for i in cond]
                           for q in g])
        exact_t = np.array([ts[subsets.index(tuple(a))] for a in map(tuple, active)])
        exact_L = L[rows][np.arange(len(g)), exact_t]
        exact_A = grid.slopes(exact_L)
        cands = []
        for t, subset in zip(ts, subsets):
            dl, dr = L[rows][:, t] - exact_L, grid.slopes(L[rows][:, t]) - exact_A
            cands.append((t, subset, *_score(dl, dr), float(np.abs(dl).max()), float(np.abs(dr).max())))
        best = min(cands, key=lambda c: c[2] + c[3])
        t, subset = best[0], best[1]
        keep = {i for i, on in zip(cond, subset) if on}
        r.elements = [("site", s) for i, (_, s) in enumerate(r.points) if i not in cond or i in keep]
        for i, on in zip(cond, subset):
            pt = r.points[i][0]
            r.notes.append(f"ConditionalPathPoint {pt.name} {'kept' if on else 'left out'} everywhere (fitted: "
                           f"max |dL| {best[4] * 1e3:.2f} mm, max |dr| {best[5] * 1e3:.2f} mm against the exact path)")

        def label(s):
            return ", ".join(f"{r.points[i][0].name} {'in' if on else 'out'}" for i, on in zip(cond, s))
        out.append(Choice(r.muscle.name, ", ".join(f"ConditionalPathPoint {r.points[i][0].name}" for i in cond),
                          "the exact conditional path in MuJoCo", desc, label(subset),
                          [(label(c[1]), c[2], c[3]) for c in cands], best[4], best[5]))
    return out


def _in_range(value, rng) -> bool:
    return rng[0] <= value <= rng[1]


def _choose_wraps(osim, layout, model, routes, n_fit) -> list[Choice]:
    from ptl_mj.osim.reference import OpenSimModel

    for r in routes:
        for pw, variants in r.variants.values():
            for v in variants:
                if v.geom not in v.body.geoms:
                    v.body.geoms.append(v.geom)
                if v.side is not None and v.side not in v.body.sites:
                    v.body.sites.append(v.side)
    # candidate tendons: each muscle's plain path, and each segment with each variant; a segment
    # whose two sites are on one body has a constant plain length (no tendon: it spans no joint)
    tendons, segs, static = [], [], {}
    for r in routes:
        sites = [s for _, s in r.points]
        tendons.append(mjcf.Tendon(f"{r.muscle.name}~plain", [("site", s) for s in sites]))
        segs.append((r, None, None))
        for k in range(len(sites) - 1):
            (b0, p0), (b1, p1) = r.site_bodies[sites[k]], r.site_bodies[sites[k + 1]]
            if b0 == b1:
                static[(r.muscle.name, k)] = float(np.linalg.norm(np.subtract(p0, p1)))
            else:
                tendons.append(mjcf.Tendon(f"{r.muscle.name}~{k}", [("site", sites[k]), ("site", sites[k + 1])]))
                segs.append((r, k, None))
            for pw, variants in r.variants.values():
                lo, hi = (pw.range if pw.range[0] > 0 else (1, len(sites)))
                if not lo - 1 <= k <= hi - 2:
                    continue
                for v in variants:
                    if b0 == b1 == v.body.name:
                        continue
                    tendons.append(mjcf.Tendon(f"{r.muscle.name}~{k}~{len(tendons)}",
                                               [("site", sites[k]), ("geom", v.geom.name, v.side.name if v.side else None),
                                                ("site", sites[k + 1])]))
                    segs.append((r, k, (pw, v)))
    grids, refs = {}, []

    def grid_fn(physics):
        names = physics.joint_names()
        refs.append(OpenSimModel(osim.source, muscles=[r.muscle.name for r in routes], coordinates=names))
        ranges, defaults = _coordinate_info(osim, names)
        spans = physics.muscle_spans()
        for t, (r, k, _) in enumerate(segs):
            if k is None:
                grids[r.muscle.name] = _grid(names, ranges, defaults, spans[t], n_fit)
        return np.vstack([g.postures for g in grids.values()])

    L, names = _evaluate(model, tendons, [seg[0].params for seg in segs], grid_fn)
    ref = refs[0]
    seen = {}  # OpenSim at each posture once: (lengths, wrapped segments) of every muscle
    for grid in grids.values():
        for q in grid.postures:
            key = tuple(q)
            if key not in seen:
                seen[key] = (ref.lengths(q), ref.wrapped_segments(q))
    out, offset = [], 0
    for i, r in enumerate(routes):
        grid = grids[r.muscle.name]
        g, desc = grid.postures, grid.desc
        rows = slice(offset, offset + len(g))
        offset += len(g)
        ref_L = np.array([seen[tuple(q)][0][i] for q in g])
        ref_A = grid.slopes(ref_L)
        wrapped = {}
        for q in g:
            for w, k in seen[tuple(q)][1][i]:
                wrapped.setdefault(w, set()).add(k)
        base = [t for t, (rr, k, opt) in enumerate(segs) if rr is r and k is None][0]
        options = {}  # segment -> [(label, tendon index or None (constant), (pw, v) or None)]
        for (name, k), _ in static.items():
            if name == r.muscle.name:
                options.setdefault(k, []).insert(0, ("no wrap", None, None))
        for t, (rr, k, opt) in enumerate(segs):
            if rr is not r or k is None:
                continue
            if opt is None:
                options.setdefault(k, []).insert(0, ("no wrap", t, None))
            elif k in wrapped.get(opt[0].wrap_object, ()):
                options.setdefault(k, []).append((f"{opt[1].wrap} {opt[1].label} in segment {k + 1}-{k + 2}", t, opt))
        options = {k: v for k, v in options.items() if len(v) > 1}
        for pw, _ in r.variants.values():
            if pw.wrap_object not in wrapped:
                r.notes.append(f"{pw.wrap_object}: OpenSim does not wrap it anywhere on the fit's grid, left out")
        if not options:
            continue
        def seg_L(k, t):
            return static[(r.muscle.name, k)] if t is None else L[rows][:, t]

        def seg_A(t):
            return 0.0 if t is None else grid.slopes(L[rows][:, t])

        plain = {k: opts[0][1] for k, opts in options.items()}
        cands = []
        for combo in itertools.product(*options.values()):
            Lc = L[rows][:, base].copy()
            Ac = grid.slopes(Lc)
            for k, (_, t, _) in zip(options, combo):
                Lc += seg_L(k, t) - seg_L(k, plain[k])
                Ac += seg_A(t) - seg_A(plain[k])
            dl, dr = Lc - ref_L, Ac - ref_A
            cands.append((combo, *_score(dl, dr), float(np.abs(dl).max()), float(np.abs(dr).max())))
        best = min(cands, key=lambda c: c[1] + c[2])
        chosen = {k: opt for k, (_, _, opt) in zip(options, best[0])}
        r.elements = []
        sites = [s for _, s in r.points]
        for k, s in enumerate(sites):
            r.elements.append(("site", s))
            if chosen.get(k) is not None:
                _, v = chosen[k]
                r.elements.append(("geom", v.geom.name, v.side.name if v.side else None))
        labels = [lab for lab, _, opt in best[0] if opt is not None] or ["no wrap"]
        r.notes.append(f"wraps fitted against OpenSim 4.6: {'; '.join(labels)} (max |dL| {best[3] * 1e3:.2f} mm, "
                       f"max |dr| {best[4] * 1e3:.2f} mm on the fit's grid, OpenSim's own jumps included)")
        out.append(Choice(r.muscle.name, ", ".join(sorted({pw.wrap_object for pw, _ in r.variants.values()})),
                          "OpenSim 4.6's path", desc, "; ".join(labels),
                          [("; ".join(lab for lab, _, opt in c[0] if opt is not None) or "no wrap", c[1], c[2])
                           for c in cands], best[3], best[4]))
    return out


def _prune(layout, routes) -> None:
    """Remove the candidate geoms and side sites no tendon uses; name each kept geom like its
    wrap object when only one of its substitutes is kept."""
    used = {e[1] for r in routes for e in r.elements if e[0] == "geom"}
    used_sites = {e[2] for r in routes for e in r.elements if e[0] == "geom" and e[2]}
    kept_by_wrap = {}
    for r in routes:
        for pw, variants in getattr(r, "variants", {}).values():
            for v in variants:
                if v.geom.name in used:
                    kept_by_wrap.setdefault(v.wrap, set()).add(v.geom.name)
    rename = {}
    for wrap, names in kept_by_wrap.items():
        if len(names) == 1:
            rename[next(iter(names))] = wrap

    def walk(body):
        body.geoms[:] = [g for g in body.geoms if g.cls != "wrap" or g.name in used]
        body.sites[:] = [s for s in body.sites if not (s.cls == "wrap" and "~" in s.name) or s.name in used_sites]
        for g in body.geoms:
            if g.name in rename:
                g.name = rename[g.name]
        for c in body.bodies:
            walk(c)
    walk(layout.world)
    for r in routes:
        r.elements = [("geom", rename.get(e[1], e[1]), e[2]) if e[0] == "geom" else e for e in r.elements]
