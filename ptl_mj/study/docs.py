"""``python -m ptl_mj.study docs [--check]``: the results tables and numbers of the README and
``docs/*.md``, generated from the committed results.

A page holds generated text between two markers. A block (a table)::

    <!-- generated: paper -->
    | method | ... |
    <!-- end generated -->

names a table of :data:`SPEC` (``results/tables.toml``); an inline value,
``<!-- generated: paper/ptl_noise/mean -->2.716<!-- end generated -->``, names one number by its
*value path* (below). ``docs`` rewrites every marked span from its source; ``docs --check``
rewrites nothing and exits 1 with a unified diff when a span differs from what its source gives
(0 when none does). A marker naming no table, a set or cell not found, a spec key misspelt: one
``error:`` line, exit 2, nothing written.

The spec's ``[sets.NAME]`` say where the numbers are (a new result set is a new entry, not code):

- ``kind = "runs"``, ``dirs = [...]``: learner runs ``<dir>/<cell>-seed<s>/metrics.csv``; a seed's
  record is the last row (the last iteration). A run name found in an earlier dir is not read again.
- ``kind = "evaluations"``, ``dirs = [...]``: baseline runs (``python -m ptl_mj.baselines``); a seed's
  record is its ``evaluation.json``, with ``d1_<key>`` from ``evaluation_d1.json`` and
  ``train_last_mean_hand_error_cm``, the mean of the last :data:`LAST_EPISODES` rows of
  ``metrics.csv``. A run with a ``metrics.csv`` and no ``evaluation.json`` is a failed seed.
- ``kind = "json"``, ``file = "..."``: any JSON record (CMC, the OpenSim validation, benchmarks).

A value path is ``SET/CELL/MEASURE[/STAT][:DIGITS]`` for runs and evaluations (MEASURE a key of the
record or an alias of :data:`MEASURES`), ``SET/KEY.KEY...[:DIGITS]`` for a JSON set (a KEY
that is a number indexes a list: ``bench_step/load_average.before.0``; a key that holds dots
itself, as a search's ``qnet.lr``, is matched whole: ``search_study_qnet/search.best.params.qnet.lr``).
STAT is one of :data:`STATS`; ``ci`` (the default) is the median over seeds with its bootstrap
95 % interval.

Statistics (:func:`interval`, :func:`difference`): ``scipy.stats.bootstrap``, the percentile
method, :data:`RESAMPLES` resamples from ``numpy.random.default_rng(SEED)`` anew for every
interval, so the same files give the same text bit for bit. A ``kind = "differences"`` table reads
the difference of two cells' medians (A − B, seeds resampled independently in each) and says
"helps" only when its interval lies below 0 (A's error lower), "hurts" only when above 0, and
"no difference resolved" when it contains 0.
"""

from __future__ import annotations

import argparse
import difflib
import functools
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ptl_mj import files, rundir

ROOT = Path(__file__).resolve().parents[2]
SPEC = "results/tables.toml"
PAGES = ("README.md", "docs/*.md")
# a marker quoted in code (`<!-- generated: NAME -->`) is text, not a marker
MARKER = re.compile(r"(?<!`)<!-- generated: (?P<name>[^>]*?) -->(?P<body>.*?)(?<!`)<!-- end generated -->", re.S)
OPEN = re.compile(r"(?<!`)<!-- generated: ")
SEED, RESAMPLES, LEVEL = 0, 9999, 0.95
LAST_EPISODES = 10  # the baselines' "last training episodes" (python -m ptl_mj.baselines.summary)
MEASURES = {  # alias -> (record key, digits)
    "mean": ("mean_hand_error_cm", 3), "final": ("final_hand_error_cm", 3), "d": ("d", 0),
    "joint": ("mean_joint_error_rad", 4), "d1": ("d1_mean_hand_error_cm", 3),
    "d1_final": ("d1_final_hand_error_cm", 3), "train": ("train_last_mean_hand_error_cm", 3),
    "samples": ("samples", 0), "wall": ("train_wall_s", 1), "excitation": ("mean_excitation", 3),
}
MEASURE_NAMES = {"mean": "mean hand error (cm)", "final": "final-posture error (cm)"}
STATS = ("ci", "median", "min", "max", "range", "each", "n", "failed", "mean", "seed<S>")
SET_KINDS = ("runs", "evaluations", "json")
SET_KEYS = {"kind", "dirs", "file", "seeds", "iteration"}
TABLE_KEYS = {"kind", "set", "label", "columns", "rows", "bold", "measures", "note"}
COLUMN_KEYS = {"measure", "stat", "header", "digits", "divide", "set"}
ROW_KEYS = {"label", "cell", "set", "text", "a", "b"}


