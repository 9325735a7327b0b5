"""Sphinx configuration of densort's HTML manual (tools/docs): MyST over the Markdown pages as
they stand. The page order is docs/index.md's: every page it links becomes the manual's table of
contents (added at build time, so that index.md reads on GitHub as it does in the manual)."""

from __future__ import annotations

import re
from pathlib import Path

project = "densort"
author = "densort"
extensions = ["myst_parser"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build/**"]
myst_heading_anchors = 3  # GitHub's anchors for "page.md#a-heading" links
html_theme = "alabaster"
html_title = "densort"
# links into the repository (../python/..., ../cpp/...) point at files, not pages
myst_url_schemes = ["http", "https", "mailto"]
suppress_warnings = ["myst.header"]  # pages open with a title and may skip a heading level

_HERE = Path(__file__).resolve().parent
_LINK = re.compile(r"\]\(([a-z0-9_/-]+)\.md(?:#[^)]*)?\)")


def _pages() -> list[str]:
    """The pages index.md links, in its order, once each; then the result tables in subfolders
    (experiments/thesis/metrics.md, ...), which the pages link."""
    seen: list[str] = []
    text = (_HERE / "index.md").read_text()
    for name in _LINK.findall(text[text.index("\n## ") :]):  # the sections' links, not the intro's
        if name not in seen and (_HERE / f"{name}.md").exists():
            seen.append(name)
    for sub in sorted(_HERE.glob("*/**/*.md")):
        name = sub.relative_to(_HERE).with_suffix("").as_posix()
        if name not in seen and not name.startswith("reference/"):
            seen.append(name)
    return seen


def _add_toctree(app, docname, source):
    if docname == "index":
        source[0] += "\n\n```{toctree}\n:hidden:\n\n" + "\n".join(_pages()) + "\n```\n"


def setup(app):
    app.connect("source-read", _add_toctree)
