"""The SB3 baselines command: the run directory (the same files as ptl_mj.train's, read by figures
and render), reproducibility, resuming, and bad input. Tiny budgets: 50-step episodes."""

import pytest

pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")
pytest.importorskip("stable_baselines3", reason="the gym extra is not installed (pip install 'ptl-mj[gym]')")

import dataclasses
import json
import shutil

import numpy as np
import pytest

from ptl_mj import rundir
from ptl_mj.baselines import cli, summary
from ptl_mj.baselines import config as configs
from ptl_mj.baselines import train as runner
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


@pytest.mark.slow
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
    assert cfg.name == "ppo_phased" and cfg.task == {"name": "reach_stable", "phased": True, "duration": 0.05}
    from ptl_mj.baselines import train as runner

    assert runner.load_checkpoint(out / "policy.pt")["timesteps"] == result["samples"]
    written = figures.make_figures([out], tmp_path / "figures")
    assert {p.name for p in written} >= {"fig6_error.png", "fig9_postures.png"}
    from ptl_mj.viz.render import render

    stats = render([out], tmp_path / "ppo.mp4", progress=False)
    assert stats["frames"] == 2 and (tmp_path / "ppo.mp4").stat().st_size > 0


@pytest.mark.slow
def test_same_seed_same_run(tmp_path):
    (a, out_a), (b, out_b) = train(tmp_path, "a"), train(tmp_path, "b")
    assert a == b == 0
    assert without_wall(rundir.read_metrics(out_a)) == without_wall(rundir.read_metrics(out_b))
    ta, tb = (rundir.load_trajectory(o / rundir.TRAJECTORY) for o in (out_a, out_b))
    np.testing.assert_array_equal(ta["excitation"], tb["excitation"])


@pytest.mark.slow
def test_subproc_envs_give_the_same_run_as_in_process(tmp_path):
    two = ["--set", "envs=2", "--phased"]
    (a, out_a), (b, out_b) = train(tmp_path, "dummy", *two), train(tmp_path, "subproc", *two, "--subproc")
    assert a == b == 0
    rows = rundir.read_metrics(out_a)
    assert len(rows) >= 4 and without_wall(rows) == without_wall(rundir.read_metrics(out_b))
    ta, tb = (rundir.load_trajectory(o / rundir.TRAJECTORY) for o in (out_a, out_b))
    np.testing.assert_array_equal(ta["excitation"], tb["excitation"])


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_resume_continues_and_refuses_another_config(tmp_path, capsys):
    code, out = train(tmp_path, "run", steps=128)
    assert code == 0
    first = rundir.read_metrics(out)
    written = (out / "metrics.csv").read_text().splitlines()
    code, _ = train(tmp_path, "run", "--resume", steps=384)
    assert code == 0
    assert (out / "metrics.csv").read_text().splitlines()[:len(written)] == written  # the same text, ints as ints
    rows = rundir.read_metrics(out)
    assert without_wall(rows[:len(first)]) == without_wall(first) and len(rows) > len(first)
    assert [r["iteration"] for r in rows] == list(range(1, len(rows) + 1))
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["samples"] >= 384
    code, _ = train(tmp_path, "run", "--resume", "--set", "learning_rate=1e-3", steps=384)
    assert code == 2 and "differs in baselines.learning_rate" in capsys.readouterr().err
    code, _ = train(tmp_path, "run", steps=128)
    assert code == 2 and "--resume" in capsys.readouterr().err


@pytest.mark.slow
def test_a_seed_whose_physics_fails_is_one_line_and_the_other_seeds_go_on(tmp_path, capsys, monkeypatch):
    from ptl_mj.physics.actuation import MuscleStateError

    real = runner.train

    def train_failing_seed_4(cfg, out, **kwargs):
        if cfg.seed == 4:
            raise MuscleStateError("muscle 'm' has an invalid state at t = 0.0100 s")
        return real(cfg, out, **kwargs)

    monkeypatch.setattr(runner, "train", train_failing_seed_4)
    code = cli.main(["--algo", "ppo", "--steps", "128", "--seeds", "3", "4", "5", "--out", str(tmp_path), *PPO_TINY])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert f"error: {tmp_path / 'ppo-seed4'}: muscle 'm' has an invalid state" in err
    assert "1 of 3 seeds failed" in err.splitlines()[-1]
    assert (tmp_path / "ppo-seed3" / "evaluation.json").is_file() and (tmp_path / "ppo-seed5" / "evaluation.json").is_file()


