"""Interactive viewer: ``python -m ptl_mj.viewer --task reach_stable [--model arm|arm26|PATH] [--policy zero|random|PATH]``.

Opens dm_control's viewer (a GLFW window) on a task of the paper arm (``--model arm``, the
default), OpenSim's Arm26 (``--model arm26``) or an MJCF file of one's own (``--model PATH``;
give ``--goal`` for it) driven by a policy:
``zero`` (all excitations 0), ``random`` (uniform excitations in [0, 1) from a seeded RNG) or
the path of a learner checkpoint (loaded with ``ptl_mj.learn.learner.load_policy``; its task and task
arguments are used unless ``--task``/``--duration`` say otherwise). On the paper arm the translucent
green ghost arm shows the current phased target posture θ_T(t); the red lines are the muscles,
as many as the model has.

The window needs a display: on a machine without one, run it under Xvfb, e.g.
``xvfb-run -a python -m ptl_mj.viewer``. The simulation starts running (``--paused``: paused);
Space pauses, Backspace restarts the episode (the phase schedule carries over, as in
training), F1 shows dm_control's key help. The free camera starts at the model's ``side`` view
(orbit with the mouse); ``[`` and ``]`` cycle through the model's cameras ``side`` and ``wide``,
Esc returns to the free camera.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from ptl_mj import libraries

DOMAIN = "ptl_arm"
NO_DISPLAY = ("no display: the viewer opens a window and needs an X display (DISPLAY is unset); "
              "run it under Xvfb, e.g. xvfb-run -a python -m ptl_mj.viewer --task reach_stable")
_INITIAL_CAMERA = "side"  # the model's camera whose view the free camera starts from


class ViewerError(RuntimeError):
    """The viewer cannot start (no display, wrong OpenGL backend, no learner)."""


@functools.lru_cache(maxsize=1)
def _paper_arm_muscles() -> int:
    """How many muscles the paper arm has, read from its model (``models/arm.xml``)."""
    from ptl_mj.physics import load_physics

    physics = load_physics()
    try:
        return len(physics.muscle_names())
    finally:
        physics.free()


class ZeroPolicy:
    """Every excitation 0, for ``muscles`` muscles (the viewer sets its model's; None: the paper arm's,
    read from its model at the first call)."""

    def __init__(self, muscles: int | None = None):
        self.muscles = muscles

    def __call__(self, time_step) -> np.ndarray:
        return np.zeros(self.muscles or _paper_arm_muscles())


class RandomPolicy:
    """Excitations drawn uniformly from [0, 1) at every step, from a seeded RNG, for ``muscles`` muscles
    (as :class:`ZeroPolicy`)."""

    def __init__(self, seed=None, muscles: int | None = None):
        self._rng = np.random.default_rng(seed)
        self.muscles = muscles

    def __call__(self, time_step) -> np.ndarray:
        return self._rng.uniform(0.0, 1.0, self.muscles or _paper_arm_muscles())


def make_policy(spec: str, seed=None, muscles: int | None = None):
    """``"zero"``, ``"random"`` or a checkpoint path → a policy ``time_step -> excitations``.

    ``muscles``: how many excitations ``zero`` and ``random`` give (None: the paper arm's; the viewer
    sets its model's once the task is built).

    A path (a checkpoint file or a run directory) must exist, else ``FileNotFoundError``; it is
    loaded with ``ptl_mj.learn.learner.load_policy``, whose policy carries ``task_name`` and
    ``task_kwargs``. Raises :class:`ViewerError` if the learner (``ptl_mj.learn.learner``) is missing.
    """
    if spec == "zero":
        return ZeroPolicy(muscles)
    if spec == "random":
        return RandomPolicy(seed, muscles)
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(f"policy checkpoint not found: {path} (or use --policy zero|random)")
    try:
        from ptl_mj.learn import learner
    except ModuleNotFoundError as err:
        if err.name != "ptl_mj.learn.learner":
            raise
        raise ViewerError(f"cannot load the policy checkpoint {path}: the learner (ptl_mj.learn.learner) is not "
                          "available in this installation; use --policy zero or --policy random") from err
    if not hasattr(learner, "load_policy"):
        raise ViewerError(f"cannot load the policy checkpoint {path}: ptl_mj.learn.learner has no load_policy()")
    return learner.load_policy(path)


def select_backend() -> None:
    """Make dm_control render with GLFW on the display; :class:`ViewerError` if it cannot.

    Must run before dm_control is imported (``import ptl_mj`` picks OSMesa when DISPLAY is unset:
    :func:`ptl_mj.viz.gl.choose_backend`).
    """
    if not os.environ.get("DISPLAY"):
        raise ViewerError(NO_DISPLAY)
    backend = os.environ.get("MUJOCO_GL", "glfw")
    if backend != "glfw":
        raise ViewerError(f"the viewer needs MUJOCO_GL=glfw (a window), but MUJOCO_GL={backend!r}; "
                          "unset it or set it to glfw")
    if "dm_control._render" in sys.modules and sys.modules["dm_control._render"].BACKEND != "glfw":
        raise ViewerError("dm_control was imported with the "
                          f"{sys.modules['dm_control._render'].BACKEND!r} backend before the viewer; "
                          "the viewer needs glfw (run it as its own process)")
    try:
        import glfw
    except (ImportError, OSError) as err:
        raise ViewerError(f"the viewer needs GLFW (pip package glfw): {err}") from err
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if not ok:
        why = "; ".join(str(w.message) for w in caught) or "glfw.init() failed"
        raise ViewerError(f"cannot open the display {os.environ['DISPLAY']!r} with GLFW ({why}); "
                          "is an X server running there? Without one: xvfb-run -a python -m ptl_mj.viewer")
    os.environ["MUJOCO_GL"] = "glfw"


def side_view(physics, camera: str = _INITIAL_CAMERA):
    """A free camera (dm_control's ``MjvCamera``) looking as the model's fixed ``camera`` does,
    at the arm's plane y = 0."""
    import mujoco
    from dm_control.mujoco import wrapper

    physics.forward()
    cam = physics.model.ptr.camera(camera).id
    pos = physics.data.cam_xpos[cam].copy()
    forward = -physics.data.cam_xmat[cam].reshape(3, 3)[:, 2]  # cameras look along their −z
    if abs(forward[1]) < 1e-6:
        raise ValueError(f"camera {camera!r} does not look at the arm's plane y = 0")
    distance = -pos[1] / forward[1]
    view = wrapper.MjvCamera()
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    view.trackbodyid = view.fixedcamid = -1
    view.lookat[:] = pos + distance * forward
    view.distance = distance
    view.azimuth = math.degrees(math.atan2(forward[1], forward[0]))
    view.elevation = math.degrees(math.asin(np.clip(forward[2], -1.0, 1.0)))
    return view


def launch(environment_loader, policy, title: str, initial_view=None, paused: bool = False,
           width: int = 1024, height: int = 768) -> None:
    """``dm_control.viewer.launch``, but starting with the free camera at ``initial_view`` (an
    ``MjvCamera``, e.g. :func:`side_view`) and the simulation running unless ``paused``.

    Returns when the window is closed. Both settings reach into dm_control's private viewer
    attributes (:func:`ptl_mj.libraries.viewer_application`); if those are missing the viewer still opens, with dm_control's defaults
    (paused, the camera zoomed to the whole scene).
    """
    pending = [initial_view]

    def on_reload(viewer):  # dm_control (re)builds its camera here
        camera = getattr(viewer, "camera", None)
        if pending[0] is not None and camera is not None:
            camera.settings, pending[0] = pending[0], None  # once: reloads keep the user's view

    app = libraries.viewer_application(on_reload, paused, title=title, width=width, height=height)
    app.launch(environment_loader=environment_loader, policy=policy)


def main(argv=None) -> None:
    """The command line (see the module docstring); exits 1 with a one-line error if it cannot start."""
    # Choose the backend before dm_control is imported (via ptl_mj.suite); report failures after
    # parsing, so that --help works everywhere.
    try:
        select_backend()
        backend_error = None
    except ViewerError as err:
        backend_error = err
        os.environ.setdefault("MUJOCO_GL", "disable")  # no window anyway: don't let dm_control retry GLFW
    from ptl_mj import suite

    tasks = suite.TASKS_BY_DOMAIN[DOMAIN]
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.viewer", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", choices=tasks, default=None,
                        help="the task (default: the checkpoint's task, else reach_stable)")
    parser.add_argument("--policy", default="zero", metavar="zero|random|PATH",
                        help="zero excitations, uniform random ones, or a learner checkpoint (default zero)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of the task's noise and of the random policy (default: the "
                             "checkpoint's, else 0)")
    parser.add_argument("--duration", type=float, default=None,
                        help="reach time t_f in s (default: the checkpoint's, else the task's 10 s)")
    parser.add_argument("--model", default=None, help="arm (the paper arm), arm26, or the path of an MJCF file "
                        "(default: the checkpoint's, else arm)")
    parser.add_argument("--goal", type=float, nargs="+", default=None, metavar="RAD",
                        help="goal joint angles in rad (needed for a model of one's own)")
    parser.add_argument("--paused", action="store_true", help="start paused (Space runs)")
    args = parser.parse_args(argv)
    if backend_error is not None:
        sys.exit(f"ptl_mj.viz.viewer: error: {backend_error}")

    try:
        policy = make_policy(args.policy, seed=0 if args.seed is None else args.seed)
    except (OSError, RuntimeError, ValueError) as err:  # missing or unreadable checkpoint, no learner
        sys.exit(f"ptl_mj.viz.viewer: error: {err}")
    task = args.task or getattr(policy, "task_name", None) or "reach_stable"
    task_kwargs = dict(getattr(policy, "task_kwargs", None) or {})
    if getattr(policy, "task_name", task) != task:
        print(f"ptl_mj.viz.viewer: note: the checkpoint was trained on {policy.task_name}, shown on {task}",
              file=sys.stderr)
    if args.seed is not None or "random" not in task_kwargs:
        task_kwargs["random"] = 0 if args.seed is None else args.seed
    if args.duration is not None:
        task_kwargs["duration"] = args.duration
    if args.goal is not None:
        task_kwargs["goal_joint_angles"] = tuple(args.goal)
    model = args.model or getattr(policy, "model", None) or "arm"
    domain = suite.domain_of(model)[0]
    try:  # build once here so that bad arguments fail before a window opens
        env = suite.load(domain, task, task_kwargs=task_kwargs)
    except (TypeError, ValueError, FileNotFoundError) as err:
        sys.exit(f"ptl_mj.viz.viewer: error: {err}")
    if isinstance(policy, (ZeroPolicy, RandomPolicy)):
        policy.muscles = env.task.muscles

    from dm_control import _render

    print(f"ptl_mj.viz.viewer: {domain}/{task}, policy {args.policy}, OpenGL backend {_render.BACKEND}, "
          f"display {os.environ['DISPLAY']}", flush=True)
    try:
        # the same environment on every restart: the task's phase schedule carries over
        launch(lambda: env, policy, title=f"ptl_mj {task} (policy {args.policy})",
               initial_view=side_view(env.physics), paused=args.paused)
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
