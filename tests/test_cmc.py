"""Computed muscle control (ptl_mj.control.cmc): tracking, the muscle model it inverts, static
optimisation, saturation, the untouched simulation, and the command line."""

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ptl_mj.control import cmc
from ptl_mj.physics.muscle import dlce_norm, force_velocity
from ptl_mj.rundir import load_trajectory
from ptl_mj.suite.rollout import record_episode

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def stable_episode():
    """The real task: reach_stable, 10 s, precise trajectory, no noise (about 10 s here)."""
    env = cmc.make_env("reach_stable")
    controller = cmc.ComputedMuscleControl(env)
    trajectory = record_episode(env, controller, "reach_stable")
    yield env.task.episode_metrics(), trajectory, controller
    env.physics.free()


def test_reach_stable_hand_error_below_2_mm(stable_episode):
    metrics, trajectory, _ = stable_episode
    assert metrics["d"] == 1 and len(trajectory["t"]) == 10001
    assert metrics["mean_hand_error_cm"] < 0.2
    assert metrics["final_hand_error_cm"] < 0.2
    assert np.array_equal(trajectory["theta_target"], trajectory["theta_precise"])


def test_excitations_stay_in_unit_interval(stable_episode):
    _, trajectory, controller = stable_episode
    sent = np.array(controller.log["excitation"])
    assert sent.shape == (10000, 4) and np.isfinite(sent).all()
    assert sent.min() >= 0.0 and sent.max() <= 1.0
    assert np.array_equal(trajectory["excitation"][1:], sent)  # what the task applied (no noise)
    demand = np.array(controller.log["excitation_demand"])
    clipped = (demand < 0) | (demand > 1)
    assert clipped.any()  # the start's velocity step asks for more than [0, 1]: clipping is exercised
    assert np.array_equal(sent[~clipped], demand[~clipped])
    assert controller.summary()["clipped_excitations"] == clipped.sum()


def test_feasible_torque_requests_are_met(stable_episode):
    _, _, controller = stable_episode
    log = {k: np.array(v) for k, v in controller.log.items()}
    feasible = log["feasible"].astype(bool)
    residual = np.abs(log["torque"] - log["muscle_torque"]).max(axis=1)
    assert feasible.mean() > 0.95
    assert residual[feasible].max() < 1e-6
    # the only requests beyond the muscles are the start's (the reference starts moving, the arm at rest)
    assert np.flatnonzero(~feasible).max() < 1000
    assert controller.summary()["saturated_steps"] == (~feasible).sum()


def test_reach_unstable_tracks():
    env = cmc.make_env("reach_unstable", duration=2.0)
    metrics, trajectory, summary = cmc.run_episode(env, task_name="reach_unstable")
    env.physics.free()
    assert metrics["mean_hand_error_cm"] < 0.2 and metrics["final_hand_error_cm"] < 0.2
    assert summary["saturated_steps"] == 0 and str(trajectory["task"]) == "reach_unstable"


def test_infeasible_goal_reports_saturation_not_nan():
    """1.3 rad of elbow in 0.1 s needs far more force than the muscles have."""
    env = cmc.make_env("reach_stable", duration=0.1)
    controller = cmc.ComputedMuscleControl(env)
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(controller(time_step))
    metrics, summary = env.task.episode_metrics(), controller.summary()
    env.physics.free()
    assert summary["saturated_steps"] > 50 and summary["max_torque_shortfall_Nm"] > 10
    assert all(math.isfinite(v) for v in metrics.values())
    for key in ("excitation", "activation_target", "muscle_torque"):
        assert np.isfinite(np.array(controller.log[key])).all(), key
    sent = np.array(controller.log["excitation"])
    assert sent.min() >= 0 and sent.max() <= 1


# -- the muscle model and the optimiser

def test_force_velocity_inverts_thelen():
    """f_v(v) (muscle.force_velocity, CMC's force model) fed to Thelen's inverse force-velocity
    (muscle.dlce_norm) gives v back, on every branch."""
    af, flen, threshold = 0.25, 1.4, 0.95
    for a in (0.01, 0.3, 1.0):
        for v in np.linspace(-2.0, 2.0, 41):
            f_v = float(force_velocity(a, v, af, flen, threshold))
            assert dlce_norm(a, 0.8, a * 0.8 * f_v, af, flen, threshold) == pytest.approx(v, abs=1e-12)
    assert float(force_velocity(1.0, 0.0, af, flen, threshold)) == 1.0


