"""The examples/ scripts run as a user runs them, and say what they claim."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.process  # every test here starts processes (tiers.py)

ROOT = Path(__file__).resolve().parents[2]


def test_engine_notebook_moves_changes_gains_stops_and_plots(tmp_path):
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "engine_notebook.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    out = r.stdout
    print(out)
    vs = re.search(r"CT \+ PID \+ VS: peak \|q - q_ref\| per joint \[([^\]]*)\]", out)
    ct = re.search(r"CT \+ PID: +peak \|q - q_ref\| per joint \[([^\]]*)\]", out)
    assert vs and ct, out
    vs_peak, ct_peak = (np.array(m.group(1).split(), float) for m in (vs, ct))
    assert vs_peak.max() < 1.5 and ct_peak.max() > 5 * vs_peak.max()  # measured 0.81 and 13.87 deg
    assert "after ESTOP: state ESTOP, fault 24" in out
    png = tmp_path / "engine_notebook.png"
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
