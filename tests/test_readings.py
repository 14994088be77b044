"""The paper's open readings (docs/method.md#readings): each option does what it says, and bad ones are refused."""

import numpy as np
import pytest

from ptl_mj import suite
from ptl_mj.suite import ptl_arm
from ptl_mj.suite.noise import SensorNoise
from ptl_mj.suite.phased import allowed_error, precise_trajectory, simplified_target, target_indices


def test_floor_staircase_lags_by_the_allowed_error_and_ceil_leads():
    precise = precise_trajectory((0.0, 0.0), (0.6, 1.3), 1000)
    d = 100
    ceil, floor = simplified_target(precise, d, "ceil"), simplified_target(precise, d, "floor")
    # floor holds θ(⌊t/d⌋·d): never ahead of the precise trajectory, ceil never behind (motion is increasing)
    assert (floor <= precise + 1e-15).all() and (ceil >= precise - 1e-15).all()
    assert np.array_equal(target_indices(1000, d, "floor")[:201:50], [0, 0, 100, 100, 200])
    # both are d-step staircases of the same samples: the same allowed error ē_T (eq. 14) up to the ends
    assert allowed_error(precise, d, "floor") == pytest.approx(allowed_error(precise, d, "ceil"), rel=0.02)
    lag = np.linalg.norm(precise[1:] - floor[1:], axis=-1).mean()
    assert lag == pytest.approx(allowed_error(precise, d, "floor"))


def _reward_at(env, theta_shift):
    """Reward after one step with the recorded state moved by ``theta_shift`` (rad) at t = 1."""
    env.reset()
    env.step(np.full(4, 0.05))
    task = env.task
    task.episode.theta[1] = task.episode.theta[1] * 0 + theta_shift
    task.episode.theta_dot[1] = task.episode.target_velocity[1]  # no velocity error
    return task.get_reward(env.physics)


def test_region_error_is_zero_inside_the_band_and_the_distance_outside():
    env = suite.load("ptl_arm", "reach_stable", task_kwargs={
        "duration": 0.5, "initial_d": 500, "error_signal": "region", "sensor_noise": None,
        "execution_noise": None, "kappa": 0.0, "random": 0})
    try:
        env.reset()
        ep, precise = env.task.episode, env.task.precise
        lo, hi = np.minimum(precise[1], ep.target[1]), np.maximum(precise[1], ep.target[1])
        assert (hi - lo > 1e-3).all()  # d = T: the band spans start to goal
        e = env.task.evaluation
        inside = _reward_at(env, (lo + hi) / 2)
        np.testing.assert_allclose(inside, e.rewards(np.zeros(2), np.zeros(2), env.task.directions))
        outside = _reward_at(env, hi + 0.01)
        np.testing.assert_allclose(outside, e.rewards(np.full(2, -0.01), np.zeros(2), env.task.directions))
        below = _reward_at(env, lo - 0.004)
        np.testing.assert_allclose(below, e.rewards(np.full(2, 0.004), np.zeros(2), env.task.directions))
    finally:
        env.physics.free()


def test_target_error_signal_is_the_target_minus_the_state():
    env = suite.load("ptl_arm", "reach_stable", task_kwargs={
        "duration": 0.5, "initial_d": 500, "sensor_noise": None, "execution_noise": None, "kappa": 0.0,
        "random": 0})
    try:
        env.reset()
        target = env.task.episode.target[1].copy()
        reward = _reward_at(env, target - 0.01)
        np.testing.assert_allclose(reward, env.task.evaluation.rewards(np.full(2, 0.01), np.zeros(2), env.task.directions))
    finally:
        env.physics.free()


def test_progress_error_against_the_precise_trajectory():
    metrics = {}
    for reading in ("target", "precise"):
        env = suite.load("ptl_arm", "reach_stable", task_kwargs={
            "duration": 0.3, "initial_d": 300, "progress_error": reading, "random": 0})
        try:
            time_step = env.reset()
            while not time_step.last():
                time_step = env.step(np.full(4, 0.1))
            metrics[reading] = env.task.episode_metrics()
        finally:
            env.physics.free()
    assert metrics["precise"]["actual_error"] == pytest.approx(metrics["precise"]["mean_joint_error_rad"])
    assert metrics["target"]["actual_error"] != pytest.approx(metrics["target"]["mean_joint_error_rad"])
    assert metrics["target"]["mean_joint_error_rad"] == metrics["precise"]["mean_joint_error_rad"]


def test_raw_sensor_count_is_biased_by_rate_times_scale():
    random = np.random.RandomState(0)
    raw = SensorNoise(rate=4.0, scale=0.01, count="raw").draw(random, (100_000,))
    centred = SensorNoise(rate=4.0, scale=0.01).draw(np.random.RandomState(0), (100_000,))
    assert raw.mean() == pytest.approx(0.04, rel=0.01)
    assert abs(centred.mean()) < 3 * 0.02 / np.sqrt(100_000)
    np.testing.assert_allclose(raw - centred, 0.04)  # the same draws, shifted by λ·scale


@pytest.mark.parametrize("key", sorted(ptl_arm.READINGS))
def test_an_unknown_reading_names_the_key_and_its_values(key):
    with pytest.raises(ValueError, match=f"{key} must be one of .*'{ptl_arm.READINGS[key][0]}'"):
        suite.load("ptl_arm", "reach_stable", task_kwargs={key: "sideways", "duration": 0.01})


def test_region_error_without_phases_is_refused():
    with pytest.raises(ValueError, match="error_signal='region' needs phased targets"):
        suite.load("ptl_arm", "reach_stable", task_kwargs={"error_signal": "region", "phased": False,
                                                            "duration": 0.01})
