"""The learner: eq. 18 and 22, Algorithm 1's loop, run directories, resume and bad input."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from ptl_mj.learn import config as configs
from ptl_mj import rundir
from ptl_mj.learn import learner, train
from ptl_mj.learn.qnet import OnlineUpdate, QNetConfig, QNetwork, preference, td_update
from ptl_mj.rundir import load_trajectory

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]


def small(name="ptl_noise", iterations=3, duration=0.2, **sections):
    raw = configs.load(name).table()
    raw["iterations"] = iterations
    raw["task"]["duration"] = duration
    for key, values in sections.items():
        raw[key].update(values)
    return configs.validate(raw, name=name)


def read_rows(path):
    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


# -- eq. 18 and eq. 22

def test_eq18_preference_layer():
    rng = np.random.default_rng(0)
    q = rng.uniform(1e-3, 1, (1000, 8))
    u = preference(q, u_max=0.9, u_min=0.1)
    b = q[:, 0::2] / q[:, 1::2]  # eq. 33: b = Q1/Q2
    np.testing.assert_allclose(u, (b * 0.9 + 0.1) / (b + 1))
    assert ((u >= 0.1) & (u <= 0.9)).all()
    assert preference([1, 1e-12] * 4, 0.8, 0.2)[0] == pytest.approx(0.8)
    assert preference([0.3, 0.3] * 4, 0.8, 0.2)[0] == pytest.approx(0.5)


@pytest.mark.parametrize("inputs, hidden, activation", [(8, (16, 12), "tanh"), (10, (32, 32), "tanh"),
                                                      (8, (7, 5, 9), "relu"), (10, (6,), "sigmoid")])
def test_compiled_update_equals_torch_autograd(inputs, hidden, activation):
    cfg = QNetConfig(inputs=inputs, hidden=hidden, activation=activation, lr=0.1)
    reference, twin = QNetwork(cfg, seed=3), QNetwork(cfg, seed=3)
    update = OnlineUpdate(twin)
    rng = np.random.default_rng(1)
    for _ in range(30):
        s, s1, e = rng.normal(size=inputs), rng.normal(size=inputs), rng.uniform(0.01, 0.09, (4, 2))
        loss, q_next = td_update(reference, s, s1, e)
        assert update.step(s, s1, e) == pytest.approx(loss, abs=1e-12)
        np.testing.assert_allclose(update.q_next, q_next, atol=1e-12)
    for a, b in zip(reference.parameters(), twin.parameters()):
        np.testing.assert_allclose(a.detach().numpy(), b.detach().numpy(), atol=1e-12)


def test_compiled_update_and_torch_share_one_parameter_buffer(tmp_path):
    net = QNetwork(QNetConfig(), seed=0)
    update = OnlineUpdate(net)
    assert all(p.untyped_storage().data_ptr() == net.flat.untyped_storage().data_ptr() for p in net.parameters())
    s = np.full(8, 0.1)
    with torch.no_grad():
        np.testing.assert_allclose(update.q(s), net(torch.as_tensor(s)).numpy(), atol=1e-14)
    update.step(s, -s, np.full(8, 0.05))  # the kernel's step is the module's
    with torch.no_grad():
        np.testing.assert_allclose(update.q(s), net(torch.as_tensor(s)).numpy(), atol=1e-14)
    torch.save(net.state_dict(), tmp_path / "net.pt")  # a checkpoint loads into a fresh network's buffer
    fresh = QNetwork(QNetConfig(), seed=1)
    fresh.load_state_dict(torch.load(tmp_path / "net.pt"))
    np.testing.assert_array_equal(OnlineUpdate(fresh).q(s), update.q(s))


@pytest.mark.parametrize("activation", ["tanh", "relu", "sigmoid"])
def test_td_update_lowers_the_loss_on_a_fixed_transition(activation):
    net = QNetwork(QNetConfig(activation=activation, lr=0.05), seed=0)
    update = OnlineUpdate(net)
    s, s1, e = np.full(8, 0.2), np.full(8, -0.1), np.array([[0.01, 0.09]] * 4)
    for _ in range(5):
        target = e.reshape(8) + net.config.gamma * update.q(s1)  # the bootstrap is held fixed
        before = update.step(s, s1, e)
        after = 0.5 * np.sum((target - update.q(s)) ** 2)
        assert after < before


def test_q_values_approach_e_over_one_minus_gamma_for_constant_e():
    gamma = 0.8
    net = QNetwork(QNetConfig(gamma=gamma, lr=0.5), seed=0)
    update = OnlineUpdate(net)
    s, e = np.full(8, 0.3), np.array([[0.02, 0.1]] * 4)
    for _ in range(20_000):
        update.step(s, s, e)
    np.testing.assert_allclose(update.q(s), e.reshape(8) / (1 - gamma), atol=5e-3)


def test_network_outputs_stay_in_bounds_and_config_is_checked():
    update = OnlineUpdate(QNetwork(QNetConfig(u_min=0.2, u_max=0.7), seed=1))
    u = update.excitation(update.q(np.random.default_rng(0).normal(size=8) * 100))
    assert ((u >= 0.2) & (u <= 0.7)).all()
    for bad, match in [(dict(gamma=1.0), "gamma"), (dict(u_min=0.5, u_max=0.4), "u_min"),
                       (dict(activation="gelu"), "activation"), (dict(hidden=()), "hidden")]:
        with pytest.raises(ValueError, match=match):
            QNetConfig(**bad)


# -- Algorithm 1's loop

def test_conventional_qnetwork_loop_is_step_for_step_identical_to_env_step():
    """The conventional Q-network (qnet.kind): compiled loop = ε-greedy ±step actions and Q-learning
    driven through env.step, on the same exploration draws."""
    cfg = small(name="qnet", duration=0.1, qnet={"kind": "conventional", "epsilon": 0.2, "step": 0.02})
    fast, slow = learner.Learner(cfg), learner.Learner(cfg)
    try:
        fast_metrics, fast_traj = fast.iteration(record=True)
        env, update, scales = slow.env, slow.update, slow.scales
        explore = np.random.default_rng([cfg.seed, 0]).random((slow.task.steps + 1, 4))
        ts = env.reset()
        state = lambda o: learner.state_vector(o["joint_angles"], o["joint_velocities"], o["target"],
                                               o["target_velocity"], scales)
        s = state(ts.observation)
        u = update.act(update.q(s), np.zeros(4), explore[0])
        excitations = [u]
        while not ts.last():
            ts = env.step(u)
            s1 = state(ts.observation)
            update.conventional_step(s, s1, ts.reward)
            u, s = update.act(update.q_next, u, explore[env.task.step_count]), s1
            excitations.append(u)
        np.testing.assert_array_equal(slow.task.trajectories()["actual"], fast_traj["theta"])
        np.testing.assert_array_equal(np.array(excitations[:-1]), fast_traj["excitation"][1:])
        for a, b in zip(fast.net.parameters(), slow.net.parameters()):
            assert torch.equal(a, b)
        assert set(np.round(np.diff(fast_traj["excitation"][1:], axis=0), 12).ravel()) <= {-0.02, 0.0, 0.02}
        assert slow.task.episode_metrics()["actual_error"] == fast_metrics["actual_error"]
    finally:
        fast.close()
        slow.close()


def test_conventional_td_step_moves_only_the_taken_actions():
    cfg = QNetConfig(kind="conventional", lr=0.5, gamma=0.9)
    net = QNetwork(cfg, seed=1)
    update = OnlineUpdate(net)
    rng = np.random.default_rng(2)
    s, s1, e = rng.normal(size=8), rng.normal(size=8), rng.uniform(0.01, 0.09, (4, 2))
    update.chosen[:] = [0, 1, 1, 0]
    before = update.q(s)
    q_next = update.q(s1)
    update.conventional_step(s, s1, e)
    after = update.q(s)
    taken = [0, 3, 5, 6]
    targets = e.reshape(8)[taken] + 0.9 * np.maximum(q_next[0::2], q_next[1::2])
    # each taken Q moves towards its Q-learning target
    assert (np.abs(after[taken] - targets) < np.abs(before[taken] - targets)).all()
    with pytest.raises(ValueError, match="qnet kind must be one of 'improved', 'conventional'"):
        QNetConfig(kind="classic")


READINGS = {"error_signal": "region", "staircase": "floor", "sensor_count": "raw", "progress_error": "precise"}


OWN = Path(__file__).resolve().parent / "data" / "one_joint_three_muscles.xml"  # an arm of one's own


def on_model(model, **task):
    """A short run on ``model`` (Arm26 or the own arm) with its task defaults."""
    raw = {"method": "ptl_noise", "model": model, "iterations": 2,
           "task": {"name": "reach_stable", "duration": 0.1, "initial_d": 20, **task}}
    return configs.validate(raw, name="small")


@pytest.mark.parametrize("cfg", [
    pytest.param(lambda: small(duration=0.1, task={"initial_d": 50}), id="arm"),
    pytest.param(lambda: small(duration=0.1, state={"target_velocity_scale": 0.2}, task={"initial_d": 50}),
                 id="arm-target-velocity"),
    pytest.param(lambda: small(duration=0.1, task={"initial_d": 50, **READINGS}), id="arm-readings"),
    pytest.param(lambda: on_model("arm26"), id="arm26"),
    pytest.param(lambda: on_model(str(OWN), goal_joint_angles=[0.8]), id="own"),
    pytest.param(lambda: on_model("arm26", directions="posture"), id="arm26-posture-directions"),
    pytest.param(lambda: on_model("arm26", directions="strength"), id="arm26-strength-directions"),
])
def test_fast_loop_is_step_for_step_identical_to_env_step(cfg):
    """The compiled episode against the Python loop through dm_control's ``env.step``, on every kind of model."""
    cfg = cfg()
    fast = learner.Learner(cfg)
    slow = learner.Learner(cfg)
    try:
        fast_metrics, fast_traj = fast.iteration(record=True)
        env, update, scales = slow.env, slow.update, slow.scales
        ts = env.reset()
        state = lambda o: learner.state_vector(o["joint_angles"], o["joint_velocities"], o["target"],
                                             o["target_velocity"], scales)
        s = state(ts.observation)
        u = update.excitation(update.q(s))
        while not ts.last():
            ts = env.step(u)
            s1 = state(ts.observation)
            update.step(s, s1, ts.reward)
            u, s = update.excitation(update.q_next), s1
        np.testing.assert_array_equal(slow.task.trajectories()["actual"], fast_traj["theta"])
        for a, b in zip(fast.net.parameters(), slow.net.parameters()):
            assert torch.equal(a, b)
        slow_metrics = slow.task.episode_metrics()
        for key in ("allowed_error", "actual_error", "mean_hand_error_cm", "next_d"):
            assert slow_metrics[key] == fast_metrics[key], key
        n, m = len(slow.physics.muscle_names()), len(slow.physics.joint_names())
        assert fast.net.config.outputs == 2 * n and fast.net.config.inputs == len(scales) in (4 * m, 5 * m)
    finally:
        fast.close()
        slow.close()
        slow.close()


