"""Users have no issue tracker: the package, its tests and benchmarks, and what they print
cite the dissertation and docs/ pages, never a tracker's issue numbers."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PATTERN = re.compile(r"issue ?#?[0-9]+", re.I)
# generated from the bindings' docstrings (tools/stubs): cleaned where the C++ says it
EXEMPT = {"python/densort/_core.pyi"}


def tracker_refs(paths):
    for p in paths:
        for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if PATTERN.search(line):
                yield f"{p.relative_to(ROOT)}:{n}: {line.strip()}"


def test_no_issue_numbers_in_the_package_tests_or_benchmarks():
    paths = [
        p
        for p in [
            *(ROOT / "python/densort").rglob("*.py"),
            *(ROOT / "tests/python").glob("*.py"),
            *(ROOT / "bench").glob("*.py"),
        ]
        if str(p.relative_to(ROOT)) not in EXEMPT and p.name != Path(__file__).name
    ]
    assert len(paths) > 100
    found = list(tracker_refs(paths))
    assert not found, "\n".join(found)


def test_the_scan_sees_an_issue_number(tmp_path):
    p = ROOT / "build" / "tracker_probe.py"
    p.parent.mkdir(exist_ok=True)
    p.write_text('"""Fixed in Issue #12."""\nx = 1  # see issue 7\ny = "tissue 3"\n')
    try:
        assert len(list(tracker_refs([p]))) == 3  # "tissue 3" too: the check errs on the side of asking
    finally:
        p.unlink()
