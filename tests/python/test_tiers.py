"""The tiers' guard (tiers.py) does what it says: a test that starts a process without the
`process` (or `browser`) marker fails, naming the command, even if the code under test
catches the guard's exception; a marked one and an in-process one pass; and an unknown
marker is refused (--strict-markers)."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

_INI = """[pytest]
addopts = --strict-markers -p tiers
markers =
    process: starts processes
    browser: drives a browser
    slow: long
"""


@pytest.mark.process
def test_an_unmarked_test_that_starts_a_process_fails_and_a_marked_one_passes(pytester, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(HERE))
    pytester.makeini(_INI)
    pytester.makepyfile(
        test_x="""
        import os, subprocess, pytest

        def test_unmarked():
            subprocess.run(["true"], check=True)

        def test_caught():
            try:
                os.system("true")
            except RuntimeError:
                pass

        @pytest.mark.process
        def test_marked():
            subprocess.run(["true"], check=True)

        def test_in_process():
            assert sum(range(4)) == 6
        """
    )
    r = pytester.runpytest_subprocess("-q")
    r.assert_outcomes(passed=2, failed=2)
    r.stdout.fnmatch_lines(["*test_unmarked started a process (subprocess.Popen: true)*"])
    r.stdout.fnmatch_lines(["*started processes but is not marked process or browser*os.system*true*"])


@pytest.mark.process
def test_an_unregistered_marker_is_refused(pytester, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(HERE))
    pytester.makeini(_INI)
    pytester.makepyfile(test_y="import pytest\n\n@pytest.mark.procss\ndef test_typo():\n    pass\n")
    r = pytester.runpytest_subprocess("-q")
    assert r.ret != 0
    r.stdout.fnmatch_lines(["*'procss' not found in `markers` configuration option*"])
