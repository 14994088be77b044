"""Off-screen videos of motions: ``python -m ptl_mj.render SOURCE --out motion.mp4 [--preset NAME|PATH]``.

SOURCE is a run directory (its ``trajectory.npz`` is replayed, labelled with the directory's
name), a trajectory ``.npz`` (replayed without the policy) or a checkpoint ``.pt`` (its policy
is rolled out in its task, then replayed). ``--compare SOURCE ...`` puts several runs of one task
side by side. Replay poses the arm from ``theta``, the ghost arm from ``theta_target`` and colours
each muscle's tendon by ``activation`` (blue 0 → red 1); frame k shows the 1 ms sample nearest to
k/fps. Presets (``render/*.toml``) set camera, size, fps and overlays.

Rendering is off screen with OSMesa (``MUJOCO_GL=osmesa`` unless another backend is chosen);
MP4 (H.264) or GIF through mediapy and ffmpeg (``imageio-ffmpeg``'s when none is on the PATH).
Each output is written to a temporary file beside it and renamed when complete: a failed render
leaves no partial file.
"""

from ptl_mj.viz import gl

gl.prefer_osmesa()  # before anything imports MuJoCo

import argparse  # noqa: E402
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from ptl_mj.files import OutputError, atomic_output  # noqa: E402,F401  (OutputError is part of this API)
from ptl_mj.viz import presets  # noqa: E402
from ptl_mj.rundir import load_trajectory  # noqa: E402

VIDEO_SUFFIXES = (".mp4", ".gif")


@dataclasses.dataclass
class Motion:
    """One trajectory ready to draw: samples t = 0..T and the numbers the overlays show."""

    label: str
    task: str
    d: int
    t: np.ndarray  # (T+1,) s
    theta: np.ndarray  # (T+1, 2) rad, actual
    theta_target: np.ndarray  # (T+1, 2) rad, phased target
    activation: np.ndarray  # (T+1, 4)
    hand: np.ndarray  # (T+1, 2) m, the hand at theta
    path: np.ndarray  # (T+1, 2) m, the hand along the precise trajectory
    error_deg: np.ndarray  # (T+1, 2) θ_T − θ in degrees
    hand_error_cm: np.ndarray  # (T+1,) hand to the target posture's hand
    path_error_cm: np.ndarray  # (T+1,) hand to the precise trajectory's hand

    @classmethod
    def from_trajectory(cls, traj: dict, label: str, hand_at) -> "Motion":
        """``traj`` in :mod:`ptl_mj.suite.rollout`'s format; ``hand_at(theta)`` gives hand (x, z) in m."""
        arrays = {k: np.asarray(traj[k], float) for k in ("t", "theta", "theta_target", "theta_precise",
                                                          "activation")}
        for key, value in arrays.items():
            if not np.isfinite(value).all():
                bad = int(np.flatnonzero(~np.isfinite(value).reshape(len(value), -1).all(axis=1))[0])
                raise ValueError(f"{label}: {key} is not finite at sample {bad}")
        theta, target = arrays["theta"], arrays["theta_target"]
        hand, path = hand_at(theta), hand_at(arrays["theta_precise"])
        return cls(label=label, task=str(traj.get("task", "")), d=int(traj.get("d", 0)), t=arrays["t"],
                   theta=theta, theta_target=target, activation=arrays["activation"], hand=hand, path=path,
                   error_deg=np.degrees(target - theta),
                   hand_error_cm=100 * np.linalg.norm(hand_at(target) - hand, axis=-1),
                   path_error_cm=100 * np.linalg.norm(path - hand, axis=-1))


# -- sources
def load_source(source) -> tuple[dict, str]:
    """(trajectory, label) of a run directory, a trajectory ``.npz`` or a checkpoint ``.pt``."""
    path = Path(source)
    if path.is_dir():
        traj = path / "trajectory.npz"
        if not traj.is_file():
            hint = (f"; to roll out its policy, render {path / 'checkpoint.pt'}"
                    if (path / "checkpoint.pt").is_file() else "")
            raise FileNotFoundError(f"run directory {path} has no trajectory.npz{hint}")
        return load_trajectory(traj), path.resolve().name
    if not path.exists():
        raise FileNotFoundError(f"source not found: {path}")
    if path.suffix == ".npz":
        return load_trajectory(path), path.stem
    if path.suffix == ".pt":
        label = path.parent.resolve().name if path.stem == "checkpoint" else path.stem
        return rollout_checkpoint(path), label
    raise ValueError(f"{path}: a source is a run directory, a trajectory .npz or a checkpoint .pt")


