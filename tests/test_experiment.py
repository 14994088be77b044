"""The paper's experiment: the config, a miniature run, its summary and figures, batching."""

import json

import pytest

from ptl_mj.files import read_toml

from ptl_mj.learn import config as configs
from ptl_mj.learn import experiment
from ptl_mj.viz import figures
from ptl_mj import rundir
from ptl_mj.learn import train

pytestmark = pytest.mark.slow  # see tests/conftest.py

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
        assert cfg.iterations == 500 and cfg.task["duration"] == 10.0, directory
    starts = {cfg.task["name"] for d, cfg in plan if d.startswith("p2p")}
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
                     "fig9_postures.png", "fig10_p2p_stable.png", "fig11_p2p_unstable.png", figures.PROVENANCE}
    for p in written:
        if p.suffix == ".png":
            assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert on_disk["provenance"]["recorded"] and on_disk["provenance"]["versions"]["mujoco"]
    made_by = (tmp_path / "figs" / figures.PROVENANCE).read_text()
    assert f"mujoco {on_disk['provenance']['versions']['mujoco']}" in made_by and "ptl (seeds 0, 1)" in made_by
    for run in out.glob("*-seed*"):  # committed runs keep no trajectory: Figs. 6-7 need only the metrics
        (run / rundir.TRAJECTORY).unlink(missing_ok=True)
    only = figures.make_figures([out], tmp_path / "curves", only=(6, 7))
    assert {p.name for p in only} == {"fig6_error.png", "fig7_allowed_error.png", figures.PROVENANCE}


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
        assert "/" not in directory and directory == f"{cfg.name}-seed0"
        assert cfg.iterations == 500


# -- repeated and bad runs stop an experiment before its first run (issue 12, items 4 and 5)

def _exp_file(tmp_path, body: str):
    path = tmp_path / "exp.toml"
    path.write_text("[experiment]\n" + body)
    return path


def _cli(capsys, *args):
    from ptl_mj.learn import cli

    code = cli.main([str(a) for a in args])
    return code, capsys.readouterr().err


def test_repeated_seed_is_refused_before_any_run(tmp_path, capsys):
    path = _exp_file(tmp_path, 'configs = ["ptl"]\nseeds = [0, 0]\n')
    with pytest.raises(configs.ConfigError, match="ptl-seed0 twice"):
        experiment.runs(experiment.load(path))
    code, err = _cli(capsys, "--config", path, "--out", tmp_path / "out", "-K", 1, "-T", 100)
    assert code == 2 and err.startswith("error: ") and "ptl-seed0 twice" in err
    assert not (tmp_path / "out").exists()


def test_the_same_config_under_two_names_is_refused(tmp_path):
    path = _exp_file(tmp_path, 'configs = ["ptl"]\nseeds = [0]\n[experiment.grid]\ntask.kappa = [0, 0.0]\n')
    with pytest.raises(configs.ConfigError, match="the same config"):
        experiment.runs(experiment.load(path))


def test_bad_seed_fails_before_another_run_trains(tmp_path, capsys):
    path = _exp_file(tmp_path, 'configs = ["ptl"]\nseeds = [-1, 0]\n')
    code, err = _cli(capsys, "--config", path, "--out", tmp_path / "out", "-K", 1, "-T", 100)
    assert code == 2 and "-1" in err and "seed" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_bad_task_value_in_one_run_fails_before_the_first_run(tmp_path, capsys):
    path = _exp_file(tmp_path, 'configs = ["ptl"]\nseeds = [0]\nthreads = 1\n'
                               '[experiment.grid]\ntask.duration = [0.1, 0.1005]\n')
    code, err = _cli(capsys, "--config", path, "--out", tmp_path / "out", "-K", 1)
    assert code == 2 and "duration" in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


# -- grids, overrides, searches: the format

def test_grid_runs_every_combination_for_every_config_and_seed(tmp_path):
    path = _exp_file(tmp_path, 'configs = ["ptl", "qnet"]\nseeds = [0, 1]\nsingle = ["p2p_stable"]\n'
                               '[experiment.overrides]\niterations = 7\nqnet.gamma = 0.9\n'
                               '[experiment.grid]\ntask.kappa = [0, 0.03]\n"qnet.hidden" = [[8], [16, 16]]\n')
    exp = experiment.load(path)
    plan = dict(experiment.runs(exp, {"iterations": 2}))
    assert len(plan) == 2 * 2 * 2 * 2 + 1
    cfg = plan["ptl-kappa=0.03-hidden=16,16-seed1"]
    assert cfg.task["kappa"] == 0.03 and cfg.qnet["hidden"] == [16, 16] and cfg.seed == 1
    assert cfg.qnet["gamma"] == 0.9 and cfg.iterations == 2  # the command line's K over the overrides
    assert plan["p2p_stable-seed0"].task["kappa"] == configs.load("p2p_stable").task["kappa"]
    assert experiment.plan_params(exp)["qnet-kappa=0-hidden=8"] == {"task.kappa": 0, "qnet.hidden": [8]}


