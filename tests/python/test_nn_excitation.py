"""The network's training data keep every limit, and the held-out excitation
classes it is tested on (issue 16, item 6; docs/nn.md)."""
from __future__ import annotations

import numpy as np
import pytest

import densort
from densort import nn


@pytest.mark.parametrize("kinds", [list(nn.TRAIN_KINDS), list(nn.HELD_OUT_KINDS)])
def test_every_excitation_keeps_the_position_and_velocity_limits(kinds):
    """Measured positions within the joint limits and |qd| <= qd_max on every
    sample; the references keep 10 deg and 20 % of the velocity limit to spare.
    (Before: 3 % of the samples above a velocity limit, up to 2.55x, and joint 5
    past 120 deg in 39 % of the sweep.)"""
    robot = densort.vp6242().model
    d = nn.collect(seed=11, runs=kinds, seconds_random=60, seconds_multisine=40, stride=2)
    assert len(d["q"]) > 10000
    assert (d["q"] >= robot.q_min).all() and (d["q"] <= robot.q_max).all()
    frac = np.abs(d["qd"]) / robot.qd_max
    assert frac.max() <= 1.0, frac.max(axis=0)
    assert frac.max() > 0.3  # and they do move


def test_a_run_that_leaves_a_limit_is_refused_naming_it():
    robot = densort.vp6242().model
    t = np.arange(100) * 1e-3
    q = np.tile(0.5 * (robot.q_min + robot.q_max), (100, 1))
    qd = np.zeros((100, 6))
    qd[40, 4] = 1.1 * robot.qd_max[4]
    with pytest.raises(RuntimeError, match=r"excitation 'random' left joint 5's velocity limit at t = 0.040 s"):
        nn._check_limits("random", {"t": t, "q": q, "qd": qd}, robot)
    q[70, 2] = robot.q_max[2] + 0.01
    with pytest.raises(RuntimeError, match="left joint 3's position limit at t = 0.070 s"):
        nn._check_limits("sweep", {"t": t, "q": q, "qd": np.zeros((100, 6))}, robot)
