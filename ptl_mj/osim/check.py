"""``--check``: a converted model against OpenSim 4.6 running its ``.osim``, through OpenSim's API.

1. Geometry: for each muscle, a grid over the coordinates it spans (the others at their default
   values): musculotendon length and moment arms (MuJoCo's tendon Jacobian, through the joints
   that follow a coordinate, against OpenSim's central-difference slope −∂L/∂q). OpenSim's own
   path jumps (a wrap engaging or letting go, a conditional point switching) are found on the grid
   lines (a step in L beyond :data:`JUMP` above its neighbours' steps) and listed; the figures are
   given over the whole grid and away from the jumps (the two grid postures beside each).
2. Forward dynamics: :data:`PATTERNS` from rest at the middle of the coordinate ranges, muscles in
   equilibrium, :data:`DURATION` s: joint coordinates and tendon forces at every 1 ms sample. Where
   wrap objects were substituted or left out, the runs are repeated with those wraps off on both
   sides (the muscles, bodies, joints and the exact wraps alone).

Writes ``report.json``, one figure per muscle (``MUSCLE.png``: OpenSim's and MuJoCo's length and
moment-arm curves) and returns the report; :func:`summary` gives the worst figures as lines.
"""

from __future__ import annotations

import itertools
import platform
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from ptl_mj.files import write_json
from ptl_mj.provenance import cpu_model

JUMP = 5e-4  # m: a step of OpenSim's path length this much beyond its neighbours' is a jump
DURATION = 1.0  # s per forward-dynamics pattern
POINTS = {1: 81, 2: (41, 11), 3: 13}  # grid points per spanned coordinate (2: the first one, then the second)
PATTERNS = ("constant 0.1", "co-contraction 0.3", "steps")


def _excitation(pattern: str, groups: np.ndarray):
    n = len(groups)
    if pattern == "constant 0.1":
        return lambda t: np.full(n, 0.1)
    if pattern == "co-contraction 0.3":
        return lambda t: np.full(n, 0.3)
    return lambda t: np.where(groups, 0.05 + 0.08 * (t >= 0.3), 0.05 + 0.1 * (t >= 0.6))


def _grid_axes(physics, i, defaults):
    rng = physics.joint_range()
    cols = list(np.flatnonzero(physics.muscle_spans()[i]))
    if len(cols) == 1:
        counts = [POINTS[1]]
    elif len(cols) == 2:
        counts = list(POINTS[2])
    else:
        counts = [POINTS.get(len(cols), 7) if len(cols) > 3 else POINTS[3]] * len(cols)
    return cols, [np.linspace(*rng[j], n) for j, n in zip(cols, counts)]


def _jumps(L: np.ndarray, R: np.ndarray, axes, cols, names, muscle) -> tuple[list, np.ndarray]:
    """Jumps of OpenSim's length along each grid axis (a step beyond what its slopes at both ends
    predict, trapezoidally, by more than :data:`JUMP`), and a mask of the postures beside one."""
    near = np.zeros(L.shape, bool)
    found = []
    for a in range(L.ndim):
        h = axes[a][1] - axes[a][0]
        d = np.diff(L, axis=a)
        slope = -R[..., a]
        predicted = h * (np.take(slope, range(0, L.shape[a] - 1), axis=a) + np.take(slope, range(1, L.shape[a]), axis=a)) / 2
        for idx in zip(*np.nonzero(np.abs(d - predicted) > JUMP)):
            k = idx[a]
            others = {names[cols[b]]: round(float(axes[b][idx[b]]), 4) for b in range(L.ndim) if b != a}
            found.append({"muscle": muscle, "coordinate": names[cols[a]],
                          "between": [round(float(axes[a][k]), 4), round(float(axes[a][k + 1]), 4)],
                          "at": others, "step_beyond_slopes_mm": round(float((d - predicted)[idx]) * 1e3, 3)})
            for kk in (k, k + 1):
                sl = list(idx)
                sl[a] = kk
                near[tuple(sl)] = True
    return found, near


