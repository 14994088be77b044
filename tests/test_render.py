"""Off-screen videos (ptl_mj.viz.render, its command line ptl_mj.viz.render_cli, its sources
ptl_mj.viz.sources): decoded frame counts and sizes, moving frames, tendon colour from activation,
clean exits, the OpenGL backend picked on import and a missing OSMesa, unwritable outputs, presets,
sources, comparison."""

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import mediapy
import numpy as np
import pytest

from ptl_mj import suite
from ptl_mj.viz import presets, render, sources
from ptl_mj import files
from ptl_mj.rundir import save_trajectory
from ptl_mj.suite.rollout import record_episode

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]
DURATION, FPS = 0.3, 30  # 0.3 s of 1 ms samples at 30 fps: frames at 0, 1/30, ..., 9/30 s
FRAMES = 10


def _decode(path) -> np.ndarray:
    """All frames of a video, (n, height, width, 3) uint8, decoded by imageio-ffmpeg's ffmpeg
    (mediapy 1.2's reader passes -vsync, which ffmpeg 8 and later reject)."""
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(path))
    width, height = next(frames)["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in frames])


TINY = {"width": 160, "height": 120, "fps": FPS, "samples": 0, "overlay": "panel", "panel_width": 160}


def _episode(excitation, task="reach_stable"):
    env = suite.load("ptl_arm", task, task_kwargs={"duration": DURATION, "random": 0})
    u = np.asarray(excitation, float)
    try:
        return record_episode(env, lambda time_step: u, task_name=task)
    finally:
        env.physics.free()


@pytest.fixture(scope="module")
def trajectories(tmp_path_factory):
    """Two 0.3 s reaches (they move visibly) saved as .npz: {name: (path, trajectory)}."""
    root = tmp_path_factory.mktemp("trajectories")
    out = {}
    for name, u in (("flex", [0.6, 0.0, 0.5, 0.0]), ("shoulder", [0.8, 0.0, 0.05, 0.3])):
        traj = _episode(u)
        out[name] = (save_trajectory(root / f"{name}.npz", traj), traj)
    return out


@pytest.fixture
def tiny_preset(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text("".join(f"{k} = {json.dumps(v)}\n" for k, v in TINY.items()))
    return path


def _cli(*args, code=None, env=None):
    command = [sys.executable, *(["-c", code] if code else ["-m", "ptl_mj.render"]), *map(str, args)]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def _clean(stderr):
    return not any(s in stderr for s in ("Traceback", "Exception ignored", "Error in atexit"))


def _leftovers(directory):
    return sorted(p.name for p in Path(directory).iterdir() if p.name.startswith("."))


# -- the command line, end to end
def test_short_render_decodes_to_expected_frames_and_moves(trajectories, tiny_preset, tmp_path):
    source, _ = trajectories["flex"]
    out, poster = tmp_path / "motion.mp4", tmp_path / "poster.png"
    done = _cli(source, "--out", out, "--preset", tiny_preset, "--poster", poster)
    assert done.returncode == 0, done.stderr
    assert _clean(done.stderr), done.stderr
    assert "wrote" in done.stdout and f"{FRAMES} frames" in done.stdout
    video = _decode(out)
    assert video.shape == (FRAMES, 120, 160 + 160, 3)
    assert mediapy.read_image(poster).shape == (120, 320, 3)
    view = video[..., :160, :].astype(float)  # the 3D view, left of the panel
    assert np.abs(view[-1] - view[0]).mean() > 2.0  # the arm moved
    steps = np.abs(np.diff(view, axis=0)).mean(axis=(1, 2, 3))
    assert (steps > 0.3).sum() >= FRAMES - 2  # and kept moving, frame after frame
    assert _leftovers(tmp_path) == []


def test_frames_sample_the_1ms_steps_at_the_preset_fps():
    t = np.arange(10001) * 0.001
    idx = render.frame_indices(t, 30)
    assert len(idx) == 301 and idx[0] == 0 and idx[-1] == 10000
    assert list(idx[1:4]) == [33, 67, 100]
    held = render.frame_indices(t, 30, end=12.0)  # a longer run beside it: hold the last sample
    assert len(held) == 361 and (held[300:] == 10000).all()
    assert len(render.frame_indices(t[:301], 60)) == 19


def test_osmesa_missing_names_the_debian_package(trajectories, tiny_preset, tmp_path):
    code = (
        "import ctypes, runpy, sys\n"
        "_init = ctypes.CDLL.__init__\n"
        "def _no_osmesa(self, name, *args, **kwargs):\n"
        "    if name and 'OSMesa' in str(name):\n"
        "        raise OSError(f'{name}: cannot open shared object file: No such file or directory')\n"
        "    _init(self, name, *args, **kwargs)\n"
        "ctypes.CDLL.__init__ = _no_osmesa\n"
        "sys.argv[0] = 'ptl_mj.render'\n"
        "runpy.run_module('ptl_mj.render', run_name='__main__', alter_sys=True)\n")
    out = tmp_path / "motion.mp4"
    done = _cli(trajectories["flex"][0], "--out", out, "--preset", tiny_preset, code=code,
                env={"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"})
    assert done.returncode == 1
    assert "libosmesa6" in done.stderr and "OSMesa" in done.stderr
    assert _clean(done.stderr), done.stderr
    assert not out.exists() and _leftovers(tmp_path) == []


@pytest.mark.parametrize("env, chosen", [({}, "osmesa"), ({"DISPLAY": ":99"}, "None"),
                                         ({"MUJOCO_GL": "egl"}, "egl")])
def test_backend_is_picked_once_on_import(env, chosen):
    """import ptl_mj picks OSMesa without a display and keeps a chosen backend; importing the
    renderer and its command line picks nothing more and loads no MuJoCo."""
    code = ("import os, sys, ptl_mj\n"
            "first = os.environ.get('MUJOCO_GL')\n"
            "import ptl_mj.render, ptl_mj.viz.render, ptl_mj.viz.render_cli\n"
            "print(first, os.environ.get('MUJOCO_GL'), 'mujoco' in sys.modules)\n")
    clean = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**clean, **env})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [chosen, chosen, "False"]


