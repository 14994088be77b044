"""Install from a wheel and use the bundled MJCF from outside the repository; the CLIs run."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_ships_the_model(tmp_path):
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(wheels), str(ROOT)], check=True)
    wheel = next(wheels.glob("ptl_mj-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                    str(wheel)], check=True)
    code = ("import ptl_mj, ptl_mj.physics.arm as a; p = a.load_physics(); p.step(); "
            "print(ptl_mj.__file__); print(a.model_path()); p.free(); "
            "from ptl_mj import suite; from ptl_mj.learn import config; from ptl_mj.viz import presets; "
            "e = suite.load('ptl_arm', 'reach_stable', task_kwargs={'duration': 0.01}); e.reset(); e.physics.free(); "
            "print(config.config_dir()); print(sorted(config.available())); "
            "print(presets.presets_dir()); print(presets.load('compare').name)")
    env = dict(os.environ, PYTHONPATH=str(target))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    assert out[0].startswith(str(target)) and out[1].startswith(str(target))
    assert out[1].endswith("ptl_mj/models/arm.xml")
    assert out[2].startswith(str(target)) and "'ptl_noise'" in " ".join(out[3:-2]) and "'paper'" in " ".join(out)
    assert out[-2].startswith(str(target)) and out[-1] == "compare"


def _run(*args):
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, check=True, capture_output=True, text=True)


def test_demo_prints_forces_and_exits_cleanly():
    done = _run("ptl_mj.demo", "--duration", "0.3")
    assert "shoulder_flexor" in done.stdout and "tendon force" in done.stdout
    assert "Traceback" not in done.stderr and "cannot schedule" not in done.stderr


def test_demo_rejects_bad_excitation():
    done = subprocess.run([sys.executable, "-m", "ptl_mj.demo", "--excitation", "2", "0", "0", "0"],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and "excitation must lie in [0, 1]" in done.stderr


def test_step_benchmark_prints_json():
    done = _run("ptl_mj.bench", "step", "--steps", "300", "--repeats", "1")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result) == {"muscle_us", "motor_us", "ratio"}
    assert result["muscle_us"] > 0 and result["motor_us"] > 0


def test_env_benchmark_prints_json():
    done = _run("ptl_mj.bench", "env", "--steps", "200", "--repeats", "2")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result) == {"env_step_us", "physics_step_us", "ratio"}
    assert result["env_step_us"] > 0 and result["physics_step_us"] > 0 and result["ratio"] > 0
    assert "repeat 2/2" in done.stdout and "Traceback" not in done.stderr


def test_train_benchmark_prints_json():
    done = _run("ptl_mj.bench", "train", "--steps", "2000", "--repeats", "2", "--config", "ptl")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert {"steps_per_s", "steps_per_s_median", "peak_rss_mb", "breakdown_us"} <= set(result)
    assert result["steps_per_s"] >= result["steps_per_s_median"] > 0 and result["repeats"] == 2
    assert {"step", "mujoco_step", "muscle_callbacks", "task", "forward", "backward_update",
            "outside_loop"} <= set(result["breakdown_us"])
    assert result["breakdown_us"]["step"] == pytest.approx(1e6 / result["cpu_steps_per_s"], rel=1e-3)
    assert result["breakdown_us"]["wall_step"] == pytest.approx(1e6 / result["steps_per_s"], rel=1e-3)
    assert "muscle callbacks" in done.stdout and "network forward" in done.stdout
    assert 0 < result["peak_rss_mb"] < 2048 and "Traceback" not in done.stderr


def test_batched_train_benchmark_prints_json():
    done = _run("ptl_mj.bench", "train", "--runs", "2", "--steps", "500")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result) == {"batched_steps_per_s", "sequential_steps_per_s", "speedup"}
    assert result["batched_steps_per_s"] > 0 and result["speedup"] > 0