# --------------------------------------------------------------------------- statistics
def interval(values) -> tuple[float, float]:
    """The bootstrap 95 % interval of the median of ``values`` (percentile method, seeded)."""
    from scipy import stats

    v = np.asarray(values, float)
    if len(v) < 2 or np.ptp(v) == 0:
        return float(np.median(v)), float(np.median(v))
    res = stats.bootstrap((v,), np.median, n_resamples=RESAMPLES, confidence_level=LEVEL,
                          method="percentile", rng=np.random.default_rng(SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def difference(a, b) -> tuple[float, float, float]:
    """median(a) − median(b) and its bootstrap 95 % interval (each sample resampled on its own)."""
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(np.median(a) - np.median(b))
    if len(a) < 2 or len(b) < 2:
        return d, float("nan"), float("nan")
    res = stats.bootstrap((a, b), lambda x, y, axis: np.median(x, axis=axis) - np.median(y, axis=axis),
                          n_resamples=RESAMPLES, confidence_level=LEVEL, method="percentile",
                          rng=np.random.default_rng(SEED))
    return d, float(res.confidence_interval.low), float(res.confidence_interval.high)


def verdict(low: float, high: float) -> str:
    """What an interval of (treatment − reference) error says: lower error helps."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "too few seeds"
    return "helps" if high < 0 else "hurts" if low > 0 else "no difference resolved"


# --------------------------------------------------------------------------- sources
@dataclass(frozen=True)
class Cell:
    """One cell's seeds: their records in seed order (None: a seed that failed) and where they are."""
    name: str
    runs: tuple[Path, ...]
    records: tuple[dict | None, ...]

    def values(self, key: str) -> list[float | None]:
        out = []
        for run, rec in zip(self.runs, self.records):
            if rec is not None and key not in rec:
                raise files.InputError(f"{run}: no {key!r} in its record")
            out.append(None if rec is None else float(rec[key]))
        return out


def _seed(run: Path) -> int:
    return int(run.name.rsplit("-seed", 1)[1])


def _runs(dirs) -> dict[str, list[Path]]:
    """Cell -> its run directories (``<cell>-seed<s>`` holding a ``metrics.csv``), seed order."""
    out: dict[str, list[Path]] = {}
    seen = set()
    for directory in dirs:
        path = ROOT / directory
        if not path.is_dir():
            raise files.InputError(f"{SPEC}: results directory not found: {directory}")
        for run in path.iterdir():
            stem, _, seed = run.name.rpartition("-seed")
            if stem and seed.isdigit() and (run / rundir.METRICS).is_file() and run.name not in seen:
                seen.add(run.name)
                out.setdefault(stem, []).append(run)
    return {k: sorted(v, key=_seed) for k, v in out.items()}


def _row_at(run: Path, iteration: int | None = None) -> dict:
    """The run's last row of ``metrics.csv``, or the row of ``iteration`` (only that row is parsed)."""
    path = run / rundir.METRICS
    lines = files.read_text(path).splitlines()
    header = lines[0].split(",") if lines else []
    if "iteration" not in header:
        raise files.InputError(f"{path}: no header with an iteration column")
    rows = [line for line in lines[1:] if line.strip()]
    if iteration is not None:
        column = header.index("iteration")
        rows = [line for line in rows if line.split(",")[column].strip() == str(iteration)]
    if not rows:
        raise files.InputError(f"{path}: no iteration {iteration or ''} recorded")
    values = rows[-1].split(",")
    try:
        if len(values) != len(header):
            raise ValueError
        return dict(zip(header, map(float, values)))
    except ValueError:
        raise files.InputError(f"{path}: its row {rows[-1]!r} is not {len(header)} numbers") from None


def _evaluation(run: Path) -> dict | None:
    if not (run / "evaluation.json").is_file():
        return None
    rec = dict(files.read_json(run / "evaluation.json"))
    if (run / "evaluation_d1.json").is_file():
        rec |= {f"d1_{k}": v for k, v in files.read_json(run / "evaluation_d1.json").items()}
    elif rec.get("d") == 1:  # evaluated on the precise trajectory already
        rec |= {f"d1_{k}": v for k, v in rec.items()}
    rows = rundir.read_metrics(run)[-LAST_EPISODES:]
    if rows:
        rec["train_last_mean_hand_error_cm"] = float(np.mean([r["mean_hand_error_cm"] for r in rows]))
    return rec


class Sources:
    """The spec's sets, each read once, on first use."""

    def __init__(self, spec: dict):
        self.sets = spec.get("sets", {})
        self._cells: dict[tuple[str, str], Cell] = {}
        self.used: dict[str, None] = {}  # the sets read since the last reset, in order

    def _set(self, name: str) -> dict:
        if name not in self.sets:
            raise files.InputError(f"{SPEC}: no set {name!r} (sets: {', '.join(self.sets)})")
        entry = self.sets[name]
        _check_keys(f"sets.{name}", entry, SET_KEYS)
        if entry.get("kind") not in SET_KINDS:
            raise files.InputError(f"{SPEC}: sets.{name}.kind must be one of {', '.join(SET_KINDS)}")
        return entry

    @functools.cache
    def _index(self, name: str) -> dict[str, list[Path]]:
        return _runs(self._set(name).get("dirs", ()))

    def cell(self, set_name: str, cell: str) -> Cell:
        self.used[set_name] = None
        key = (set_name, cell)
        if key not in self._cells:
            entry, runs = self._set(set_name), self._index(set_name).get(cell)
            if not runs:
                raise files.InputError(f"{SPEC}: set {set_name!r} has no cell {cell!r} "
                                       f"(in {', '.join(entry.get('dirs', ()))})")
            seeds = entry.get("seeds")
            if seeds is not None:
                runs = [r for r in runs if _seed(r) in seeds]
            if entry["kind"] == "runs":
                records = tuple(_row_at(r, entry.get("iteration")) for r in runs)
            else:
                records = tuple(_evaluation(r) for r in runs)
            self._cells[key] = Cell(cell, tuple(runs), records)
        return self._cells[key]

    def record(self, set_name: str) -> dict:
        self.used[set_name] = None
        return self._record(set_name)

    @functools.cache
    def _record(self, set_name: str) -> dict:
        entry = self._set(set_name)
        if entry["kind"] != "json":
            raise files.InputError(f"{SPEC}: set {set_name!r} is not a JSON record")
        return files.read_json(ROOT / entry["file"])

    def kind(self, set_name: str) -> str:
        return self._set(set_name)["kind"]

    def describe(self, set_name: str) -> str:
        entry = self._set(set_name)
        if entry["kind"] == "json":
            return f"`{entry['file']}`"
        row = f"the row of iteration {entry['iteration']}" if entry.get("iteration") else "the last row"
        what = f"metrics.csv`, {row}" if entry["kind"] == "runs" else "evaluation.json`"
        if len(entry["dirs"]) == 1:
            return f"`{entry['dirs'][0]}/<cell>-seed<s>/{what}"
        return f"`<cell>-seed<s>/{what}, in the dirs of set `{set_name}` (`{SPEC}`)"


# --------------------------------------------------------------------------- values
def _measure(name: str) -> tuple[str, int]:
    return MEASURES.get(name, (name, 3))


def _fmt(x: float, digits: int) -> str:
    return f"{x:.{digits}f}"


def render_stat(cell: Cell, measure: str, stat: str = "ci", digits: int | None = None, divide: float = 1) -> str:
    """One statistic of a cell's measure over its seeds, as text."""
    key, default = _measure(measure)
    digits = default if digits is None else digits
    raw = cell.values(key)
    done = [v / divide for v in raw if v is not None]
    failed = len(raw) - len(done)
    if stat == "n":
        return str(len(done))
    if stat == "failed":
        return str(failed)
    if re.fullmatch(r"seed\d+", stat):  # one seed's value
        seeds = [_seed(r) for r in cell.runs]
        if int(stat[4:]) not in seeds:
            raise files.InputError(f"{SPEC}: cell {cell.name!r} has no {stat}")
        v = raw[seeds.index(int(stat[4:]))]
        return "failed" if v is None else _fmt(v / divide, digits)
    if stat == "each":
        return ", ".join("failed" if v is None else _fmt(v / divide, digits) for v in raw)
    if not done:
        return "failed"
    if stat in ("median", "min", "max", "mean"):
        return _fmt(float(getattr(np, stat)(done)), digits)
    if stat == "range":
        lo, hi = min(done), max(done)
        return _fmt(lo, digits) if _fmt(lo, digits) == _fmt(hi, digits) else f"{_fmt(lo, digits)}–{_fmt(hi, digits)}"
    if stat != "ci":
        raise files.InputError(f"{SPEC}: unknown statistic {stat!r} (one of {', '.join(STATS)})")
    text = _fmt(float(np.median(done)), digits)
    if len(done) > 1:
        lo, hi = interval(done)
        text += f" [{_fmt(lo, digits)}, {_fmt(hi, digits)}]"
    return text + (f" ({failed} failed)" if failed else "")


def value(sources: Sources, path: str) -> str:
    """The text of a value path (module docstring)."""
    path, _, digits = path.partition(":")
    try:
        ndigits = int(digits) if digits else None
    except ValueError:
        raise files.InputError(f"value {path}:{digits}: digits must be an integer") from None
    set_name, _, rest = path.partition("/")
    if sources.kind(set_name) == "json":
        node, parts = sources.record(set_name), rest.split(".")
        while parts:
            if isinstance(node, list) and parts[0].isdigit() and int(parts[0]) < len(node):
                node = node[int(parts.pop(0))]  # a list's item by its index
                continue
            # a key that itself holds dots (a search's "qnet.lr"): the longest one the record has
            n = next((n for n in range(len(parts), 0, -1)
                      if isinstance(node, dict) and ".".join(parts[:n]) in node), 0)
            if not n:
                raise files.InputError(f"{sources.sets[set_name]['file']}: no {rest!r} (value {path})")
            node, parts = node[".".join(parts[:n])], parts[n:]
        if isinstance(node, bool) or not isinstance(node, (int, float)):
            return str(node)
        return _fmt(float(node), 3 if ndigits is None else ndigits)
    parts = rest.split("/")
    if len(parts) not in (2, 3):
        raise files.InputError(f"value {path}: not SET/CELL/MEASURE[/STAT]")
    return render_stat(sources.cell(set_name, parts[0]), parts[1], parts[2] if len(parts) == 3 else "ci", ndigits)


_TEMPLATE = re.compile(r"\{([^{}]+)\}")


def fill(sources: Sources, text: str) -> str:
    """``text`` with each ``{value path}`` replaced by its value."""
    return _TEMPLATE.sub(lambda m: value(sources, m.group(1)), text)


# --------------------------------------------------------------------------- tables
def _check_keys(where: str, entry: dict, allowed: set) -> None:
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise files.InputError(f"{SPEC}: {where}: unknown key {unknown[0]!r} (keys: {', '.join(sorted(allowed))})")


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _described(sources: Sources) -> str:
    """The files the sets a table read come from, each once, in the order first read."""
    return "; ".join(dict.fromkeys(sources.describe(s) for s in sources.used))


def _cells_table(sources: Sources, name: str, spec: dict) -> list[str]:
    columns = spec.get("columns", [])
    for i, column in enumerate(columns):
        _check_keys(f"tables.{name}.columns[{i}]", column, COLUMN_KEYS)
    lines = [_row([spec.get("label", "")] + [c.get("header", c.get("measure", "")) for c in columns]),
             _row(["---"] * (len(columns) + 1))]
    body = []
    for i, row in enumerate(spec.get("rows", [])):
        _check_keys(f"tables.{name}.rows[{i}]", row, ROW_KEYS)
        if "text" in row:
            cells = [fill(sources, t) for t in row["text"]]
            cells += [""] * (len(columns) - len(cells))
            body.append((row.get("label", ""), cells, None))
            continue
        if "cell" not in row:
            raise files.InputError(f"{SPEC}: tables.{name}.rows[{i}]: needs cell or text")
        cells, medians = [], []
        for column in columns:
            set_name = row.get("set", column.get("set", spec.get("set")))
            cell = sources.cell(set_name, row["cell"])
            stat = column.get("stat", "ci")
            cells.append(render_stat(cell, column["measure"], stat, column.get("digits"), column.get("divide", 1)))
            done = [v for v in cell.values(_measure(column["measure"])[0]) if v is not None]
            medians.append(float(np.median(done)) if done and stat in ("ci", "median") else None)
        body.append((row.get("label", f"`{row['cell']}`"), cells, medians))
    if spec.get("bold") == "min":  # the lowest median of each column in bold
        for j in range(len(columns)):
            found = [(m[j], k) for k, (_, _, m) in enumerate(body) if m is not None and m[j] is not None]
            if len(found) > 1:
                k = min(found)[1]
                body[k][1][j] = f"**{body[k][1][j]}**"
    lines += [_row([label, *cells]) for label, cells, _ in body]
    note = spec.get("note", "median [bootstrap 95 % interval of the median] over seeds")
    lines += ["", f"*{note}; from {_described(sources)}.*"]
    return lines


def _differences_table(sources: Sources, name: str, spec: dict) -> list[str]:
    measures = spec.get("measures", ["mean", "final"])
    header = [spec.get("label", "comparison (A against B)")]
    for m in measures:
        header += [f"A − B: {MEASURE_NAMES.get(m, m)}", "verdict"]
    lines = [_row(header), _row(["---"] * len(header))]
    for i, row in enumerate(spec.get("rows", [])):
        _check_keys(f"tables.{name}.rows[{i}]", row, ROW_KEYS)
        try:
            (sa, ca), (sb, cb) = (row[k].split("/") for k in ("a", "b"))
        except (KeyError, ValueError):
            raise files.InputError(f"{SPEC}: tables.{name}.rows[{i}]: needs a and b as SET/CELL") from None
        a, b = sources.cell(sa, ca), sources.cell(sb, cb)
        cells = []
        for m in measures:
            key, digits = _measure(m)
            va = [v for v in a.values(key) if v is not None]
            vb = [v for v in b.values(key) if v is not None]
            d, lo, hi = difference(va, vb)
            ci = f" [{lo:+.{digits}f}, {hi:+.{digits}f}]" if np.isfinite(lo) else ""
            cells += [f"{d:+.{digits}f}{ci}", verdict(lo, hi)]
        lines.append(_row([row.get("label", f"`{ca}` against `{cb}`"), *cells]))
    lines += ["", "*A − B: the difference of the medians over seeds [bootstrap 95 % interval, the seeds of A "
              "and B resampled independently]; \"helps\": the interval below 0 (A's error lower), \"hurts\": above "
              f"0; from {_described(sources)}.*"]
    return lines


def table(sources: Sources, spec: dict, name: str) -> str:
    """The markdown of table ``name`` (without its markers)."""
    tables = spec.get("tables", {})
    if name not in tables:
        raise files.InputError(f"{SPEC}: no table {name!r}")
    entry = tables[name]
    _check_keys(f"tables.{name}", entry, TABLE_KEYS)
    kind = entry.get("kind", "cells")
    sources.used = {}
    if kind == "cells":
        lines = _cells_table(sources, name, entry)
    elif kind == "differences":
        lines = _differences_table(sources, name, entry)
    else:
        raise files.InputError(f"{SPEC}: tables.{name}.kind must be cells or differences")
    return "\n".join(lines) + "\n"


def regenerate(text: str, where: str, sources: Sources, spec: dict) -> str:
    """``text`` with every marked span rewritten from its source."""
    if len(OPEN.findall(text)) != len(MARKER.findall(text)):
        raise files.InputError(f"{where}: a '<!-- generated: NAME -->' marker without its '<!-- end generated -->'")

    def one(match):
        name = match.group("name").strip()
        body = fill(sources, "{" + name + "}") if "/" in name else "\n" + table(sources, spec, name)
        return f"<!-- generated: {name} -->{body}<!-- end generated -->"

    return MARKER.sub(one, text)


def pages(root: Path | None = None) -> list[Path]:
    root = root or ROOT
    return sorted({p for pattern in PAGES for p in root.glob(pattern)})


def load_spec(path: Path) -> dict:
    spec = files.read_toml(path)
    unknown = sorted(set(spec) - {"sets", "tables"})
    if unknown:
        raise files.InputError(f"{path}: unknown key {unknown[0]!r} (keys: sets, tables)")
    return spec


def generated(root: Path | None = None) -> dict[Path, tuple[str, str]]:
    """Every page with markers: (its text now, its text regenerated)."""
    root = root or ROOT
    spec = load_spec(root / SPEC)
    sources = Sources(spec)
    out = {}
    for page in pages(root):
        text = files.read_text(page)
        if OPEN.search(text):
            out[page] = (text, regenerate(text, str(page.relative_to(root)), sources, spec))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.study docs", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 with a diff if a page is stale")
    args = parser.parse_args(argv)
    results = generated()  # everything is read and computed before the first write
    stale = {page: pair for page, pair in results.items() if pair[0] != pair[1]}
    if args.check:
        for page, (old, new) in stale.items():
            name = str(page.relative_to(ROOT))
            sys.stdout.writelines(difflib.unified_diff(old.splitlines(True), new.splitlines(True),
                                                       f"{name} (committed)", f"{name} (from its sources)"))
        return 1 if stale else 0
    for page, (_, new) in stale.items():
        files.atomic_write(page, new)
        print(f"wrote {page.relative_to(ROOT)}")
    return 0
