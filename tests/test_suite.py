"""The ptl_arm dm-control domain: conformance, phased targets (eq. 13-17), evaluation
(eq. 20-21), noise (eq. 28-30) and bad input."""

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from ptl_mj import suite
from ptl_mj.suite.evaluation import Evaluation
from ptl_mj.suite.noise import ExecutionNoise, SensorNoise
from ptl_mj.suite.phased import (PhaseSchedule, allowed_error, geometric_rule, precise_trajectory,
                           simplified_target)

SHORT = 0.05  # s: 50 steps, enough to exercise every path quickly


def make(task="reach_stable", domain="ptl_arm", **kwargs):
    kwargs.setdefault("duration", SHORT)
    return suite.load(domain, task, task_kwargs=kwargs)


@pytest.fixture(params=suite.ALL_TASKS, ids=lambda dt: f"{dt[0]}-{dt[1]}")
def env(request):
    environment = make(request.param[1], domain=request.param[0], random=0)
    yield environment
    environment.physics.free()


def rollout(environment, seed=0, steps=None):
    rng = np.random.default_rng(seed)
    spec = environment.action_spec()
    out = [environment.reset()]
    while not out[-1].last() and (steps is None or len(out) <= steps):
        out.append(environment.step(rng.uniform(spec.minimum, spec.maximum, spec.shape)))
    return out


# -- conformance, in the manner of dm_control's suite_test.py

def test_all_tasks_lists_the_paper_and_arm26_tasks():
    assert suite.ALL_TASKS == (("arm26", "reach_stable"), ("arm26", "reach_unstable"),
                               ("ptl_arm", "reach_stable"), ("ptl_arm", "reach_unstable"))


def test_specs_match_observations_and_values_are_finite(env):
    obs_spec, reward_spec = env.observation_spec(), env.reward_spec()
    assert reward_spec.shape == (len(env.physics.muscle_names()), 2)
    steps = rollout(env)
    assert len(steps) == env.task.steps + 1 == int(round(SHORT / 0.001)) + 1
    for ts in steps:
        assert list(ts.observation) == list(obs_spec)
        for name, spec in obs_spec.items():
            spec.validate(ts.observation[name])
            assert np.isfinite(ts.observation[name]).all(), name
        if not ts.first():
            reward_spec.validate(ts.reward)
            assert ts.discount == 1.0
    assert steps[-1].last() and all(ts.mid() for ts in steps[1:-1])


def test_observations_do_not_alias_between_steps(env):
    first = env.reset().observation
    copies = {k: v.copy() for k, v in first.items()}
    second = env.step(np.full(env.action_spec().shape, 0.5)).observation
    for name in first:
        assert not np.shares_memory(first[name], second[name]), name
        np.testing.assert_array_equal(first[name], copies[name], err_msg=name)


def test_same_seed_identical_trajectories_different_seed_different_noise():
    def observed(seed):
        environment = make(random=seed)
        try:
            return np.array([np.concatenate([v.ravel() for v in ts.observation.values()])
                             for ts in rollout(environment, seed=1)])
        finally:
            environment.physics.free()

    a, b, c = observed(3), observed(3), observed(4)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_episodes_repeat_d_and_reset_state():
    environment = make(random=0, phased=False)
    try:
        first = [ts.observation["joint_angles"] for ts in rollout(environment, seed=2)]
        metrics = environment.task.episode_metrics()
        assert metrics["d"] == metrics["next_d"] == 1 and metrics["allowed_error"] == 0.0
        second = [ts.observation["joint_angles"] for ts in rollout(environment, seed=2)]
        assert first[0].shape == second[0].shape  # a fresh episode restarted from the start
        np.testing.assert_allclose(second[0], first[0], atol=0.05)
    finally:
        environment.physics.free()


class ReachStableConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own conformance checks; the action sequence runs past an episode's end."""

    def make_object_under_test(self):
        return make(random=0, duration=0.01)

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(25):
            yield rng.uniform(0, 1, 4)

    def tearDown(self):
        physics = self.environment.physics
        super().tearDown()
        physics.free()


# -- actions and the task's bookkeeping

def test_actions_outside_are_clipped_nan_raises_applied_excitation_observed():
    environment = make(random=0, execution_noise=None)
    try:
        environment.reset()
        ts = environment.step(np.array([1.7, -0.3, 0.4, 2.0]))
        np.testing.assert_array_equal(ts.observation["excitation"], [1.0, 0.0, 0.4, 1.0])
        with pytest.raises(ValueError, match="NaN"):
            environment.step(np.array([0.1, np.nan, 0.1, 0.1]))
        with pytest.raises(ValueError, match="4 excitations"):
            environment.step(np.zeros(3))
    finally:
        environment.physics.free()


