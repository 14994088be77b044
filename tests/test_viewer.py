"""``python -m ptl_mj.viewer`` opens a real window under Xvfb that shows the arm and the ghost
target arm (checked on a screenshot's pixels); its errors are clear."""

import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ptl_mj.viz import viewer

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]
SCREEN = (1024, 768)  # the viewer's window size: the window covers the whole screen
STARTUP_S = 120  # the first frame takes a few seconds; a shared 2-core machine can be slow


def _stop(proc, timeout=10):
    """Terminate ``proc`` and reap it (no zombie); kill it if it does not stop."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)


@pytest.fixture
def xvfb(tmp_path):
    """A private Xvfb server; yields its display name (":N", a free number chosen by Xvfb)."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb is not installed (Debian package xvfb; scripts/setup.sh installs it)")
    log = open(tmp_path / "xvfb.log", "wb")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(write_fd), "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24",
                             "-nolisten", "tcp"], pass_fds=(write_fd,), stdout=log, stderr=log,
                            stdin=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        number = b""
        deadline = time.monotonic() + 30
        while not number.endswith(b"\n") and time.monotonic() < deadline:
            if select.select([read_fd], [], [], 0.5)[0]:
                chunk = os.read(read_fd, 16)
                if not chunk:  # Xvfb exited without a display
                    break
                number += chunk
        if not number.strip().isdigit():
            _stop(proc)
            pytest.fail(f"Xvfb did not start: {(tmp_path / 'xvfb.log').read_text(errors='replace')}")
        yield f":{int(number)}"
    finally:
        os.close(read_fd)
        _stop(proc)
        log.close()
    assert proc.returncode is not None  # reaped


def _grab(display):
    from PIL import ImageGrab, features

    if not features.check("xcb"):
        pytest.fail("this Pillow has no XCB support, needed for ImageGrab.grab(xdisplay=...)")
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB")).astype(int)


def _colours(shot):
    r, g, b = shot[..., 0], shot[..., 1], shot[..., 2]
    ghost = (g - r > 40) & (g - b > 30)  # the translucent green target arm (rgba 0.2 0.75 0.3 0.3)
    muscle = (r > 150) & (g < 90) & (b < 90)  # the red muscle lines
    return ghost, muscle


