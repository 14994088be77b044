"""Bad input gets one line: every CLI prints ``error: ...`` naming the key or file (exit status 2;
1 where the machine failed, 130 for Ctrl-C), the suite API a ``ValueError`` naming the keyword,
and never a traceback from deeper code. A property test (hypothesis) drives configs and task
keywords, valid, invalid and extreme, through both."""

import builtins
import contextlib
import errno
import io
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ptl_mj import files, rundir, suite
from ptl_mj.learn import cli
from ptl_mj.learn import config as configs
from ptl_mj.suite import ptl_arm
from ptl_mj.viz import figures, render, render_cli

ROOT = Path(__file__).resolve().parents[1]


def train_cli(*argv):
    """``python -m ptl_mj.train`` in this process: (exit status, stderr). An exception escaping
    ``main`` (a traceback on the command line) fails the test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in argv])
    return code, err.getvalue()


def one_error_line(stderr):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


# -- the training CLI (defect 8)

@pytest.mark.parametrize("toml, key", [
    ("[task]\nduration = -1.0", "task.duration"),
    ("[task]\nduration = 0.0105", "task.duration"),
    ("[task]\ngoal = [5.0, 5.0]", "task.goal"),
    ('[task]\ngoal = "far"', "task.goal"),
    ("[task]\ninitial_d = -3", "task.initial_d"),
    ("[task]\nphase_rule = 1.5", "task.phase_rule"),
    ("[task]\nsensor_noise = [1.0]", "task.sensor_noise"),
    ("[task]\nexecution_noise = -1.0", "task.execution_noise"),
    ("[task]\nkappa = -1.0", "task.kappa"),
    ('method = "qnet"\n[task]\nsensor_noise = [4.0, -1.0]', "task.sensor_noise"),  # off, but still checked
    ("seed = -1", "seed"),
    ("seed = 4294967296", "seed"),
    ("[task]\nduration = 1e9", "task.duration"),  # 10¹² steps: refused before allocating
    ("[qnet]\nhidden = [100000000, 100000000]", "qnet.hidden"),  # 10¹⁶ parameters
    ("[qnet]\nlr = -0.1", "qnet.lr"),
    ("[state]\nangle_scale = 0.0", "state.angle_scale"),
])
def test_a_bad_config_value_is_one_line_naming_its_key(tmp_path, toml, key):
    path = tmp_path / "bad.toml"
    path.write_text(toml + "\n")
    code, err = train_cli("--config", path, "-K", "1", "--out", tmp_path / "run", "--quiet")
    assert code == 2 and f"{path}: {key}" in one_error_line(err)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("argv, key", [(["--seed", "-1"], "seed"), (["--seed", str(2**32)], "seed"),
                                       (["-T", str(10**12)], "T = 1,000,000,000,000 steps"),
                                       (["-T", str(10**30)], "--steps")])
def test_a_bad_command_line_value_is_one_line_naming_it(tmp_path, argv, key):
    code, err = train_cli(*argv, "-K", "1", "--out", tmp_path / "run", "--quiet")
    assert code == 2 and key in one_error_line(err)
    assert not (tmp_path / "run").exists()


def test_a_baseline_config_given_to_the_learner_names_the_command_that_runs_it(tmp_path):
    code, err = train_cli("--config", ROOT / "train" / "baselines" / "ppo.toml", "-K", "1",
                          "--out", tmp_path / "run", "--quiet")
    assert code == 2 and "[baselines]" in one_error_line(err) and "python -m ptl_mj.baselines" in err
    assert not (tmp_path / "run").exists()


def test_configs_that_are_not_utf8_are_named(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("# Müller\nseed = 1\n".encode("latin-1"))
    code, err = train_cli("--config", path, "-K", "1", "--out", tmp_path / "run", "--quiet")
    assert code == 2 and f"{path}: not UTF-8" in one_error_line(err)
    run = tmp_path / "run"
    assert train_cli("-K", "1", "-T", "20", "--out", run, "--quiet")[0] == 0
    (run / "config.toml").write_bytes(b"seed = 0\n# \xff\n")  # the run's own config, damaged
    code, err = train_cli("-K", "1", "-T", "20", "--out", run, "--quiet", "--resume")
    assert code == 2 and f"{run / 'config.toml'}: not UTF-8" in one_error_line(err)


def test_a_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch):
    def no_space(path, mode="r", *args, **kwargs):
        if "w" in mode and "_metrics." in Path(path).name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return builtins.open(path, mode, *args, **kwargs)

    monkeypatch.setattr(files, "open", no_space, raising=False)
    code, err = train_cli("-K", "1", "-T", "20", "--out", tmp_path / "run", "--quiet")
    assert code == 1 and f"cannot write {tmp_path / 'run' / 'metrics.csv'}: No space left" in one_error_line(err)


def test_ctrl_c_while_starting_exits_130_without_a_traceback(tmp_path):
    # -X importtime reports each finished import: Ctrl-C once NumPy is in, while the libraries
    # still load (a fixed delay would land in Python's own start-up on a busy machine)
    for attempt in range(3):  # a signal that lands after the imports finished lets the short run end (0): again
        proc = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "ptl_mj.train", "-K", "1", "-T", "20",
                                 "--quiet", "--out", str(tmp_path / f"run{attempt}")], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for line in proc.stderr:
            if line.rstrip().split("|")[-1].strip() == "numpy":
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        if proc.returncode != 0:
            break
    assert proc.returncode == 130 and "Traceback" not in err and "interrupted" in err, err


@pytest.mark.slow  # a fresh interpreter
def test_an_invalid_mujoco_gl_is_one_line_naming_the_variable(tmp_path):
    done = subprocess.run([sys.executable, "-m", "ptl_mj.train", "--config", "ptl", "-K", "1", "-T", "100",
                           "--out", str(tmp_path / "run")], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MUJOCO_GL": "nonsense"})
    assert done.returncode == 2 and "MUJOCO_GL='nonsense'" in one_error_line(done.stderr), done.stderr
    assert not (tmp_path / "run").exists()


# -- figures and render (defects 8, 9)

def test_figures_name_a_truncated_or_bad_metrics_file_and_an_unusable_out(tmp_path, capsys):
    run = tmp_path / "run"
    assert train_cli("--config", "ptl", "-K", "2", "-T", "20", "--out", run, "--quiet")[0] == 0
    good = (run / "metrics.csv").read_text()
    (run / "metrics.csv").write_text(good[:-20])  # cut inside the last row
    assert figures.main([str(run), "--out", str(tmp_path / "figs")]) == 2
    err = one_error_line(capsys.readouterr().err)
    fields = len(good[:-20].splitlines()[2].split(","))  # the truncated row's real count, not the padded one
    assert f"{run / 'metrics.csv'}, line 3: the row has {fields} fields, the header 9" in err
    (run / "metrics.csv").write_text(good.replace(good.splitlines()[1].split(",")[2], "abc", 1))
    assert figures.main([str(run), "--out", str(tmp_path / "figs")]) == 2
    assert f"{run / 'metrics.csv'}, line 2: allowed_error = 'abc'" in one_error_line(capsys.readouterr().err)
    (run / "metrics.csv").write_text(good)
    blocker = tmp_path / "a-file"
    blocker.write_text("keep")
    assert figures.main([str(run), "--out", str(blocker)]) == 2
    assert f"cannot write to --out {blocker}" in one_error_line(capsys.readouterr().err)
    assert blocker.read_text() == "keep"
    for only in ("5", "6,x", ""):
        with pytest.raises(SystemExit) as refused:
            figures.main([str(run), "--out", str(tmp_path / "figs"), "--only", only])
        last = capsys.readouterr().err.strip().splitlines()[-1]  # argparse's usage line, then its error line
        assert refused.value.code == 2 and "error: argument --only" in last


def _motion(seconds=0.2):
    t = np.arange(round(seconds * 1000) + 1) * 0.001
    zeros2, zeros4 = np.zeros((len(t), 2)), np.zeros((len(t), 4))
    return {"t": t, "theta": zeros2, "theta_target": zeros2, "theta_precise": zeros2, "excitation": zeros4,
            "activation": zeros4, "tendon_force": zeros4, "d": 1, "task": "reach_stable"}


@pytest.mark.parametrize("at", [-0.1, 0.3, float("nan")])
def test_a_poster_time_outside_the_motion_is_refused_before_drawing(tmp_path, at):
    with pytest.raises(ValueError, match="--poster-at .* outside the motion, 0 to 0.2 s"):
        render.render([(_motion(), "x")], tmp_path / "a.mp4", poster=tmp_path / "a.png", poster_at=at)
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_render_exits_130_like_train(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(render_cli, "render", interrupted)
    with pytest.raises(SystemExit) as exit_:
        render_cli.main([str(tmp_path), "--out", str(tmp_path / "a.mp4")])
    assert exit_.value.code == 130 and "interrupted" in capsys.readouterr().err


def test_a_temporary_file_left_by_a_killed_writer_goes_with_the_next_write(tmp_path):
    target = tmp_path / "motion.mp4"
    killed = textwrap.dedent(f"""
        import os, signal
        from ptl_mj.files import atomic_output
        with atomic_output({str(target)!r}) as tmp:
            tmp.write_bytes(b"half a video")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    done = subprocess.run([sys.executable, "-c", killed], cwd=ROOT, capture_output=True, timeout=120)
    assert done.returncode == -signal.SIGKILL
    left = list(tmp_path.glob(f"{files.TEMP_PREFIX}*"))
    assert len(left) == 1, "the killed writer left no temporary file to clean"
    mine = tmp_path / f"{files.TEMP_PREFIX}{os.getpid()}_{left[0].name.split('_')[1]}_other.x.mp4"
    mine.write_bytes(b"a live writer's")  # a live process's temporary file is never touched
    files.atomic_write(target, b"the whole video")
    assert target.read_bytes() == b"the whole video"
    assert sorted(tmp_path.iterdir()) == sorted([target, mine])