def test_execution_noise_is_applied_inside_the_task():
    environment = make(random=0, execution_noise=1e-3)
    try:
        environment.reset()
        for _ in range(5):
            u = np.full(4, 0.5)
            applied = environment.step(u).observation["excitation"]
            assert not np.array_equal(applied, u) and ((applied >= 0) & (applied <= 1)).all()
    finally:
        environment.physics.free()


def test_reward_is_the_evaluation_of_the_true_error():
    environment = make(random=0, sensor_noise=(4.0, 0.05), execution_noise=None)
    task = environment.task
    try:
        environment.reset()
        for _ in range(3):
            ts = environment.step(np.full(4, 0.3))
        t = task._t
        true_error = task.trajectories()["target"][t] - environment.physics.joint_angles()
        true_velocity_error = ts.observation["target_velocity"] - environment.physics.joint_velocities()
        np.testing.assert_allclose(ts.reward, task.evaluation.rewards(true_error, true_velocity_error, task.directions))
        # the observation is noisy, the reward is not
        assert not np.allclose(ts.observation["joint_angles"], environment.physics.joint_angles())
    finally:
        environment.physics.free()


def test_episode_metrics_and_phase_update_follow_eq_17():
    environment = make(random=0, goal_joint_angles=(0.4, 0.6))
    task = environment.task
    try:
        with pytest.raises(RuntimeError, match="no episode"):
            task.episode_metrics()
        assert task.d == task.steps
        rollout(environment, seed=0)
        m = task.episode_metrics()
        for key in ("d", "allowed_error", "actual_error", "mean_joint_error_rad", "mean_hand_error_cm",
                    "final_hand_error_cm", "next_d"):
            assert np.isfinite(m[key]), key
        expected = geometric_rule(0.9)(m["d"]) if m["allowed_error"] > m["actual_error"] else m["d"]
        assert m["next_d"] == expected == task.d
        traj = task.trajectories()
        hand = environment.physics.hand_at
        final = np.linalg.norm(hand(traj["precise"][-1]) - hand(traj["actual"][-1])) * 100
        assert m["final_hand_error_cm"] == pytest.approx(final)
    finally:
        environment.physics.free()


def feedback(ts, gain=3.0):
    """A hand-tuned PD policy on the observed error: flexors pull when the joint must flex."""
    o = ts.observation
    e = o["error"] + 0.15 * (o["target_velocity"] - o["joint_velocities"])
    return np.clip(gain * np.array([e[0], -e[0], e[1], -e[1]]) + 0.05, 0, 1)


def test_the_task_shrinks_d_when_the_arm_tracks_the_target():
    environment = make(duration=0.5, goal_joint_angles=(0.2, 0.4), sensor_noise=None, execution_noise=None)
    task = environment.task
    try:
        for expected_d in (500, 450):  # D(d) = 0.9 d after each tracked episode
            ts = environment.reset()
            while not ts.last():
                ts = environment.step(feedback(ts))
            m = task.episode_metrics()
            assert m["d"] == expected_d and m["actual_error"] < m["allowed_error"]
            assert task.d == m["next_d"] == int(0.9 * expected_d)
        idle = rollout(environment, seed=0)  # random excitations: no tracking, d stays
        m = task.episode_metrics()
        assert len(idle) == 501 and m["actual_error"] > m["allowed_error"] and task.d == m["d"] == 405
    finally:
        environment.physics.free()


def test_ghost_arm_shows_the_target():
    environment = make(random=0, goal_joint_angles=(0.5, 0.8))
    physics = environment.physics
    try:
        environment.reset()
        target = environment.task.trajectories()["target"][0]
        hand = physics.data.site_xpos[physics.model.site("target_hand").id][[0, 2]]
        np.testing.assert_allclose(hand, physics.hand_at(target), atol=1e-12)
        physics.set_joint_angles(target)
        np.testing.assert_allclose(physics.hand_position(), hand, atol=1e-12)
    finally:
        physics.free()


# -- phased targets, eq. 13-14 and 17

TRAJ = precise_trajectory([0.0, 0.0], [0.6, 1.2], 100)


