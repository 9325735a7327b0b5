"""The network's training data keep every limit, and the held-out excitation
classes it is tested on (docs/nn.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import nn

pytestmark = pytest.mark.slow  # every test here is a long in-process run (tiers.py)


@pytest.mark.parametrize("kinds", [list(nn.TRAIN_KINDS), list(nn.HELD_OUT_KINDS)])
def test_every_excitation_keeps_the_position_and_velocity_limits(kinds):
    """Measured positions within the joint limits and |qd| <= qd_max on every
    sample; the references keep 10 deg and 20 % of the velocity limit to spare.
    (Before: 3 % of the samples above a velocity limit, up to 2.55x, and joint 5
    past 120 deg in 39 % of the sweep.)"""
    robot = densort.vp6242()
    d = nn.collect(seed=11, runs=kinds, seconds_random=60, seconds_multisine=40, stride=2)
    assert len(d["q"]) > 10000
    assert (d["q"] >= robot.q_min).all() and (d["q"] <= robot.q_max).all()
    frac = np.abs(d["qd"]) / robot.qd_max
    assert frac.max() <= 1.0, frac.max(axis=0)
    assert frac.max() > 0.3  # and they do move


def test_a_run_that_leaves_a_limit_is_refused_naming_it():
    robot = densort.vp6242()
    t = np.arange(100) * 1e-3
    q = np.tile(0.5 * (robot.q_min + robot.q_max), (100, 1))
    qd = np.zeros((100, 6))
    qd[40, 4] = 1.1 * robot.qd_max[4]
    with pytest.raises(RuntimeError, match=r"excitation 'random' left joint 5's velocity limit at t = 0.040 s"):
        nn._check_limits("random", {"t": t, "q": q, "qd": qd}, robot)
    q[70, 2] = robot.q_max[2] + 0.01
    with pytest.raises(RuntimeError, match="left joint 3's position limit at t = 0.070 s"):
        nn._check_limits("sweep", {"t": t, "q": q, "qd": np.zeros((100, 6))}, robot)


def _held_out(kind: str, seed: int = 7) -> dict:
    """Small fresh data of one held-out class: p2p_fast 120 s, multisine_high 60 s, fourier six
    excitations of 30 s (6 periods each: one excitation alone is a single path, and R on it
    varies with the path more than with the net)."""
    if kind == "fourier":
        return nn.collect(seed=seed, runs=[kind] * 6, seconds_multisine=30, stride=8)
    return nn.collect(seed=seed, runs=[kind], seconds_random=120, seconds_multisine=60, stride=8)


def test_shipped_general_net_reaches_r_0999_on_every_joint_on_classes_it_never_trained_on():
    """Through the C++ inference: general.json trained on the limit-keeping
    sweep, random moves and multisine alone (its file says so); on every held-out class
    (fast point-to-point moves, a multisine in 1-3 Hz, Fourier-series excitations), freshly
    collected with a seed none of its data used, R >= 0.999 on every joint (docs/nn.md)."""
    path = densort.data_path("nn/general.json")
    w = json.loads(Path(path).read_text())
    parts = w["dataset"]["parts"]
    trained = {k for p in parts for k in p["runs"]}
    assert trained == set(nn.TRAIN_KINDS) and not trained & set(nn.HELD_OUT_KINDS), trained
    assert not any(p.get("legacy") for p in parts)  # the limit-keeping excitation only
    assert 7 not in {p["seed"] for p in parts}
    for kind in nn.HELD_OUT_KINDS:
        r = nn.evaluate(path, _held_out(kind), split=None)
        assert r["samples"] > 5000, (kind, r["samples"])
        assert (r["R"] >= 0.999).all(), (kind, r["R"])