# -- the suite API (defect 9)

def test_suite_names_the_keyword_and_refuses_a_duration_too_long_for_memory():
    with pytest.raises(ptl_arm.TaskArgumentError, match="^goal needs 2 finite values") as err:
        suite.load("ptl_arm", "reach_stable", task_kwargs={"goal": "far"})
    assert err.value.keyword == "goal"
    with pytest.raises(ptl_arm.TaskArgumentError, match=r"^duration 1e\+09 s is T = 1,000,000,000,000 steps.*"
                                                        r"about 640 TB of memory") as err:
        suite.load("ptl_arm", "reach_stable", task_kwargs={"duration": 1e9})
    assert err.value.keyword == "duration"


def test_a_complex_action_and_a_step_after_free_are_errors():
    env = suite.load("ptl_arm", "reach_stable", task_kwargs={"duration": 0.01, "random": 0})
    env.reset()
    with pytest.raises(ValueError, match="real excitations, got complex128"):
        env.step(np.array([0.5, 0.5, 0.5, 0.5j]))
    env.step(np.full(4, 0.5))
    env.physics.free()
    for call in (lambda: env.step(np.full(4, 0.5)), env.reset):
        with pytest.raises(RuntimeError, match=r"physics was freed \(physics.free\(\)\)"):
            call()