def test_eq13_d_equal_T_holds_the_end_state():
    target = simplified_target(TRAJ, 100)
    np.testing.assert_array_equal(target[1:], np.repeat(TRAJ[-1:], 100, axis=0))
    assert allowed_error(TRAJ, 100) == max(allowed_error(TRAJ, d) for d in range(1, 101))


def test_eq13_d_equal_1_is_the_precise_trajectory():
    np.testing.assert_array_equal(simplified_target(TRAJ, 1), TRAJ)
    assert allowed_error(TRAJ, 1) == 0.0


def test_eq13_staircase_holds_each_sample_for_d_steps():
    target = simplified_target(TRAJ, 10)
    for t in range(1, 101):
        np.testing.assert_array_equal(target[t], TRAJ[min(100, -(-t // 10) * 10)])


def test_eq14_allowed_error_grows_with_d():
    errors = [allowed_error(TRAJ, d) for d in (1, 2, 5, 10, 20, 50, 100)]
    assert all(a < b for a, b in zip(errors, errors[1:]))
    # the end state held throughout: the mean distance to the end, |Δθ|·(1 − mean t/T)
    assert errors[-1] == pytest.approx(np.linalg.norm([0.6, 1.2]) * 0.495)


def test_eq17_d_shrinks_only_when_actual_below_allowed_never_below_1():
    schedule = PhaseSchedule(TRAJ, initial_d=100, rule=0.5)
    allowed = schedule.allowed_error()
    assert schedule.update(allowed) == 100  # equal: no progress
    assert schedule.update(allowed + 1e-3) == 100
    assert schedule.update(allowed - 1e-3) == 50
    for _ in range(20):
        schedule.update(-1.0)
    assert schedule.d == 1


def test_eq17_custom_rule_and_unphased_schedule():
    schedule = PhaseSchedule(TRAJ, initial_d=30, rule=lambda d: d - 7)
    schedule.update(0.0)
    assert schedule.d == 23
    with pytest.raises(ValueError, match="shrink"):
        PhaseSchedule(TRAJ, initial_d=30, rule=lambda d: d).update(0.0)
    fixed = PhaseSchedule(TRAJ, initial_d=30, phased=False)
    assert fixed.d == 1 and fixed.update(-1.0) == 1
    with pytest.raises(ValueError, match="d must be"):
        PhaseSchedule(TRAJ, initial_d=0)
    with pytest.raises(ValueError, match="factor"):
        geometric_rule(1.0)


# -- evaluation, eq. 20-21

def test_evaluation_increases_with_error_and_saturates():
    e = Evaluation()
    values = e.value(np.linspace(0, 3 * e.e0, 31))
    assert values[0] == pytest.approx(e.minimum) and e.minimum == e.p + e.k
    assert np.all(np.diff(values[:11]) > 0) and np.all(values[10:] == pytest.approx(e.maximum))
    assert e.maximum / (1 - 0.9) < 1  # representable by sigmoid Q values at γ = 0.9


PAPER_ARM = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]  # the paper arm's muscle directions


def test_evaluation_rewards_the_action_that_removes_the_error():
    e = Evaluation(kappa=0.0)
    r = e.rewards([0.025, -0.02], [0.0, 0.0], PAPER_ARM)  # shoulder behind its target, elbow ahead
    # flexors: "increase" when the joint must flex; extensors the reverse
    assert r[0, 0] == pytest.approx(e.value(0.025)) and r[0, 1] == e.minimum
    assert r[1, 1] == pytest.approx(e.value(0.025)) and r[1, 0] == e.minimum
    assert r[2, 1] == pytest.approx(e.value(0.02)) and r[2, 0] == e.minimum
    assert r[3, 0] == pytest.approx(e.value(0.02)) and r[3, 1] == e.minimum
    velocity = Evaluation(kappa=0.5).rewards([0.0, 0.0], [0.1, 0.0], PAPER_ARM)  # must speed up the shoulder
    assert velocity[0, 0] > velocity[0, 1]


@pytest.mark.parametrize("bad", [dict(p=0), dict(m=-1), dict(k=float("nan")), dict(e0=0), dict(kappa=-1)])
def test_evaluation_rejects_bad_parameters(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        Evaluation(**bad)


# -- noise, eq. 28-30, over >= 1e5 samples

def test_sensor_noise_is_a_centred_scaled_poisson_law():
    noise = SensorNoise(rate=3.0, scale=0.01)
    x = noise.draw(np.random.RandomState(0), (200_000,))
    assert abs(x.mean()) < 4 * noise.std / np.sqrt(len(x))
    assert x.var() == pytest.approx(0.01**2 * 3.0, rel=0.02)
    counts = x / 0.01 + 3.0
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)  # integer Poisson counts
    assert np.mean(counts == 0) == pytest.approx(np.exp(-3.0), rel=0.05)  # P(0) of Poisson(3)


def test_execution_noise_sd_proportional_to_tendon_force_and_clipped():
    noise = ExecutionNoise(v=2e-4)
    z = noise.draw(np.random.RandomState(1), (100_000, 4))
    force = np.array([100.0, 200.0, 400.0, 800.0])
    u = noise.apply(np.full(4, 0.5), force, z)
    interior = u[:, :3]  # SD 0.02-0.08: clipping is negligible there
    np.testing.assert_allclose(interior.std(axis=0), 2e-4 * force[:3], rtol=0.02)
    np.testing.assert_allclose(interior.mean(axis=0), 0.5, atol=1e-3)
    assert ((u >= 0) & (u <= 1)).all() and (u[:, 3] == 1).any() and (u[:, 3] == 0).any()


# -- loading and bad input

def test_unknown_domain_or_task_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid domains: arm26, ptl_arm"):
        suite.load("cartpole", "swingup")
    with pytest.raises(ValueError, match="valid tasks: reach_stable, reach_unstable"):
        suite.load("ptl_arm", "reach")


def test_unreachable_goal_gives_the_reachable_radius():
    with pytest.raises(ValueError, match=r"reaches 0\.0000 to 0\.6000 m"):
        make(goal=(0.5, -0.5))
    with pytest.raises(ValueError, match="joint range"):
        make(goal_joint_angles=(2.0, 0.5))


def test_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="'sensor_nosie'"):
        make(sensor_nosie=None)
    with pytest.raises(TypeError, match="time_limit"):
        suite.load("ptl_arm", "reach_stable", environment_kwargs={"time_limit": 3})


@pytest.mark.parametrize("bad, match", [(dict(duration=-1), "duration"), (dict(duration=0.0105), "whole number"),
                                        (dict(sensor_noise=(1.0,)), "sensor_noise"),
                                        (dict(execution_noise=-1), "execution noise"),
                                        (dict(initial_d=0), "d must be")])
def test_bad_task_parameters(bad, match):
    with pytest.raises(ValueError, match=match):
        make(**bad)


def test_register_makes_dm_control_suite_load_work():
    from dm_control import suite as dm_suite

    suite.register()
    suite.register()  # idempotent
    assert ("ptl_arm", "reach_unstable") in dm_suite.ALL_TASKS
    assert ("cartpole", "swingup") in dm_suite.ALL_TASKS
    environment = dm_suite.load("ptl_arm", "reach_stable", task_kwargs={"duration": SHORT, "random": 0})
    try:
        assert isinstance(environment.task, suite.ptl_arm.Reach)
        assert environment.reset().step_type == dm_env.StepType.FIRST
    finally:
        environment.physics.free()


def test_a_task_record_and_keywords_build_the_same_reach():
    """``reach_stable(config=TaskConfig(...))`` is the reach the keywords give; a keyword beside the record wins."""
    import dataclasses

    from ptl_mj.suite import arm26, ptl_arm

    for module in (ptl_arm, arm26):
        record = dataclasses.replace(module.DEFAULTS, duration=0.05, initial_d=10)
        by_record = module.reach_stable(config=record, random=3)
        by_keywords = module.reach_stable(duration=0.05, initial_d=10, random=3)
        longer = module.reach_stable(record, duration=0.1, random=3)
        try:
            assert by_record.task.steps == by_keywords.task.steps == 50 and longer.task.steps == 100
            a, b = by_record.reset(), by_keywords.reset()
            u = np.full(by_record.task.muscles, 0.3)
            for _ in range(5):
                a, b = by_record.step(u), by_keywords.step(u)
            for key in a.observation:
                assert np.array_equal(a.observation[key], b.observation[key]), key
        finally:
            for env in (by_record, by_keywords, longer):
                env.physics.free()
    with pytest.raises(TypeError, match="'bogus'"):
        ptl_arm.reach_stable(bogus=1)
    with pytest.raises(TypeError, match="config must be a TaskConfig"):
        ptl_arm.reach_stable(config={"duration": 1.0})