def rollout_checkpoint(path) -> dict:
    """Roll the policy of checkpoint ``path`` out in its task (``ptl_mj.learn.learner.load_policy``)."""
    try:
        from ptl_mj.learn.learner import load_policy
    except ModuleNotFoundError as err:
        if err.name != "ptl_mj.learn.learner":
            raise
        raise RuntimeError(f"{path}: rendering a checkpoint rolls its policy out with "
                           "ptl_mj.learn.learner.load_policy, and ptl_mj.learn.learner is not available here; "
                           "render the run directory or its trajectory.npz instead") from None
    except ImportError as err:
        raise RuntimeError(f"{path}: ptl_mj.learn.learner has no load_policy ({err})") from None
    from ptl_mj import suite
    from ptl_mj.suite.rollout import record_episode

    policy = load_policy(path)
    task, kwargs = policy.task_name, dict(policy.task_kwargs or {})
    env = suite.load("ptl_arm", task, task_kwargs=kwargs)
    try:
        print(f"render: rolling out {path} on {task} ({env.task.steps * env.physics.timestep():g} s)",
              file=sys.stderr, flush=True)
        return record_episode(env, policy, task_name=task)
    finally:
        env.physics.free()


# -- sampling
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


# -- output


def use_ffmpeg() -> str:
    """The ffmpeg mediapy will run: the PATH's, else imageio-ffmpeg's."""
    import mediapy

    found = shutil.which("ffmpeg")
    if found:
        mediapy.set_ffmpeg(found)
        return found
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as err:
        raise RuntimeError(f"no ffmpeg to encode the video ({err}); install the Debian package ffmpeg "
                           "or the Python package imageio-ffmpeg") from None
    mediapy.set_ffmpeg(exe)
    return exe


