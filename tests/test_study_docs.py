"""The docs' results tables are generated from the committed results (``python -m ptl_mj.study
docs``): every generated span matches its source; a stale span, a missing source or a misspelt
spec is found; the statistics are the documented bootstrap, seeded. And the excitation ceiling
rule (:mod:`ptl_mj.study.ceiling`) on the paper arm and Arm26."""

from __future__ import annotations

import numpy as np
import pytest

from ptl_mj import commands, files
from ptl_mj.study import ceiling, docs


def test_every_generated_table_and_number_matches_its_source(capsys):
    """``docs --check`` on the committed pages: exit 0, nothing printed (else: run the command)."""
    code = commands.run(docs.main, ["--check"])
    out = capsys.readouterr().out
    assert code == 0, f"stale generated docs; run python -m ptl_mj.study docs:\n{out[:4000]}"
    assert docs.generated(), "no page has a generated block"


def _tree(tmp_path, pages: dict[str, str], spec: str):
    (tmp_path / "results" / "exp" / "a-seed0").mkdir(parents=True)
    for seed, value in enumerate([1.0, 2.0, 3.0]):
        run = tmp_path / "results" / "exp" / f"a-seed{seed}"
        run.mkdir(exist_ok=True)
        (run / "metrics.csv").write_text("iteration,d,mean_hand_error_cm,final_hand_error_cm\n"
                                         f"1,10,9,9\n2,5,{value},{value / 10}\n")
    (tmp_path / "results" / "tables.toml").write_text(spec)
    (tmp_path / "docs").mkdir()
    for name, text in pages.items():
        (tmp_path / name).write_text(text)


PAGE = "/".join(("docs", "p.md"))  # a page of the temporary tree
SPEC = '''
[sets.exp]
kind = "runs"
dirs = ["results/exp"]
[tables.t]
set = "exp"
label = "cell"
columns = [{measure = "mean", header = "mean"}, {measure = "d", stat = "each", header = "d"}]
rows = [{cell = "a", label = "A"}]
'''


def test_check_reports_a_stale_span_with_a_diff_and_docs_rewrites_it(tmp_path, monkeypatch, capsys):
    page = ("Text <!-- generated: exp/a/mean/median -->9.999<!-- end generated --> cm.\n\n"
            "<!-- generated: t -->\nold\n<!-- end generated -->\n")
    _tree(tmp_path, {PAGE: page, "README.md": "no markers\n"}, SPEC)
    monkeypatch.setattr(docs, "ROOT", tmp_path)
    assert commands.run(docs.main, ["--check"]) == 1
    diff = capsys.readouterr().out
    assert "-Text <!-- generated: exp/a/mean/median -->9.999" in diff and "+Text <!-- generated: exp/a/mean/median -->2.000" in diff
    assert (tmp_path / PAGE).read_text() == page  # --check writes nothing
    assert commands.run(docs.main, []) == 0
    text = (tmp_path / PAGE).read_text()
    assert "-->2.000<!--" in text and "| A | 2.000 [1.000, 3.000] | 5, 5, 5 |" in text
    assert "`results/exp/<cell>-seed<s>/metrics.csv`, the last row" in text
    assert commands.run(docs.main, ["--check"]) == 0


@pytest.mark.parametrize("page, spec, says", [
    ("<!-- generated: nope -->\n<!-- end generated -->\n", SPEC, "no table 'nope'"),
    ("<!-- generated: exp/b/mean -->1<!-- end generated -->", SPEC, "no cell 'b'"),
    ("<!-- generated: t -->\n", SPEC, "without its '<!-- end generated -->'"),
    ("<!-- generated: t -->\n<!-- end generated -->\n", SPEC.replace('label = "cell"', 'lable = "cell"'),
     "unknown key 'lable'"),
    ("<!-- generated: t -->\n<!-- end generated -->\n", SPEC.replace('"results/exp"', '"results/gone"'),
     "results directory not found: results/gone"),
])
def test_bad_input_is_one_error_line_and_nothing_is_written(tmp_path, monkeypatch, capsys, page, spec, says):
    _tree(tmp_path, {PAGE: page}, spec)
    monkeypatch.setattr(docs, "ROOT", tmp_path)
    assert commands.run(docs.main, []) == commands.BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and says in err, err
    assert (tmp_path / PAGE).read_text() == page


