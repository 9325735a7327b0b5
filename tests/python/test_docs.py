"""The manual (docs/index.md) builds, warnings as errors, and its committed reference pages
(docs/reference/python-api.md, cpp-api.md) are what the code generates: tools/docs --check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.process
@pytest.mark.slow
def test_the_manual_builds_and_its_reference_pages_are_current():
    r = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "docs.py"), "--check"], capture_output=True, text=True, timeout=1200
    )
    assert r.returncode == 0, (r.stdout[-4000:], r.stderr[-4000:])
    html = ROOT / "build" / "docs" / "html"
    for page in ("index", "references", "reference/python-api", "reference/cpp-api", "tutorial"):
        assert (html / f"{page}.html").stat().st_size > 2000, page
    api = (html / "reference" / "python-api.html").read_text()
    assert "inverse_dynamics" in api and "densort.Client" in api  # the docstrings are there
    cpp = (html / "reference" / "cpp-api.html").read_text()
    assert "forward_dynamics" in cpp and "RT-safe" in cpp  # the headers' doc comments are there