# -- the property test

EXTREME = st.sampled_from([0.0, -0.0, 1e-300, -1e300, 1e300, math.inf, -math.inf, math.nan, 2**70, -(2**70)])
TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cc", "Cs")), max_size=6)
JUNK = st.one_of(st.booleans(), TEXT, st.lists(st.integers(-3, 3), max_size=2), st.just({"x": 1}))


def either(valid, *bad):
    """Valid values, the key's own invalid or extreme ones (``bad``: of the right type, mostly), and
    junk of every type."""
    return st.one_of(valid, *bad, *bad, EXTREME, JUNK)  # (one_of draws its branches alike)


def number(lo, hi, valid_lo, valid_hi):
    return either(st.floats(valid_lo, valid_hi), st.floats(lo, hi, allow_nan=False), st.integers(int(lo), int(hi)))


# Values for each config key. Durations stay short (at most 5 s) or far too long to fit in
# memory: a valid one must train in moments.
CONFIG_VALUES = {
    "method": either(st.sampled_from(list(configs.METHODS)), TEXT),
    "seed": either(st.integers(0, 2**32 - 1), st.integers(-(2**70), 2**70)),
    "iterations": either(st.integers(1, 10**12), st.integers(-2, 0)),
    "name": either(st.from_regex(r"[A-Za-z0-9_.é -]{1,12}", fullmatch=True).filter(lambda n: n not in (".", "..")),
                   st.sampled_from(["a/b", "..", "", "a\\b"])),
    "task.name": either(st.sampled_from(configs.TASKS), st.just("reach")),
    "task.duration": either(st.sampled_from([0.005, 0.01, 0.02, 0.1]),
                            st.sampled_from([0.0105, 1e-10, 1e9, 1e300]), st.floats(-1, 5, allow_nan=False)),
    "task.goal": either(st.sampled_from([[0.45, -0.15], [0.3, -0.3], [0.5, 0.1]]),
                        st.lists(st.floats(-1, 1), min_size=0, max_size=3)),
    "task.initial_d": either(st.integers(0, 20), st.integers(-3, 40), st.integers(0, 2**70)),
    "task.phase_rule": number(-1, 2, 0.05, 0.95),
    "task.sensor_noise": either(st.tuples(st.floats(0.1, 10), st.floats(1e-4, 0.1)).map(list) | st.just(False),
                                st.lists(st.floats(-1, 10), max_size=3)),
    "task.execution_noise": either(st.floats(1e-6, 1e-3) | st.just(False), st.floats(-1, 1)),
    "task.p": number(-1, 10, 0.001, 1), "task.m": number(-1, 1e4, 1, 100), "task.k": number(-1, 10, 0.001, 1),
    "task.e0": number(-1, 1, 0.01, 0.2), "task.kappa": number(-1, 1, 0, 0.5),
    **{f"task.{key}": either(st.sampled_from(values), TEXT) for key, values in ptl_arm.READINGS.items()},
    "qnet.hidden": either(st.lists(st.integers(1, 24), min_size=1, max_size=3),
                          st.lists(st.integers(-2, 40), max_size=3), st.just([10**9, 10**9]), st.just([2**70])),
    "qnet.activation": either(st.sampled_from(["tanh", "relu", "sigmoid"]), st.just("gelu")),
    "qnet.lr": number(-1, 2, 0.01, 0.5), "qnet.gamma": number(-1, 2, 0.5, 0.99),
    "qnet.u_max": number(-1, 2, 0.4, 1.0), "qnet.u_min": number(-1, 2, 0, 0.3),
    "qnet.init_scale": number(-1, 2, 0.01, 1),
    "state.angle_scale": number(-1, 10, 0.1, 5), "state.velocity_scale": number(-1, 10, 0.1, 5),
    "state.error_scale": number(-1, 10, 0.01, 1), "state.target_velocity_scale": number(-1, 10, 0, 5),
    "bogus": JUNK, "task.bogus": JUNK,
}


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # control characters excluded: TOML reads JSON's escapes
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"