def test_force_model_matches_tendon_force_in_equilibrium(physics):
    params = cmc.muscle_params(physics.model)
    physics.set_joint_angles([0.8, 1.0])
    for activation in ([0.01, 0.2, 0.5, 0.05], [0.6, 0.01, 0.1, 0.9], [1.0, 1.0, 1.0, 1.0]):
        physics.set_excitation(activation)
        physics.equilibrate_muscles()
        gain, passive = cmc.muscle_force_model(params, physics.activations(), physics.fiber_lengths(), np.zeros(4))
        expected = np.asarray(activation) * gain + passive
        np.testing.assert_allclose(expected, physics.tendon_forces(), rtol=1e-8, atol=1e-6)


def _two_muscle_optimum(g_flexor, g_extensor, b, lower):
    """min a_f² + a_e² on g_f·a_f + g_e·a_e = b (g_f > 0 > g_e): one muscle rests at its lower bound,
    the flexor pulling when b exceeds the torque of both at rest."""
    if b >= (g_flexor + g_extensor) * lower:
        return (b - g_extensor * lower) / g_flexor, lower
    return lower, (b - g_flexor * lower) / g_extensor


def test_static_optimization_finds_the_minimum_effort_solution():
    rng = np.random.default_rng(0)
    lower, upper = np.full(4, 0.01), np.ones(4)
    for _ in range(50):
        gains = rng.uniform(5, 60, 4) * np.array([1, -1, 1, -1])
        A = np.array([[gains[0], gains[1], 0, 0], [0, 0, gains[2], gains[3]]])
        b = rng.uniform(-0.5, 0.5, 2) * np.abs(gains).reshape(2, 2).min(axis=1)
        alloc = cmc.static_optimization(A, b, lower, upper)
        assert alloc.feasible
        assert np.abs(A @ alloc.activation - b).max() < 1e-6
        expected = [*_two_muscle_optimum(gains[0], gains[1], b[0], 0.01),
                    *_two_muscle_optimum(gains[2], gains[3], b[1], 0.01)]
        np.testing.assert_allclose(alloc.activation, expected, atol=1e-6)


def test_static_optimization_saturates_on_infeasible_request():
    A = np.array([[50.0, -20.0, 0, 0], [0, 0, 30.0, -25.0]])
    alloc = cmc.static_optimization(A, np.array([1e4, -1e4]), np.full(4, 0.01), np.ones(4))
    assert not alloc.feasible and np.isfinite(alloc.activation).all()
    np.testing.assert_allclose(alloc.activation, [1.0, 0.01, 0.01, 1.0], atol=1e-9)  # the closest it gets
    np.testing.assert_allclose(alloc.torque, A @ alloc.activation)
    with pytest.raises(ValueError, match="finite"):
        cmc.static_optimization(A, np.array([np.nan, 0.0]), np.full(4, 0.01), np.ones(4))


def test_excitation_inverts_activation_dynamics():
    """Eq. 1 with the returned u gives ȧ = (a* − ā)/horizon, rising and falling."""
    params = {"minimum_activation": np.full(2, 0.01), "activation_time_constant": np.full(2, 0.015),
              "deactivation_time_constant": np.full(2, 0.05)}
    a, target = np.array([0.2, 0.6]), np.array([0.3, 0.4])
    u = cmc.excitation_for(params, a, target, 0.01)
    tau = np.array([0.015 * (0.5 + 1.5 * 0.2), 0.05 / (0.5 + 1.5 * 0.6)])
    np.testing.assert_allclose((u - a) / tau, (target - a) / 0.01)


# -- inverse dynamics in the paper's coordinates, and an untouched simulation

def test_inverse_dynamics_gives_the_requested_joint_accelerations():
    env = cmc.make_env("reach_stable", duration=0.5)
    env.reset()
    controller = cmc.ComputedMuscleControl(env)
    physics = env.physics
    m = physics.model.ptr
    physics.set_joint_angles([0.7, 1.1])
    g, (m1, m2, mb) = 9.81, (2.0, 1.8, 0.001)  # models/arm.xml: uniform 0.3 m rods, 1 g bisector at the elbow
    gravity = g * np.array([(m1 * 0.15 + (mb + m2) * 0.3) * math.sin(0.7) + m2 * 0.15 * math.sin(1.8),
                            m2 * 0.15 * math.sin(1.8)])
    np.testing.assert_allclose(controller.inverse_dynamics(np.zeros(2)), gravity, rtol=1e-9)
    physics.data.qvel[:] = (0.3, 0.2, 0.2)
    physics.forward()
    before = physics.get_state()
    for acc in ((3.0, -5.0), (-20.0, 40.0)):
        tau = controller.inverse_dynamics(np.array(acc))
        # forward dynamics with (τ1, τ2, τ2) on each elbow half, as the muscles apply them
        data = mujoco.MjData(m)
        mujoco.mj_copyData(data, m, physics.data.ptr)
        mujoco.mj_forward(m, data)
        data.qfrc_applied[:] = np.array([tau[0], tau[1], tau[1]]) - data.qfrc_actuator
        mujoco.mj_forward(m, data)
        theta_acc = (data.qacc[0], data.qacc[1] + data.qacc[2])
        np.testing.assert_allclose(theta_acc, acc, rtol=1e-4)
    assert np.array_equal(physics.get_state(), before)
    env.physics.free()


