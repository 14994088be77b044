"""The documentation site: it builds with ``mkdocs build --strict`` (a broken link or anchor, a page
left out of the nav, a docstring the API reference cannot read all fail), and the environment's
keyword table is the one generated from the task factories."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _env_table():
    spec = importlib.util.spec_from_file_location("env_table", ROOT / "scripts" / "env_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_keyword_table_is_generated():
    """docs/environment.md's table equals what the task factories' signatures give."""
    env_table = _env_table()
    page = env_table.PAGE.read_text(encoding="utf-8")
    assert env_table.replaced(page) == page, "docs/environment.md is stale: run python scripts/env_table.py"


def test_keyword_table_covers_every_domain_and_keyword():
    """Every keyword of every exposed domain's task factories has a row, with its default."""
    import inspect

    from ptl_mj import suite

    env_table = _env_table()
    rows = {row[0].strip("`"): row for row in env_table.rows()}
    for domain in [*suite.TASKS_BY_DOMAIN, "model.xml"]:
        for factory in suite.task_module(domain).SUITE.values():
            for key, param in inspect.signature(factory).parameters.items():
                assert key in rows, f"{domain}: keyword {key!r} missing from the table"
                assert f"`{param.default!r}`" in rows[key][3] or f'`"{param.default}"`' in rows[key][3]


def test_keyword_table_check_command(tmp_path):
    """``--check`` exits 0 on the committed page; bad arguments are one error line, exit 2."""
    script = str(ROOT / "scripts" / "env_table.py")
    ok = subprocess.run([sys.executable, script, "--check"], capture_output=True, text=True, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([sys.executable, script, "--nope"], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.startswith("error: ") and bad.stderr.count("\n") == 1


@pytest.mark.slow  # builds the whole site
def test_site_builds_strict(tmp_path):
    """``mkdocs build --strict``: every page in the nav, every link and anchor resolves, every
    docstring of the API reference renders."""
    pytest.importorskip("mkdocs", reason="the docs extra is not installed (pip install 'ptl-mj[docs]')")
    pytest.importorskip("mkdocstrings_handlers.python", reason="the docs extra is not installed")
    pytest.importorskip("material", reason="the docs extra is not installed")
    mkdocs = [sys.executable, "-m", "mkdocs"]
    out = subprocess.run([*mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stdout + out.stderr
    for page in ("index.html", "method/index.html", "environment/index.html", "api/suite/index.html"):
        assert (tmp_path / "site" / page).is_file(), page
    api = (tmp_path / "site" / "api" / "suite" / "index.html").read_text(encoding="utf-8")
    assert 'id="ptl_mj.suite.ptl_arm.reach_stable"' in api  # the reference is generated from the code


def test_no_page_outside_the_nav():
    """Every Markdown page under docs/ is in mkdocs.yml's nav (also a --strict failure; checked here
    without the docs extra)."""
    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    nav = text[text.index("\nnav:"):]
    pages = sorted(p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md"))
    missing = [p for p in pages if f": {p}" not in nav]
    assert not missing, f"pages missing from mkdocs.yml's nav: {missing}"



def _anchors(page: Path) -> set[str]:
    """The anchors of a Markdown page as the site builds them: explicit ``{#id}`` attributes, and
    headings slugified as Python-Markdown's toc extension does."""
    import re
    import unicodedata

    out = set()
    for line in page.read_text(encoding="utf-8").splitlines():
        heading = re.match(r"^#{1,6}\s+(.*?)\s*$", line)
        if not heading:
            continue
        text = heading.group(1)
        explicit = re.search(r"\{#([\w-]+)\}\s*$", text)
        if explicit:
            out.add(explicit.group(1))
            continue
        slug = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
        slug = re.sub(r"[^\w\s-]", "", slug).strip().lower()
        out.add(re.sub(r"[-\s]+", "-", slug))
    return out


def test_references_to_the_docs_resolve():
    """Every ``docs/<page>.md#<anchor>`` named in the code, the tests, the configs or the README names a
    page and an anchor that exist (the pages' own links are checked by the strict build)."""
    import re

    pattern = re.compile(r"docs/([\w/.-]+?\.md)(?:#([\w-]+))?")
    sources = [ROOT / "README.md", *ROOT.glob("train/**/*.toml"), *ROOT.glob("ptl_mj/**/*.py"),
               *ROOT.glob("tests/*.py"), *ROOT.glob("scripts/*")]
    broken = []
    for source in sources:
        if not source.is_file():
            continue
        for n, line in enumerate(source.read_text(encoding="utf-8").splitlines(), 1):
            for page, anchor in pattern.findall(line):
                where = f"{source.relative_to(ROOT)}:{n}: docs/{page}" + (f"#{anchor}" if anchor else "")
                target = ROOT / "docs" / page
                if not target.is_file():
                    broken.append(f"{where} (no such page)")
                elif anchor and anchor not in _anchors(target):
                    broken.append(f"{where} (no such anchor)")
    assert not broken, "\n".join(broken)


def test_every_bundled_config_is_listed():
    """docs/training.md names every top-level config of train/ (``study/*`` and ``variants/*`` by their folders)."""
    page = (ROOT / "docs" / "training.md").read_text(encoding="utf-8")
    missing = [p.stem for p in sorted((ROOT / "train").glob("*.toml")) if f"`{p.stem}`" not in page]
    assert not missing, f"docs/training.md does not list the configs {missing}"