def test_the_loop_turns_mujocos_timers_off_only_while_it_runs():
    import mujoco

    from ptl_mj.learn import episode

    run = learner.Learner(small(duration=0.05))
    try:
        m, d = run.physics.model.ptr, run.physics.data.ptr
        step = mujoco.mjtTimer.mjTIMER_STEP
        with episode.timers_off(), episode.timers_off():  # nested, as loops in several threads
            mujoco.mj_step(m, d)
            assert d.timer[step].duration == 0.0
        run.iteration()
        mujoco.mj_step(m, d)
        assert d.timer[step].duration > 0.0  # the bindings' timer is back
    finally:
        run.close()


def test_learning_happens_on_a_short_reach():
    cfg = small(name="ptl", iterations=30, duration=2.0)
    run = learner.Learner(cfg)
    try:
        errors = [run.iteration()[0]["mean_hand_error_cm"] for _ in range(30)]
    finally:
        run.close()
    assert errors[-1] < 0.5 * errors[0], errors


# -- run directories

def test_short_run_writes_every_output(tmp_path):
    rows = train.train(small(), tmp_path / "run", progress=False)
    run = tmp_path / "run"
    assert len(rows) == 3
    with open(run / "metrics.csv") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == rundir.COLUMNS
        table = list(reader)
    assert [int(r["iteration"]) for r in table] == [1, 2, 3]
    for r in table:
        assert all(np.isfinite(float(r[c])) for c in rundir.COLUMNS)
    resolved = configs.loads((run / "config.toml").read_text())
    assert resolved.iterations == 3 and resolved.task["duration"] == 0.2
    traj = load_trajectory(run / "trajectory.npz")
    assert traj["theta"].shape == (201, 2) and traj["task"] == "reach_stable"
    assert ((traj["excitation"] >= 0) & (traj["excitation"] <= 1)).all()
    policy = learner.load_policy(run)
    assert policy.task_name == "reach_stable" and policy.task_kwargs["duration"] == 0.2


