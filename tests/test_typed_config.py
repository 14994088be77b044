"""The one typed-config system the learner's and the baselines' configs share (ptl_mj.typed_config)."""

import pytest

from ptl_mj import files, typed_config
from ptl_mj.baselines import config as baselines_config
from ptl_mj.learn import config as learn_config


def test_one_config_error():
    assert baselines_config.ConfigError is learn_config.ConfigError is typed_config.ConfigError
    assert issubclass(typed_config.ConfigError, files.InputError) and issubclass(typed_config.ConfigError, ValueError)


@pytest.mark.parametrize("default, value, message", [
    (0.5, True, "k must be float, got True"),
    (1, 1.5, "k must be int, got 1.5"),
    (True, 1, "k must be bool, got 1"),
    (0.5, float("inf"), "k must be finite, got inf"),
    (0.5, 2**1024, "k must be a finite number, got a 1025-bit integer"),
    ([1.0], [True], "k must be a list of numbers, got [True]"),
    ("ceil", 3, "k must be str, got 3"),
])
def test_typed_names_the_key(default, value, message):
    with pytest.raises(typed_config.ConfigError, match=None) as err:
        typed_config.typed("src", "k", default, value)
    assert str(err.value) == f"src: {message}"


def test_typed_values():
    assert typed_config.typed("s", "k", 0.5, 2) == 2.0 and type(typed_config.typed("s", "k", 0.5, 2)) is float
    listed = [64, 64]
    checked = typed_config.typed("s", "k", [1], listed, items="integers")
    assert checked == listed and checked is not listed
    with pytest.raises(typed_config.ConfigError, match="k must be a list of integers, got \\[1.5\\]"):
        typed_config.typed("s", "k", [1], [1.5], items="integers")
    assert typed_config.typed("s", "k", [4.0, 0.0025], False, off=True) is False
    with pytest.raises(typed_config.ConfigError, match="a list of numbers, got False"):
        typed_config.typed("s", "k", [4.0, 0.0025], False)


def test_task_keywords():
    table = {"name": "reach_stable", "goal": [0.4, -0.1], "sensor_noise": False, "execution_noise": 1e-4, "k": 2}
    assert typed_config.task_keywords(table) == {"goal": (0.4, -0.1), "sensor_noise": None,
                                                 "execution_noise": 1e-4, "k": 2}
    cfg = baselines_config.build("ppo", "reach_stable", True, 1000, 0, noise=False)
    assert baselines_config.task_kwargs(cfg) == {"phased": True, "sensor_noise": None, "execution_noise": None}


@pytest.mark.parametrize("module", [learn_config, baselines_config])
def test_loads_reads_back_and_names_malformed_toml(module):
    with pytest.raises(typed_config.ConfigError, match="src: malformed TOML"):
        module.loads("seed = [", "src")
    cfg = learn_config.load("ptl_noise") if module is learn_config else \
        baselines_config.build("sac", "reach_unstable", False, 5000, 3)
    assert module.loads(learn_config.dumps(cfg), "src") == cfg


def test_both_schemas_name_their_model_at_the_top():
    learner = learn_config.validate({"model": "arm26"}, name="t")
    baseline = baselines_config.build("ppo", "reach_stable", False, 1000, 0, raw={"model": "arm26"})
    assert isinstance(learner, typed_config.RunConfig) and isinstance(baseline, typed_config.RunConfig)
    assert learner.model == baseline.model == "arm26"
    assert learn_config.validate({}, name="t").model == typed_config.DEFAULT_MODEL
    assert baselines_config.build("ppo", "reach_stable", False, 1000, 0).model == typed_config.DEFAULT_MODEL
    assert learn_config.SEEDS == baselines_config.SEED_LIMIT  # one seed limit
    with pytest.raises(typed_config.ConfigError, match="src: task.model: the model is named at the top"):
        baselines_config.build("ppo", "reach_stable", False, 1000, 0, raw={"task": {"model": "arm26"}}, source="src")
    with pytest.raises(typed_config.ConfigError, match="src: model: 'nowhere.xml' is neither a bundled model"):
        baselines_config.build("ppo", "reach_stable", False, 1000, 0, raw={"model": "nowhere.xml"}, source="src")


def test_the_shared_defaults_are_written_once():
    learner, baseline = learn_config.validate({}, name="t"), baselines_config.build("ppo", None, False, 1000, None)
    assert learner.seed == baseline.seed == typed_config.DEFAULT_SEED
    assert learn_config.DEFAULTS["model"] == typed_config.DEFAULT_MODEL


def test_a_record_is_frozen_and_read_by_name():
    cfg = learn_config.load("ptl_noise")
    with pytest.raises(AttributeError):
        cfg.seed = 3
    assert cfg.task_name == cfg.task["name"] == "reach_stable"
    table = cfg.table()
    table["task"]["kappa"] = -1.0  # a copy: the record keeps its value
    assert cfg.task["kappa"] != -1.0
    assert learn_config.with_overrides(cfg, {"seed": 3}, "src").seed == 3 and cfg.seed == 0


def test_a_baseline_run_written_with_the_model_in_task_reads_back():
    """Run directories written before the model moved to the top keep [task] model; they read back
    as the same run (so --resume and the figures accept them)."""
    new = baselines_config.build("ppo", "reach_stable", False, 1000, 0, raw={"model": "arm26"})
    old = learn_config.dumps(new).replace('model = "arm26"\n', "").replace("[task]\n", '[task]\nmodel = "arm26"\n')
    assert "[task]\nmodel" in old and baselines_config.loads(old, "old") == new
    assert typed_config.model_of(typed_config.parse_toml(old, "old")) == "arm26"