def test_a_json_value_path_reads_keys_list_items_and_text(tmp_path, monkeypatch):
    """``SET/KEY.KEY...[:DIGITS]``: a number rounded to DIGITS (3 by default), a KEY that is a number
    indexes a list (a dict's keys that are numbers stay keys), a key holding dots (a search's
    parameter) is matched whole, text as it is; a missing key or an index past the list's end is one
    error naming the file."""
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "b.json").write_text(
        '{"date": "2026-12-24T03:52:58+00:00", "load_average": {"before": [3.5996, 3.3, 2.3]},'
        ' "result": {"ratio": 1.5483, "n": {"64": {"x": 0.25}}},'
        ' "best": {"params": {"qnet.lr": 0.0760363, "qnet.hidden": [64, 32], "qnet": {"lr": 9.0}}}}')
    (tmp_path / "results" / "tables.toml").write_text('[sets.b]\nkind = "json"\nfile = "results/b.json"\n')
    monkeypatch.setattr(docs, "ROOT", tmp_path)
    sources = docs.Sources(docs.load_spec(tmp_path / "results" / "tables.toml"))
    assert docs.value(sources, "b/result.ratio") == "1.548"
    assert docs.value(sources, "b/result.ratio:2") == "1.55"
    assert docs.value(sources, "b/load_average.before.0:1") == "3.6"
    assert docs.value(sources, "b/result.n.64.x:2") == "0.25"
    assert docs.value(sources, "b/date") == "2026-12-24T03:52:58+00:00"
    assert docs.value(sources, "b/best.params.qnet.lr") == "0.076"  # the whole key before the nested one
    assert docs.value(sources, "b/best.params.qnet.hidden.1:0") == "32"
    for path in ("b/load_average.before.3", "b/result.nope", "b/best.params.qnet.gamma"):
        with pytest.raises(files.InputError, match="results/b.json: no"):
            docs.value(sources, path)


def test_the_interval_is_the_seeded_percentile_bootstrap_of_the_median():
    from scipy import stats

    x = np.array([2.728, 2.729, 2.693, 2.716, 2.711])
    expected = stats.bootstrap((x,), np.median, n_resamples=docs.RESAMPLES, method="percentile",
                               rng=np.random.default_rng(docs.SEED)).confidence_interval
    assert docs.interval(x) == (expected.low, expected.high) == docs.interval(x)  # deterministic
    assert docs.interval([3.0]) == (3.0, 3.0)


def test_verdicts_read_the_interval_of_the_difference():
    lower, higher = [1.0, 1.1, 1.2, 1.05, 1.15], [2.0, 2.1, 2.2, 2.05, 2.15]
    d, lo, hi = docs.difference(lower, higher)
    assert d == pytest.approx(-1.0) and hi < 0 and docs.verdict(lo, hi) == "helps"
    assert docs.verdict(*docs.difference(higher, lower)[1:]) == "hurts"
    assert docs.verdict(*docs.difference(lower, [1.1, 1.0, 1.2, 1.15, 1.05])[1:]) == "no difference resolved"


@pytest.fixture(scope="module")
def requirements():
    from ptl_mj import suite

    out = {}
    for model, domain in (("arm", "ptl_arm"), ("arm26", "arm26")):
        for task in ("reach_stable", "reach_unstable"):
            env = suite.load(domain, task)
            try:
                out[model, task] = ceiling.holding_requirement(env.physics, env.task.start, env.task.goal, samples=5)
            finally:
                env.physics.free()
    return out


def test_the_paper_arms_ceiling_holds_its_reaches_and_not_arm26s(requirements):
    """u_max = 0.6 (the paper arm's default) holds the paper arm's tasks; Arm26's goal needs BIClong
    above it (0.61, docs/arm26_tasks.md), its unstable start more (0.74)."""
    for task in ("reach_stable", "reach_unstable"):
        assert ceiling.check(0.6, requirements["arm", task]) is None
    stable, unstable = requirements["arm26", "reach_stable"], requirements["arm26", "reach_unstable"]
    assert stable.muscle == "BIClong" and stable.activation == pytest.approx(0.61, abs=0.005)
    assert stable.fraction == 1.0  # at the goal
    assert unstable.activation == pytest.approx(0.74, abs=0.005) and unstable.fraction == 0.0
    assert "BIClong" in ceiling.check(0.6, stable)


def test_every_rule_gives_a_ceiling_that_holds_the_task(requirements):
    for req in requirements.values():
        for rule in ceiling.RULES:
            c = ceiling.excitation_ceiling(req, rule)
            assert ceiling.check(c.u_max, req) is None and c.u_max <= 1.0
    assert ceiling.excitation_ceiling(requirements["arm26", "reach_stable"], "full").u_max == 1.0
    assert ceiling.excitation_ceiling(requirements["arm", "reach_stable"], "holding", 0.2).u_max == pytest.approx(
        requirements["arm", "reach_stable"].activation + 0.2, abs=1e-3)
    with pytest.raises(files.InputError, match="rule"):
        ceiling.excitation_ceiling(requirements["arm", "reach_stable"], "half")
