"""ReachEnv's public API for an external loop (ptl_mj.gym.vec): the link lengths, the reset flag,
the episode's actions, a shared model, and catching up with (and ending) an externally stepped episode."""

import pytest

pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")

import numpy as np

from ptl_mj.gym.env import ReachEnv

T = 20  # steps (duration 0.02 s)


def _env(**kwargs):
    return ReachEnv(duration=T / 1000, execution_noise=1e-3, **kwargs)  # both noises on


def test_link_lengths_reset_flag_and_episode_actions():
    env = _env()
    assert env.link_lengths == (env.physics.kinematics.l1, env.physics.kinematics.l2)
    assert env.needs_reset
    env.reset(seed=0)
    assert not env.needs_reset and env.episode_actions.shape == (T, 4)
    actions = np.random.default_rng(0).uniform(0, 1, (T, 4))
    for a in actions:
        env.step(a)
    assert env.needs_reset and np.array_equal(env.episode_actions, actions)
    env.close()
    other = ReachEnv(model="arm26", duration=T / 1000)
    assert other.link_lengths is None
    other.close()


def test_use_physics_shares_the_model_and_steps_the_same():
    a, b, fresh = _env(random=1), _env(random=1), _env(random=1)
    b.use_physics(a.physics.copy(share_model=True))
    assert b.physics.model.ptr is a.physics.model.ptr and b.physics.data.ptr is not a.physics.data.ptr
    a.close()
    u = np.full(4, 0.3)
    assert np.array_equal(b.reset(seed=3)[0], fresh.reset(seed=3)[0])
    for _ in range(T):
        assert np.array_equal(b.step(u)[0], fresh.step(u)[0])


def test_sync_from_batch_and_end_batch_episode_are_steps_bookkeeping():
    stepped, external = _env(random=2), _env(random=2)
    stepped.reset(seed=5), external.reset(seed=5)
    rng = np.random.default_rng(1)
    for t in range(1, T + 1):  # `external` takes stepped's rows, as the compiled batch fills them
        obs, _, _, truncated, info = stepped.step(rng.uniform(0, 1, 4))
        ep, mine = stepped.task.episode, external.task.episode
        mine.theta[t], mine.theta_dot[t] = ep.theta[t], ep.theta_dot[t]
        external.episode_actions[t - 1] = stepped.episode_actions[t - 1]
        if t == 7:
            external.sync_from_batch(t, obs, ended=False)
            assert external.task.step_count == 7 and not external.needs_reset
            seen = external.task.get_observation(external.physics)["excitation"]
            assert np.array_equal(seen, obs[external.observation_slices["excitation"]])
    external.sync_from_batch(T - 1, obs, ended=False)
    assert external.end_batch_episode() == info["episode_metrics"]
    assert external.needs_reset and external.d == stepped.d
    external.reset(seed=0)
    d = external.d
    assert external.end_batch_episode(completed=False) is None and external.needs_reset and external.d == d
