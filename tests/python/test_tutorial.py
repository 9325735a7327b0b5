"""docs/tutorial.md, every block, in order, in one shell (doc_blocks.py), on the simulated
plant and the RC7M/RC8 emulator; each figure the page shows is made by the run.

`bash admin` blocks (what an administrator runs once as root: the multicast route) run
in a fresh network namespace of their own, where they change nothing else.

DENSORT_TUTORIAL_FIGURES=1 copies the run's figures into docs/tutorial/ (to refresh them)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from doc_blocks import ROOT, Session, blocks
from engine_procs import need_netns

PAGE = ROOT / "docs" / "tutorial.md"


def _figures(md: str):
    return re.findall(r"!\[[^\]]*\]\((tutorial/[^)]+\.png)\)", md)


def test_every_block_is_runnable_and_every_step_has_a_figure():
    md = PAGE.read_text()
    bs = blocks(md)
    assert {b.info for b in bs} <= {"bash", "python", "bash admin"}, {b.info for b in bs}
    assert not [b for b in bs if "notest" in b.info]
    steps = re.split(r"^## ", md, flags=re.M)[1:]
    for step in steps:
        title = step.splitlines()[0]
        # the steps that produce something (1: install; 2: the move, whose log section 3 plots; 8: set-up)
        if title[0] in "34567":
            assert _figures(step), f"step '{title}' has no figure"
    for f in _figures(md):
        assert (ROOT / "docs" / f).stat().st_size > 10_000, f


@need_netns
def test_tutorial_runs(tmp_path):
    md = PAGE.read_text()
    s = Session(tmp_path)
    out = {}
    try:
        for b in blocks(md):
            if b.info == "bash admin":
                out[b.line] = _run_admin(b.code)
            else:
                out[b.line] = s.run(b, timeout=600)
    finally:
        s.close()
    text = "\n".join(out.values())
    # what the page says happens, happens
    assert "doctor: densort can run across processes here" in text
    assert "state HOLDING  controller ctpid" in text                           # describe() before the move
    assert re.search(r"ctpid_vs: \|e\| \[deg\]", text) and re.search(r"nn_vs: \|e\| \[deg\]", text)
    assert "wrote out/tutorial/vs_gains.yaml" in text and "VERIFIED" in text
    assert "held-out samples" in text                                          # nn eval's table
    assert "base parameters: 52" in text                                        # ident fit
    # the emulated RC8 over b-CAP: holding on the position law, the drive without an error
    assert "state HOLDING  controller position" in text
    assert re.search(r"^  drive bcap: .*error 0x00000000$", text, re.M), text[-3000:]
    assert "route      239.255.76.67 routes through lo" in text                # the admin block, then doctor
    for f in _figures(md):
        made = tmp_path / "out" / f
        assert made.stat().st_size > 10_000, f
        if os.environ.get("DENSORT_TUTORIAL_FIGURES") == "1":
            (ROOT / "docs" / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(made, ROOT / "docs" / f)


def _run_admin(code: str) -> str:
    """An administrator's block, as root, in a fresh network namespace with lo up."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    r = subprocess.run(["unshare", "-n", "bash", "-c", "ip link set lo up; set -eo pipefail; " + code],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, (code, r.stdout, r.stderr)
    return r.stdout