def test_same_seed_same_metrics_different_seed_different(tmp_path):
    cfg = small()
    train.train(cfg, tmp_path / "a", progress=False)
    train.train(cfg, tmp_path / "b", progress=False)
    other = configs.validate({**cfg.table(), "seed": 1})
    train.train(other, tmp_path / "c", progress=False)
    assert read_rows(tmp_path / "a" / "metrics.csv") == read_rows(tmp_path / "b" / "metrics.csv")
    assert read_rows(tmp_path / "a" / "metrics.csv") != read_rows(tmp_path / "c" / "metrics.csv")


def cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "ptl_mj.train", *args], capture_output=True, text=True,
                          cwd=ROOT, **kwargs)


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    common = ["--config", "ptl_noise", "--iterations", "8", "--steps", "1500", "--quiet"]
    assert cli(*common, "--out", str(tmp_path / "whole")).returncode == 0
    proc = subprocess.Popen([sys.executable, "-m", "ptl_mj.train", *common, "--out", str(tmp_path / "cut")],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    metrics = tmp_path / "cut" / "metrics.csv"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if metrics.is_file() and len(metrics.read_text().splitlines()) >= 4:  # header + 3 iterations
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(read_rows(metrics))
    assert 3 <= done < 8, "the run finished before it could be killed"
    refused = cli(*common, "--out", str(tmp_path / "cut"))
    assert refused.returncode == 2 and "--resume" in refused.stderr
    resumed = cli(*common, "--out", str(tmp_path / "cut"), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert read_rows(metrics) == read_rows(tmp_path / "whole" / "metrics.csv")


# -- bad input

def test_malformed_or_unknown_configs_are_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("method = 'ptl'\n[task\n")
    with pytest.raises(configs.ConfigError, match="malformed TOML"):
        configs.load(bad)
    bad.write_text("method = 'ptl'\n[qnet]\nlearning_rate = 0.1\n")
    with pytest.raises(configs.ConfigError, match="'learning_rate'"):
        configs.load(bad)
    bad.write_text("method = 'sarsa'\n")
    with pytest.raises(configs.ConfigError, match="unknown method 'sarsa'"):
        configs.load(bad)
    bad.write_text("iterations = 0\n")
    with pytest.raises(configs.ConfigError, match="iterations"):
        configs.load(bad)
    bad.write_text("[qnet]\nhidden = 'big'\n")
    with pytest.raises(configs.ConfigError, match="qnet.hidden"):
        configs.load(bad)
    with pytest.raises(configs.ConfigError, match="bundled configs: .*ptl_noise"):
        configs.load("ptl_nosie")
    with pytest.raises(FileNotFoundError):
        configs.load(tmp_path / "missing.toml")


def test_bundled_configs_validate():
    names = configs.available()
    assert {"qnet", "qnet_noise", "ptl", "ptl_noise", "p2p_stable", "p2p_unstable"} <= set(names)
    from ptl_mj.learn import experiment

    for name in names:
        if experiment.is_experiment(name):
            continue
        cfg = configs.load(name)
        assert cfg.iterations == 500 and cfg.task["duration"] == 10.0


def test_cli_names_a_malformed_config(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("method = 'ptl'\n[task\n")
    r = cli("--config", str(bad), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "malformed TOML" in r.stderr and "Traceback" not in r.stderr


def test_cli_rejects_bad_k_and_unwritable_out(tmp_path):
    r = cli("--iterations", "0", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "iterations" in r.stderr and not (tmp_path / "x").exists()
    blocker = tmp_path / "file"
    blocker.write_text("keep")
    r = cli("--iterations", "1", "--steps", "10", "--out", str(blocker / "run"))
    assert r.returncode == 2 and "cannot write" in r.stderr and blocker.read_text() == "keep"


def test_corrupt_or_mismatched_checkpoint_leaves_files_untouched(tmp_path):
    run = tmp_path / "run"
    train.train(small(), run, progress=False)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    with pytest.raises(rundir.RunError, match="differs in .*qnet.lr"):
        train.train(small(qnet={"lr": 0.5}), run, resume=True, progress=False)
    (run / "checkpoint.pt").write_bytes(b"not a checkpoint")
    before["checkpoint.pt"] = b"not a checkpoint"
    with pytest.raises(rundir.RunError, match="corrupt"):
        train.train(small(), run, resume=True, progress=False)
    with pytest.raises(rundir.RunError, match="already holds a run"):
        train.train(small(), run, progress=False)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    with pytest.raises(rundir.RunError, match="nothing to resume"):
        train.train(small(), tmp_path / "empty", resume=True, progress=False)
