"""MkDocs hooks (``mkdocs.yml``'s ``hooks:``): pictures the pages show from outside ``docs/``.

The pages link the committed figures where they lie in the repository (``../results/paper/figures/
fig6_error.png`` from ``docs/results.md``), so that they also show on a plain Markdown view of the
repository. The site holds only ``docs/``; this hook adds every such linked file (not a page) to the
site under its repository path and points the page's link at it. A link to a file that does not
exist stays as it is, and ``--strict`` reports it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

_LINK = re.compile(r"(\]\()((?:\.\./)+[^)\s#]+)")


def _outside(config, page_uri: str, target: str) -> str | None:
    """The repository path of ``target`` (a link from the page ``page_uri``) when it climbs out of
    ``docs/`` to an existing file that is not Markdown; else None."""
    docs = Path(config["docs_dir"]).resolve()
    root = Path(config["config_file_path"]).resolve().parent
    resolved = (docs / posixpath.dirname(page_uri) / target).resolve()
    if docs in resolved.parents or resolved.suffix == ".md" or not resolved.is_file():
        return None
    try:
        return resolved.relative_to(root).as_posix()
    except ValueError:
        return None


def on_files(files, config):
    for page in [f for f in files if f.src_uri.endswith(".md")]:
        text = Path(page.abs_src_path).read_text(encoding="utf-8")
        for _, target in _LINK.findall(text):
            path = _outside(config, page.src_uri, target)
            if path and files.get_file_from_path(path) is None:
                files.append(File.generated(config, path, abs_src_path=str(Path(config["config_file_path"]).parent / path)))
    return files


def on_page_markdown(markdown, page, config, files):
    def link(match):
        path = _outside(config, page.file.src_uri, match.group(2))
        if path is None:
            return match.group(0)
        return match.group(1) + posixpath.relpath(path, posixpath.dirname(page.file.src_uri) or ".")

    return _LINK.sub(link, markdown)
