"""The SB3 baselines command: the run directory (the same files as ptl_mj.train's, read by figures
and render), reproducibility, resuming, and bad input. Tiny budgets: 50-step episodes."""

import json

import numpy as np
import pytest

from ptl_mj import rundir
from ptl_mj.baselines import cli, summary
from ptl_mj.baselines import config as configs
from ptl_mj.viz import figures

TINY = ["--set", "task.duration=0.05", "--set", "net=[8]", "--set", "action_repeat=1", "--quiet"]
PPO_TINY = TINY + ["--set", "n_steps=64", "--set", "batch_size=32", "--set", "n_epochs=1"]
SAC_TINY = TINY + ["--set", "learning_starts=40", "--set", "batch_size=16"]


def train(tmp_path, name, *args, algo="ppo", steps=256):
    extra = PPO_TINY if algo == "ppo" else SAC_TINY
    code = cli.main(["--algo", algo, "--steps", str(steps), "--seed", "3", "--out", str(tmp_path / name),
                     *extra, *args])
    return code, tmp_path / name


def without_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_ppo_run_writes_the_run_directory_that_figures_and_render_read(tmp_path, capsys):
    code, out = train(tmp_path, "ppo", "--phased")
    assert code == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = rundir.read_metrics(out)
    assert list(rows[0]) == list(rundir.COLUMNS)
    assert len(rows) == result["episodes"] == result["samples"] // 50 and result["samples"] >= 256
    assert [r["iteration"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[0]["d"] == 50 and all(1 <= r["d"] <= 50 for r in rows)  # phased: d starts at T
    traj = rundir.load_trajectory(out / rundir.TRAJECTORY)
    assert traj["theta"].shape == (51, 2) and traj["task"] == "reach_stable"
    assert json.loads((out / "evaluation.json").read_text()) == result
    cfg = configs.loads((out / rundir.CONFIG).read_text(), "config.toml")
    assert cfg["name"] == "ppo_phased" and cfg["task"] == {"name": "reach_stable", "phased": True, "duration": 0.05}
    from ptl_mj.baselines import train as runner

    assert runner.load_checkpoint(out / "policy.pt")["timesteps"] == result["samples"]
    written = figures.make_figures([out], tmp_path / "figures")
    assert {p.name for p in written} >= {"fig6_error.png", "fig9_postures.png"}
    from ptl_mj.viz.render import render

    stats = render([out], tmp_path / "ppo.mp4", progress=False)
    assert stats["frames"] == 2 and (tmp_path / "ppo.mp4").stat().st_size > 0


def test_same_seed_same_run(tmp_path):
    (a, out_a), (b, out_b) = train(tmp_path, "a"), train(tmp_path, "b")
    assert a == b == 0
    assert without_wall(rundir.read_metrics(out_a)) == without_wall(rundir.read_metrics(out_b))
    ta, tb = (rundir.load_trajectory(o / rundir.TRAJECTORY) for o in (out_a, out_b))
    np.testing.assert_array_equal(ta["excitation"], tb["excitation"])


def test_subproc_envs_give_the_same_run_as_in_process(tmp_path):
    two = ["--set", "envs=2", "--phased"]
    (a, out_a), (b, out_b) = train(tmp_path, "dummy", *two), train(tmp_path, "subproc", *two, "--subproc")
    assert a == b == 0
    rows = rundir.read_metrics(out_a)
    assert len(rows) >= 4 and without_wall(rows) == without_wall(rundir.read_metrics(out_b))
    ta, tb = (rundir.load_trajectory(o / rundir.TRAJECTORY) for o in (out_a, out_b))
    np.testing.assert_array_equal(ta["excitation"], tb["excitation"])


def test_a_second_writer_is_refused_and_changes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    with rundir.RunLock(out):
        code, _ = train(tmp_path, "run")
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(out) in err and len(err.strip().splitlines()) == 1
    assert not rundir.holds_run(out)  # nothing written but the lock
    code, _ = train(tmp_path, "run")  # the lock is released: a fresh run starts in the same directory
    assert code == 0 and (out / "evaluation.json").is_file()


def test_sac_run_with_action_repeat(tmp_path, capsys):
    code, out = train(tmp_path, "sac", "--set", "action_repeat=5", "--no-noise", algo="sac", steps=250)
    assert code == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["samples"] == 250 and result["episodes"] == 5 and result["d"] == 1
    assert (out / "replay_buffer.npz").is_file()
    traj = rundir.load_trajectory(out / rundir.TRAJECTORY)
    held = traj["excitation"][1:].reshape(10, 5, 4)  # no execution noise: each action is held 5 steps
    assert np.all(held == held[:, :1]) and not np.all(held == held[:1, :1])
    assert summary.main([str(tmp_path)]) == 0
    groups = json.loads((tmp_path / "summary.json").read_text())["groups"]
    assert groups["sac/reach_stable"]["samples"]["values"] == [250]


def test_resume_continues_and_refuses_another_config(tmp_path, capsys):
    code, out = train(tmp_path, "run", steps=128)
    assert code == 0
    first = rundir.read_metrics(out)
    code, _ = train(tmp_path, "run", "--resume", steps=384)
    assert code == 0
    rows = rundir.read_metrics(out)
    assert without_wall(rows[:len(first)]) == without_wall(first) and len(rows) > len(first)
    assert [r["iteration"] for r in rows] == list(range(1, len(rows) + 1))
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["samples"] >= 384
    code, _ = train(tmp_path, "run", "--resume", "--set", "learning_rate=1e-3", steps=384)
    assert code == 2 and "differs in baselines.learning_rate" in capsys.readouterr().err
    code, _ = train(tmp_path, "run", steps=128)
    assert code == 2 and "--resume" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--set", "bogus=1"], "unknown key baselines.'bogus'"),
    (["--set", "learning_rate=fast"], "baselines.learning_rate must be float"),
    (["--set", "task.bogus=1"], "task.bogus: unknown keyword"),
    (["--set", "reward=distance"], "baselines.reward must be one of"),
])
def test_bad_settings_are_one_error_line(tmp_path, capsys, args, message):
    code, out = train(tmp_path, "bad", *args)
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.startswith("error: ") and "Traceback" not in err
    assert not out.exists()


def test_evaluate_replays_a_phased_policy_on_the_precise_trajectory(tmp_path, capsys):
    code, out = train(tmp_path, "ppo_phased", "--phased")
    assert code == 0
    trained = json.loads((out / "evaluation.json").read_text())
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert cli.main(["--evaluate", str(out)]) == 0
    assert f"{out}: at d = 1" in capsys.readouterr().out
    at_d1 = json.loads((out / "evaluation_d1.json").read_text())
    assert at_d1["d"] == 1 and trained["d"] > 1 and at_d1["allowed_error"] == 0.0
    assert at_d1["mean_hand_error_cm"] != trained["mean_hand_error_cm"]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name in before} == before
    assert cli.main(["--evaluate", str(out)]) == 0  # deterministic: the same episode again
    assert json.loads((out / "evaluation_d1.json").read_text()) == at_d1
    assert summary.main([str(tmp_path)]) == 0
    group = json.loads((tmp_path / "summary.json").read_text())["groups"]["ppo_phased/reach_stable"]
    assert group["eval_d1_mean_hand_error_cm"]["values"] == [at_d1["mean_hand_error_cm"]]
    assert cli.main(["--evaluate", str(tmp_path / "missing")]) == 2
    assert "holds no finished baseline run" in capsys.readouterr().err
