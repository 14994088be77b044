"""The committed results still follow from the code, on any machine.

On one machine with the locked versions a run is bit for bit the same (``tests/test_train.py``,
``tests/test_runs.py``, ``tests/test_experiment.py`` compare with ``==``). ``results/paper`` may
have been written on another CPU or with other versions, where floating point differs in the
last bits (SIMD dispatch in numpy, torch and libm, numba's code for the host CPU), so these
tests compare the first iterations of a rerun with a tolerance derived from measurement.

The bound for the first iterations is :data:`ptl_mj.learn.verify.RELATIVE` = 1e-9 (its one home):
orders of magnitude above what another build gives there (the measured cross-build differences,
``tests/data/cross_machine/``, are in docs/reproducibility.md), while a changed behaviour exceeds
it by 5 orders or more (:func:`test_a_changed_behaviour_exceeds_the_bound` checks each of
:data:`CHANGES`). The rows are the iteration-by-iteration metrics; ``d`` (an integer) must be equal.
"""

import csv
from pathlib import Path

import pytest

from ptl_mj import rundir
from ptl_mj.learn import config as configs
from ptl_mj.learn import train
from ptl_mj.learn.verify import RELATIVE, compare

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "cross_machine"
ITERATIONS = 3  # of T = 10,000 steps: about 2 s per run


def relative_difference(rows, reference) -> float:
    """The largest relative difference over the metric columns and rows (:func:`ptl_mj.learn.verify.compare`)."""
    return max(compare(rows, reference).values())


def read_rows(path: Path, n: int) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))[:n]


def rerun(name: str, tmp_path, **changes) -> list[dict]:
    raw = configs.load(name).table()
    raw.update(iterations=ITERATIONS, seed=0)
    for key, value in changes.items():
        table, leaf = key.split("__")
        raw[table] = {**raw[table], leaf: value}
    cfg = configs.validate(raw, name=name)
    train.train(cfg, tmp_path / name, progress=False)
    return rundir.read_metrics(tmp_path / name)


@pytest.fixture(scope="module")
def reruns(tmp_path_factory):
    """The first iterations of ``qnet`` and ``ptl_noise`` seed 0 retrained by the code under test (once)."""
    out = tmp_path_factory.mktemp("reruns")
    return {name: rerun(name, out) for name in ("qnet", "ptl_noise")}


@pytest.mark.parametrize("name", ["qnet", "ptl_noise"])
def test_first_iterations_match_results_paper(name, reruns):
    """A rerun of the first iterations lies within the measured cross-build bound of the committed run."""
    committed = rundir.read_metrics(ROOT / "results" / "paper" / f"{name}-seed0")[:ITERATIONS]
    diff = relative_difference(reruns[name], committed)
    assert diff <= RELATIVE, f"{name}: relative difference {diff:.2e} from results/paper exceeds {RELATIVE:.0e}"


@pytest.mark.parametrize("name", ["qnet", "ptl_noise"])
@pytest.mark.parametrize("build", ["another-machine", "earlier-versions"])
def test_other_builds_measured_rows_pass_the_bound(name, build, reruns):
    """The measured rows of other builds (another CPU; earlier versions) agree within the bound
    with the rows this code retrains — the cross-machine case as it can be checked here, and one
    that fails when the learner's output changes."""
    other = read_rows(DATA / f"{name}-seed0-first3-{build}.csv", ITERATIONS)
    assert relative_difference(other, reruns[name]) <= RELATIVE


CHANGES = {  # a changed default or equation, each small: what the bound must catch
    "learning rate η +1 %": {"qnet__lr": 0.202},
    "γ 0.99 -> 0.991": {"qnet__gamma": 0.991},
    "initial output scale +1 %": {"qnet__init_scale": 0.101},
    "phase rule 0.9 -> 0.91": {"task__phase_rule": 0.91},
    "sensor noise amplitude +1 %": {"task__sensor_noise": [4.0, 0.002525]},
    "execution noise +1 %": {"task__execution_noise": 1.01e-4},
    "eq. 13's ceiling as a floor": {"task__staircase": "floor"},
}


@pytest.mark.parametrize("change", CHANGES)
def test_a_changed_behaviour_exceeds_the_bound(change, tmp_path):
    """Each small change of behaviour moves the first iterations by at least 1e5 × the bound."""
    reference = rerun("ptl_noise", tmp_path / "reference")
    changed = rerun("ptl_noise", tmp_path / "changed", **CHANGES[change])
    assert relative_difference(changed, reference) > 1e5 * RELATIVE, change


