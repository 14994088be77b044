"""The paper's experiment: the config, a miniature run, its summary and figures, batching."""

import json
from pathlib import Path

import pytest

from ptl_mj.learn import config as configs
from ptl_mj.learn import experiment
from ptl_mj.viz import figures
from ptl_mj import rundir
from ptl_mj.learn import train

MINI = {"iterations": 3, "task": {"duration": 0.3}}


def miniature(tmp_path, seeds=(0, 1)):
    exp = experiment.load("paper")
    return {**exp, "seeds": list(seeds)}


def test_paper_config_lists_the_four_methods_five_seeds_and_both_starts():
    exp = experiment.load("paper")
    assert exp["configs"] == ["qnet", "qnet_noise", "ptl", "ptl_noise"] and len(exp["seeds"]) >= 5
    plan = experiment.runs(exp)
    assert len(plan) == 4 * len(exp["seeds"]) + 2
    for directory, cfg in plan:
        assert cfg["iterations"] == 500 and cfg["task"]["duration"] == 10.0, directory
    starts = {cfg["task"]["name"] for d, cfg in plan if d.startswith("p2p")}
    assert starts == {"reach_stable", "reach_unstable"}


def test_bad_experiment_configs_are_named(tmp_path):
    bad = tmp_path / "exp.toml"
    bad.write_text('[experiment]\nconfigs = ["ptl", "pt1"]\n')
    with pytest.raises(configs.ConfigError, match="'pt1'"):
        experiment.load(bad)
    bad.write_text('[experiment]\nconfigs = ["ptl"]\nseed = [1]\n')
    with pytest.raises(configs.ConfigError, match="'seed'"):
        experiment.load(bad)


def test_miniature_experiment_writes_summary_and_every_figure(tmp_path):
    out = tmp_path / "paper"
    summary = experiment.run(miniature(tmp_path), out, MINI, progress=False)
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["methods"].keys() == summary["methods"].keys() == {
        "qnet", "qnet_noise", "ptl", "ptl_noise", "p2p_stable", "p2p_unstable"}
    for name, entry in on_disk["methods"].items():
        error = entry["mean_hand_error_cm"]
        assert error["iqr"][0] <= error["median"] <= error["iqr"][1], name
        assert entry["iterations"] == 3
    assert on_disk["methods"]["ptl"]["runs"] == 2 and on_disk["methods"]["qnet"]["d"]["median"] == 1
    written = figures.make_figures([out], tmp_path / "figs")
    names = {p.name for p in written}
    assert names == {"fig6_error.png", "fig7_allowed_error.png", "fig8_excitation_force.png",
                     "fig9_postures.png", "fig10_p2p_stable.png", "fig11_p2p_unstable.png"}
    for p in written:
        assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_batched_runs_equal_runs_made_one_at_a_time(tmp_path):
    exp = {**miniature(tmp_path, seeds=(0, 1, 2)), "single": []}
    experiment.run(exp, tmp_path / "batched", MINI, threads=2, progress=False)
    for directory, cfg in experiment.runs(exp, MINI):
        alone = tmp_path / "alone" / directory
        train.train(cfg, alone, progress=False)
        batched = rundir.read_metrics(tmp_path / "batched" / directory)
        single = rundir.read_metrics(alone)
        strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
        assert strip(batched) == strip(single), directory


def test_experiment_refuses_to_overwrite_before_any_work(tmp_path):
    exp = {**miniature(tmp_path, seeds=(0,)), "configs": ["ptl"], "single": []}
    experiment.run(exp, tmp_path / "x", MINI, progress=False)
    before = (tmp_path / "x" / "ptl-seed0" / "metrics.csv").read_bytes()
    with pytest.raises(rundir.RunError, match="already holds a run"):
        experiment.run(exp, tmp_path / "x", MINI, progress=False)
    assert (tmp_path / "x" / "ptl-seed0" / "metrics.csv").read_bytes() == before


def test_figures_cli_errors_name_the_problem(tmp_path):
    assert figures.main([str(tmp_path / "nowhere"), "--out", str(tmp_path / "f")]) == 2


def test_variants_experiment_validates_and_names_runs_by_config():
    exp = experiment.load("variants")
    plan = experiment.runs(exp)
    assert len(plan) == len(exp["configs"]) >= 10
    for directory, cfg in plan:
        assert "/" not in directory and directory == f"{cfg['name']}-seed0"
        assert cfg["iterations"] == 500
