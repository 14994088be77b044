"""The batched environment (ptl_mj.gym.vec) and its SB3 adapter (ptl_mj.gym.sb3): sub-env i bit
for bit the single env seeded s + i (whole episodes, phased targets, both noises, autoresets in
every mode), Gymnasium's info layout, the sub-envs' methods, bad input, a diverging arm, and SB3:
its wrappers and a PPO run equal to PPO through DummyVecEnv."""

import pytest

pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")
pytest.importorskip("stable_baselines3", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

import ptl_mj.gym
from ptl_mj.gym import observation_slices, vec
from ptl_mj.physics import names

OBSERVATION_SLICES = observation_slices(len(names.MUSCLES), len(names.COORDINATES))  # the paper arm's
from ptl_mj.gym.env import ReachEnv

# 40-step reaches that the flexors track well enough for d to shrink (eq. 16-17) between episodes;
# both noises on (execution noise larger than the default so that it matters)
KW = dict(duration=0.04, goal_joint_angles=(0.05, 0.05), progress_error="precise", execution_noise=1e-3)
FLEX = np.array([1.0, 0.0, 1.0, 0.0], np.float32)
THREADS = min(2, vec.available_cores())  # two threads where the machine has two cores


def make(n, env_id="ptl_mj/ReachStable-v0", **kwargs):
    kw = dict(KW, **kwargs)
    return gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def reference(n, env_id="ptl_mj/ReachStable-v0", autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
    kw = dict(KW, **kwargs)
    task = ptl_mj.gym.IDS[env_id]
    return SyncVectorEnv([lambda: ReachEnv(task, **kw) for _ in range(n)], autoreset_mode=autoreset_mode)


def assert_same(a, b, path="result"):
    """Equal bit for bit, with equal keys, dtypes and shapes (recursively through info dicts)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys differ: {set(a) ^ set(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{path}[{key!r}]")
        return
    if isinstance(a, (tuple, list)):
        assert isinstance(b, (tuple, list)) and len(a) == len(b), f"{path}: lengths differ"
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{k}]")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{path}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
    if a.dtype == object:
        for k, (x, y) in enumerate(zip(a, b)):
            assert (x is None) == (y is None), f"{path}[{k}]"
            if x is not None:
                assert_same(x, y, f"{path}[{k}]")
    else:
        assert np.array_equal(a, b), f"{path}: {a} != {b}"


def actions(rng, n, low=0.0):
    """Mostly the flexors, with noise; float32 like the action space."""
    return np.clip(FLEX + rng.normal(0.0, 0.1, (n, 4)), low, 1.0).astype(np.float32)


def run_both(envs, ref, steps, seed=5, low=0.0, action_seed=0):
    rng = np.random.default_rng(action_seed)
    assert_same(envs.reset(seed=seed), ref.reset(seed=seed), "reset")
    ends = 0
    for k in range(steps):
        a = actions(rng, envs.num_envs, low)
        got, want = envs.step(a), ref.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), got, want):
            assert_same(x, y, f"step {k} {name}")
        ends += int(got[3].sum())
    return ends


def test_make_vec_gives_the_batched_env_for_both_ids():
    for env_id in ptl_mj.gym.IDS:
        envs = make(2, env_id, num_threads=THREADS)
        assert isinstance(envs, VectorEnv) and isinstance(envs.unwrapped, vec.ReachVectorEnv)
        assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        assert envs.single_observation_space == ReachEnv(duration=0.04).observation_space
        assert envs.observation_space.shape == (2, envs.single_observation_space.shape[0])
        assert envs.action_space.shape == (2, 4) and envs.unwrapped.num_threads == THREADS
        assert envs.unwrapped.envs[0].task_name == ptl_mj.gym.IDS[env_id]
        envs.close()


def test_default_threads_are_the_cores_at_most_the_arms():
    envs = make(1)
    assert envs.unwrapped.num_threads == 1
    envs.close()
    envs = make(3, duration=0.001)
    assert envs.unwrapped.num_threads == 1  # too few arms to share
    envs.close()
    envs = make(8, duration=0.001)
    assert envs.unwrapped.num_threads == min(vec.available_cores(), 8 // vec.ARMS_PER_THREAD)
    envs.close()
    envs = make(64, duration=0.001)
    assert envs.unwrapped.num_threads == min(vec.available_cores(), 64 // vec.ARMS_PER_THREAD)
    envs.close()


def test_sub_env_i_is_the_single_env_seeded_s_plus_i_across_autoresets():
    """Three arms on two threads over three whole episodes and the autoresets between them
    (NEXT_STEP: the step after the last resets and ignores the action), phased targets with
    their d shrinking, sensor and execution noise: everything equal to SyncVectorEnv of
    ReachEnv, info layout included."""
    envs, ref = make(3, num_threads=THREADS), reference(3)
    assert run_both(envs, ref, 3 * 41 + 2) == 9
    d = envs.unwrapped.d
    assert (d < 40).all() and d.tolist() == [env.d for env in ref.envs]  # the curriculum moved
    envs.close()


@pytest.mark.skipif(vec.available_cores() < 2, reason="one core: no helper threads")
@pytest.mark.parametrize("polls", [0, 10**9], ids=["helpers sleep after each step", "helpers never sleep"])
def test_helper_threads_that_sleep_or_poll_between_steps(monkeypatch, polls):
    """Helpers that go to sleep after every step (woken through their locks) and helpers that
    only poll the step counter give the same episodes, pauses between steps included, and stop
    when the batch closes."""
    import threading
    import time

    monkeypatch.setattr(vec, "HELPER_POLLS", polls)
    before = set(threading.enumerate())
    envs, ref = make(4, num_threads=2), reference(4)
    helpers = [t for t in set(threading.enumerate()) - before if t.name.startswith("ptl_mj-vec-")]
    assert helpers
    rng = np.random.default_rng(0)
    assert_same(envs.reset(seed=3), ref.reset(seed=3), "reset")
    for k in range(45):
        if k % 10 == 0:
            time.sleep(0.01)  # a pause: a sleeping helper is woken after it, a polling one waits it out
        a = actions(rng, 4)
        assert_same(envs.step(a), ref.step(a), f"step {k}")
    envs.close()
    assert not any(thread.is_alive() for thread in helpers)


def test_same_step_unstable_hand_reward_symmetric_actions():
    kw = dict(reward="hand", symmetric_actions=True, autoreset_mode="same_step")
    envs = make(2, "ptl_mj/ReachUnstable-v0", num_threads=1, **kw)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    kw.pop("autoreset_mode")
    ref = reference(2, "ptl_mj/ReachUnstable-v0", autoreset_mode=AutoresetMode.SAME_STEP, **kw)
    assert run_both(envs, ref, 2 * 40 + 3, low=-1.0) == 4
    envs.close()


def test_action_repeat_is_the_baselines_wrapper_over_each_arm():
    from ptl_mj.baselines.train import ActionRepeat

    envs = make(3, action_repeat=3, num_threads=THREADS)  # 40 = 13 × 3 + 1: the last step is one step
    ref = SyncVectorEnv([lambda: ActionRepeat(ReachEnv(**KW), 3) for _ in range(3)])
    assert run_both(envs, ref, 2 * 15) == 6
    envs.close()


@pytest.mark.parametrize("reward", ["tracking", "hand"])
def test_arm26_its_six_muscles_batched(reward):
    """OpenSim's Arm26 (six muscles, its own directions and hand): the batch equals its single env."""
    kw = dict(duration=0.03, model="arm26", reward=reward, execution_noise=1e-3)
    envs = gymnasium.make_vec("ptl_mj/Arm26ReachStable-v0", num_envs=2, vectorization_mode="vector_entry_point",
                              **{k: v for k, v in kw.items() if k != "model"})
    assert envs.single_action_space.shape == (6,)
    ref = SyncVectorEnv([lambda: ReachEnv("reach_stable", **kw) for _ in range(2)])
    rng = np.random.default_rng(0)
    assert_same(envs.reset(seed=1), ref.reset(seed=1))
    for k in range(2 * 31):
        a = rng.random((2, 6), dtype=np.float32)
        assert_same(envs.step(a), ref.step(a), f"step {k}")
    envs.close()


def test_evaluation_reward_and_disabled_autoreset_with_a_reset_mask():
    envs = make(2, reward="evaluation", initial_d=8, autoreset_mode="disabled")
    ref = reference(2, reward="evaluation", initial_d=8, autoreset_mode=AutoresetMode.DISABLED)
    assert run_both(envs, ref, 40) == 2
    with pytest.raises(RuntimeError, match="sub-env 0's episode has ended"):
        envs.step(np.zeros((2, 4), np.float32))
    mask = np.array([False, True])
    assert_same(envs.reset(options={"reset_mask": mask}), ref.reset(options={"reset_mask": mask.copy()}))
    envs.close()


def test_seeds_none_and_lists():
    envs = make(2)
    obs, _ = envs.reset(seed=[7, 7])
    assert np.array_equal(obs[0], obs[1])  # same seed, same sensor noise
    obs, _ = envs.reset(seed=None)  # no reseeding: the two streams go on alike
    assert np.array_equal(obs[0], obs[1])
    envs.close()
    envs = make(2)
    obs, _ = envs.reset()  # never seeded: each sub-env's own entropy
    assert not np.array_equal(obs[0], obs[1])
    with pytest.raises(ValueError, match="one per sub-env"):
        envs.reset(seed=[1, 2, 3])
    envs.close()
    envs, single = make(2, random=10), ReachEnv(**KW, random=11)
    assert np.array_equal(envs.reset()[0][1], single.reset()[0])  # random=s: sub-env i gets s + i


def test_the_sub_envs_methods_and_attributes():
    envs, ref = make(2), reference(2)
    envs.reset(seed=0), ref.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        a = actions(rng, 2)
        envs.step(a), ref.step(a)
    # mid-episode the sub-envs are in step with the batch
    assert envs.unwrapped.get_attr("d") == (40, 40)
    assert [e.task.step_count for e in envs.unwrapped.envs] == [10, 10]
    assert envs.unwrapped.call("set_phase", 20) == (None, None)
    ref.call("set_phase", 20)
    for _ in range(31):  # the episode ends, the next starts at d = 20
        a = actions(rng, 2)
        assert_same(envs.step(a), ref.step(a))
    assert envs.unwrapped.d.tolist() == [e.d for e in ref.envs]
    envs.unwrapped.set_attr("reward_name", "hand")
    assert envs.unwrapped.get_attr("reward_name") == ("hand", "hand")
    with pytest.raises(IndexError, match="out of range"):
        envs.unwrapped.call_at([2], "d")
    envs.close()


def test_bad_input_is_named():
    for n in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="num_envs must be a positive integer"):
            make(n)
    with pytest.raises(ValueError, match="num_threads=3 is more than num_envs=2"):
        make(2, num_threads=3)
    with pytest.raises(ValueError, match="num_threads must be a positive integer"):
        make(2, num_threads=0)
    with pytest.raises(ValueError, match="action_repeat must be a positive integer"):
        make(2, action_repeat=0)
    with pytest.raises(ValueError, match="more than the .* cores"):
        make(64, num_threads=vec.available_cores() + 1)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        make(2, autoreset_mode="later")
    with pytest.raises(ValueError, match="random must be an int seed"):
        make(2, random=np.random.RandomState(0))
    with pytest.raises(TypeError):
        make(2, no_such_keyword=1)
    envs = make(3)
    with pytest.raises(RuntimeError, match="call reset"):
        envs.step(np.zeros((3, 4), np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 4\).*got \(4,\)"):
        envs.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match=r"got \(3, 5\)"):
        envs.step(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="real excitations"):
        envs.step(np.full((3, 4), "a"))
    a = np.zeros((3, 4), np.float32)
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions row 2 \(sub-env 2\) contains NaN"):
        envs.step(a)
    assert [e.task.step_count for e in envs.unwrapped.envs] == [0, 0, 0]  # nothing stepped
    envs.step(np.ones((3, 4), dtype=np.int64))  # integers are excitations too
    envs.close()
    with pytest.raises(RuntimeError, match="closed"):
        envs.step(np.zeros((3, 4), np.float32))


def test_a_diverging_arm_ends_with_a_flag_and_the_others_go_on():
    envs, ref = make(3), reference(3)
    envs.reset(seed=0), ref.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = actions(rng, 3)
        envs.step(a), ref.step(a)
    physics = envs.unwrapped.envs[1].physics
    adr = physics.model.ptr.actuator_actadr[physics.ids.muscles[2]]
    physics.data.act[adr + 1] = 1e3  # the elbow flexor's fiber length far outside (0, 10 lopt]
    before = envs.unwrapped._obs[1].copy()
    a = actions(rng, 3)
    obs, reward, terminated, truncated, info = envs.step(a)
    want = ref.step(a)
    assert terminated.tolist() == [False, True, False] and not truncated.any()
    assert info["_fault"].tolist() == [False, True, False] and info["fault"][1] == "muscle_state"
    assert "elbow_flexor" in info["fault_message"][1]
    assert reward[1] == 0.0 and np.array_equal(obs[1], before)  # the last valid observation
    assert info["_tracking_error"].tolist() == [True, False, True]
    for k in (0, 2):
        assert np.array_equal(obs[k], want[0][k]) and reward[k] == want[1][k]
    # the faulted arm starts afresh at the next step (its action ignored); the others go on
    obs, reward, terminated, truncated, info = envs.step(actions(rng, 3))
    assert reward[1] == 0.0 and not terminated.any() and "fault" not in info
    assert [task.step_count for task in envs.unwrapped.get_attr("task")] == [7, 0, 7]
    fresh = ReachEnv(**KW)
    assert np.array_equal(obs[1][OBSERVATION_SLICES["target"]], fresh.reset()[0][OBSERVATION_SLICES["target"]])
    for _ in range(3):
        assert np.isfinite(envs.step(actions(rng, 3))[0]).all()
    envs.close()


def test_compiled_norm_and_sum_are_pythons():
    """The kernels that make the rewards bit-identical: CPython's math.hypot and NumPy's sum."""
    rng = np.random.default_rng(0)
    for scale in (1e-6, 1e-2, 1.0, 1e3):
        for x in rng.normal(0.0, scale, (3000, 2)):
            assert vec.vector_norm(x) == math.hypot(*x)
    for x in (np.zeros(2), np.array([3.0, -4.0]), np.array([5e-324, 0.0]), np.array([math.inf, math.nan])):
        assert vec.vector_norm(x) == math.hypot(*x)
    assert math.isnan(vec.vector_norm(np.array([1.0, math.nan])))
    for n in list(range(1, 20)) + [64, 130, 300]:
        for _ in range(50):
            x = rng.random(n) * 10.0 ** rng.integers(-6, 1, n)
            assert vec.pairwise_sum(x) == x.sum()
            assert vec.pairwise_sum(x) == x.reshape(-1, 1).sum()


# -- Stable-Baselines3
def sb3_env(n, **kwargs):
    from ptl_mj.gym.sb3 import ReachSB3VecEnv

    return ReachSB3VecEnv("ptl_mj/ReachStable-v0", n, **dict(KW, **kwargs))


def test_sb3_vec_env_contract():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor

    env = VecMonitor(VecCheckNan(sb3_env(2, infos="all"), raise_exception=True))
    ref = DummyVecEnv([lambda: ReachEnv(**KW) for _ in range(2)])
    env.seed(3), ref.seed(3)
    assert np.array_equal(env.reset(), ref.reset())
    assert env.unwrapped.reset_infos == [{"d": 40}, {"d": 40}] == ref.reset_infos
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(81):
        a = actions(rng, 2)
        env.step_async(a), ref.step_async(a)
        (obs, reward, dones, infos), (obs_r, reward_r, dones_r, infos_r) = env.step_wait(), ref.step_wait()
        assert np.array_equal(obs, obs_r) and reward.dtype == reward_r.dtype == np.float32
        assert np.array_equal(reward, reward_r) and np.array_equal(dones, dones_r)
        for info, info_r, done in zip(infos, infos_r, dones):
            info_r = dict(info_r)
            if not done:
                del info_r["TimeLimit.truncated"]
            else:
                episodes += 1
                assert info.pop("episode")["l"] == 40 and info["TimeLimit.truncated"] is True
                assert np.array_equal(info.pop("terminal_observation"), info_r.pop("terminal_observation"))
            assert_same(info, info_r)
    assert episodes == 4
    assert env.get_attr("d") == [e.d for e in ref.envs] and env.get_attr("d", indices=1) == [ref.envs[1].d]
    assert env.env_method("set_phase", 10, indices=[0]) == [None] and env.get_attr("d")[0] == 10
    assert env.env_is_wrapped(VecMonitor) == [False, False]
    env.set_attr("reward_name", "hand", indices=[1])
    assert env.get_attr("reward_name") == ["tracking", "hand"]
    env.close()


def test_sb3_staggered_starts_cut_each_arms_first_reach_and_keep_the_reaches_apart():
    from stable_baselines3.common.vec_env import VecMonitor

    n, reach = 4, 40  # KW's 40-step reaches
    env = VecMonitor(sb3_env(n, stagger=True))
    env.seed(3)
    env.reset()
    ends = {i: [] for i in range(n)}
    for t in range(1, 3 * reach + 1):
        before = env.get_attr("d")
        env.step_async(np.tile(FLEX, (n, 1)))
        obs, _, dones, infos = env.step_wait()
        for i in np.flatnonzero(dones).tolist():
            ends[i].append(t)
            info = infos[i]
            assert info["TimeLimit.truncated"] is True and info["terminal_observation"].shape == obs[i].shape
            if info.get("stagger_cut"):  # a cut reach reports no metrics and leaves the phase where it was
                assert "episode_metrics" not in info and env.get_attr("d", indices=i) == [before[i]]
            else:
                assert info["episode_metrics"]["next_d"] == env.get_attr("d", indices=i)[0]
    assert ends == {i: list(range(reach * (n - i) // n, 3 * reach + 1, reach)) for i in range(n)}
    env.close()


def test_sb3_ppo_learns_exactly_as_through_dummy_vec_env():
    """A short PPO run (2 rollouts of 2 × 48 steps, so episodes end inside them and PPO
    bootstraps from the terminal observation): the same losses, returns and final weights."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    def learn(env):
        model = PPO("MlpPolicy", VecMonitor(env), n_steps=48, batch_size=32, n_epochs=2, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [16]})
        model.learn(2 * 2 * 48)
        returns = [ep["r"] for ep in model.ep_info_buffer]
        return returns, [p.detach().clone() for p in model.policy.parameters()]

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        ours = learn(sb3_env(2))
        theirs = learn(DummyVecEnv([lambda: ReachEnv(**KW) for _ in range(2)]))
    finally:
        torch.set_num_threads(threads)
    assert len(ours[0]) == 4 and ours[0] == theirs[0]
    assert all(torch.equal(a, b) for a, b in zip(ours[1], theirs[1]))