# -- unwritable outputs
def test_output_under_a_file_is_a_clear_error(trajectories, tmp_path):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a directory")
    done = _cli(trajectories["flex"][0], "--out", blocker / "motion.mp4")
    assert done.returncode == 2 and "cannot write" in done.stderr and "not a directory" in done.stderr
    assert _clean(done.stderr), done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("name, why", [("motion.avi", "must end in .mp4 or .gif"), ("folder.mp4", "is a directory")])
def test_output_must_be_a_video_file(trajectories, tmp_path, name, why):
    (tmp_path / "folder.mp4").mkdir()
    with pytest.raises(files.OutputError, match=f"cannot write .*{why}"):
        render.render([trajectories["flex"][0]], tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.mp4"]


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes anywhere")
def test_read_only_directory_is_a_clear_error(trajectories, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(files.OutputError, match="cannot write.*Permission denied"):
            render.render([trajectories["flex"][0]], locked / "motion.mp4")
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


def test_unwritable_output_fails_before_rendering(trajectories, tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    def must_not_render():
        raise AssertionError("rendering started before the output was checked")

    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    monkeypatch.setattr(render.gl, "require_gl", must_not_render)
    with pytest.raises(files.OutputError, match="cannot write .*motion.mp4: Permission denied"):
        render.render([trajectories["flex"][0]], tmp_path / "motion.mp4")


def test_failed_render_leaves_no_partial_file(trajectories, tmp_path, monkeypatch):
    from ptl_mj.viz.scene import ArmView

    out = tmp_path / "motion.mp4"
    out.write_bytes(b"the previous video")
    draw, calls = ArmView.draw, []

    def failing_draw(self, *args, **kwargs):
        calls.append(1)
        if len(calls) > 3:
            raise RuntimeError("simulated failure mid-render")
        return draw(self, *args, **kwargs)

    monkeypatch.setattr(ArmView, "draw", failing_draw)
    with pytest.raises(RuntimeError, match="mid-render"):
        render.render([trajectories["flex"][0]], out, presets.from_dict(TINY), poster=tmp_path / "p.png",
                      progress=False)
    assert out.read_bytes() == b"the previous video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motion.mp4"]


# -- what the viewer sees
def _tendon_pixels(view, muscle, level):
    theta = np.array([0.6, 1.0])
    low = view.draw(theta, theta, np.zeros(4))
    act = np.zeros(4)
    act[muscle] = level
    high = view.draw(theta, theta, act)
    changed = (np.abs(high.astype(int) - low.astype(int)) > 30).any(axis=-1)
    return low[changed].astype(float), high[changed].astype(float)


def test_tendon_colour_follows_its_activation():
    from ptl_mj.viz.scene import ArmView, activation_rgb

    assert activation_rgb(0.0)[2] > activation_rgb(0.0)[0] and activation_rgb(1.0)[0] > activation_rgb(1.0)[2]
    preset = presets.from_dict({"ghost": False, "target_path": False, "hand_trail": False,
                                      "overlay": "none", "samples": 0})
    with ArmView(preset, 240, 320) as view:
        for muscle in range(4):
            low, high = _tendon_pixels(view, muscle, 1.0)
            assert len(low) > 20, f"muscle {muscle}: its tendon is not visible"
            assert low[:, 2].mean() > low[:, 0].mean() + 40  # inactive: blue
            assert high[:, 0].mean() > high[:, 2].mean() + 40  # active: red
            low_half, half = _tendon_pixels(view, muscle, 0.5)
            assert low[:, 0].mean() < half[:, 0].mean() < high[:, 0].mean()  # redder as it activates
        # only the activated muscle's tendon changes colour
        theta = np.array([0.6, 1.0])
        a = view.draw(theta, theta, [1.0, 0, 0, 0])
        b = view.draw(theta, theta, [1.0, 0, 0, 1.0])
        c = view.draw(theta, theta, [1.0, 0, 0, 0])
        assert (a != b).any() and (a == c).all()


def test_overlays_show_time_and_change_with_it(trajectories, tmp_path):
    _, traj = trajectories["flex"]
    for overlay in ("panel", "text"):
        preset = presets.from_dict({**TINY, "width": 320, "height": 240, "panel_width": 240,
                                          "overlay": overlay})
        out = tmp_path / f"{overlay}.mp4"
        render.render([(traj, "flex")], out, preset, progress=False)
        video = _decode(out).astype(float)
        h, w = preset.tile_size()
        assert video.shape == (FRAMES, h, w, 3)
        numbers = video[:, :, 320:] if overlay == "panel" else video[:, :60, :140]
        assert np.abs(numbers[-1] - numbers[0]).mean() > 0.5  # time, error and bars are redrawn


def test_compare_renders_runs_side_by_side(trajectories, tmp_path):
    (a, _), (b, _) = trajectories["flex"], trajectories["shoulder"]
    preset = presets.from_dict({**TINY, "overlay": "text", "columns": 2})
    out = tmp_path / "compare.mp4"
    stats = render.render([a, b], out, preset, labels=["PTL"], progress=False)
    video = _decode(out).astype(float)
    assert video.shape == (FRAMES, 120, 320, 3) and stats["frames"] == FRAMES
    assert np.abs(video[-1, :, :160] - video[-1, :, 160:]).mean() > 1.0  # two different motions
    three = render.render([a, b, a], tmp_path / "three.mp4", preset, progress=False)
    assert (three["height"], three["width"]) == (240, 320)  # two columns, two rows


def test_compare_refuses_runs_of_different_tasks(trajectories, tmp_path):
    other = _episode([0.3, 0.1, 0.2, 0.1], task="reach_unstable")
    with pytest.raises(ValueError, match="share a task"):
        render.render([trajectories["flex"][0], (other, "unstable")], tmp_path / "x.mp4", progress=False)
    assert list(tmp_path.iterdir()) == []


def test_gif_output(trajectories, tmp_path):
    out = tmp_path / "motion.gif"
    render.render([trajectories["flex"][0]], out, presets.from_dict({**TINY, "overlay": "none"}),
                  progress=False)
    assert _decode(out).shape[:3] == (FRAMES, 120, 160)


# -- sources
def test_run_directory_is_its_trajectory_labelled_by_name(trajectories, tmp_path):
    path, traj = trajectories["flex"]
    run = tmp_path / "ptl_noise"
    run.mkdir()
    (run / "trajectory.npz").write_bytes(path.read_bytes())
    loaded, label = sources.load_source(run)
    assert label == "ptl_noise" and np.array_equal(loaded["theta"], traj["theta"])
    (tmp_path / "unfinished").mkdir()
    (tmp_path / "unfinished" / "checkpoint.pt").write_bytes(b"")
    with pytest.raises(FileNotFoundError, match="no trajectory.npz.*checkpoint.pt"):
        sources.load_source(tmp_path / "unfinished")


def test_checkpoint_is_rolled_out_with_the_learners_policy(tmp_path, monkeypatch):
    class FakePolicy:
        task_name, task_kwargs = "reach_stable", {"duration": 0.05, "random": 0}

        def __call__(self, time_step):
            return np.array([0.5, 0.0, 0.4, 0.0])

    checkpoint = tmp_path / "my_run" / "checkpoint.pt"
    checkpoint.parent.mkdir()
    checkpoint.write_bytes(b"fake")
    seen = []
    fake = types.ModuleType("ptl_mj.learn.learner")
    fake.load_policy = lambda path: seen.append(Path(path)) or FakePolicy()
    monkeypatch.setitem(sys.modules, "ptl_mj.learn.learner", fake)
    traj, label = sources.load_source(checkpoint)
    assert seen == [checkpoint] and label == "my_run"
    assert traj["task"] == "reach_stable" and len(traj["t"]) == 51
    assert traj["excitation"][-1][0] > 0.4  # the policy drove the episode

    monkeypatch.setitem(sys.modules, "ptl_mj.learn.learner", None)  # as if the learner were not installed
    with pytest.raises(RuntimeError, match="ptl_mj.learn.learner"):
        sources.load_source(checkpoint)


def test_bad_sources_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="source not found"):
        sources.load_source(tmp_path / "missing.npz")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match="run directory, a trajectory .npz or a checkpoint .pt"):
        sources.load_source(tmp_path / "notes.txt")
    done = _cli("--out", tmp_path / "x.mp4")
    assert done.returncode == 2 and "give a SOURCE" in done.stderr


