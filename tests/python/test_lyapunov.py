"""The certificate checked along the real closed loop: the full arm of the thesis
scenario (coupled M(q), friction, payload, quantised encoders) (docs/lmi.md)."""

import numpy as np
import pytest

import densort
from densort import experiments as ex
from densort import lmi
from densort import lyapunov as ly

pytestmark = pytest.mark.slow  # every test here is a long in-process run (tiers.py)

GAINS = str(densort.data_path("gains/certified.yaml"))


@pytest.fixture(scope="module")
def reaching():
    return ly.reaching_run("thesis", GAINS, initial_error_deg=5.0, duration=1.0)


def test_certified_law_V_never_rises_outside_the_layer_and_the_layer_is_reached_in_time(reaching):
    """5° initial error on every joint (|Y| = 1.8 > ystar = 1.0): V_i = x_i^T P_i x_i does
    not rise on any cycle outside the layer where the certificate's condition
    beta_i s_i >= |w_i| holds (checked on > 100 such cycles), the sliding variable
    enters the layer before the certificate's bound (measured 10-80 ms against 2.39 s)
    and never leaves it."""
    sm = reaching.check.summary()
    claimed_outside = (reaching.check.claim & reaching.check.outside)[:-1].sum()
    assert claimed_outside > 100, claimed_outside
    assert np.all(sm["violations_outside"] == 0), sm
    assert np.all(reaching.t_reached < reaching.t_predicted / 1.25), (reaching.t_reached, reaching.t_predicted)
    assert np.all(reaching.left_after == 0)


def test_moves_stay_in_the_layer_and_the_dissertations_argument_fails_along_its_loop():
    """2 s moves: the certified law's sliding variable starts in its layer and stays in
    it (the certificate's prediction; measured max |Y| 0.32 against ystar = 1.0). The
    dissertation's law (App. E, delta = 1e-13): V_i rises on thousands of the cycles
    where its argument (beta > |tau - tau_hat|, C9) says it falls, outside any layer
    (measured 85 000 of 150 000) — the switching term reaches the error through M^-1."""
    cf = lmi.read_certificate(GAINS)
    cert = ex.run_experiment("ctpid_vs_2s")
    chk = ly.check(
        cert["log"],
        ly.joint_blocks(cf.P, 6),
        lmi.joint_rows(cf.F, 6),
        cf.beta,
        cf.boundary_layer,
        "model",
        "thesis",
        cf.robust["layer_ystar"],
    )
    assert chk.summary()["outside"].sum() == 0
    assert np.abs(chk.Y).max() < np.asarray(cf.robust["layer_ystar"]).min() / 1.25
    beta = ex.size_beta("thesis")["beta"]
    app_e = ex.run_experiment("ctpid_vs_app_e_2s", beta=beta)
    th = ly.check(
        app_e["log"],
        ly.thesis_lyapunov(),
        np.tile([1.73, 2.05, 0.90], (6, 1)),
        beta,
        ex.APP_E_LAYER,
        "torque",
        "thesis",
    )
    sm = th.summary()
    assert sm["violations_outside"].sum() > 10_000, sm
    assert np.all(sm["violations_outside"] > 1000), sm


def test_lyapunov_figure_is_written(reaching, tmp_path):
    cf = lmi.read_certificate(GAINS)
    log = ex.run_experiment("ctpid_vs_2s")["log"]
    chk = ly.check(
        log,
        ly.joint_blocks(cf.P, 6),
        lmi.joint_rows(cf.F, 6),
        cf.beta,
        cf.boundary_layer,
        "model",
        "thesis",
        cf.robust["layer_ystar"],
    )
    p = tmp_path / "lyapunov.png"
    ly.figure(p, [chk], ["certified"], reaching)
    assert p.stat().st_size > 20_000