@pytest.mark.parametrize("body, says", [
    ('configs = ["ptl"]\n[experiment.grid]\ntask.kapa = [0, 1]\n', "'task.kapa'"),
    ('configs = ["ptl"]\n[experiment.grid]\nseed = [0, 1]\n', "experiment.seeds"),
    ('configs = ["ptl"]\n[experiment.grid]\n', "empty"),
    ('configs = ["ptl"]\n[experiment.overrides]\nqnet.size = 3\n', "'qnet.size'"),
    ('configs = ["ptl"]\n[experiment.grid]\ntask.kappa = [0]\n[experiment.search]\nbudget = 1\n'
     '[experiment.search.space]\n"qnet.lr" = { uniform = [0.1, 1] }\n', "exclude each other"),
    ('configs = ["ptl", "qnet"]\n[experiment.search]\nbudget = 1\n[experiment.search.space]\n'
     '"qnet.lr" = { uniform = [0.1, 1] }\n', "exactly one"),
    ('configs = ["ptl"]\n[experiment.search]\nbudget = 4\n[experiment.search.space]\n', "space is empty"),
    ('configs = ["ptl"]\n[experiment.search]\nbudget = 4\nmetric = "wall_s"\n[experiment.search.space]\n'
     '"qnet.lr" = { uniform = [0.1, 1] }\n', "metric"),
    ('configs = ["ptl"]\n[experiment.search]\nbudget = 4\n[experiment.search.space]\n'
     '"qnet.lr" = { normal = [0.1, 1] }\n', "qnet.lr must be one of"),
    ('configs = ["ptl"]\n[experiment.search]\nbudget = 4\n[experiment.search.space]\n'
     '"qnet.lr" = { uniform = [1, 0.1] }\n', "low < high"),
])
def test_bad_grid_and_search_tables_are_named(tmp_path, body, says):
    with pytest.raises(configs.ConfigError, match=None) as err:
        experiment.load(_exp_file(tmp_path, body))
    assert says in str(err.value)


def test_search_space_is_checked_at_its_ends(tmp_path):
    path = _exp_file(tmp_path, 'configs = ["ptl"]\n[experiment.search]\nbudget = 2\n[experiment.search.space]\n'
                               '"qnet.hidden" = { choice = [[8], [0]] }\n')
    with pytest.raises(configs.ConfigError, match="hidden"):
        experiment.search_base(experiment.load(path))


def test_a_search_on_the_local_backend_says_to_use_ray(tmp_path, capsys):
    code, err = _cli(capsys, "--config", "search_lr", "--backend", "local", "--out", tmp_path / "out")
    assert code == 2 and "Ray Tune" in err and not (tmp_path / "out").exists()


def test_bundled_sweeps_validate_every_run():
    exp = experiment.load("sweep_kappa")
    plan = experiment.runs(exp)
    assert len(plan) == 3 * len(exp["seeds"]) and plan[0][0] == "ptl_noise-kappa=0.0-seed0"
    search = experiment.load("search_lr")
    assert search["search"]["budget"] >= 1 and len(experiment.search_base(search)) == len(search["seeds"])


# -- --resume of an experiment: finished runs kept, begun ones continued, the others started

def test_resume_continues_an_experiment_begun_in_part(tmp_path):
    exp = {**miniature(tmp_path, seeds=(0, 1, 2)), "configs": ["ptl"], "single": []}
    experiment.run(exp, tmp_path / "whole", MINI, threads=1, progress=False)
    plan = dict(experiment.runs(exp, MINI))
    part = tmp_path / "part"
    train.train(plan["ptl-seed0"], part / "ptl-seed0", progress=False)  # finished
    train.train(configs.with_overrides(plan["ptl-seed1"], {"iterations": 1}, source="t"), part / "ptl-seed1",
                progress=False)  # begun; ptl-seed2 not begun
    kept = (part / "ptl-seed0" / "metrics.csv").read_bytes()
    experiment.run(exp, part, MINI, resume=True, threads=2, progress=False)
    assert (part / "ptl-seed0" / "metrics.csv").read_bytes() == kept
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
    for directory in plan:
        whole = rundir.read_metrics(tmp_path / "whole" / directory)
        assert strip(rundir.read_metrics(part / directory)) == strip(whole), directory


def _check_baseline_config(path, raw):
    pytest.importorskip("stable_baselines3", reason="the gym extra is not installed")
    from ptl_mj.baselines import config as baseline_configs
    from ptl_mj.baselines import search

    if "space" in raw:
        search.load(path)
    else:
        baseline_configs.build(raw["baselines"]["algo"], None, False, 10_000, 0, raw=raw, source=str(path))


def test_every_bundled_config_loads_and_the_study_names_its_cells_once():
    """Each shipped TOML (run, experiment, search) validates with every run it plans; the study's
    experiments (read together by ``python -m ptl_mj.study``, which keys cells by run name) plan no
    run name twice, except the literal reruns it reads first from ``results/paper``."""
    root = configs.config_dir()
    study = {}
    for path in sorted(root.rglob("*.toml")):
        name = path.relative_to(root).with_suffix("").as_posix()
        raw = read_toml(path)
        if "algo" in raw or "baselines" in raw:  # a Stable-Baselines3 config or search (the gym extra's)
            _check_baseline_config(path, raw)
            continue
        if not experiment.is_experiment(name):
            configs.load(name)
            continue
        exp = experiment.load(name)
        plan = experiment.search_base(exp) if exp.get("search") else experiment.runs(exp)
        assert plan, name
        if name.startswith("study_") and name != "study_literal":
            study[name] = {run for run, _ in plan}
    assert len(study) >= 6
    names = [run for runs in study.values() for run in runs]
    assert len(names) == len(set(names)), "two study experiments plan the same run name"