# -- presets
def test_shipped_presets_load_and_fit_h264():
    names = presets.available()
    assert {"default", "compare", "readme"} <= set(names)
    for name in names:
        preset = presets.load(name)
        assert preset.name == name and all(v % 2 == 0 for v in preset.tile_size())
        assert 30 <= preset.fps <= 60


def test_preset_errors_name_the_key(tmp_path):
    with pytest.raises(ValueError, match="unknown key.*'zoom'"):
        presets.from_dict({"zoom": 2})
    with pytest.raises(ValueError, match="width = 641 must be an even"):
        presets.from_dict({"width": 641})
    with pytest.raises(ValueError, match="ghost = 'yes' must be true or false"):
        presets.from_dict({"ghost": "yes"})
    with pytest.raises(ValueError, match="overlay = 'side'"):
        presets.from_dict({"overlay": "side"})
    bad = tmp_path / "bad.toml"
    bad.write_text("fps = 30\ncolour = 'red'\n")
    with pytest.raises(ValueError, match=r"bad.toml: unknown key\(s\) 'colour'"):
        presets.load(bad)
    with pytest.raises(ValueError, match="unknown preset 'nope'; available: .*default"):
        presets.load("nope")


def test_unknown_camera_lists_the_cameras(trajectories, tmp_path):
    with pytest.raises(ValueError, match="camera 'top' is not in the model; cameras: side, wide"):
        render.render([trajectories["flex"][0]], tmp_path / "x.mp4", presets.from_dict({"camera": "top"}),
                      progress=False)
    assert list(tmp_path.iterdir()) == []


def test_bench_render_prints_frames_per_second(tiny_preset):
    done = subprocess.run([sys.executable, "-m", "ptl_mj.bench", "render", "--seconds", "0.2",
                           "--preset", str(tiny_preset)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["frames_per_s"] > 0 and result["frames"] == 7 and result["size"] == "320x120"
    assert _clean(done.stderr), done.stderr