def _viewer(xvfb, log_path, *args):
    """``python -m ptl_mj.viewer ARGS`` on the display ``xvfb``, its output into ``log_path``."""
    env = dict(os.environ, DISPLAY=xvfb)
    env.pop("MUJOCO_GL", None)
    env.pop("PYOPENGL_PLATFORM", None)
    with open(log_path, "wb") as log:
        return subprocess.Popen([sys.executable, "-m", "ptl_mj.viewer", *args], cwd=ROOT, env=env, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _screen_until(proc, xvfb, log_path, drawn):
    """Screenshots until ``drawn(shot)`` or :data:`STARTUP_S`; the last one (the viewer must stay up)."""
    deadline, shot = time.monotonic() + STARTUP_S, None
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the viewer exited ({proc.returncode}): {log_path.read_text(errors='replace')}")
        shot = _grab(xvfb)
        if drawn(shot):
            break
        time.sleep(0.5)
    return shot


def test_viewer_window_shows_arm_and_ghost_target(xvfb, tmp_path):
    log_path = tmp_path / "viewer.log"
    proc = _viewer(xvfb, log_path, "--task", "reach_stable", "--policy", "zero")
    try:
        shot = _screen_until(proc, xvfb, log_path,
                             lambda shot: _colours(shot)[0].sum() > 1000 and _colours(shot)[1].sum() > 300)
        assert shot is not None
        from PIL import Image

        Image.fromarray(shot.astype(np.uint8)).save(tmp_path / "screenshot.png")
        ghost, muscle = _colours(shot)
        where = f"(screenshot: {tmp_path / 'screenshot.png'}; viewer log: {log_path.read_text(errors='replace')})"
        assert shot.shape[:2] == SCREEN[::-1]
        assert shot.reshape(-1, 3).std(axis=0).max() > 10, f"the screen is uniform {where}"
        assert muscle.sum() > 300, f"no muscles drawn {where}"
        assert ghost.sum() > 1000, f"no ghost target arm drawn {where}"
        # the ghost shows the goal posture θ_T = θg ≈ (0.59, 1.32) rad, reaching forward (to the
        # right in the side view) while the arm hangs under zero excitation
        ghost_x, muscle_x = np.nonzero(ghost)[1].mean(), np.nonzero(muscle)[1].mean()
        assert ghost_x > muscle_x + 50, f"the ghost is not at the goal posture {where}"
        # most of the window is the light sky, not black: the window covers the screen
        assert (shot.mean(axis=-1) > 150).mean() > 0.8, f"the window does not fill the screen {where}"
        assert proc.poll() is None, "the viewer died"
    finally:
        _stop(proc)
    out = log_path.read_text(errors="replace")
    assert "OpenGL backend glfw" in out and f"display {xvfb}" in out, out
    assert "Traceback" not in out, out


def test_viewer_runs_a_model_converted_from_opensim(xvfb, tmp_path):
    """``python -m ptl_mj.osim convert`` then the viewer on the result: muscles drawn, no traceback."""
    model = tmp_path / "tug_of_war.xml"
    done = subprocess.run([sys.executable, "-m", "ptl_mj.osim", "convert", str(ROOT / "tests" / "data" / "Tug_of_War.osim"),
                           "-o", str(model)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    log_path = tmp_path / "viewer.log"
    proc = _viewer(xvfb, log_path, "--model", str(model), "--goal", "0.05", "--policy", "random")
    try:
        shot = _screen_until(proc, xvfb, log_path, lambda shot: (shot.mean(axis=-1) > 150).mean() > 0.5
                             and shot.reshape(-1, 3).std(axis=0).max() > 10)
        from PIL import Image

        Image.fromarray(shot.astype(np.uint8)).save(tmp_path / "screenshot.png")
        where = f"(screenshot: {tmp_path / 'screenshot.png'}; viewer log: {log_path.read_text(errors='replace')})"
        assert (shot.mean(axis=-1) > 150).mean() > 0.5, f"no scene in the window {where}"
        assert shot.reshape(-1, 3).std(axis=0).max() > 10, f"the screen is uniform {where}"
        assert proc.poll() is None, "the viewer died"
    finally:
        _stop(proc)
    assert "Traceback" not in log_path.read_text(errors="replace")


def test_no_display_is_a_clear_error():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    done = subprocess.run([sys.executable, "-m", "ptl_mj.viewer", "--task", "reach_stable"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert "no display" in done.stderr and "xvfb-run -a python -m ptl_mj.viewer" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and "GLFWError" not in done.stderr, done.stderr


def test_wrong_backend_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    with pytest.raises(viewer.ViewerError, match="needs MUJOCO_GL=glfw"):
        viewer.select_backend()


def test_policies(tmp_path, monkeypatch):
    assert np.array_equal(viewer.make_policy("zero")(None), np.zeros(4))
    a, b = viewer.make_policy("random", seed=3), viewer.make_policy("random", seed=3)
    u = np.array([a(None) for _ in range(50)])
    assert u.shape == (50, 4) and (u >= 0).all() and (u < 1).all() and u.std() > 0.1
    assert np.array_equal(u, [b(None) for _ in range(50)])  # seeded
    missing = tmp_path / "nothere.pt"
    with pytest.raises(FileNotFoundError, match=str(missing)):
        viewer.make_policy(str(missing))
    checkpoint = tmp_path / "checkpoint.pt"
    checkpoint.write_bytes(b"")
    with pytest.raises(Exception, match="corrupt or unreadable"):
        viewer.make_policy(str(checkpoint))
    from ptl_mj.learn import config as configs
    from ptl_mj.learn import train

    cfg = configs.validate({**configs.load("ptl").table(), "iterations": 1, "task": {**configs.load("ptl").task,
                                                                           "duration": 0.05}})
    train.train(cfg, tmp_path / "run", progress=False)
    policy = viewer.make_policy(str(tmp_path / "run"))
    assert policy.task_name == "reach_stable"


def test_side_view_matches_the_side_camera(physics):
    view = viewer.side_view(physics)
    assert view.azimuth == pytest.approx(90) and view.elevation == pytest.approx(0, abs=1e-9)
    pos = physics.model.cam_pos[physics.model.name2id("side", "camera")]  # it looks along +y
    assert np.allclose(view.lookat, [pos[0], 0.0, pos[2]]) and view.distance == pytest.approx(-pos[1])