@pytest.mark.slow
def test_an_evaluation_episode_the_physics_cannot_finish_is_named(finished, tmp_path, capsys, monkeypatch):
    from ptl_mj.gym import ReachEnv
    from ptl_mj.physics.actuation import MuscleStateError

    def step(self, action):
        raise MuscleStateError("muscle 'm' has an invalid state at t = 0.0010 s")

    monkeypatch.setattr(ReachEnv, "step", step)
    before = {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()}
    assert cli.main(["--evaluate", str(finished)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: the evaluation episode (the deterministic policy at d = 1) failed: muscle 'm'")
    assert {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()} == before


@pytest.mark.slow
def test_a_linear_schedule_takes_the_learning_rate_to_0_at_the_end_of_the_budget(tmp_path):
    code, out = train(tmp_path, "lin", "--set", "lr_schedule=linear", "--set", "learning_rate=1e-3", steps=128)
    assert code == 0
    cfg = configs.loads((out / "config.toml").read_text(), "config.toml")
    assert cfg.baselines["lr_schedule"] == "linear"
    for schedule, last in (("linear", 0.0), ("constant", 1e-3)):
        cfg = dataclasses.replace(cfg, baselines={**cfg.baselines, "lr_schedule": schedule})
        vec = runner.vec_env(cfg)
        model = runner.agent(cfg, vec, 0)
        model.learn(total_timesteps=128)  # two rollouts of 64: the last update at none of the budget left
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(last)
        vec.close()


@pytest.mark.parametrize("args, message", [
    (["--set", "bogus=1"], "unknown key baselines.'bogus'"),
    (["--set", "learning_rate=fast"], "baselines.learning_rate must be float"),
    (["--set", "task.bogus=1"], "task.bogus: unknown keyword"),
    (["--set", "reward=distance"], "baselines.reward must be one of"),
    (["--set", "lr_schedule=cosine"], "baselines.lr_schedule must be one of"),
    (["--set", "stagger=true", "--subproc"], "baselines.stagger needs the batched env"),
])
def test_bad_settings_are_one_error_line(tmp_path, capsys, args, message):
    code, out = train(tmp_path, "bad", *args)
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.startswith("error: ") and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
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


# -- the runs' standard (README "Runs: what is guaranteed and how it is tested")

import builtins  # noqa: E402
import contextlib  # noqa: E402
import errno  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import pickle  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from ptl_mj import files  # noqa: E402


ROOT = Path(__file__).resolve().parents[1]


def quiet(fn, *argv):
    """``fn(argv)`` with its output captured: (exit status, stdout, stderr). An exception escaping
    ``main`` (a traceback on the command line) fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = fn([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def one_error_line(stderr):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in Path(folder).rglob("*") if p.is_file()}


def base_argv(out, algo="ppo", steps=256, *args):
    return ["--algo", algo, "--steps", steps, "--seed", 3, "--out", out,
            *(PPO_TINY if algo == "ppo" else SAC_TINY), *args]


class Payload:
    """Unpickling this creates ``path`` (what a crafted file in a run directory would do)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (builtins.open, (self.path, "w"))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished SAC run (it holds every kind of file a baseline run has) and its --evaluate."""
    out = tmp_path_factory.mktemp("finished") / "sac"
    code, _, err = quiet(cli.main, *base_argv(out, "sac", 200, "--phased"))
    assert code == 0, err
    assert quiet(cli.main, "--evaluate", out)[0] == 0
    return out


@pytest.mark.slow
def test_a_run_holds_no_pickle_and_loads_weights_only(finished):
    names = {p.name for p in finished.iterdir()}
    assert {"policy.pt", "replay_buffer.npz", "config.toml", "metrics.csv", "trajectory.npz",
            "evaluation.json", "evaluation_d1.json"} <= names
    assert not names & set(runner.LEGACY)
    import torch

    torch.load(finished / "policy.pt", weights_only=True)  # only tensors, numbers and strings
    with np.load(finished / "replay_buffer.npz", allow_pickle=False) as data:
        assert all(data[k].dtype.kind in "biuf" for k in data.files)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["policy.pt", "policy.pt in a tensor's place", "replay_buffer.npz",
                                  "model.zip", "vecnormalize.pkl", "replay_buffer.pkl"])
def test_a_crafted_pickle_in_a_run_directory_runs_no_code(finished, tmp_path, name):
    import torch

    run = tmp_path / "run"
    shutil.copytree(finished, run)
    marker = tmp_path / "pwned"
    target = name.split()[0]
    if name == "policy.pt":
        torch.save(Payload(marker), run / target)
    elif name.startswith("policy.pt"):
        state = torch.load(run / target, weights_only=True)
        state["normalizer"]["obs_mean"] = Payload(marker)
        torch.save(state, run / target)
    elif target == "replay_buffer.npz":
        np.savez(run / target, observations=np.array([Payload(marker)], dtype=object))
    else:  # an earlier version's pickles: never opened, even beside no policy.pt
        (run / "policy.pt").unlink()
        (run / target).write_bytes(pickle.dumps(Payload(marker)))
    before = snapshot(run)
    for argv in (["--evaluate", run], [*base_argv(run, "sac", 400, "--phased"), "--resume"]):
        code, _, err = quiet(cli.main, *argv)
        if target == "replay_buffer.npz" and argv[0] == "--evaluate":
            assert code == 0  # the evaluation needs no buffer
            continue
        line = one_error_line(err)
        assert code == 2 and str(run) in line and ("refusing to load" in line or "never" in line), line
        assert not marker.exists()
        assert snapshot(run) == before
    assert not marker.exists()


def test_a_trajectory_holding_objects_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    np.savez(tmp_path / "trajectory.npz", t=np.array([Payload(marker)], dtype=object))
    with pytest.raises(ValueError, match="not a readable trajectory"):
        rundir.load_trajectory(tmp_path / "trajectory.npz")
    assert not marker.exists()


@pytest.mark.slow
def test_a_missing_or_truncated_file_the_evaluation_needs_is_named(finished, tmp_path):
    import torch

    run = tmp_path / "run"
    shutil.copytree(finished, run)
    state = torch.load(run / "policy.pt", weights_only=True)
    torch.save({**state, "normalizer": None}, run / "policy.pt")  # the normaliser's statistics lost
    before = snapshot(run)
    code, _, err = quiet(cli.main, "--evaluate", run)
    assert code == 2 and f"{run / 'policy.pt'}" in one_error_line(err) and "normaliser" in err
    assert snapshot(run) == before  # no evaluation with a fresh normaliser
    torch.save(state, run / "policy.pt")
    data = (run / "policy.pt").read_bytes()
    (run / "policy.pt").write_bytes(data[: len(data) // 2])
    code, _, err = quiet(cli.main, "--evaluate", run)
    assert code == 2 and f"{run / 'policy.pt'} is corrupt" in one_error_line(err)
    (run / "policy.pt").unlink()
    code, _, err = quiet(cli.main, "--evaluate", run)
    assert code == 2 and f"{run / 'policy.pt'} is missing" in one_error_line(err)
    legacy = tmp_path / "legacy"  # a run of the earlier version (tests/data): its results, no model
    shutil.copytree(ROOT / "tests" / "data" / "legacy_baseline_run", legacy)
    code, _, err = quiet(cli.main, "--evaluate", legacy)
    assert code == 2 and "state.json" in one_error_line(err) and "--force" in err


@pytest.mark.slow
def test_derived_files_are_redone_when_the_run_changes(tmp_path):
    out = tmp_path / "run"
    assert quiet(cli.main, *base_argv(out, "ppo", 128, "--phased"))[0] == 0
    assert quiet(cli.main, "--evaluate", out)[0] == 0
    old = json.loads((out / "evaluation_d1.json").read_text())
    assert quiet(cli.main, *base_argv(out, "ppo", 384, "--phased"), "--resume")[0] == 0
    redone = json.loads((out / "evaluation_d1.json").read_text())
    assert quiet(cli.main, "--evaluate", out)[0] == 0  # what --evaluate says of the resumed policy
    assert json.loads((out / "evaluation_d1.json").read_text()) == redone != old
    assert quiet(cli.main, *base_argv(out, "ppo", 128, "--phased"), "--force")[0] == 0
    assert not (out / "evaluation_d1.json").exists()
    assert json.loads((out / "evaluation.json").read_text())["samples"] == 128


@pytest.mark.slow
def test_resume_refuses_a_smaller_budget_than_done_and_changes_nothing(tmp_path):
    out = tmp_path / "run"
    assert quiet(cli.main, *base_argv(out, "ppo", 256))[0] == 0
    before = snapshot(out)
    code, _, err = quiet(cli.main, *base_argv(out, "ppo", 100), "--resume")
    assert code == 2 and "already done" in one_error_line(err) and str(out) in err
    assert snapshot(out) == before


@pytest.mark.parametrize("args, key", [
    (["--set", "clip_range=-1"], "baselines.clip_range"),
    (["--set", "gae_lambda=5"], "baselines.gae_lambda"),
    (["--set", "batch_size=1"], "baselines.batch_size"),
    (["--set", "batch_size=128"], "baselines.batch_size"),  # above n_steps × envs = 64
    (["--set", "learning_rate=1e300"], "baselines.learning_rate"),
    (["--set", "log_std_init=1e3"], "baselines.log_std_init"),
    (["--set", "net=[100000000, 100000000]"], "baselines.net"),
    (["--set", "task.phased=\"maybe\""], "task.phased"),
    (["--set", "task.duration=-1"], "task.duration"),
    (["--set", "n_steps=1099511627776000000"], "baselines.n_steps"),
    (["--seed", "1099511627776"], "seed"),
    (["--steps", "0"], "steps"),
    (["--checkpoint-every", "0"], "--checkpoint-every"),
    (["--algo", "sac", "--set", "tau=-3"], "baselines.tau"),
    (["--algo", "sac", "--set", "ent_coef=\"auto_x\""], "baselines.ent_coef"),
    (["--algo", "sac", "--set", "ent_coef=-1"], "baselines.ent_coef"),
    (["--algo", "sac", "--set", "buffer_size=100000000000", "--steps", "100000000000"], "memory"),
])
def test_a_bad_setting_is_one_line_naming_it_and_creates_nothing(tmp_path, args, key):
    out = tmp_path / "run"
    algo = "sac" if "sac" in args else "ppo"
    args = [a for a in args if a not in ("--algo", "sac")]
    code, _, err = quiet(cli.main, *base_argv(out, algo), *args)
    assert code == 2 and key in one_error_line(err)
    assert not out.exists()


@pytest.mark.slow
def test_a_full_disk_is_one_line_naming_the_file_and_keeps_the_old_files(tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert quiet(cli.main, *base_argv(out, "ppo", 128))[0] == 0
    before = snapshot(out)

    def no_space(path, mode="r", *args, **kwargs):
        if "w" in mode and "_policy." in Path(path).name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return builtins.open(path, mode, *args, **kwargs)

    monkeypatch.setattr(files, "open", no_space, raising=False)
    code, _, err = quiet(cli.main, *base_argv(out, "ppo", 256), "--resume")
    assert code == 1 and f"cannot write {out / 'policy.pt'}: No space left" in one_error_line(err)
    assert (out / "policy.pt").read_bytes() == before[Path("policy.pt")]
    assert not [p for p in out.iterdir() if p.name.startswith(files.TEMP_PREFIX)]
    monkeypatch.undo()
    code, stdout, _ = quiet(cli.main, *base_argv(out, "ppo", 256), "--resume")
    assert code == 0 and json.loads(stdout.splitlines()[-1])["samples"] >= 256
    for name in ("summary.json", "evaluation.json"):
        failing = f"_{Path(name).stem}."

        def no_space_for(path, mode="r", *args, **kwargs):
            if "w" in mode and failing in Path(path).name:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return builtins.open(path, mode, *args, **kwargs)

        monkeypatch.setattr(files, "open", no_space_for, raising=False)
        if name == "summary.json":
            code, _, err = quiet(summary.main, tmp_path)
            where = tmp_path / name
        else:
            code, _, err = quiet(cli.main, *base_argv(out, "ppo", 256), "--force")
            where = out / name
        assert code == 1 and f"cannot write {where}: No space left" in one_error_line(err)
        monkeypatch.undo()


@pytest.mark.slow
@pytest.mark.parametrize("workers", [[], pytest.param(["--subproc"], marks=pytest.mark.slow)], ids=["", "subproc"])
def test_ctrl_c_exits_130_without_a_traceback_and_the_run_resumes(tmp_path, workers):
    # compile (and cache on disk) the batched env's kernels in this process first: on a fresh clone
    # the child would otherwise spend the wait below compiling, and be interrupted before it saves
    assert quiet(cli.main, *base_argv(tmp_path / "warm", "ppo", 64, "--set", "envs=2"))[0] == 0
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "ptl_mj.baselines", *map(str, base_argv(out, "ppo", 10**7, *workers,
                                                                           "--set", "envs=2"))]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not (out / "policy.pt").is_file() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C does: to the workers too
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err and "--resume" in err, err
    done = runner.load_checkpoint(out / "policy.pt")["timesteps"]
    code, stdout, err = quiet(cli.main, *base_argv(out, "ppo", done + 64, "--set", "envs=2"), "--resume")
    assert code == 0, err
    assert json.loads(stdout.splitlines()[-1])["samples"] >= done + 64


# The property test: --set keys drawn valid, invalid, extreme or junk through the CLI.
EXTREME = st.sampled_from([0.0, -0.0, 1e-300, -1e300, 1e300, math.inf, -math.inf, math.nan, 2**70, -(2**70)])
TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cc", "Cs")), max_size=6)
JUNK = st.one_of(st.booleans(), TEXT, st.lists(st.integers(-3, 3), max_size=2), st.just({"x": 1}))


def either(valid, *bad):
    return st.one_of(valid, *bad, *bad, EXTREME, JUNK)


def number(lo, hi, valid_lo, valid_hi):
    return either(st.floats(valid_lo, valid_hi), st.floats(lo, hi, allow_nan=False), st.integers(int(lo), int(hi)))


# Valid values stay small (a valid draw trains 128 samples in a moment); invalid ones are clearly so.
SETTINGS = {
    "reward": either(st.sampled_from(["tracking", "hand", "evaluation"]), st.just("distance")),
    "symmetric_actions": either(st.booleans(), st.just("no")),
    "action_repeat": either(st.integers(1, 4), st.integers(-2, 0)),
    "envs": either(st.integers(1, 2), st.integers(-2, 0), st.just(10**6)),
    "normalize_obs": either(st.booleans()), "normalize_reward": either(st.booleans()),
    "net": either(st.lists(st.integers(1, 16), min_size=1, max_size=2), st.lists(st.integers(-2, 3), max_size=2),
                  st.just([10**9, 10**9])),
    "learning_rate": number(-1, 10, 1e-5, 1e-2), "gamma": number(-1, 2, 0.5, 1.0),
    "n_steps": either(st.integers(32, 64), st.integers(-2, 1), st.just(10**15)),
    "batch_size": either(st.integers(2, 32), st.integers(-2, 1), st.just(10**6)),
    "n_epochs": either(st.integers(1, 2), st.integers(-2, 0)),
    "gae_lambda": number(-1, 5, 0, 1), "clip_range": number(-1, 5, 0.05, 1), "ent_coef": number(-1, 5, 0, 0.1),
    "log_std_init": number(-100, 100, -2, 1),
    "task.duration": either(st.sampled_from([0.02, 0.05]), st.sampled_from([0.0105, 1e-10, 1e9])),
    "task.kappa": number(-1, 1, 0, 0.5), "task.phase_rule": number(-1, 2, 0.05, 0.95),
    "task.execution_noise": either(st.floats(1e-6, 1e-3) | st.just(False), st.floats(-1, 1)),
    "task.phased": either(st.booleans(), st.just("maybe")),
    "bogus": JUNK, "task.bogus": JUNK,
}
SAC_SETTINGS = {
    "buffer_size": either(st.integers(1, 10**6), st.integers(-2, 0), st.just(10**15)),
    "learning_starts": either(st.integers(0, 100), st.integers(-5, -1)),
    "tau": number(-3, 5, 0.001, 1), "train_freq": either(st.integers(1, 4), st.integers(-2, 0)),
    "gradient_steps": either(st.integers(1, 2), st.integers(-2, 0)),
    "ent_coef": either(st.sampled_from(["auto", "auto_0.1"]) | st.floats(0.01, 1), st.just("auto_x"),
                       st.floats(-1, 0)),
    "batch_size": either(st.integers(1, 32), st.integers(-2, 0)),
}


DQN_SETTINGS = {
    "increment": number(-1, 3, 0.01, 1), "exploration_fraction": number(-1, 3, 0, 1),
    "exploration_final_eps": number(-1, 3, 0, 1), "target_update_interval": either(st.integers(1, 50),
                                                                                   st.integers(-2, 0)),
    "max_grad_norm": number(-1, 100, 0.1, 10), "tau": number(-3, 5, 0.001, 1),
    "learning_starts": either(st.integers(0, 100), st.integers(-5, -1)),
    "train_freq": either(st.integers(1, 4), st.integers(-2, 0)),
    "batch_size": either(st.integers(1, 32), st.integers(-2, 0)),
}


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"


def drawn(algo):
    pool = {**SETTINGS, **{"sac": SAC_SETTINGS, "dqn": DQN_SETTINGS}.get(algo, {})}
    keys = sorted(pool)
    return st.lists(st.sampled_from(keys), min_size=1, max_size=2).map(dict.fromkeys).flatmap(
        lambda ks: st.fixed_dictionaries({k: pool[k] for k in ks}))


def names_key(line, key):
    table, _, sub = key.rpartition(".")
    full = key if table else f"baselines.{key}"
    return full in line or f"{full.rpartition('.')[0]}.{sub!r}" in line or f"{sub!r}" in line


NUMERICAL = ("non-finite", "diverged", "MuJoCo flagged", "Stable-Baselines3 refuses")


@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["ppo", "sac", "dqn"]).flatmap(lambda algo: st.tuples(st.just(algo), drawn(algo))))
def test_any_setting_trains_cleanly_or_is_one_line_naming_its_key(case):
    algo, perturbed = case
    with tempfile.TemporaryDirectory() as work, contextlib.chdir(work):
        sets = [f"{k}={toml_value(v)}" for k, v in perturbed.items()]
        argv = ["--algo", algo, "--steps", "128", "--seed", "1", "--out", "run", "--quiet",
                "--set", "task.duration=0.02", "--set", "net=[8]", "--set", "n_steps=32", "--set", "batch_size=16",
                "--set", "n_epochs=1"] if algo == "ppo" else [
                "--algo", algo, "--steps", "128", "--seed", "1", "--out", "run", "--quiet",
                "--set", "task.duration=0.02", "--set", "net=[8]", "--set", "learning_starts=20",
                "--set", "batch_size=16"]
        for s in sets:
            argv += ["--set", s]
        code, _, err = quiet(cli.main, *argv)
        event("trained" if code == 0 else "refused")
        if code == 0:
            assert (Path("run") / "evaluation.json").is_file() and (Path("run") / "policy.pt").is_file(), err
            assert {p.parts[0] for p in Path(".").rglob("*")} == {"run"}
        else:
            line = one_error_line(err)
            assert code == 2, line
            if not any(word in line for word in NUMERICAL):
                assert any(names_key(line, k) for k in perturbed), (line, perturbed)
                assert not list(Path(".").iterdir()), "it wrote files"


@pytest.mark.slow
def test_a_config_files_task_seed_and_name_are_used_or_refused(tmp_path):
    cfg = tmp_path / "b.toml"
    cfg.write_text('name = "mine"\nseed = 7\n[task]\nname = "reach_unstable"\n')
    out = tmp_path / "run"
    code, _, err = quiet(cli.main, "--algo", "ppo", "--steps", 128, "--out", out, "--config", cfg, *PPO_TINY)
    assert code == 0, err
    saved = configs.loads((out / rundir.CONFIG).read_text(), "config.toml")
    assert (saved.name, saved.seed, saved.task["name"]) == ("mine", 7, "reach_unstable")
    for text, key in (('name = "a/b"', "name"), ('[baselines]\nalgo = "sac"', "baselines.algo"),
                      ('seed = -1', "seed"), ('[task]\nname = "reach"', "unknown task")):
        cfg.write_text(text + "\n")
        code, _, err = quiet(cli.main, "--algo", "ppo", "--steps", 128, "--out", tmp_path / "bad", "--config", cfg,
                             *PPO_TINY)
        assert code == 2 and key in one_error_line(err) and not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_render_and_the_viewer_load_a_baseline_runs_files_without_running_code(finished, tmp_path):
    import torch

    from ptl_mj.viz import sources, viewer

    traj, label = sources.load_source(finished)  # a baseline run is replayed from its trajectory.npz
    assert label == finished.name and len(traj["t"]) == 51
    marker = tmp_path / "pwned"
    crafted = tmp_path / "policy.pt"
    torch.save(Payload(marker), crafted)
    for path in (finished / "policy.pt", crafted):  # a baseline's checkpoint is no learner checkpoint
        for load in (sources.load_source, lambda p: viewer.make_policy(str(p))):
            with pytest.raises(rundir.RunError, match=str(path)):
                load(path)
    assert not marker.exists()


@pytest.mark.slow
def test_a_diverged_agent_is_a_failed_run_not_a_traceback(tmp_path):
    out = tmp_path / "run"
    code, _, err = quiet(cli.main, *base_argv(out, "sac", 3000, "--set", "learning_rate=1.0", "--set",
                                                    "normalize_reward=true", "--checkpoint-every", "1"))
    assert code == 2 and "diverged" in one_error_line(err)
    assert not (out / "evaluation.json").exists()  # no result is reported
    import torch

    weights = runner.load_checkpoint(out / "policy.pt")["params"]["policy"]
    assert all(torch.isfinite(w).all() for w in weights.values())  # the last checkpoint saved is a finite one


@pytest.mark.parametrize("algo", ["sac", "ppo"])
@pytest.mark.parametrize("model, task", [("arm26", {}), (str(ROOT / "tests" / "data" / "one_joint_three_muscles.xml"),
                                                          {"goal_joint_angles": [0.8]})], ids=["arm26", "own"])
def test_the_memory_estimate_is_the_real_buffers_size(algo, model, task):
    """The baselines' memory estimate on Arm26 and a model of one's own against the buffer SB3 allocates."""
    from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer

    from ptl_mj.gym import ReachEnv

    agent = {"buffer_size": 3000, "action_repeat": 1} if algo == "sac" else {"n_steps": 64, "batch_size": 32}
    cfg = configs.build(algo, "reach_stable", False, 3000, 0, raw={"model": model, "task": task, "baselines": agent})
    env = ReachEnv(duration=0.01, model=cfg.model, **configs.task_kwargs(cfg))
    try:
        assert configs.spaces(cfg) == (env.observation_space.shape[0], env.action_space.shape[0])
        b = cfg.baselines
        if algo == "sac":
            buf = ReplayBuffer(b["buffer_size"], env.observation_space, env.action_space, n_envs=b["envs"])
            arrays = (buf.observations, buf.next_observations, buf.actions, buf.rewards, buf.dones, buf.timeouts)
        else:
            buf = RolloutBuffer(b["n_steps"], env.observation_space, env.action_space, n_envs=b["envs"])
            buf.reset()
            arrays = (buf.observations, buf.actions, buf.rewards, buf.returns, buf.episode_starts, buf.values,
                      buf.log_probs, buf.advantages)
        real = sum(a.nbytes for a in arrays)
        assert real <= configs.buffer_bytes(cfg) <= 1.25 * real
        assert configs.memory_needed(cfg) > configs.buffer_bytes(cfg)
    finally:
        env.close()


def test_summary_lists_a_groups_seeds_in_numeric_order(tmp_path):
    for seed in (10, 2, 5):  # committed runs: seed10's folder sorts before seed2's by name
        shutil.copytree(ROOT / "results" / "baselines" / f"ppo-seed{seed}", tmp_path / f"ppo-seed{seed}")
    assert summary.main([str(tmp_path)]) == 0
    group = json.loads((tmp_path / "summary.json").read_text())["groups"]["ppo/reach_stable"]
    assert group["seeds"] == [2, 5, 10] and group["runs"] == ["ppo-seed2", "ppo-seed5", "ppo-seed10"]
