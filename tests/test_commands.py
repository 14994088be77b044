"""The one standard of every command (:mod:`ptl_mj.commands`): entry modules exit with ``main``'s
status, ``bench``'s sub-commands each give 0, 2 or 1 as they should, ``baselines.summary`` and
``study`` refuse corrupt input before writing anything, the Gymnasium API names a bad keyword,
and a diverged Ray Tune trial is a failed one."""

import ast
import builtins
import contextlib
import errno
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ptl_mj import bench, commands, files, rundir
from ptl_mj.baselines import summary
from ptl_mj.study import report

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ptl_mj"


def quiet(fn, *argv):
    """``fn(argv)``: (exit status, stdout, stderr); argparse's own refusals (SystemExit) count too.
    Any other exception escaping (a traceback on the command line) fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = fn([str(a) for a in argv])
        except SystemExit as exit_:
            code = exit_.code
    return code, out.getvalue(), err.getvalue()


def error_line(stderr):
    """The last line of stderr, an ``error:`` line (argparse puts its usage line before it)."""
    lines = stderr.strip().splitlines()
    assert lines and "error: " in lines[-1] and "Traceback" not in stderr, stderr
    return lines[-1]


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in Path(folder).rglob("*") if p.is_file()}


# -- entry modules

def _entry_modules():
    """Every module ``python -m`` runs: ptl_mj/*.py with a __main__ block, every __main__.py, and
    the sub-package modules a README command names (``ptl_mj.baselines.summary``)."""
    out = [p for p in PACKAGE.glob("*.py") if '__name__ == "__main__"' in p.read_text()]
    return sorted(out + list(PACKAGE.rglob("__main__.py")) + [PACKAGE / "baselines" / "summary.py"])


@pytest.mark.parametrize("path", _entry_modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_entry_module_exits_with_mains_status(path):
    tree = ast.parse(path.read_text())
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and getattr(node.func, "attr", None) == "exit" and getattr(node.func.value, "id", None) == "sys"]
    assert any(len(c.args) == 1 and isinstance(c.args[0], ast.Call) and getattr(c.args[0].func, "id", None) == "main"
               for c in calls), f"{path}: no sys.exit(main())"


@pytest.mark.parametrize("path", _entry_modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_entry_modules_main_keeps_the_standard(path):
    import importlib

    module = importlib.import_module(".".join(path.relative_to(ROOT).with_suffix("").parts))
    assert callable(getattr(module.main, "unwrapped", None)), f"{path}: main is not wrapped by ptl_mj.commands"


def test_the_wrapper_maps_what_escapes_to_the_standard_statuses():
    def raising(err):
        def main(argv):
            raise err
        return main

    cases = [(commands.CommandError("--x: bad"), 2, "error: --x: bad"),
             (rundir.RunError("run: taken"), 2, "error: run: taken"),
             (FileNotFoundError(errno.ENOENT, "No such file", "in.toml"), 2, "in.toml"),
             (files.OutputError("cannot write out.json: No space left on device"), 1, "cannot write out.json"),
             (OSError(errno.ENOSPC, "No space left on device", "out.json"), 1, "error: out.json: No space left"),
             (MemoryError(), 1, "error: out of memory"),
             (KeyboardInterrupt(), 130, "interrupted")]
    for err, code, text in cases:
        status, _, stderr = quiet(lambda argv: commands.run(raising(err), argv))
        assert status == code and text in stderr and "Traceback" not in stderr, (err, stderr)
        assert len(stderr.strip().splitlines()) == 1
    assert quiet(lambda argv: commands.run(lambda a: None, argv))[0] == 0


# -- bench: every sub-command's exit status

BAD = [("step", "--steps", "0"), ("step", "--repeats", "-1"), ("env", "--steps", "0"), ("env", "--repeats", "0"),
       ("train", "--steps", "0"), ("train", "--config", "no_such_config"), ("train", "--runs", "0"),
       ("render", "--seconds", "0"), ("render", "--seconds", "nan"), ("render", "--preset", "no_such_preset"),
       ("gym", "--steps", "0"), ("gym", "--reward", "distance"), ("sweep", "--runs", "0"), ("sweep", "-K", "0"),
       ("sac", "--steps", "0"), ("sac", "--batch-size", "0"), ("sac", "--warmup", "10"),
       ("sac", "--config", "no_such_file.toml"), ("ppo", "--n-steps", "0"), ("ppo", "--gradient-steps", "2"),
       ("ppo", "--batch-size", "100000"), ("vec", "--envs", "0"), ("vec", "--envs", "8,x"),
       ("vec", "--threads", "999"), ("vec", "--arm-steps", "0"), ("vec", "--helper-polls", "-1"), ("no_such_command",), ("step", "--steps", "many")]


@pytest.mark.parametrize("argv", BAD, ids=" ".join)
def test_bench_bad_input_is_an_error_line_and_exit_2(argv):
    code, _, err = quiet(bench.main, *argv)
    assert code == 2 and error_line(err)


@pytest.mark.parametrize("argv", [("step", "--steps", "20", "--repeats", "1"), ("env", "--steps", "20", "--repeats", "1"),
                                  ("gym", "--steps", "20", "--repeats", "1")], ids=" ".join)
def test_bench_measures_and_exits_0_with_json_last(argv):
    code, out, err = quiet(bench.main, *argv)
    assert code == 0, err
    assert isinstance(json.loads(out.strip().splitlines()[-1]), dict)


@pytest.mark.parametrize("argv", [("step", "--steps", "20", "--repeats", "1"), ("gym", "--steps", "20", "--repeats", "1")],
                         ids=" ".join)
def test_bench_record_writes_the_command_provenance_and_the_result(argv, tmp_path):
    """``--record FILE`` keeps what the docs cite: the command, the date, the load, the build and CPU,
    and the same result the JSON line printed (a measured and a delegated sub-command)."""
    path = tmp_path / "bench.json"
    code, out, err = quiet(bench.main, "--record", path, *argv)
    assert code == 0, err
    held = json.loads(path.read_text())
    printed = [line for line in out.splitlines() if line.startswith("{")][-1]
    assert held["result"] == json.loads(printed)
    assert held["command"] == "python -m ptl_mj.bench " + " ".join(argv)
    assert held["provenance"]["recorded"] and held["provenance"]["cpu"]["model"]
    assert held["date"].startswith("20") and len(held["load_average"]["before"]) == 3


def test_bench_record_keeps_stdout_a_text_stream():
    """Under ``--record`` the printed lines pass through a tee that is still a text stream to the
    code it runs (Ray's import reads ``sys.stdout.encoding``): what it does not define is the
    stream's."""
    import io

    stream = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")
    tee = bench._Tee(stream)
    assert tee.encoding == "utf-8" and tee.isatty() is False
    tee.write('{"a": 1}\n')
    assert tee.last_json() == {"a": 1}


def test_bench_record_refuses_a_path_it_cannot_write_and_writes_nothing_on_failure(tmp_path):
    code, _, err = quiet(bench.main, "--record", tmp_path / "no_such_folder" / "b.json", "step")
    assert code == 2 and "--record" in error_line(err)
    path = tmp_path / "b.json"
    code, _, err = quiet(bench.main, "--record", path, "step", "--steps", "0")
    assert code == 2 and error_line(err) and not path.exists()


@pytest.mark.slow  # worker processes (AsyncVectorEnv, SubprocVecEnv) start by forkserver
def test_bench_vec_reports_each_n_against_both_limits():
    code, out, err = quiet(bench.main, "vec", "--envs", "1,2", "--arm-steps", "40", "--repeats", "1",
                           "--max-processes", "1")
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert set(result["n"]) == {"1", "2"}
    assert result["all_cores_mj_step_steps_per_s"] > 0 and result["limit_steps_per_s"] > 0
    for row in result["n"].values():
        assert 0 < row["vec_fraction_of_all_cores"] and 0 < row["vec_fraction_of_limit"]
        assert {"sync_steps_per_s", "sb3_steps_per_s", "vec_cpu_us_per_step"} <= set(row)
    assert "async_steps_per_s" in result["n"]["1"] and "async_steps_per_s" not in result["n"]["2"]


@pytest.mark.slow
@pytest.mark.parametrize("argv", [("train", "--steps", "20", "--repeats", "1", "--config", "ptl"),
                                  ("render", "--seconds", "0.1"),
                                  ("sac", "--impl", "sb3", "--envs", "2", "--batch-size", "16", "--steps", "40",
                                   "--warmup", "1002"),
                                  ("ppo", "--impl", "sb3", "--envs", "2", "--n-steps", "16", "--batch-size", "8",
                                   "--n-epochs", "1", "--steps", "20", "--warmup", "1")], ids=" ".join)
def test_bench_train_and_render_exit_0_with_json_last(argv, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "osmesa"))
    code, out, err = quiet(bench.main, *argv)
    assert code == 0, err
    assert isinstance(json.loads(out.strip().splitlines()[-1]), dict)


def test_bench_sweep_whose_metrics_differ_exits_1(monkeypatch):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'ptl-mj[ray]')")
    result = {"sequential_runs_per_min": 1.0, "threads_runs_per_min": 2.0, "ray_runs_per_min": 2.0,
              "ray_startup_s": 1.0, "metrics_equal": False}
    monkeypatch.setattr(bench, "sweep_benchmark", lambda *a, **k: result)
    code, out, err = quiet(bench.main, "sweep", "--runs", "1")
    assert code == 1 and "differ" in error_line(err) and json.loads(out.strip().splitlines()[-1]) == result
    monkeypatch.setattr(bench, "sweep_benchmark", lambda *a, **k: {**result, "metrics_equal": True})
    assert quiet(bench.main, "sweep", "--runs", "1")[0] == 0


def test_python_m_bench_exits_with_mains_status():
    done = subprocess.run([sys.executable, "-m", "ptl_mj.bench", "step", "--steps", "0"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and error_line(done.stderr)


# -- baselines.summary: corrupt input refused before summary.json is written

RUN_FILES = ("config.toml", "evaluation.json", "metrics.csv", "evaluation_d1.json")


@pytest.fixture
def baseline_runs(tmp_path):
    """A copy of two committed baseline runs (their results; no model) and a summary.json already there."""
    import shutil

    folder = tmp_path / "runs"
    for name in ("ppo_phased-seed0", "ppo_phased-seed1"):
        (folder / name).mkdir(parents=True)
        for f in RUN_FILES:
            shutil.copy(ROOT / "results" / "baselines" / name / f, folder / name / f)
    assert quiet(summary.main, folder)[0] == 0
    return folder


@pytest.mark.parametrize("name, damage, says", [
    ("evaluation.json", lambda t: t[: len(t) // 2], "malformed JSON"),
    ("evaluation.json", lambda t: json.dumps({k: v for k, v in json.loads(t).items() if k != "samples"}), "'samples'"),
    ("evaluation.json", lambda t: json.dumps({**json.loads(t), "mean_hand_error_cm": "a lot"}), "not a finite number"),
    ("evaluation.json", lambda t: "[1, 2]", "not a JSON object"),
    ("evaluation_d1.json", lambda t: "{}", "'mean_hand_error_cm'"),
    ("metrics.csv", lambda t: t[:-30], "line"),
    ("metrics.csv", lambda t: t.splitlines()[0] + "\n", "no training episode"),
    ("metrics.csv", lambda t: "a,b\n1,2\n", "mean_hand_error_cm"),
    ("config.toml", lambda t: t.replace("[baselines]", "[baseline]"), "config.toml"),
    ("config.toml", lambda t: t + "\n\xff", None),
])
def test_summary_refuses_corrupt_input_naming_the_file_before_writing(baseline_runs, name, damage, says):
    path = baseline_runs / "ppo_phased-seed1" / name
    if says is None:  # not UTF-8
        path.write_bytes(path.read_bytes() + b"\n\xff")
        says = "not UTF-8"
    else:
        path.write_text(damage(path.read_text()))
    before = snapshot(baseline_runs)
    code, _, err = quiet(summary.main, baseline_runs)
    line = error_line(err)
    assert code == 2 and str(path) in line and says in line, line
    assert snapshot(baseline_runs) == before


def test_summary_of_no_runs_or_a_file_is_one_line(tmp_path):
    code, _, err = quiet(summary.main, tmp_path)
    assert code == 2 and "holds no finished baseline run" in error_line(err)
    (tmp_path / "f").write_text("x")
    code, _, err = quiet(summary.main, tmp_path / "f")
    assert code == 2 and error_line(err)


def test_summary_on_a_full_disk_exits_1_naming_the_file(baseline_runs, monkeypatch):
    before = (baseline_runs / "summary.json").read_bytes()

    def no_space(path, mode="r", *args, **kwargs):
        if "w" in mode and "_summary." in Path(path).name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return builtins.open(path, mode, *args, **kwargs)

    monkeypatch.setattr(files, "open", no_space, raising=False)
    code, out, err = quiet(summary.main, baseline_runs)
    assert code == 1 and f"cannot write {baseline_runs / 'summary.json'}: No space left" in error_line(err)
    assert out == "" and (baseline_runs / "summary.json").read_bytes() == before


# -- study: corrupt input refused before any output is written

@pytest.fixture
def experiment(tmp_path):
    exp = tmp_path / "exp"
    for cell, errors in (("ptl", (1.2, 1.4)), ("qnet", (1.0,))):
        for seed, e in enumerate(errors):
            run = exp / f"{cell}-seed{seed}"
            run.mkdir(parents=True)
            rows = [{"iteration": k, "d": 100 // k, "allowed_error": 0.1, "actual_error": 0.1,
                     "mean_joint_error_rad": 0.1, "mean_hand_error_cm": e + 1 / k, "final_hand_error_cm": 0.5,
                     "mean_excitation": 0.3, "wall_s": 1.0} for k in (1, 2)]
            rundir.write_metrics(run / rundir.METRICS, rows)
    return exp


def test_study_writes_its_outputs(experiment, tmp_path):
    code, out, err = quiet(report.main, experiment, "--out", tmp_path / "out")
    assert code == 0, err
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"table.md", "cells.png", "d.png", "analysis.json"}


@pytest.mark.parametrize("damage, says", [
    ("truncated", "line 3"), ("header only", "no iteration"), ("no column", "no column"),
    ("trajectory", "trajectory"), ("trajectory of objects", "trajectory"),
])
def test_study_refuses_corrupt_input_before_writing_anything(experiment, tmp_path, damage, says):
    metrics = experiment / "ptl-seed1" / rundir.METRICS
    text = metrics.read_text()
    if damage == "truncated":
        metrics.write_text(text[:-25])
    elif damage == "header only":
        metrics.write_text(text.splitlines()[0] + "\n")
    elif damage == "no column":
        metrics.write_text(text.replace("mean_hand_error_cm", "hand_error", 1))
    elif damage == "trajectory":
        (experiment / "ptl-seed0" / rundir.TRAJECTORY).write_bytes(b"PK\x03\x04 truncated")
    else:
        np.savez(experiment / "ptl-seed0" / rundir.TRAJECTORY, t=np.array([object()], dtype=object))
    out = tmp_path / "out"
    code, stdout, err = quiet(report.main, experiment, "--out", out)
    line = error_line(err)
    assert code == 2 and says in line and str(experiment) in line, line
    assert not out.exists() and stdout == ""


def test_study_out_at_a_file_is_bad_input(experiment, tmp_path):
    (tmp_path / "file").write_text("x")
    code, _, err = quiet(report.main, experiment, "--out", tmp_path / "file")
    assert code == 2 and f"--out {tmp_path / 'file'}" in error_line(err)
    assert (tmp_path / "file").read_text() == "x"


# -- the Gymnasium API

@pytest.mark.parametrize("kwargs, keyword", [
    ({"symmetric_actions": "no"}, "symmetric_actions"), ({"symmetric_actions": 1}, "symmetric_actions"),
    ({"phased": "maybe"}, "phased"), ({"bogus": 1}, "bogus"), ({"reward": 3}, "reward"),
    ({"width": 0}, "width"), ({"height": True}, "height"), ({"camera": 2}, "camera"),
    ({"render_mode": "ansi"}, "render_mode"), ({"duration": -1.0}, "duration"),
])
def test_gymnasium_make_names_a_bad_keyword(kwargs, keyword):
    import gymnasium

    import ptl_mj.gym  # noqa: F401
    from ptl_mj.suite.ptl_arm import TaskArgumentError

    with pytest.raises(TaskArgumentError) as info:
        gymnasium.make("ptl_mj/ReachStable-v0", **kwargs)
    assert info.value.keyword == keyword and str(info.value).startswith(keyword)
    if keyword == "bogus":
        assert isinstance(info.value, TypeError)  # what Python raises for an unexpected keyword, too


# -- a diverged Ray Tune trial is a failed one

def test_a_run_with_huge_or_non_finite_weights_or_metrics_has_diverged(tmp_path):
    import torch

    from ptl_mj.learn import config as configs
    from ptl_mj.learn import ray_backend, train

    out = tmp_path / "run"
    cfg = configs.with_overrides(configs.load("ptl"), {"iterations": 1, "task": {"duration": 0.02}}, source="test")
    train.train(cfg, out, progress=False)
    assert ray_backend.divergence(out) is None
    ckpt = torch.load(out / rundir.CHECKPOINT, weights_only=True)
    name = next(iter(ckpt["learner"]["net"]))
    for value, says in ((1e210, "reaches 1e+210"), (float("nan"), "reaches inf")):
        bad = {**ckpt, "learner": {**ckpt["learner"], "net": dict(ckpt["learner"]["net"])}}
        bad["learner"]["net"][name] = torch.full_like(ckpt["learner"]["net"][name], value)
        rundir.write_checkpoint(out / rundir.CHECKPOINT, bad)
        assert says in ray_backend.divergence(out) and name in ray_backend.divergence(out)
    rows = rundir.read_metrics(out)
    rundir.write_metrics(out / rundir.METRICS, [{**rows[-1], "mean_hand_error_cm": float("inf")}])
    assert "mean_hand_error_cm not finite" in ray_backend.divergence(out)