def toml_text(entries: dict) -> str:
    top = [f"{k} = {toml_value(v)}" for k, v in entries.items() if "." not in k]
    tables = {}
    for key, v in entries.items():
        if "." in key:
            table, sub = key.split(".")
            tables.setdefault(table, []).append(f"{sub} = {toml_value(v)}")
    return "\n".join(top + [f"[{t}]\n" + "\n".join(lines) for t, lines in tables.items()]) + "\n"


def names(message, key):
    """Whether an error message names ``key`` (``task.goal``, or ``task.'bogus'`` for an unknown one)."""
    table, _, sub = key.rpartition(".")
    return key in message or (table and f"{table}.{sub!r}" in message) or (not table and f"{key!r}" in message)


NUMERICAL = ("diverged", "non-finite", "MuJoCo flagged")  # a valid config may still fail as it runs


# The keys checked deepest (the task's, which only building the task can check) drawn three times as often.
CONFIG_KEYS = sorted(CONFIG_VALUES) + 2 * sorted(k for k in CONFIG_VALUES if k.startswith("task."))


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(CONFIG_KEYS), min_size=1, max_size=2).map(dict.fromkeys).flatmap(
    lambda keys: st.fixed_dictionaries({k: CONFIG_VALUES[k] for k in keys})), st.booleans())
