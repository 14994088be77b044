"""The Gymnasium environments: both checkers, keywords passed through, rewards (tracking = −ē_R,
eq. 15), truncation at T, seeding, vector envs, rendering and bad input."""

import pytest

pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")
pytest.importorskip("stable_baselines3", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")

import json
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ptl_mj.gym
from ptl_mj.gym import observation_slices
from ptl_mj.physics import names

OBSERVATION_SLICES = observation_slices(len(names.MUSCLES), len(names.COORDINATES))  # the paper arm's
OBSERVATION_SIZE = max(s.stop for s in OBSERVATION_SLICES.values())

SHORT = 0.05  # s: 50 steps
IDS = sorted(ptl_mj.gym.IDS)


def make(env_id="ptl_mj/ReachStable-v0", **kwargs):
    kwargs.setdefault("duration", SHORT)
    return gymnasium.make(env_id, **kwargs)


def run(env, seed, action_seed=0):
    """One episode with uniform random actions; returns stacked observations, rewards, infos."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], []
    while True:
        action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        assert not terminated
        if truncated:
            return np.array(observations), np.array(rewards), infos


@pytest.mark.parametrize("env_id", IDS)
def test_both_checkers_pass(env_id):
    env = make(env_id, render_mode="rgb_array", width=32, height=32)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # joint angles etc. are unbounded
        warnings.filterwarnings("ignore", message=".*symmetric and normalized Box action.*")  # [0, 1] by default
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    env.close()
    symmetric = make(env_id, symmetric_actions=True)
    sb3_check_env(symmetric.unwrapped)  # no warning needed for [-1, 1]
    symmetric.close()


def test_task_keywords_pass_through_and_bad_ones_are_named():
    env = gymnasium.make("ptl_mj/ReachStable-v0", duration=2.0, phased=False, sensor_noise=None)
    assert env.unwrapped.task.steps == 2000 and env.unwrapped.d == 1
    obs, info = env.reset(seed=1)
    assert obs.shape == (OBSERVATION_SIZE,) == env.observation_space.shape and info == {"d": 1}
    env.close()
    with pytest.raises(TypeError, match="'bogus'"):
        gymnasium.make("ptl_mj/ReachStable-v0", bogus=1)
    with pytest.raises(ValueError, match="reward must be one of"):
        make(reward="distance")
    with pytest.raises(ValueError, match="goal"):
        make(goal=(5.0, 0.0))


def test_observation_is_the_task_observation_flattened_in_the_documented_order():
    env = make(sensor_noise=None, execution_noise=None)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.array([0.5, 0.0, 0.25, 1.0], np.float32))
    task, physics = env.unwrapped.task, env.unwrapped.physics
    angles, velocities, target, target_velocity = task.observed()
    expected = {"joint_angles": angles, "joint_velocities": velocities, "target": target,
                "target_velocity": target_velocity, "error": target - angles,
                "activation": physics.activations(), "excitation": [0.5, 0.0, 0.25, 1.0],
                "tendon_force": physics.tendon_forces()}
    assert list(OBSERVATION_SLICES) == list(expected)
    for key, value in expected.items():
        np.testing.assert_array_equal(obs[OBSERVATION_SLICES[key]], value, err_msg=key)
    env.close()


def test_tracking_reward_mean_is_minus_the_actual_error_and_episode_truncates_at_T():
    env = make(duration=0.2)
    _, rewards, infos = run(env, seed=3)
    T = env.unwrapped.task.steps
    assert len(rewards) == T == 200
    metrics = infos[-1]["episode_metrics"]
    assert metrics == {**env.unwrapped.task.episode_metrics(), "mean_excitation": metrics["mean_excitation"]}
    assert rewards.mean() == pytest.approx(-metrics["actual_error"], rel=1e-12)
    assert all("episode_metrics" not in i for i in infos[:-1])
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(env.action_space.sample())
    env.close()


def test_reward_choices_match_their_formulas():
    rewards = {}
    for reward in ptl_mj.gym.REWARDS:
        env = make(reward=reward, phased=False, goal_joint_angles=(0.01, 0.02), kappa=0.01)  # E not saturated
        _, rewards[reward], infos = run(env, seed=0)
        physics, episode = env.unwrapped.physics, env.unwrapped.task.episode
        hand = np.linalg.norm(physics.hand_at(episode.target[1:]) - physics.hand_at(episode.theta[1:]), axis=-1)
        np.testing.assert_allclose([i["hand_error"] for i in infos], hand, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose([i["tracking_error"] for i in infos],
                                   np.linalg.norm(episode.target[1:] - episode.theta[1:], axis=-1), rtol=1e-12)
        evaluation = np.array([i["evaluation"] for i in infos])
        assert evaluation.shape == (len(infos), 4, 2)
        env.close()
    np.testing.assert_array_equal(rewards["tracking"], [-i["tracking_error"] for i in infos])
    np.testing.assert_array_equal(rewards["hand"], [-i["hand_error"] for i in infos])
    np.testing.assert_allclose(rewards["evaluation"], -evaluation.sum(axis=(1, 2)), rtol=1e-15)
    worse = rewards["tracking"] < np.median(rewards["tracking"])  # more error: a lower reward, every choice
    assert rewards["evaluation"][worse].mean() < rewards["evaluation"][~worse].mean()


def test_same_seed_same_episode_and_another_seed_another():
    a, b = make(), make()
    first, second = run(a, seed=7), run(b, seed=7)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    other = run(b, seed=8)
    assert not np.array_equal(first[0], other[0])
    a.close(), b.close()
    unphased = make(phased=False)  # d stays 1, so reseeding replays the episode
    again = run(unphased, seed=7), run(unphased, seed=7)
    np.testing.assert_array_equal(again[0][0], again[1][0])


def test_phase_carries_over_episodes_and_can_be_set():
    env = make()
    _, _, infos = run(env, seed=0)
    d = env.unwrapped.d
    assert infos[-1]["episode_metrics"]["d"] == env.unwrapped.task.steps and infos[-1]["d"] == d
    assert env.reset(seed=0)[1] == {"d": d}
    env.unwrapped.set_phase(10)
    assert env.unwrapped.d == 10
    with pytest.raises(ValueError, match="d must be an integer"):
        env.unwrapped.set_phase(0)
    env.close()


def test_symmetric_actions_map_to_excitations():
    env = make(symmetric_actions=True, execution_noise=None)
    assert env.action_space.low.tolist() == [-1] * 4 and env.action_space.high.tolist() == [1] * 4
    env.reset(seed=0)
    obs, *_ = env.step(np.array([-1.0, 0.0, 0.5, 1.0], np.float32))
    np.testing.assert_array_equal(obs[OBSERVATION_SLICES["excitation"]], [0.0, 0.5, 0.75, 1.0])
    env.close()


def test_async_vector_env_steps_and_truncates():
    envs = gymnasium.make_vec("ptl_mj/ReachStable-v0", num_envs=2, vectorization_mode="async", duration=0.01)
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, OBSERVATION_SIZE)
        for step in range(10):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert truncated.all() and not terminated.any() and reward.shape == (2,)
        assert np.all(reward <= 0) and obs.shape == (2, OBSERVATION_SIZE)
    finally:
        envs.close()


def test_render_rgb_array_and_close_frees():
    env = make(render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()
    assert env.unwrapped.physics is None
    env.close()  # idempotent


@pytest.mark.slow  # a fresh interpreter
def test_make_with_module_prefix_needs_no_import_and_exit_without_close_is_clean():
    code = ("import gymnasium; e = gymnasium.make('ptl_mj.gym:ptl_mj/ReachUnstable-v0', duration=0.01, "
            "sensor_noise=None, render_mode='rgb_array', width=32, height=32); o, _ = e.reset(seed=0); "
            "print(o[:2].tolist()); print(e.render().shape)")  # no close(): the renderer is left open
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[:2] == ["[1.0, 0.2]", "(32, 32, 3)"]  # the unstable start
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


@pytest.mark.slow  # runs a benchmark
def test_bench_gym_prints_json():
    done = subprocess.run([sys.executable, "-m", "ptl_mj.bench", "gym", "--steps", "200", "--repeats", "1"],
                          capture_output=True, text=True, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result) == {"gym_steps_per_s", "dm_control_steps_per_s", "mj_step_steps_per_s", "overhead"}
    assert result["gym_steps_per_s"] > 0 and result["mj_step_steps_per_s"] > result["dm_control_steps_per_s"]
    assert "repeat 1/1" in done.stdout and "Traceback" not in done.stderr