def _small_run(out: Path) -> Path:
    raw = configs.load("ptl_noise").table()
    raw.update(iterations=2, seed=0)
    raw["task"] = {**raw["task"], "duration": 0.02}
    train.train(configs.validate(raw, name="ptl_noise"), out, progress=False)
    return out


def test_verify_passes_a_faithful_run_and_flags_drift(tmp_path, capsys):
    """``python -m ptl_mj.verify`` exits 0 for a run the code reproduces, 1 for one whose metrics
    moved by more than the tolerance, and 2 naming the file for a directory that holds no run."""
    from ptl_mj.learn import verify

    run = _small_run(tmp_path / "run")
    assert verify.main([str(run), "--iterations", "2"]) == 0
    rows = rundir.read_metrics(run)
    rows[1]["mean_hand_error_cm"] *= 1 + 1e-7
    rundir.write_metrics(run / rundir.METRICS, rows)
    capsys.readouterr()
    assert verify.main([str(run), "--iterations", "2"]) == 1
    out = capsys.readouterr().out
    assert "mean_hand_error_cm" in out and "NO" in out and "drift:" in out
    assert verify.main([str(tmp_path / "none"), "--iterations", "2"]) == 2
    assert "none/config.toml: not found" in capsys.readouterr().err
    assert verify.main([str(run), "--iterations", str(verify.MAX_ITERATIONS + 1)]) == 2


def test_verify_provenance_records_the_reproducing_build_only_where_it_reproduces(tmp_path, capsys):
    """``--provenance`` on a folder of runs: a run that did not record its build gets a
    ``provenance.json`` naming this build once its first iterations reproduce (and the run's readers
    report it); a run that drifted gets none; a run that recorded its own build is left as it is."""
    import json

    from ptl_mj.learn import verify

    folder = tmp_path / "runs"
    faithful, drifted, recorded = (_small_run(folder / name) for name in ("a-seed0", "b-seed0", "c-seed0"))
    for run in (faithful, drifted):
        (run / rundir.PROVENANCE).unlink()
    rows = rundir.read_metrics(drifted)
    rows[0]["mean_hand_error_cm"] *= 1 + 1e-7
    rundir.write_metrics(drifted / rundir.METRICS, rows)
    own = (recorded / rundir.PROVENANCE).read_text()

    assert verify.main([str(folder), "--iterations", "2", "--provenance"]) == 1
    assert "1 of 3 runs recorded their build" in capsys.readouterr().out
    held = json.loads((faithful / rundir.PROVENANCE).read_text())
    assert held["recorded"] is False and held["reproduced_by"]["recorded"] is True
    assert held["reproduced_by"]["iterations"] == 2 and held["reproduced_by"]["largest_relative_difference"] <= verify.RELATIVE
    assert rundir.read_provenance(faithful) == held
    assert not (drifted / rundir.PROVENANCE).exists()
    assert (recorded / rundir.PROVENANCE).read_text() == own
    assert verify.main([str(tmp_path / "empty"), "--provenance"]) == 2


def test_verify_summaries_compares_medians_with_the_spread_over_seeds(tmp_path, capsys):
    """``--summaries A B``: a median that moved less than B's IQR width passes (exit 0), one that
    moved more fails (exit 1), a method of one seed is reported without a verdict, a file that is
    no summary is one error line (exit 2)."""
    import json

    from ptl_mj.learn import verify

    def summary(path, median, iqr, runs=5):
        entry = {k: {"median": median, "iqr": iqr, "min": 0, "max": 9} for k in verify.SPREAD_KEYS}
        path.write_text(json.dumps({"methods": {"ptl": {"runs": runs, **entry}}}))
        return str(path)

    a = summary(tmp_path / "a.json", 2.70, [2.6, 2.8])
    assert verify.main(["--summaries", a, summary(tmp_path / "b.json", 2.75, [2.6, 2.8])]) == 0
    assert verify.main(["--summaries", a, summary(tmp_path / "c.json", 3.0, [2.9, 3.1])]) == 1
    assert "| ptl | mean_hand_error_cm | 2.700 | 3.000 | +0.300 | [2.900, 3.100] | no |" in capsys.readouterr().out
    assert verify.main(["--summaries", a, summary(tmp_path / "d.json", 3.0, [3.0, 3.0], runs=1)]) == 0
    assert "one seed: no spread" in capsys.readouterr().out
    (tmp_path / "e.json").write_text('{"methods": 3}')
    assert verify.main(["--summaries", a, str(tmp_path / "e.json")]) == 2
    assert "e.json: no 'methods' table" in capsys.readouterr().err