def geometry(physics, ref) -> tuple[dict, list, dict]:
    """Per muscle: figures of ΔL and Δr; OpenSim's jumps; curves for the figures (kinematics only:
    the muscle callbacks are suspended meanwhile)."""
    from ptl_mj.physics.model import callbacks_suspended

    with callbacks_suspended():
        return _geometry(physics, ref)


def _geometry(physics, ref) -> tuple[dict, list, dict]:
    names = physics.joint_names()
    defaults = np.array([ref.model.getCoordinateSet().get(n).getDefaultValue() for n in names])
    cache: dict[tuple, tuple] = {}
    out, jumps, curves = {}, [], {}
    for i, muscle in enumerate(physics.muscle_names()):
        cols, axes = _grid_axes(physics, i, defaults)
        shape = tuple(len(a) for a in axes)
        Lm, Lo = np.empty(shape), np.empty(shape)
        Rm, Ro = np.empty(shape + (len(cols),)), np.empty(shape + (len(cols),))
        for idx in itertools.product(*[range(n) for n in shape]):
            q = defaults.copy()
            q[cols] = [axes[a][k] for a, k in enumerate(idx)]
            key = (tuple(q), tuple(cols))
            if key not in cache:
                cache[key] = (ref.lengths(q), ref.slopes(q, columns=cols))
            lo, so = cache[key]
            physics.set_joint_angles(q)
            Lm[idx] = physics.data.ten_length[physics.model_ids.tendons[i]]
            Rm[idx] = physics.moment_arms()[i, cols]
            Lo[idx], Ro[idx] = lo[i], so[i, cols]
        found, near = _jumps(Lo, Ro, axes, cols, names, muscle)
        jumps += found
        dl, dr = np.abs(Lm - Lo), np.abs(Rm - Ro).max(axis=-1)
        away = ~near

        def stats(mask):
            if not mask.any():
                return None
            return {"max_abs_dL_mm": round(float(dl[mask].max()) * 1e3, 4), "mean_abs_dL_mm": round(float(dl[mask].mean()) * 1e3, 4),
                    "max_abs_dr_mm": round(float(dr[mask].max()) * 1e3, 4), "mean_abs_dr_mm": round(float(dr[mask].mean()) * 1e3, 4),
                    "postures": int(mask.sum())}
        out[muscle] = {"coordinates": [names[c] for c in cols], "grid": list(shape),
                       "all": stats(np.ones(shape, bool)), "away_from_jumps": stats(away)}
        curves[muscle] = (cols, axes, Lm, Lo, Rm, Ro)
    return out, jumps, curves


def _without(text: str, wraps) -> str:
    for w in wraps:
        text = re.sub(rf'\s*<geom geom="{re.escape(w)}"[^>]*/>', "", text)
    return text


def _locked(text: str, values: dict) -> str:
    """``text`` with joint equalities holding the joints in ``values`` at those values."""
    from ptl_mj.osim.mjcf import EQUALITY_SOLIMP, EQUALITY_SOLREF, num

    lines = "".join(f'    <joint joint1="{j}" polycoef="{num(v)} 0 0 0 0" solref="{EQUALITY_SOLREF}" '
                    f'solimp="{EQUALITY_SOLIMP}"/>\n' for j, v in values.items())
    if "<equality>" in text:
        return text.replace("<equality>\n", "<equality>\n" + lines, 1)
    return text.replace("  <tendon>", f"  <equality>\n{lines}  </equality>\n  <tendon>", 1)


