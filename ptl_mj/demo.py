"""A short simulation of the muscle arm: ``python -m ptl_mj.demo [--duration S] [--excitation U U U U]``.

Starts hanging at rest, applies constant excitations (default: flex shoulder and elbow) and
prints joint angles, hand position and the four tendon forces (:class:`ptl_mj.physics.arm.Physics`).
``--figure PATH`` instead renders the arm off screen at rest and flexed (the README's picture),
written atomically (:func:`ptl_mj.files.atomic_output`); without a working OpenGL backend it
says what to install (:func:`ptl_mj.viz.gl.require_gl`).
"""

from __future__ import annotations

import argparse
import sys

from ptl_mj.commands import command
from ptl_mj.physics.arm import load_physics
from ptl_mj.physics.names import MUSCLES


@command()
def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.demo", description=__doc__)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds (default 2)")
    parser.add_argument("--excitation", type=float, nargs=4, default=[0.4, 0.05, 0.3, 0.05],
                        metavar="U", help="excitations in [0, 1], order: " + ", ".join(MUSCLES))
    parser.add_argument("--figure", metavar="PATH", help="render the arm to a PNG and exit")
    args = parser.parse_args(argv)
    if args.figure:
        try:
            return render_figure(args.figure)
        except OSError as err:  # an unwritable PATH (ptl_mj.files.OutputError)
            parser.error(str(err))
        except RuntimeError as err:  # no OpenGL (ptl_mj.viz.gl.GLUnavailable)
            sys.exit(f"python -m ptl_mj.demo: error: {err}")
    if not args.duration > 0:
        parser.error("--duration must be > 0")
    physics = load_physics()
    try:
        physics.set_excitation(args.excitation)
    except ValueError as err:
        parser.error(str(err))
    steps = int(round(args.duration / physics.timestep()))
    every = max(1, steps // 10)
    names = "".join(f"{n:>19}" for n in MUSCLES)
    print(f"{'t (s)':>6} {'θ1 (rad)':>9} {'θ2 (rad)':>9} {'hand x,z (m)':>15}{names}   [tendon force, N]")
    for k in range(steps + 1):
        if k % every == 0 or k == steps:
            x, z = physics.hand_position()
            th1, th2 = physics.joint_angles()
            forces = "".join(f"{f:19.1f}" for f in physics.tendon_forces())
            print(f"{physics.data.time:6.3f} {th1:9.4f} {th2:9.4f} {x:7.3f},{z:7.3f}{forces}")
        if k < steps:
            physics.step()
    physics.free()


def render_figure(path: str) -> None:
    """The arm at rest and flexed, side by side, as an image at ``path`` (PNG, or as its suffix says)."""
    import numpy as np

    from ptl_mj.files import atomic_output
    from ptl_mj.viz import gl, video

    with atomic_output(path) as tmp:
        gl.require_gl()
        physics = load_physics()
        try:
            frames = []
            for pose in ((0.0, 0.0), (0.8, 1.2)):
                physics.set_joint_angles(pose)
                frames.append(physics.render(height=480, width=480, camera_id="side"))
        finally:
            physics.free()
        video.write_image(tmp, np.concatenate(frames, axis=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
