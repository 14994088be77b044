"""The conventional Q-network: SB3's DQN over discrete excitation increments, and the baselines' search."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the gym extra is not installed")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from ptl_mj import rundir  # noqa: E402
from ptl_mj.baselines import cli, search  # noqa: E402
from ptl_mj.gym import ReachEnv  # noqa: E402
from ptl_mj.gym.increments import ExcitationIncrements, VecExcitationIncrements, increment_signs  # noqa: E402
from ptl_mj.gym.sb3 import ReachSB3VecEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHORT = {"duration": 0.02, "execution_noise": None}
DQN_TINY = ["--set", "task.duration=0.05", "--set", "net=[8]", "--set", "action_repeat=5", "--set",
            "learning_starts=10", "--set", "batch_size=8", "--set", "increment=0.2", "--quiet"]


@pytest.mark.parametrize("muscles", [1, 4, 6])
def test_each_action_raises_or_lowers_every_muscle_and_all_combinations_exist(muscles):
    signs = increment_signs(muscles)
    assert signs.shape == (2**muscles, muscles) and set(np.unique(signs)) == {-1.0, 1.0}
    assert len({tuple(r) for r in signs}) == 2**muscles
    assert (signs[0] == -1).all() and (signs[-1] == 1).all()


def test_the_commanded_excitation_integrates_the_increments_and_is_observed():
    env = ExcitationIncrements(ReachEnv(**SHORT), increment=0.3)
    n = env.muscles
    obs, _ = env.reset(seed=0)
    exc = env.unwrapped.observation_slices["excitation"]
    assert env.observation_space.shape == (env.unwrapped.observation_space.shape[0] + n,)
    assert (obs[-n:] == 0).all() and (obs[exc] == 0).all()
    for k in range(1, 5):  # raise every muscle: 0.3, 0.6, 0.9, then clipped at 1
        obs, *_ = env.step(2**n - 1)
        assert np.allclose(obs[-n:], min(0.3 * k, 1.0)) and np.allclose(obs[exc], obs[-n:], atol=1e-7)  # float32 actions
    obs, *_ = env.step(0)
    assert np.allclose(obs[-n:], 0.7)
    assert env.reset(seed=0)[0][-n:].tolist() == [0.0] * n
    with pytest.raises(ValueError, match="integer"):
        env.step(2**n)
    env.close()


def test_the_batched_wrapper_is_the_single_one_bit_for_bit_across_an_autoreset():
    rng = np.random.default_rng(0)
    kwargs = {"duration": 0.02, "action_repeat": 1}
    batched = VecExcitationIncrements(ReachSB3VecEnv("reach_stable", 2, **kwargs), 0.1,
                                      ReachEnv(duration=0.02).observation_slices["excitation"])
    single = DummyVecEnv([lambda: ExcitationIncrements(ReachEnv(duration=0.02), 0.1)] * 2)
    for venv in (batched, single):
        venv.seed(5)
    a, b = batched.reset(), single.reset()
    assert np.array_equal(a, b)
    ends = 0
    for _ in range(45):  # 20 steps per episode: two autoresets
        actions = rng.integers(0, batched.action_space.n, size=2)
        (oa, ra, da, ia), (ob, rb, db, ib) = batched.step(actions), single.step(actions)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)
        for i in np.flatnonzero(da):
            assert np.array_equal(ia[i]["terminal_observation"], ib[i]["terminal_observation"])
            ends += 1
    assert ends == 4
    batched.close()
    single.close()


@pytest.mark.slow  # trains and resumes a run
def test_a_dqn_run_trains_resumes_and_replays_deterministically(tmp_path, capsys):
    argv = ["--algo", "dqn", "--steps", "200", "--seed", "2", "--no-noise", *DQN_TINY]
    assert cli.main([*argv, "--out", str(tmp_path / "a")]) == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first["samples"] == 200 and first["episodes"] == 4 and first["algo"] == "dqn"
    assert (tmp_path / "a" / "replay_buffer.npz").is_file() and (tmp_path / "a" / "policy.pt").is_file()
    assert cli.main([*argv, "--out", str(tmp_path / "b")]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["mean_hand_error_cm"] == \
        first["mean_hand_error_cm"]
    traj = rundir.load_trajectory(tmp_path / "a" / rundir.TRAJECTORY)
    held = traj["excitation"][1:].reshape(10, 5, -1)  # each action is held 5 steps, then moves by ± 0.2
    assert (held == held[:, :1]).all()
    u = np.concatenate([traj["excitation"][:1], held[:, 0]])
    moved = np.diff(u, axis=0)
    assert np.all(np.isclose(np.abs(moved), 0.2) | np.isin(u[1:], (0.0, 1.0)))
    metrics = cli.main(["--evaluate", str(tmp_path / "a")])
    assert metrics == 0 and json.loads((tmp_path / "a" / "evaluation_d1.json").read_text())["mean_hand_error_cm"] \
        == first["mean_hand_error_cm"]
    capsys.readouterr()
    assert cli.main(["--algo", "dqn", "--steps", "400", "--seed", "2", "--no-noise", *DQN_TINY, "--resume",
                     "--out", str(tmp_path / "a")]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["samples"] == 400
    assert len(rundir.read_metrics(tmp_path / "a")) == 8


@pytest.mark.parametrize("setting, message", [
    ("increment=0", "baselines.increment must be a number in (0, 1]"),
    ("increment=1.5", "baselines.increment must be a number in (0, 1]"),
    ("exploration_fraction=2", "baselines.exploration_fraction must be a number in [0, 1]"),
    ("target_update_interval=0", "baselines.target_update_interval must be an integer"),
    ("n_epochs=3", "unknown key baselines.'n_epochs' for dqn"),
])
def test_a_bad_dqn_setting_is_one_error_line_naming_it(tmp_path, capsys, setting, message):
    code = cli.main(["--algo", "dqn", "--steps", "200", "--out", str(tmp_path / "run"), *DQN_TINY, "--set", setting])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


SEARCH = """algo = "dqn"
steps = 100
seeds = [0]
trials = {trials}
noise = false
[task]
name = "reach_stable"
duration = 0.05
[baselines]
net = [8]
action_repeat = 5
learning_starts = 10
batch_size = 8
[space]
learning_rate = {{ loguniform = [1e-4, 1e-2] }}
net = {{ choice = [[8], [4, 4]] }}
"""


@pytest.mark.parametrize("text, message", [
    ('algo = "dqn"\nsteps = 100\nbogus = 1\n[space]\ngamma = { uniform = [0.5, 0.9] }', "unknown key(s) 'bogus'"),
    ('algo = "dqn"\nsteps = 100\n[space]\ngamma = { normal = [0.5, 0.9] }', "space.gamma must be one of"),
    ('algo = "dqn"\nsteps = 100\n[space]\ngamma = { uniform = [0.9, 0.5] }', "space.gamma.uniform must be [lo, hi]"),
    ('algo = "dqn"\nsteps = 100\n[space]\ngamma = { uniform = [0.5, 2] }', "baselines.gamma must be a number"),
    ('algo = "dqn"\nsteps = 100\n[space]\nbogus = { uniform = [0.5, 2] }', "unknown key baselines.'bogus'"),
    ('algo = "td3"\nsteps = 100\n[space]\ngamma = { uniform = [0.5, 0.9] }', "algo must be one of"),
])
def test_a_bad_search_config_is_one_error_line_naming_the_key(tmp_path, capsys, text, message):
    config = tmp_path / "search.toml"
    config.write_text(text)
    code = search.main(["--config", str(config), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_search_records_each_trial_and_continues_where_it_stopped(tmp_path, capsys):
    config = tmp_path / "search.toml"
    config.write_text(SEARCH.format(trials=1))
    assert search.main(["--config", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    first = json.loads((tmp_path / "out" / "search.json").read_text())["trials"]
    assert len(first) == 1 and (tmp_path / "out" / "trial-000" / "seed0" / "evaluation.json").is_file()
    config.write_text(SEARCH.format(trials=2))
    assert search.main(["--config", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    record = json.loads((tmp_path / "out" / "search.json").read_text())
    assert record["trials"][0] == first[0] and len(record["trials"]) == 2
    assert record["best"]["score"] == min(t["score"] for t in record["trials"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == record["best"]
    assert search.main(["--config", str(config), "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    whole = json.loads((tmp_path / "whole" / "search.json").read_text())["trials"]
    assert [t["params"] for t in whole] == [t["params"] for t in record["trials"]]  # as if never stopped


@pytest.mark.parametrize("where, departs", [
    ("results/arm26_fair/search/dqn", 24),  # docs/reproducibility.md
    ("results/study/search/dqn_noise", None),  # made on another CPU: its trial-011 differs in the last bit
    ("results/arm26_fair/search/ppo", None), ("results/arm26_fair/search/sac", None), ("results/study/search/ppo", None),
])
def test_each_committed_search_is_its_samplers_draws_up_to_where_the_docs_say_it_was_resumed(where, departs):
    import optuna

    record = json.loads((ROOT / where / "search.json").read_text())
    settings, distributions = search.load(ROOT / record["config"])
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=settings["seed"]))
    assert search.replay(study, distributions, record["trials"]) == departs


def test_a_search_record_its_sampler_does_not_draw_is_refused_before_any_training(tmp_path, capsys):
    config, out = tmp_path / "search.toml", tmp_path / "out"
    config.write_text(SEARCH.format(trials=2))
    out.mkdir()
    trial = {"number": 0, "params": {"learning_rate": 0.5, "net": [8]}, "samples": 100, "scores": [1.0],
             "score": 1.0, "rungs": {"100": 1.0}}
    (out / "search.json").write_text(json.dumps({"trials": [trial]}))
    code = search.main(["--config", str(config), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and "search.json: trial 1 is not what" in err
    assert len(err.strip().splitlines()) == 1 and sorted(p.name for p in out.iterdir()) == ["search.json"]


def test_seeds_train_an_experiment_of_runs_and_resume_keeps_the_finished_ones(tmp_path, capsys):
    argv = ["--algo", "dqn", "--steps", "100", "--seeds", "0", "1", "--no-noise", *DQN_TINY, "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    results = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["seed"] for r in results] == [0, 1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dqn-seed0", "dqn-seed1"]
    assert (tmp_path / "dqn-seed1" / "evaluation.json").is_file()
    shutil.rmtree(tmp_path / "dqn-seed1")
    assert cli.main([*argv, "--resume"]) == 0
    out = capsys.readouterr().out
    again = json.loads(out.strip().splitlines()[-1])
    assert "dqn-seed0: finished, kept" in out and again[0] == results[0]
    assert {k: v for k, v in again[1].items() if k != "train_wall_s"} == \
        {k: v for k, v in results[1].items() if k != "train_wall_s"}  # the same seed: the same run
    code = cli.main(["--algo", "dqn", "--steps", "100", "--seeds", "3", "3", *DQN_TINY, "--out", str(tmp_path / "x")])
    assert code == 2 and "a seed is given twice" in capsys.readouterr().err and not (tmp_path / "x").exists()
