"""The committed results still follow from the code: the first iterations of two paper runs,
retrained now, equal ``results/paper`` in every column but ``wall_s``."""

from pathlib import Path

import pytest

from ptl_mj import rundir
from ptl_mj.learn import config as configs
from ptl_mj.learn import train

ROOT = Path(__file__).resolve().parents[1]
ITERATIONS = 3  # of T = 10,000 steps: about 2 s per run


@pytest.mark.parametrize("name", ["qnet", "ptl_noise"])
def test_first_iterations_equal_results_paper(name, tmp_path):
    committed = rundir.read_metrics(ROOT / "results" / "paper" / f"{name}-seed0")
    cfg = configs.with_overrides(configs.load(name), {"iterations": ITERATIONS, "seed": 0}, source=name)
    rows = train.train(cfg, tmp_path / name, progress=False)
    again = rundir.read_metrics(tmp_path / name)
    assert len(rows) == len(again) == ITERATIONS
    for new, old in zip(again, committed[:ITERATIONS]):
        assert {k: v for k, v in new.items() if k != "wall_s"} == {k: v for k, v in old.items() if k != "wall_s"}
