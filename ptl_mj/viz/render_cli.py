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
leaves no partial file. Bad input (a source, a value, an output path) is one ``error: ...`` line
and exit status 2; a failure of the machine (no OpenGL, a full disk) exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ptl_mj import files
from ptl_mj.viz import gl, presets
from ptl_mj.viz.render import render  # imports no MuJoCo: the backend is still open to choose


def main(argv=None) -> None:
    """The command line of :func:`ptl_mj.viz.render.render` (see the module docstring)."""
    gl.prefer_osmesa()  # off screen even with a display, unless the user chose a backend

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
    except KeyboardInterrupt:  # as python -m ptl_mj.train: 130, the shell's code for Ctrl-C
        print("render: interrupted; nothing written", file=sys.stderr)
        sys.exit(130)
    except (ValueError, FileNotFoundError, files.OutputError) as err:  # bad input: a source, a value, a path
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except (OSError, RuntimeError, ArithmeticError) as err:  # the machine: no OpenGL, a full disk, ...
        print(f"error: {err}", file=sys.stderr)
        sys.exit(1)
    size = Path(args.out).stat().st_size
    print(f"wrote {args.out} ({size / 1024:.0f} KiB): {stats['frames']} frames, {stats['width']}x{stats['height']}, "
          f"{stats['fps']:g} fps, {stats['motion_s']:g} s of motion, rendered in {stats['wall_s']:.1f} s"
          + (f"; poster {args.poster}" if args.poster else ""))


if __name__ == "__main__":
    main()
