"""Off-screen videos of motions: :func:`render` draws trajectories frame by frame into one video.

Each run becomes a :class:`Motion` (the trajectory plus the numbers the overlays show); frame k
shows the 1 ms sample nearest to k/fps (:func:`frame_indices`). The arm is posed from ``theta``,
the ghost arm from ``theta_target``, and each muscle's tendon is coloured by ``activation``
(blue 0 → red 1; :mod:`ptl_mj.viz.scene`), with the preset's overlay beside or on it
(:mod:`ptl_mj.viz.overlay`); several runs of one task are tiled side by side. The preset
(:mod:`ptl_mj.viz.presets`) sets camera, size, fps and overlays; runs come from
:mod:`ptl_mj.viz.sources`, frames go to :mod:`ptl_mj.viz.video`.

The GL context is opened through :func:`ptl_mj.viz.gl.require_gl` (OSMesa unless another
backend was chosen; a missing library is an error that says what to install). The video and the
poster are written through :func:`ptl_mj.files.atomic_output`: a failed render leaves no partial
file, and an unwritable output fails before anything is drawn. The command line is
:mod:`ptl_mj.viz.render_cli` (``python -m ptl_mj.render``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time

import numpy as np

from ptl_mj.files import atomic_output
from ptl_mj.progress import Progress
from ptl_mj.viz import gl, presets, video
from ptl_mj.viz.sources import load_source


@dataclasses.dataclass
class Motion:
    """One trajectory ready to draw: samples t = 0..T and the numbers the overlays show."""

    label: str
    task: str
    d: int
    t: np.ndarray  # (T+1,) s
    theta: np.ndarray  # (T+1, M) rad, actual
    theta_target: np.ndarray  # (T+1, M) rad, phased target
    activation: np.ndarray  # (T+1, N)
    hand: np.ndarray  # (T+1, 2 or 3) m, the hand at theta
    path: np.ndarray  # (T+1, 2 or 3) m, the hand along the precise trajectory
    error_deg: np.ndarray  # (T+1, M) θ_T − θ in degrees
    hand_error_cm: np.ndarray  # (T+1,) hand to the target posture's hand
    path_error_cm: np.ndarray  # (T+1,) hand to the precise trajectory's hand
    muscles: tuple[str, ...]  # (N,) the model's muscle names, in its order (the physics' muscle_names())
    joints: tuple[str, ...]  # (M,) its joint coordinates (joint_names())

    @classmethod
    def from_trajectory(cls, traj: dict, label: str, hand_at, muscles, joints) -> "Motion":
        """``traj`` in :mod:`ptl_mj.suite.rollout`'s format; ``hand_at(theta)`` gives the hand in m;
        ``muscles``, ``joints``: the model's names (:class:`ptl_mj.viz.scene.ArmView` gives them),
        one per column of ``activation`` and of ``theta``."""
        arrays = {k: np.asarray(traj[k], float) for k in ("t", "theta", "theta_target", "theta_precise",
                                                          "activation")}
        for key, value in arrays.items():
            if not np.isfinite(value).all():
                bad = int(np.flatnonzero(~np.isfinite(value).reshape(len(value), -1).all(axis=1))[0])
                raise ValueError(f"{label}: {key} is not finite at sample {bad}")
        theta, target = arrays["theta"], arrays["theta_target"]
        muscles, joints = tuple(muscles), tuple(joints)
        for key, names in (("activation", muscles), ("theta", joints)):
            if arrays[key].ndim != 2 or arrays[key].shape[1] != len(names):
                raise ValueError(f"{label}: {key} has shape {arrays[key].shape}, but the model has "
                                 f"{len(names)} ({', '.join(names)})")
        hand, path = hand_at(theta), hand_at(arrays["theta_precise"])
        return cls(label=label, task=str(traj.get("task", "")), d=int(traj.get("d", 0)), t=arrays["t"],
                   theta=theta, theta_target=target, activation=arrays["activation"], hand=hand, path=path,
                   error_deg=np.degrees(target - theta),
                   hand_error_cm=100 * np.linalg.norm(hand_at(target) - hand, axis=-1),
                   path_error_cm=100 * np.linalg.norm(path - hand, axis=-1), muscles=muscles, joints=joints)


def frame_indices(t, fps: float, end: float | None = None) -> np.ndarray:
    """Indices of the samples nearest to the frame times t[0] + k/fps, k = 0, 1, ... up to ``end``
    (default t[-1]); frames after the last sample hold it."""
    t = np.asarray(t, float)
    end = t[-1] if end is None else end
    n = int(math.floor((end - t[0]) * fps + 1e-6)) + 1
    times = t[0] + np.arange(n) / fps
    if len(t) == 1:
        return np.zeros(n, int)
    i = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    return np.where(times - t[i - 1] <= t[i] - times, i - 1, i)


def render(sources, out, preset="default", poster=None, poster_at: float | None = None,
           labels=(), progress: bool = True) -> dict:
    """Render ``sources`` side by side (one source: one run) into the video ``out`` (.mp4 or .gif).

    A source is a path (see :func:`ptl_mj.viz.sources.load_source`) or a ``(trajectory, label)``
    pair; ``labels`` replace the first sources' labels. ``poster``: also write the frame at
    ``poster_at`` s (default the last) as a PNG. ``preset``: a name, a path or a
    :class:`~ptl_mj.viz.presets.Preset`. ``progress``: a :class:`ptl_mj.progress.Progress` line on
    stderr. Returns frames, width, height, fps, motion_s, wall_s. An output that cannot be
    written raises :class:`ptl_mj.files.OutputError` before anything is loaded or drawn.
    """
    start = time.perf_counter()
    if not isinstance(preset, presets.Preset):
        preset = presets.load(preset)
    if not sources:
        raise ValueError("nothing to render: give at least one source")
    with contextlib.ExitStack() as stack:
        out_tmp = stack.enter_context(atomic_output(out, video.VIDEO_SUFFIXES))
        still = stack.enter_context(atomic_output(poster, (".png",))) if poster else None
        runs = [s if isinstance(s, tuple) else load_source(s) for s in sources]
        runs = [(traj, label) for (traj, _), label in zip(runs, labels)] + runs[len(labels):]
        _check_poster_at(poster_at, runs)
        stats = _draw(runs, out_tmp, preset, still, poster_at, progress)
    stats["wall_s"] = time.perf_counter() - start
    return stats


def _check_poster_at(poster_at, runs) -> None:
    """A poster time must lie within the motion (the runs' first to last sample)."""
    if poster_at is None:
        return
    times = [np.asarray(traj["t"], float) for traj, _ in runs]
    start, end = min(t[0] for t in times), max(t[-1] for t in times)
    if not start <= poster_at <= end:
        raise ValueError(f"--poster-at {poster_at:g} s lies outside the motion, {start:g} to {end:g} s")


def _draw(runs, out, preset, still, poster_at, progress) -> dict:
    """Draw ``runs`` tiled into the video ``out`` (and the poster frame into ``still``)."""
    tasks = sorted({str(traj.get("task", "")) for traj, _ in runs} - {""})
    if len(tasks) > 1:
        raise ValueError(f"runs side by side must share a task, got {', '.join(tasks)}")
    models = sorted({str(traj.get("model", "arm")) for traj, _ in runs})  # no entry: the paper arm
    if len(models) > 1:
        raise ValueError(f"runs side by side must share a model, got {', '.join(models)}")
    gl.require_gl()
    from ptl_mj.viz import overlay  # after require_gl: these import MuJoCo
    from ptl_mj.viz.scene import ArmView

    n = len(runs)
    cols = min(preset.columns, n)
    rows = -(-n // cols)
    tile_h, tile_w = preset.tile_size()
    height, width = rows * tile_h, cols * tile_w
    with ArmView(preset, preset.height, preset.width, model=models[0]) as view:
        motions = [Motion.from_trajectory(traj, label, view.hand_at, view.muscle_names(), view.joint_names())
                   for traj, label in runs]
        t0 = min(m.t[0] for m in motions)
        end = max(m.t[-1] for m in motions)
        frames = [frame_indices(m.t, preset.fps, end) for m in motions]
        count = min(len(f) for f in frames)
        panels = [overlay.Panel(m, preset.panel_width, preset.height) if preset.overlay == "panel" else None
                  for m in motions]
        poster_frame = count - 1 if poster_at is None else int(np.clip(round((poster_at - t0) * preset.fps),
                                                                       0, count - 1))
        canvas = np.full((height, width, 3), 248, np.uint8)
        bar = Progress(count, what="frame", count_unit="frames", enabled=progress)
        with video.writer(out, height, width, preset.fps, preset.qp) as writer:
            for f in range(count):
                for i, (m, idx) in enumerate(zip(motions, frames)):
                    k = idx[f]
                    img = view.draw(m.theta[k], m.theta_target[k], m.activation[k], path=m.path,
                                    trail=m.hand[idx[:f + 1]])
                    if preset.overlay == "panel":
                        img = np.concatenate([img, panels[i].draw(k)], axis=1)
                    elif preset.overlay == "text":
                        img = overlay.text_box(img, m, k)
                    r, c = divmod(i, cols)
                    canvas[r * tile_h:(r + 1) * tile_h, c * tile_w:(c + 1) * tile_w] = img
                writer.add_image(canvas)
                if still is not None and f == poster_frame:
                    video.write_image(still, canvas)
                bar.update(f + 1)
        bar.close()
    return {"frames": count, "width": width, "height": height, "fps": preset.fps, "motion_s": float(end - t0)}