class Progress:
    """A progress line on stderr for long renders: rewritten in place on a terminal, else every 5 s."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = self.last = time.perf_counter()

    def update(self, n: int) -> None:
        now = time.perf_counter()
        if not self.enabled or (now - self.last < (0.5 if self.tty else 5.0) and n < self.total):
            return
        self.last = now
        rate = n / max(now - self.start, 1e-9)
        msg = f"render: frame {n}/{self.total}, {rate:.1f} frames/s, {(self.total - n) / rate:.0f} s left"
        self.stream.write(f"\r{msg}   " if self.tty else msg + "\n")
        self.stream.flush()

    def done(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# -- rendering
def render(sources, out, preset="default", poster=None, poster_at: float | None = None,
           labels=(), progress: bool = True) -> dict:
    """Render ``sources`` side by side (one source: one run) into the video ``out`` (.mp4 or .gif).

    A source is a path (see :func:`load_source`) or a ``(trajectory, label)`` pair; ``labels``
    replace the first sources' labels. ``poster``: also
    write the frame at ``poster_at`` s (default the last) as a PNG. ``preset``: a name, a path or a
    :class:`~ptl_mj.viz.presets.Preset`. Returns frames, width, height, fps, motion_s, wall_s.
    """
    start = time.perf_counter()
    if not isinstance(preset, presets.Preset):
        preset = presets.load(preset)
    if not sources:
        raise ValueError("nothing to render: give at least one source")
    with contextlib.ExitStack() as stack:
        video = stack.enter_context(atomic_output(out, VIDEO_SUFFIXES))
        still = stack.enter_context(atomic_output(poster, (".png",))) if poster else None
        runs = [s if isinstance(s, tuple) else load_source(s) for s in sources]
        runs = [(traj, label) for (traj, _), label in zip(runs, labels)] + runs[len(labels):]
        stats = _write(runs, video, preset, still, poster_at, progress)
    stats["wall_s"] = time.perf_counter() - start
    return stats


def _write(runs, video: Path, preset, still, poster_at, progress) -> dict:
    tasks = sorted({str(traj.get("task", "")) for traj, _ in runs} - {""})
    if len(tasks) > 1:
        raise ValueError(f"runs side by side must share a task, got {', '.join(tasks)}")
    gl.require_gl()
    import mediapy

    from ptl_mj.viz import overlay
    from ptl_mj.viz.scene import ArmView

    use_ffmpeg()
    n = len(runs)
    cols = min(preset.columns, n)
    rows = -(-n // cols)
    tile_h, tile_w = preset.tile_size()
    height, width = rows * tile_h, cols * tile_w
    with ArmView(preset, preset.height, preset.width) as view:
        motions = [Motion.from_trajectory(traj, label, view.hand_at) for traj, label in runs]
        t0 = min(m.t[0] for m in motions)
        end = max(m.t[-1] for m in motions)
        frames = [frame_indices(m.t, preset.fps, end) for m in motions]
        count = min(len(f) for f in frames)
        panels = [overlay.Panel(m, preset.panel_width, preset.height) if preset.overlay == "panel" else None
                  for m in motions]
        poster_frame = count - 1 if poster_at is None else int(np.clip(round((poster_at - t0) * preset.fps),
                                                                       0, count - 1))
        canvas = np.full((height, width, 3), 248, np.uint8)
        if video.suffix.lower() == ".gif":
            options = {"codec": "gif"}
        else:
            options = {"codec": "h264", "qp": preset.qp, "ffmpeg_args": ["-movflags", "+faststart"]}
        bar = Progress(count, progress)
        with mediapy.VideoWriter(video, (height, width), fps=preset.fps, **options) as writer:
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
                    mediapy.write_image(still, canvas)
                bar.update(f + 1)
        bar.done()
    return {"frames": count, "width": width, "height": height, "fps": preset.fps, "motion_s": float(end - t0)}


def benchmark(seconds: float = 10.0, preset="default") -> dict:
    """Render a hand-made ``seconds`` s motion (:mod:`ptl_mj.control.open_loop`) to a scratch MP4; time it.

    ``frames_per_s`` counts everything from opening the output to the finished file (GL context,
    drawing, overlays, encoding); the rollout that makes the motion is not timed.
    """
    from ptl_mj.control.open_loop import trajectory

    preset = preset if isinstance(preset, presets.Preset) else presets.load(preset)
    traj = trajectory(duration=seconds)
    with tempfile.TemporaryDirectory(prefix="ptl_mj_bench_") as scratch:
        out = Path(scratch) / "bench.mp4"
        stats = render([(traj, "open loop")], out, preset, progress=False)
        size = out.stat().st_size
    return {"frames_per_s": round(stats["frames"] / stats["wall_s"], 2), "frames": stats["frames"],
            "wall_s": round(stats["wall_s"], 2), "motion_s": seconds, "fps": preset.fps,
            "size": f"{stats['width']}x{stats['height']}", "preset": preset.name, "mp4_bytes": size,
            "gl": os.environ.get("MUJOCO_GL", "auto")}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.render", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", nargs="?", help="run directory, trajectory .npz or checkpoint .pt")
    parser.add_argument("--compare", nargs="+", metavar="SOURCE", default=[],
                        help="more runs of the same task, rendered side by side (after SOURCE, if given)")
    parser.add_argument("--out", required=True, help="video to write: .mp4 (H.264) or .gif")
    parser.add_argument("--preset", default=None,
                        help="preset name in render/ or a .toml path (default: default; compare with --compare)")
    parser.add_argument("--label", action="append", default=[], metavar="TEXT",
                        help="label of each source in order (default: the run directory's or file's name)")
    parser.add_argument("--poster", metavar="PNG", help="also write one frame as a PNG")
    parser.add_argument("--poster-at", type=float, metavar="S", help="time of the poster frame (default: the end)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    args = parser.parse_args(argv)
    sources = ([args.source] if args.source else []) + args.compare
    if not sources:
        parser.error("give a SOURCE or --compare SOURCE ...")
    if len(args.label) > len(sources):
        parser.error(f"{len(args.label)} labels for {len(sources)} sources")
    try:
        preset = presets.load(args.preset or ("compare" if len(sources) > 1 else "default"))
    except (ValueError, RuntimeError) as err:
        parser.error(str(err))
    try:
        stats = render(sources, args.out, preset, poster=args.poster, poster_at=args.poster_at,
                       labels=args.label, progress=not args.quiet)
    except KeyboardInterrupt:
        sys.exit("render: interrupted; nothing written")
    except (OSError, ValueError, RuntimeError, ArithmeticError) as err:
        sys.exit(f"render: error: {err}")
    size = Path(args.out).stat().st_size
    print(f"wrote {args.out} ({size / 1024:.0f} KiB): {stats['frames']} frames, {stats['width']}x{stats['height']}, "
          f"{stats['fps']:g} fps, {stats['motion_s']:g} s of motion, rendered in {stats['wall_s']:.1f} s"
          + (f"; poster {args.poster}" if args.poster else ""))


if __name__ == "__main__":
    main()