def dynamics(xml_text: str, osim_path, inactive=(), patterns=PATTERNS, duration=DURATION) -> dict:
    """Each pattern's max |Δq| (deg for hinges, mm for slides) and max |ΔF| (% F0) against OpenSim.
    Coordinates no muscle spans (a floating pelvis) are held at their start on both sides."""
    import mujoco

    from ptl_mj.osim.reference import OpenSimModel
    from ptl_mj.physics.model import load_physics

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "model.xml"
        path.write_text(_without(xml_text, inactive))
        p = load_physics(path)
        rng = p.joint_range()
        start = rng.mean(axis=1)
        free = ~p.muscle_spans().any(axis=0)
        lock = {n: float(v) for n, v, f in zip(p.joint_names(), start, free) if f}
        if lock:
            p.free()
            path.write_text(_locked(_without(xml_text, inactive), lock))
            p = load_physics(path)
    try:
        names = p.muscle_names()
        ref = OpenSimModel(osim_path, muscles=names, coordinates=p.joint_names(), inactive=inactive)
        p.set_joint_angles(start)
        r0 = p.moment_arms()
        j_main = np.abs(r0).sum(axis=0).argmax()
        groups = r0[:, j_main] > 0
        m = p.model.ptr
        hinge = np.array([int(m.jnt_type[c[0]]) == int(mujoco.mjtJoint.mjJNT_HINGE) for c in p.model_ids.coordinates])
        scale = np.where(hinge, 180 / np.pi, 1e3)
        f0 = m.actuator_dynprm[p.model_ids.muscles, 0]
        out = {}
        for pattern in patterns:
            u = _excitation(pattern, groups)
            sim = ref.simulate(start, u, duration, locked=tuple(lock))
            bad = ~np.isfinite(sim["angles"]).all(axis=1)
            n_ok = int(np.argmax(bad)) if bad.any() else sim["time"].size
            p.set_joint_angles(start)
            p.set_excitation(u(0.0))
            p.equilibrate_muscles()
            n = n_ok
            q, f = np.empty((n, len(start))), np.empty((n, len(names)))
            q[0], f[0] = p.joint_angles(), p.tendon_forces()
            for k in range(1, n):
                p.set_excitation(u(sim["time"][k - 1]))
                p.step()
                q[k], f[k] = p.joint_angles(), p.tendon_forces()
            dq = np.abs(q - sim["angles"][:n]).max(axis=0) * scale
            dF = np.abs(f - sim["tendon_force"][:n]) / f0
            df = dF.max(axis=0)
            out[pattern] = {"compared_s": round(float(sim["time"][n - 1]), 3),
                            "opensim_failed_at_s": None if n == sim["time"].size else round(float(sim["time"][n]), 3),
                            "max_abs_dq": {c: round(float(v), 4) for c, v in zip(p.joint_names(), dq)},
                            "mean_abs_dF_percent_F0": round(float(dF.mean()) * 100, 4),
                            "max_abs_dq_unit": {c: ("deg" if h else "mm") for c, h in zip(p.joint_names(), hinge)},
                            "max_abs_dF_percent_F0": {mu: round(float(v) * 100, 4) for mu, v in zip(names, df)},
                            "within_ranges": bool(((q >= rng[:, 0]) & (q <= rng[:, 1])).all())}
        return {"start": [round(float(v), 4) for v in start], "duration_s": duration, "held": sorted(lock),
                "excitations": "piecewise constant per 1 ms step; groups by the sign of the moment arm about "
                               f"{p.joint_names()[j_main]}", "patterns": out}
    finally:
        p.free()


