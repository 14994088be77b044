"""The one module that reaches into libraries' private parts (ptl_mj.libraries): the installed
versions still have every part it reaches, and each reach does what its caller relies on."""

import pytest

from ptl_mj import libraries


def test_the_installed_libraries_have_every_part_we_reach_into():
    assert libraries.check() == []


@pytest.mark.slow  # trains SAC and DQN briefly
def test_sb3_counters_and_saved_tensors_round_trip():
    import gymnasium
    from stable_baselines3 import DQN, SAC

    env = gymnasium.make("Pendulum-v1")
    sac = SAC("MlpPolicy", env, buffer_size=100, learning_starts=10, seed=0)
    sac.learn(20)
    assert "log_ent_coef" in libraries.sb3_saved_tensors(sac)
    counters = libraries.sb3_counters(sac)
    assert counters["n_updates"] > 0 and counters["n_calls"] == 0
    other = SAC("MlpPolicy", env, buffer_size=100, seed=0)
    libraries.set_sb3_counters(other, **counters)
    assert libraries.sb3_counters(other) == counters
    dqn = DQN("MlpPolicy", gymnasium.make("CartPole-v1"), buffer_size=100, learning_starts=10, seed=0)
    dqn.learn(30)
    assert libraries.sb3_counters(dqn)["n_calls"] > 0