def test_controller_leaves_the_simulation_bit_identical():
    """CMC's excitations replayed open loop on a fresh environment give the same trajectory, bit for bit."""
    env = cmc.make_env("reach_stable", duration=0.3)
    controller = cmc.ComputedMuscleControl(env)
    time_step = env.reset()
    sent, states = [], []
    data = env.physics.data
    while not time_step.last():
        state = env.physics.get_state()
        derived = [getattr(data, k).copy() for k in ("qacc", "qfrc_inverse", "qfrc_constraint", "act_dot", "userdata")]
        u = controller(time_step)
        assert np.array_equal(env.physics.get_state(), state)
        assert all(np.array_equal(getattr(data, k), v) for k, v in
                   zip(("qacc", "qfrc_inverse", "qfrc_constraint", "act_dot", "userdata"), derived))
        sent.append(u)
        time_step = env.step(u)
        states.append(env.physics.get_state())
    closed = env.task.trajectories()["actual"]
    env.physics.free()
    replay = cmc.make_env("reach_stable", duration=0.3)
    replay.reset()
    for u, state in zip(sent, states):
        replay.step(u)
        assert np.array_equal(replay.physics.get_state(), state)
    assert np.array_equal(replay.task.trajectories()["actual"], closed)
    replay.physics.free()


def test_bad_gains_name_themselves():
    with pytest.raises(ValueError, match="kp"):
        cmc.Gains(kp=(-1.0, 400.0))
    with pytest.raises(ValueError, match="kv"):
        cmc.Gains(kv=(40.0,))
    with pytest.raises(ValueError, match="horizon"):
        cmc.Gains(horizon=0.0)
    with pytest.raises(ValueError, match="kp"):
        cmc.Gains(kp=(0.0, 400.0))


# -- command line

def test_cli_json_and_run_directory(tmp_path, capsys):
    out = tmp_path / "cmc-stable"
    done = subprocess.run([sys.executable, "-m", "ptl_mj.cmc", "--task", "reach_stable", "--duration", "0.3",
                           "--json", "--out", str(out)], cwd=ROOT, check=True, capture_output=True, text=True)
    metrics = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(metrics) == {"d", "allowed_error", "actual_error", "mean_joint_error_rad", "mean_hand_error_cm",
                            "final_hand_error_cm", "next_d"}
    assert "saturation:" in done.stdout and "300/300 steps" in done.stderr
    assert json.loads((out / "metrics.json").read_text()) == metrics
    settings = json.loads((out / "cmc.json").read_text())
    assert settings["method"] == "cmc" and settings["steps"] == 300 and settings["noise"] is False
    trajectory = load_trajectory(out / "trajectory.npz")
    assert trajectory["task"] == "reach_stable" and trajectory["theta"].shape == (301, 2)
    # an existing run is kept without --force
    before = (out / "trajectory.npz").read_bytes()
    assert cmc.main(["--duration", "0.2", "--out", str(out), "--quiet"]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "trajectory.npz").read_bytes() == before
    assert cmc.main(["--duration", "0.2", "--out", str(out), "--force", "--quiet"]) == 0
    assert load_trajectory(out / "trajectory.npz")["theta"].shape == (201, 2)


@pytest.mark.parametrize("args, words", [
    (["--task", "reach_sideways"], ["reach_sideways", "reach_stable", "reach_unstable"]),
    (["--kp", "-5"], ["kp"]),
    (["--kv", "1", "2", "3"], ["kv"]),
    (["--duration", "0"], ["--duration"]),
])
def test_cli_rejects_bad_input(args, words, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cmc.main(args)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and all(w in err for w in words), err