def figures(curves: dict, names, folder: Path) -> list[str]:
    """One PNG per muscle: L and r against its first coordinate, OpenSim dashed, MuJoCo solid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ptl_mj.files import atomic_output

    written = []
    for muscle, (cols, axes, Lm, Lo, Rm, Ro) in curves.items():
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.4))
        x = axes[0]
        others = range(Lm.shape[1]) if Lm.ndim > 1 else [None]
        picks = sorted(set(np.linspace(0, len(others) - 1, min(3, len(others))).round().astype(int))) if Lm.ndim > 1 else [None]
        for k in picks:
            sl = (slice(None),) + ((k,) + (0,) * (Lm.ndim - 2) if k is not None else ())
            label = "" if k is None else f"{names[cols[1]]} = {axes[1][k]:.2f}"
            line, = a1.plot(x, Lm[sl] * 1e3, label=f"MuJoCo {label}".strip())
            a1.plot(x, Lo[sl] * 1e3, "--", color=line.get_color(), label=f"OpenSim {label}".strip())
            a2.plot(x, Rm[sl + (0,)] * 1e3, color=line.get_color())
            a2.plot(x, Ro[sl + (0,)] * 1e3, "--", color=line.get_color())
        a1.set(xlabel=names[cols[0]], ylabel="musculotendon length (mm)", title=muscle)
        a2.set(xlabel=names[cols[0]], ylabel=f"moment arm about {names[cols[0]]} (mm)")
        a1.legend(fontsize=7)
        fig.tight_layout()
        target = folder / f"{muscle}.png"
        with atomic_output(target) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        written.append(target.name)
    return written


def run(conversion, xml_text: str, folder) -> dict:
    """The whole check of ``conversion`` (its MJCF ``xml_text``) into ``folder``; returns the report."""
    import mujoco
    import opensim

    from ptl_mj.osim.reference import OpenSimModel
    from ptl_mj.physics.model import load_physics

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "model.xml"
        path.write_text(xml_text)
        physics = load_physics(path)
    try:
        ref = OpenSimModel(conversion.osim.source, muscles=physics.muscle_names(), coordinates=physics.joint_names())
        geo, jumps, curves = geometry(physics, ref)
        names = physics.joint_names()
    finally:
        physics.free()
    report = {"model": conversion.osim.name, "conversion": conversion.report(), "geometry": geo, "opensim_jumps": jumps}
    report["dynamics"] = dynamics(xml_text, conversion.osim.source)
    substituted = sorted({w for c in conversion.choices for w in c.what.split(", ")
                          if conversion.osim.wrap_objects.get(w) is not None})
    off = [w for w in substituted if conversion.osim.wrap_objects[w].kind == "WrapEllipsoid"
           or not re.search(rf'<geom geom="{re.escape(w)}"', xml_text)]
    if off:
        report["dynamics_substituted_wraps_off"] = dict(dynamics(xml_text, conversion.osim.source, inactive=off),
                                                        wraps_off=off)
    report["figures"] = figures(curves, names, folder)
    report["check_seconds"] = round(time.perf_counter() - start, 1)
    report["versions"] = {"opensim": opensim.__version__, "mujoco": mujoco.__version__, "python": platform.python_version()}
    report["machine"] = {"cpu": cpu_model(), "date": time.strftime("%Y-%m-%d")}
    write_json(folder / "report.json", report)
    return report


def summary(report: dict, worst: int = 3) -> list[str]:
    """Lines with the worst figures of a report."""
    lines = []
    geo = report["geometry"]
    for key, what in (("max_abs_dL_mm", "length"), ("max_abs_dr_mm", "moment arm")):
        ranked = sorted(geo.items(), key=lambda kv: -(kv[1]["away_from_jumps"] or kv[1]["all"])[key])[:worst]
        lines.append(f"worst {what} (away from OpenSim's jumps): " + ", ".join(
            f"{m} {(v['away_from_jumps'] or v['all'])[key]:.3f} mm" for m, v in ranked))
    for label in ("dynamics", "dynamics_substituted_wraps_off"):
        if label not in report:
            continue
        for pattern, v in report[label]["patterns"].items():
            mdq = max(v["max_abs_dq"].items(), key=lambda kv: kv[1])
            mdf = max(v["max_abs_dF_percent_F0"].items(), key=lambda kv: kv[1])
            unit = v["max_abs_dq_unit"][mdq[0]]
            failed = f"; OpenSim's integration failed at {v['opensim_failed_at_s']} s" if v["opensim_failed_at_s"] else ""
            lines.append(f"{label.replace('_', ' ')}, {pattern}: max |dq| {mdq[1]:.3f} {unit} ({mdq[0]}), "
                         f"max |dF| {mdf[1]:.3f} % F0 ({mdf[0]}), mean |dF| {v['mean_abs_dF_percent_F0']:.3f} % F0{failed}")
    if report["opensim_jumps"]:
        lines.append(f"OpenSim's own path jumps on the grid: {len(report['opensim_jumps'])} (listed in report.json)")
    return lines
