"""Every code block of README.md runs, in order, in one shell, as a new user would type
them (doc_blocks.py); the few it cannot run here are named, each with the reason."""

from __future__ import annotations

import pytest

from doc_blocks import ROOT, Session, blocks
from engine_procs import need_netns

# blocks not run here (first line -> why). A new block that is not run fails the test.
NOT_RUN = {
    "tools/demo     # set up (Debian packages, .venv, build) and run the main job": "the README's two commands: tools/test is the suite this test is part of; tools/demo (45 s) is the main job",
    ".venv/bin/densort experiment all                  # the dissertation's experiments in-process, lock-step -> out/experiments/": "long runs: every experiment and benchmark (tests/python/test_control.py runs `densort experiment` itself)",
    "CMakeLists.txt        one build: libdensort, densort-engine, densort._core, C++ tests, benchmarks": "the layout (text)",
    "tools/wheel                                    # -> dist/densort-VERSION-cp311-cp311-manylinux_*.whl": "the wheel's set-up: tests/python/test_wheel.py builds the wheel and installs it into a fresh venv",
}


def test_readme_blocks_are_run_or_named():
    bs = blocks((ROOT / "README.md").read_text())
    skipped = {b.head() for b in bs if "notest" in b.info.split() or b.lang == "text"}
    assert skipped == set(NOT_RUN), skipped ^ set(NOT_RUN)
    assert {b.lang for b in bs if b.head() not in NOT_RUN} <= {"bash", "python"}
    # the README starts with its two commands
    first = bs[0].code.splitlines()
    assert first[0].startswith("tools/demo ") and first[1].startswith("tools/test ")


@pytest.mark.process
@need_netns
def test_readme_runs(tmp_path):
    s = Session(tmp_path)
    outputs = []
    try:
        for b in blocks((ROOT / "README.md").read_text()):
            if b.head() in NOT_RUN:
                continue
            outputs.append((b, s.run(b, timeout=300)))
    finally:
        s.close()
    text = "\n".join(o for _, o in outputs)
    # what the blocks print is what they claim
    assert "G(q) [N m]:" in text
    assert "HOLDING peak |e| [deg]:" in text
    assert "controller ctpid_vs" in text and "state" in text  # describe(): the switch took
    assert "every control law of this build" not in text  # (a comment, not output)
    assert "doctor: densort can run across processes here" in text
    assert "ct " in text and "pd_gravity" in text  # controller --help
    assert (tmp_path / "out" / "gains.yaml").exists()
