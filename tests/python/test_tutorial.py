"""docs/tutorial.md, every block, in order, in one shell (doc_blocks.py), on the simulated
plant and the RC7M/RC8 emulator; every step (1-8) shows a figure, and each figure the page
shows is made by the run.

The shell runs in the test's network namespace (tools/netns-run), whose only multicast
route is the one section 8's administrator adds (224.0.0.0/4 on lo): section 8's engine
and client, two processes, talk over that route as they would on a host set up so.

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

import pytest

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
    steps = [st for st in re.split(r"^## ", md, flags=re.M)[1:] if re.match(r"\d+\. ", st)]
    assert [int(st.split(".")[0]) for st in steps] == list(range(1, 9)), [st.splitlines()[0] for st in steps]
    for step in steps:  # every step, install (1) and set-up (8) too, shows what it made
        assert _figures(step), f"step '{step.splitlines()[0]}' has no figure"
    for f in _figures(md):
        assert (ROOT / "docs" / f).stat().st_size > 10_000, f


@pytest.mark.process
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
    assert "state HOLDING  controller ctpid" in text  # describe() before the move
    assert re.search(r"ctpid_vs: \|e\| \[deg\]", text) and re.search(r"nn_vs: \|e\| \[deg\]", text)
    assert "wrote out/tutorial/vs_gains.yaml" in text and "VERIFIED" in text
    # 5: nn train --init's table (the fine-tuned net), then nn eval's of the shipped net, on the same samples:
    # the fine-tuned one's torque error is lower in sum over the joints
    tables = re.findall(r"\d+ held-out samples:\n  joint .*\n((?:  \d .*\n){6})", text)
    assert len(tables) == 2, tables
    rms = [sum(float(row.split()[2]) for row in t.strip().splitlines()) for t in tables]
    assert rms[0] < rms[1], rms
    # 6: the engine process played the excitation, lcm-logger recorded it, and the fit read that log
    assert "the in-process run" not in text and "wrote out/tutorial/exc_engine_sim.yaml" in text
    assert "reading out/tutorial/ident.lcmlog" in text and "2 periods averaged" in text
    assert "base parameters: 52" in text  # ident fit
    # the emulated RC8 over b-CAP: holding on the position law, the drive without an error
    assert "state HOLDING  controller position" in text
    assert re.search(r"^  drive bcap: .*error 0x00000000$", text, re.M), text[-3000:]
    # the controller's watchdog (100 ms) never released the engine, nor at the start
    assert re.search(r"^watchdog trips 0  first target [\d.]+ ms after slave mode$", text, re.M), text[-3000:]
    assert "route      239.255.76.67 routes through lo" in text  # the admin block, then doctor
    # 1: the C++ model and the URDF reader put the flange at the same place
    assert re.search(r"flange, URDF chain vs C\+\+ kinematics \[um\]: \[[0-9.]+, [0-9.]+\]", text)
    # 2: the client received (nearly) every cycle of the two 2 s moves
    m = re.search(r"received (\d+) status messages, cycles (\d+)\.\.(\d+)", text)
    assert m and int(m.group(1)) > 3000 and int(m.group(1)) >= 0.8 * (int(m.group(3)) - int(m.group(2)) + 1), m
    # 8: two processes over the lo route: >= 2 s of status, 80 % of its cycles received at least
    m = re.search(r"across processes: \{'received': ([0-9.]+), 'cycles': ([0-9.]+), 'missed': ([0-9.]+)", text)
    assert m and float(m.group(2)) >= 2000 and float(m.group(3)) <= 0.2 * float(m.group(2)), m
    for f in _figures(md):
        made = tmp_path / "out" / f
        assert made.stat().st_size > 10_000, f
        if os.environ.get("DENSORT_TUTORIAL_FIGURES") == "1":
            (ROOT / "docs" / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(made, ROOT / "docs" / f)


def _run_admin(code: str) -> str:
    """An administrator's block, as root, in a fresh network namespace with lo up."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    r = subprocess.run(
        ["unshare", "-n", "bash", "-c", "ip link set lo up; set -eo pipefail; " + code],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 0, (code, r.stdout, r.stderr)
    return r.stdout