def test_any_config_trains_cleanly_or_is_one_line_naming_its_key(perturbed, default_out):
    entries = {"iterations": 1, "task.duration": 0.02, **perturbed}
    with tempfile.TemporaryDirectory() as work, contextlib.chdir(work):
        Path("cfg.toml").write_text(toml_text(entries), encoding="utf-8")
        before = {p: p.stat().st_mtime_ns for p in Path(".").rglob("*")}
        argv = ["--config", "cfg.toml", "-K", "1", "--quiet"] + ([] if default_out else ["--out", "run"])
        code, err = train_cli(*argv)
        event("trained" if code == 0 else "refused")
        if code == 0:
            runs = [p for p in Path(".").glob("runs/*")] if default_out else [Path("run")]
            assert len(runs) == 1 and len(rundir.read_metrics(runs[0])) == 1, err
            changed = {p for p in Path(".").rglob("*") if before.get(p) != (p.stat().st_mtime_ns)}
            assert all(runs[0] in p.parents or p in (runs[0], runs[0].parent) for p in changed), changed
        else:
            line = one_error_line(err)
            assert code == 2, line
            if not any(word in line for word in NUMERICAL):
                assert any(names(line, key) for key in perturbed), (line, perturbed)
                assert {p: p.stat().st_mtime_ns for p in Path(".").rglob("*")} == before, "it wrote files"


TASK_VALUES = {
    "duration": either(st.sampled_from([0.003, 0.01, 0.02]), st.sampled_from([0.0105, 1e-10, 1e9, 1e300])),
    "goal": either(st.sampled_from([(0.45, -0.15), (0.3, -0.3)]), st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
                   st.just("far")),
    "goal_joint_angles": either(st.sampled_from([(0.5, 1.0), (0.2, 0.4)]),
                                st.tuples(st.floats(-1, 3), st.floats(-1, 3))),
    "phased": st.booleans(),
    "initial_d": either(st.none() | st.integers(1, 10), st.integers(-2, 15)),
    "phase_rule": st.one_of(number(-1, 2, 0.05, 0.95), st.just(lambda d: d - 1)),
    "sensor_noise": either(st.none() | st.tuples(st.floats(0.1, 10), st.floats(1e-4, 0.1)),
                           st.tuples(st.floats(-1, 10), st.floats(-1, 1))),
    "execution_noise": either(st.none() | st.floats(1e-6, 1e-3), st.floats(-1, 1)),
    "p": number(-1, 10, 0.001, 1), "m": number(-1, 1e4, 1, 100), "k": number(-1, 10, 0.001, 1),
    "e0": number(-1, 1, 0.01, 0.2), "kappa": number(-1, 1, 0, 0.5),
    "random": either(st.integers(0, 2**32 - 1), st.integers(-(2**40), 2**40)),
    **{key: either(st.sampled_from(values), TEXT) for key, values in ptl_arm.READINGS.items()},
}


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.sampled_from(sorted(TASK_VALUES)), min_size=1, max_size=2).map(dict.fromkeys).flatmap(
    lambda keys: st.fixed_dictionaries({k: TASK_VALUES[k] for k in keys})), st.sampled_from(configs.TASKS))
def test_any_task_keywords_build_and_step_cleanly_or_raise_naming_one(perturbed, task):
    try:
        env = suite.load("ptl_arm", task, task_kwargs={"duration": 0.01, **perturbed})
    except ptl_arm.TaskArgumentError as err:
        event("refused")
        assert set(err.keywords) & set(perturbed) and str(err).startswith(err.keyword), (str(err), perturbed)
        return
    except TypeError as err:  # the one other refusal: both ways of giving the goal
        assert {"goal", "goal_joint_angles"} <= set(perturbed) and "goal_joint_angles" in str(err)
        return
    event("built and stepped")
    try:
        ts = env.reset()
        for _ in range(3):
            ts = env.step(np.full(4, 0.3))
        assert all(np.isfinite(v).all() for v in ts.observation.values())
    finally:
        env.physics.free()
