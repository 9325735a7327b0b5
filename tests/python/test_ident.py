"""Identification: the regressor against Pinocchio, base parameters,
excitation design, the log reader's refusals, and the done-when bounds on the
simulated thesis plant (docs/identification.md)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import lcm
import numpy as np
import pytest

import densort
from densort import _core, ident
from densort.ident import excitation, runs
from densort.link.logs import read_log
from engine_procs import bcap_rc8_identification_run, need_netns

D = densort.data_path


@pytest.fixture(scope="module")
def vp():
    return densort.vp6242()


@pytest.fixture(scope="module")
def prior():
    return _core.load_scenario(str(D("scenarios/thesis.yaml"))).model


@pytest.fixture(scope="module")
def base(vp):
    return ident.base_parameters(vp)


def _random_physical(rng, n):
    """13 n standard parameters of random rigid bodies (m, c, I_c) and drives."""
    pi = np.zeros(13 * n)
    for i in range(n):
        m = rng.uniform(0.2, 3)
        c = rng.uniform(-0.1, 0.1, 3)
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        d = rng.uniform(0.2, 1.0, 3) * 1e-2
        d[2] = min(d[2], d[0] + d[1])
        Ic = R @ np.diag(d) @ R.T
        C = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        Io = Ic + m * C @ C.T
        pi[13 * i : 13 * i + 13] = [
            m,
            *(m * c),
            Io[0, 0],
            Io[0, 1],
            Io[1, 1],
            Io[0, 2],
            Io[1, 2],
            Io[2, 2],
            rng.uniform(0, 0.05),
            rng.uniform(0, 2),
            rng.uniform(0, 2),
        ]
    return pi


# ---------------------------------------------------------------- regressor
@pytest.mark.parametrize("name", ["vp6242", "vp6242_thesis_dh"])
def test_regressor_batch_is_the_inverse_dynamics(name, rng):
    dyn = densort.Dynamics(getattr(densort, name)())
    reg = _core.Regressor(dyn.model)
    pi = ident.standard_parameters(dyn.model)
    q, qd, qdd = rng.uniform(-3, 3, (300, 6)), rng.uniform(-2, 2, (300, 6)), rng.uniform(-15, 15, (300, 6))
    tau = reg.matrix_batch(q, qd, qdd) @ pi
    ref = np.array([dyn.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    assert np.abs(tau - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())
    with pytest.raises(ValueError, match="qd: row 2 is not finite"):
        bad = qd[:3].copy()
        bad[2, 1] = np.nan
        reg.matrix_batch(q[:3], bad, qdd[:3])


@pytest.mark.parametrize("name", ["vp6242", "vp6242_thesis_dh"])
def test_regressor_matches_pinocchio_on_random_parameters(name, tmp_path, rng):
    """Pinocchio's computeJointTorqueRegressor, an independent implementation, on the
    URDF densort writes for the model (its link frames are densort's, so the ten
    inertial parameters per link compare one to one, in the same order), for random
    physical parameters and random states. Also: densort reads that URDF back as the
    same robot (inverse dynamics equal; a DH model's link frames come back turned about
    their joint axes, which URDF cannot carry as a joint offset, so compare physics)."""
    pin = pytest.importorskip("pinocchio")
    model = getattr(densort, name)()
    path = tmp_path / "model.urdf"
    path.write_text(ident.urdf_text(model))
    back = densort.load_robot(path, _drive_file(model, tmp_path))
    _assert_same_dynamics(model, back, rng)
    pm = pin.buildModelFromUrdf(str(path))
    pm.gravity.linear = model.gravity_vector
    pd = pm.createData()
    reg = _core.Regressor(model)
    inertial = np.concatenate([np.arange(13 * i, 13 * i + 10) for i in range(6)])
    worst = 0.0
    for _ in range(200):
        q, qd, qdd = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-15, 15, 6)
        Yp = pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd)
        Yd = reg.matrix(q, qd, qdd)[:, inertial]
        worst = max(worst, np.abs(Yp - Yd).max() / max(1.0, np.abs(Yp).max()))
    assert worst < 1e-10
    pi = _random_physical(rng, 6)
    q, qd, qdd = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-15, 15, 6)
    tau_pin = pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd) @ pi[inertial]
    tau_dens = reg.matrix(q, qd, qdd)[:, inertial] @ pi[inertial]
    assert np.abs(tau_pin - tau_dens).max() < 1e-10 * max(1.0, np.abs(tau_pin).max())


def _assert_same_dynamics(a, b, rng, tol=1e-10):
    da, db = _core.Dynamics(a), _core.Dynamics(b)
    for _ in range(100):
        q, qd, qdd = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-15, 15, 6)
        ta, tb = da.inverse_dynamics(q, qd, qdd), db.inverse_dynamics(q, qd, qdd)
        assert np.abs(ta - tb).max() < tol * max(1.0, np.abs(ta).max())
    assert np.abs(da.forward_kinematics(q) - db.forward_kinematics(q)).max() < 1e-12


def _rt_logger(procs, path):
    """lcm-logger at SCHED_FIFO 70 (below the engine's 80): a fit needs every 1 kHz status
    message, and a logger at normal priority drops hundreds when the shared machine is
    loaded (seen at load 13-26)."""
    return procs.logger(path, realtime=True)


def _drive_file(model, tmp_path):
    p = tmp_path / "drive.yaml"
    p.write_text(ident.drive_text(model))
    return p


@pytest.mark.slow
def test_base_parameters_span_the_regressor(vp, base, rng):
    """Y = Y_b K on new random states (what the base map claims), rank 52 of 78 on the
    VP6242 (joint 1's rotor inertia merges with Izz_1, joint 2's with Izz_2), and the
    base regressor has full rank."""
    assert base.rank == 52 and base.K.shape == (52, 78)
    np.testing.assert_array_equal(base.K[:, base.independent], np.eye(52))
    reg = _core.Regressor(vp, ident.COULOMB_SMOOTHING)
    q, qd, qdd = rng.uniform(-3, 3, (200, 6)), rng.uniform(-2, 2, (200, 6)), rng.uniform(-9, 9, (200, 6))
    Y = reg.matrix_batch(q, qd, qdd).reshape(-1, 78)
    Yb = base.columns(Y)
    assert np.abs(Y - Yb @ base.K).max() < 1e-9 * np.abs(Y).max()
    assert np.linalg.matrix_rank(Yb) == 52
    assert "Izz_1 +1 Ia_1" in base.names[0]


# ---------------------------------------------------------------- excitation
@pytest.mark.slow
def test_excitation_design_keeps_every_limit_and_lowers_the_condition_number(vp, prior, base):
    e = ident.design_excitation(
        vp, prior=prior, frequency_hz=0.5, harmonics=3, periods=2, samples=40, maxiter=8, base=base, seed=3
    )
    d = e.info["design"]
    assert d["condition"] < 0.7 * d["condition_start"], d
    lo, hi, vmax, amax, _tmax = excitation._limits(vp, 0.2, 10 * vp.qd_max)
    traj = e.trajectory()
    assert traj.check_limits(lo, hi, vmax, 1e-3) == ""  # 1 ms grid, the C++ check
    t = np.arange(0, e.period, 1e-3)
    q, qd, qdd = traj.evaluate(t)
    assert (np.abs(qdd) <= amax).all()
    tau = _core.Regressor(vp, 0.02).matrix_batch(q, qd, qdd) @ ident.standard_parameters(prior)
    assert (np.abs(tau) <= 0.7 * vp.tau_max).all()
    q0, qd0, qdd0 = traj.evaluate(np.array([0.0, e.period, traj.duration]))
    assert np.abs(qd0).max() < 1e-12 and np.abs(qdd0).max() < 1e-9  # at rest at every period's ends
    assert np.abs(q0 - traj.start).max() < 1e-12


def test_shipped_excitations_keep_the_limits_and_say_how_they_were_made(vp):
    for name, periods in (("identification", 40), ("validation", 4)):
        e = ident.Excitation.load(D(f"ident/{name}.json"))
        assert e.periods == periods
        lo, hi, vmax, _, _ = excitation._limits(vp, 0.2)
        assert e.trajectory().check_limits(lo, hi, vmax, 1e-3) == ""
        assert e.info["robot"]["fingerprint"] == ident.robot_fingerprint(vp)
        assert e.info["design"]["condition"] < 60


# ---------------------------------------------------------------- the done-when bounds
@pytest.mark.slow
def test_identified_model_meets_the_bounds_on_the_thesis_plant(vp, prior, base, tmp_path):
    """Thesis plant (1 kg payload, friction, quantised encoders) with 0.002 A of white
    current noise (thesis_noise.yaml); torque from the commanded torque, as the engine
    logs it in torque mode. In one run:
    - every base parameter within 1 % of the truth (the plant's standard parameters,
      payload merged, through the same base map; ident.parameter_errors),
    - held-out excitation (validation.json): R >= 0.999 and RMS < 2 % of the peak torque
      on every joint,
    - CT + PID on the identified model: peak errors >= 5x smaller than on the a-priori
      model on the dissertation's 2 s and 10 s moves.
    Measured (docs/identification.md): worst parameter 0.69 %, R >= 0.99997, RMS <= 0.37 %
    of peak, ratios >= 85. (By plain relative error on the 29 base parameters that carry
    >= 1 % of some joint's torque, the worst is 0.84 %: docs/identification.md.)"""
    exc = ident.Excitation.load(D("ident/identification.json"))
    st = ident.status_from_simulation(ident.run_in_process(exc, "thesis_noise"), vp)
    data = ident.process(ident.run_from_status(st, exc, vp))
    fit = ident.estimate(data, vp, base=base, prior=prior)
    assert fit.data.torque_source.startswith("commanded")
    truth = ident.true_base_parameters("thesis_noise", base)
    W = base.columns(ident.regressor_matrix(vp, data)).reshape(-1, base.rank)
    for beta in (fit.beta_wls, fit.beta_sdp):
        err = ident.parameter_errors(beta, truth, W, data.tau.ravel())
        assert err.max() < 0.01, (err.max(), base.names[int(err.argmax())])
    assert fit.condition < 60
    # held out
    held = ident.Excitation.load(D("ident/validation.json"))
    hst = ident.status_from_simulation(ident.run_in_process(held, "thesis_noise"), vp)
    hdata = ident.process(ident.run_from_status(hst, held, vp))
    m = ident.torque_metrics(ident.predict(fit.robot, hdata), hdata.tau)
    assert (m["R"] >= 0.999).all(), m["R"]
    assert (m["rms_over_peak"] < 0.02).all(), m["rms_over_peak"]
    # the written model loads unchanged, into densort and the engine
    paths = ident.write_model(fit, tmp_path, scenario="thesis_noise")
    loaded = densort.load_robot(paths["urdf"], paths["drive"])
    _assert_same_dynamics(loaded, fit.robot, np.random.default_rng(0))
    _core.check_engine_config(str(paths["engine"]))
    # control on the identified model against the a-priori estimate, same plant
    for move, r in ident.compare_control(paths["scenario"], "thesis_noise").items():
        assert (r["a_priori"] >= 5 * r["identified"]).all(), (move, r["a_priori"], r["identified"])


@pytest.mark.slow
def test_measured_current_readback_is_preferred_and_tighter(vp, prior, base):
    """A status with a measured-current field (the drive's readback, quantised to 1 mA
    here) gives tau = G Kt i; the fit then does not see the current noise as an
    unknown disturbance: 10 periods reach what 40 periods of commanded torque do."""
    exc = ident.Excitation.load(D("ident/identification.json"))
    exc.periods = 10
    st = ident.status_from_simulation(
        ident.run_in_process(exc, "thesis_noise"), vp, current_readback=True, current_quantum=1e-3
    )
    run = ident.run_from_status(st, exc, vp)
    assert run.torque_source.startswith("measured current 'current_meas'")
    data = ident.process(run)
    fit = ident.estimate(data, vp, base=base, prior=prior)
    truth = ident.true_base_parameters("thesis_noise", base)
    Wj = base.columns(ident.regressor_matrix(vp, data))
    W = Wj.reshape(-1, base.rank)
    assert ident.parameter_errors(fit.beta_sdp, truth, W, data.tau.ravel()).max() < 0.01
    # and by plain relative error, every parameter that carries >= 1 % of some joint's torque (measured 0.1 %)
    sig = ident.significant_parameters(truth, Wj, data.tau)
    assert sig.sum() >= 25
    rel = np.abs(fit.beta_wls - truth)[sig] / np.abs(truth[sig])
    assert rel.max() < 0.005, rel.max()


@pytest.mark.slow
def test_on_8_ms_samples_the_regressor_is_the_mean_over_the_torques_window(vp, base):
    """The torque the fit holds at an RC8's 8 ms sample is the mean over [t_k - T, t_k + T]
    (the readback's 8 ms mean, and torque_delay's half sample): the regressor row is then
    the mean of Y over that window too (densort.ident.estimation._window_mean_regressor), not Y at the centre.
    On noise-free data (scenario thesis, no quantum), in-process at 8 ms, 4 periods, by
    ordinary least squares: measured 0.41 % for the worst base parameter with the window,
    0.93 % with Y at the centre (0.52 % and 0.94 % with five-point differences). The
    assertions: < 0.7 % with it, and > 0.8 % without, so the test fails on the fit it
    replaced."""
    exc = ident.Excitation.load(D("ident/identification.json"))
    exc.periods = 4
    truth = ident.true_base_parameters("thesis", base)
    st = ident.status_from_simulation(ident.run_in_process(exc, "thesis"), vp, current_readback=True, sample_cycles=8)
    data = ident.process(ident.run_from_status(st, exc, vp))
    assert data.dt == 8e-3 and data.decimate == 1
    Y = ident.regressor_matrix(vp, data)
    centre = _core.Regressor(vp, ident.COULOMB_SMOOTHING).matrix_batch(data.q, data.qd, data.qdd)
    centre[..., ident.NP * np.arange(6) + 12] = Y[..., ident.NP * np.arange(6) + 12]  # the same Coulomb column
    # the window's mean differs from the centre by about (T^2 / 6) d2Y/dt2: small, not zero
    d = np.abs(Y - centre)[1:-1].max() / np.abs(centre).max()  # the end rows: a one-sided window
    assert 1e-6 < d < 0.05, d  # measured 1.5 % of the largest entry, where qdd turns fastest
    errs = {}
    for name, M in (("window", Y), ("centre", centre)):
        W = base.columns(M).reshape(-1, base.rank)
        beta, *_ = np.linalg.lstsq(W, data.tau.ravel(), rcond=None)
        errs[name] = ident.parameter_errors(beta, truth, W, data.tau.ravel()).max()
    print(
        f"8 ms, noise-free: worst base parameter {100 * errs['window']:.3f} % (window), "
        f"{100 * errs['centre']:.3f} % (centre)"
    )
    assert errs["window"] < 0.007 and errs["centre"] > 0.008, errs


# ---------------------------------------------------------------- the log, and bad input
@pytest.fixture(scope="module")
def short(vp, prior, base):
    """A small, quick excitation (1 s periods) and its in-process run."""
    e = ident.design_excitation(
        vp, prior=prior, frequency_hz=1.0, harmonics=3, periods=4, samples=40, maxiter=10, base=base, seed=5
    )
    return e, ident.run_in_process(e, "thesis_noise")


@pytest.mark.slow
def test_the_engine_log_file_reads_as_the_in_process_status(short, vp, tmp_path):
    e, log = short
    path = ident.write_status_log(log, tmp_path / "run.lcmlog")
    a = ident.read_run(path, e, vp)
    b = ident.run_from_status(ident.status_from_simulation(log, vp), e, vp)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.phase, b.phase)
    assert a.period_ok.all() and a.samples_per_period == 1000


@pytest.mark.slow
def test_a_log_with_holes_fits_as_the_whole_log(short, vp, base, prior):
    """lcm-logger is not real-time: it drops messages when the machine is loaded. With
    allow_gaps the samples it dropped are missing, not a refusal: short holes (<= 8 ms) are bridged by
    a spline, a long one costs the samples near it in its period, a stale drive sample
    restarts the filter. The fit on such a log is the whole log's, within its noise."""
    e, log = short
    st = ident.status_from_simulation(log, vp)
    N = len(st["cycle"])
    rng = np.random.default_rng(11)
    singles = rng.choice(np.arange(1000, N), 200, replace=False)  # isolated drops
    bursts = np.concatenate([np.arange(s, s + rng.integers(2, 9)) for s in rng.choice(np.arange(1000, N - 10), 20)])
    drop = np.unique(np.r_[np.arange(2500, 2537), singles, bursts])  # and one 37 ms hole
    holes = {k: np.delete(v, drop, axis=0) for k, v in st.items()}
    holes["drive_fresh"] = holes["drive_fresh"].copy()
    holes["drive_fresh"][rng.choice(np.arange(1000, len(holes["cycle"])), 5, replace=False)] = False
    a, b = ident.run_from_status(holes, e, vp, allow_gaps=True), ident.run_from_status(st, e, vp)
    assert a.missing == len(drop) and b.missing == 0
    da, db = ident.process(a), ident.process(b)
    assert len(da.periods) == len(db.periods) == e.periods - 1
    assert len(da.t) >= 0.7 * len(db.t)  # what the holes cost: 84 of 100 samples kept (seed 11)
    fa = ident.estimate(da, vp, base=base, prior=prior)
    fb = ident.estimate(db, vp, base=base, prior=prior)
    # the same model: it predicts the whole log's torque nearly as the whole log's fit does (this short
    # excitation leaves some base parameters ill-determined, so they are compared by what they predict)
    ma = ident.torque_metrics(ident.predict(fa.robot, db), db.tau)
    mb = ident.torque_metrics(ident.predict(fb.robot, db), db.tau)
    ratio = ma["rms_over_peak"] / mb["rms_over_peak"]
    print(
        f"holes: {a.missing} samples missing, {len(da.t)} of {len(db.t)} kept; R {ma['R'].round(5)}; "
        f"RMS error / the whole log's fit's {ratio.round(2)}"
    )
    assert (ma["R"] >= 0.999).all(), ma["R"]
    assert ratio.max() < 2.5, ratio  # measured 1.7 (joint 6), 1.0-1.3 elsewhere


@pytest.mark.slow
def test_bad_input_is_refused_naming_the_cause(short, vp, base, prior, tmp_path):

    e, log = short
    st = ident.status_from_simulation(log, vp)
    # a log with gaps (the logger dropped messages): refused unless allowed (test_a_log_with_holes_...)
    gappy = {k: np.delete(v, np.s_[2500:2537], axis=0) for k, v in st.items()}
    with pytest.raises(
        ident.IdentError,
        match=r"gaps: 37 status messages missing in 1 gap\(s\), the first after "
        r"cycle 2499 .*allow_gaps",
    ):
        ident.run_from_status(gappy, e, vp)
    # two engines on one channel (the cycles go back)
    twice = {k: np.concatenate([v, v]) for k, v in st.items()}
    with pytest.raises(ident.IdentError, match="cycles do not increase"):
        ident.run_from_status(twice, e, vp)
    # the wrong robot: another kinematics than the excitation was designed for, or another joint count
    with pytest.raises(ident.IdentError, match="wrong robot: the excitation was designed for 'vp6242'"):
        ident.run_from_status(st, e, densort.vp6242_thesis_dh())
    two = dict(st, njoints=np.full(len(st["cycle"]), 2))
    e_free = ident.Excitation(e.q0, e.a, e.b, e.frequency_hz, e.periods)  # no robot recorded
    with pytest.raises(ident.IdentError, match="wrong robot: the log has 2 joints"):
        ident.run_from_status(two, e_free, vp)
    # an excitation the log does not contain, one cut short
    other = ident.Excitation(e.q0, 1.1 * e.a, e.b, e.frequency_hz, e.periods, e.info)
    with pytest.raises(ident.IdentError, match="never started"):
        ident.run_from_status(st, other, vp)
    cut = {k: v[:3500] for k, v in st.items()}
    with pytest.raises(ident.IdentError, match="cut short: the log ends 2.50 s into it, of 4.00 s"):
        ident.run_from_status(cut, e, vp)
    # position mode without a current readback
    pos = dict(st, controller=np.full(len(st["cycle"]), 5))
    with pytest.raises(ident.IdentError, match="position-mode run .* without a measured current"):
        ident.run_from_status(pos, e, vp)
    # no fresh drive sample after the first period: nothing left to average
    stale = dict(st, drive_fresh=st["drive_fresh"].copy())
    stale["drive_fresh"][1000:] = False
    with pytest.raises(ident.IdentError, match="no usable period"):
        ident.process(ident.run_from_status(stale, e, vp))
    # too little excitation: only joint 1 moves -> the base regressor is rank-deficient
    a, b = np.zeros_like(e.a), np.zeros_like(e.b)
    a[0], b[0] = e.a[0], e.b[0]
    poor = ident.Excitation(e.q0, a, b, e.frequency_hz, e.periods, e.info)
    pst = ident.status_from_simulation(ident.run_in_process(poor, "thesis_noise"), vp)
    with pytest.raises(ident.IdentError, match="too little excitation: .*condition number .*least excited"):
        ident.estimate(ident.process(ident.run_from_status(pst, poor, vp)), vp, base=base, prior=prior)
    # not an engine log; a damaged one
    empty = tmp_path / "empty.lcmlog"
    lcm.EventLog(str(empty), "w", overwrite=True).close()
    with pytest.raises(ident.IdentError, match="no DENSORT_STATUS"):
        ident.read_run(empty, e, vp)
    good = ident.write_status_log(log, tmp_path / "good.lcmlog")
    broken = tmp_path / "broken.lcmlog"
    broken.write_bytes(good.read_bytes()[:-100])
    with pytest.raises(ident.IdentError, match="damaged log"):
        ident.read_run(broken, e, vp)


@pytest.mark.process
def test_cli_fit_and_validate_as_a_user_runs_them(short, vp, tmp_path):
    e, log = short
    exc_path = tmp_path / "exc.json"
    e.save(exc_path)
    run_log = ident.write_status_log(log, tmp_path / "run.lcmlog")
    cli = [sys.executable, "-m", "densort.cli", "ident"]
    r = subprocess.run(
        cli
        + [
            "fit",
            str(run_log),
            "--excitation",
            str(exc_path),
            "-o",
            str(tmp_path / "out"),
            "--truth-scenario",
            "thesis_noise",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "base parameters: 52" in r.stdout and "worst base-parameter error" in r.stdout
    for f in (
        "identified.urdf",
        "identified_drive.yaml",
        "identified_scenario.yaml",
        "identified_engine.yaml",
        "params.json",
        "report.md",
        "fit.png",
    ):
        assert (tmp_path / "out" / f).exists(), f
    assert json.loads((tmp_path / "out" / "params.json").read_text())["rank"] == 52
    r = subprocess.run(
        cli
        + [
            "validate",
            str(run_log),
            "--excitation",
            str(exc_path),
            "--model",
            str(tmp_path / "out" / "identified.urdf"),
            "-o",
            str(tmp_path / "val"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "| 6 |" in r.stdout and (tmp_path / "val" / "validation.png").exists()
    # bad input: exit 2 and the reason
    r = subprocess.run(
        cli
        + [
            "fit",
            str(run_log),
            "--excitation",
            str(exc_path),
            "-o",
            str(tmp_path / "x"),
            "--robot",
            str(D("vp6242_thesis_dh.yaml")),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2 and "wrong robot" in r.stderr and not (tmp_path / "x").exists()
    # a log the logger left with holes (5 and 30 status messages): refused, then fitted with --allow-gaps
    holed = tmp_path / "holed.lcmlog"
    src, dst, k = lcm.EventLog(str(run_log), "r"), lcm.EventLog(str(holed), "w", overwrite=True), 0
    for ev in src:
        k += ev.channel == "DENSORT_STATUS"
        if not (ev.channel == "DENSORT_STATUS" and (1500 <= k < 1505 or 2600 <= k < 2630)):
            dst.write_event(ev.timestamp, ev.channel, ev.data)
    dst.close()
    fit = cli + ["fit", str(holed), "--excitation", str(exc_path), "-o", str(tmp_path / "h")]
    r = subprocess.run(fit, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "the log has gaps: 35 status messages missing in 2 gap(s)" in r.stderr, r.stderr
    r = subprocess.run(fit + ["--allow-gaps"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "misses 35 of" in r.stdout and "2 hole(s)" in r.stdout and "1 of <= 8 samples, bridged" in r.stdout
    assert (tmp_path / "h" / "identified.urdf").exists()


# ---------------------------------------------------------------- the engine plays it
@pytest.mark.process
@need_netns
def test_engine_plays_an_excitation_file_bit_identical_to_in_process(short, procs, tmp_path, vp):
    """densort-engine (virtual clock) with `excitation: {file, start_s}` in its config:
    every logged status equals the in-process simulation of the same config, and the
    log is the run the fit reads."""
    e, _ = short
    e2 = ident.Excitation(e.q0, e.a, e.b, e.frequency_hz, 2, e.info)
    exc_path = tmp_path / "exc.json"
    e2.save(exc_path)
    cfg = tmp_path / "engine.yaml"
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {D("scenarios/thesis_noise.yaml")}
        gains: {D("gains/ident.yaml")}
        controller: ctpid
        start_q_deg: {np.degrees(e2.start).tolist()}
        excitation: {{file: {exc_path.name}, start_s: 0.5}}
    """)
    )
    duration = 3.0
    log_path = tmp_path / "engine.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, clock="virtual", duration=duration, extra=["--max-rate", "500"], quiet=False)
    assert eng.wait(60) == 0
    procs.stop_logger(logger)
    st = read_log(log_path)["DENSORT_STATUS"]
    with densort.Engine(cfg) as local:  # the same Engine in-process
        ref = local.run(duration - 1e-3).log()
    cyc = st["cycle"]
    assert cyc.max() == len(ref["cycle"]) - 1
    for f in ("q", "q_ref", "tau_cmd", "moving", "state"):
        np.testing.assert_array_equal(st[f], ref[f][cyc], err_msg=f)
    t = np.arange(2000) * 1e-3
    q, _, _ = e2.trajectory().evaluate(t)
    np.testing.assert_allclose(ref["q_ref"][500:2500], q, atol=1e-12)  # the excitation, from 0.5 s
    assert (ref["q_ref"][2500:] == ref["q_ref"][2500]).all()  # then the hold at its start
    moving = st["moving"].astype(bool)  # status: moving (TRACKING) while it plays
    assert moving[(cyc > 510) & (cyc < 2490)].all() and not moving[cyc > 2600].any()
    assert (st["state"][(cyc > 510) & (cyc < 2490)] == 2).all()


def test_engine_config_refuses_an_excitation_outside_the_limits(tmp_path, vp):
    e = ident.Excitation.load(D("ident/validation.json"))
    big = ident.Excitation(e.q0, 3 * e.a, 3 * e.b, e.frequency_hz, 1, e.info)
    big.save(tmp_path / "big.json")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"scenario: {D('scenarios/thesis.yaml')}\nexcitation: {{file: big.json, start_s: 1}}\n")
    with pytest.raises(
        ValueError, match=r"excitation.file.*big.json: joint \d (leaves its position limits|exceeds its velocity)"
    ):
        _core.check_engine_config(str(cfg))


@pytest.mark.process
@need_netns
def test_bcap_position_mode_plays_the_excitation_and_the_fit_names_what_is_missing(short, procs, client, tmp_path, vp):
    """b-CAP slave mode against the emulator: the engine streams the excitation as
    position targets and the controller's own servo tracks it (no speed error, the
    emulator refuses a target step above a joint's velocity limit). The fit then
    needs the drive's measured current, which status does not carry yet: it says so."""
    import signal

    e, _ = short
    e2 = ident.Excitation(e.q0, e.a, e.b, e.frequency_hz, 3, e.info)
    exc_path = tmp_path / "exc.json"
    e2.save(exc_path)
    start = np.degrees(e2.start).tolist()
    cfg = tmp_path / "bcap.yaml"
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {D("scenarios/thesis.yaml")}
        controller: position
        start_q_deg: {start}
        schedule:
          - {{t: 0.2, q_deg: {start}, duration: 1.0}}
        excitation: {{file: {exc_path.name}, start_s: 1.5}}
        drive: {{type: bcap, transport: udp, host: 127.0.0.1, port: 5007, mode: 0x102}}
    """)
    )
    emu, _, bport = procs.emulator(cfg, extra=["--realtime"], stats=tmp_path / "emu.json", stream="off")
    log_path = tmp_path / "bcap.lcmlog"
    logger = _rt_logger(procs, log_path)
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    s = client.wait_for(lambda st: st.cycle > 1500 + 3000 + 300, 30.0)
    assert s.state == 1 and s.drive == 3, (s.state, s.fault_code, hex(s.drive_error))
    assert procs.stop(eng, signal.SIGTERM) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    q, _, _ = e2.trajectory().evaluate(np.arange(0, 3.0, 1e-3))
    # the excitation is in the log's reference (matched by cycle: the logger may drop a message
    # under load), and the servo tracks it within a degree
    cyc = st["cycle"]
    c1 = int(cyc[np.flatnonzero(np.abs(st["q_ref"] - q[1]).max(1) < 1e-9)[0]])  # the cycle of e(dt)
    rows = np.flatnonzero((cyc >= c1 - 1) & (cyc < c1 - 1 + 3000))
    assert len(rows) > 1500  # what the logger kept of the 3000 cycles (it drops some when the machine is loaded)
    np.testing.assert_allclose(st["q_ref"][rows], q[cyc[rows] - (c1 - 1)], atol=1e-9)
    err = np.degrees(np.abs(st["q"][rows] - st["q_ref"][rows])).max(0)
    print(f"b-CAP excitation: peak |q - q_ref| {err.round(3)} deg")
    assert (err < 1.0).all(), err
    with pytest.raises(ident.IdentError, match="position-mode run .* without a measured current"):
        ident.read_run(log_path, e2, vp)


@pytest.mark.slow
def test_bcap_samples_sit_on_the_slave_cycles_whatever_the_logger_drops(short, vp):
    """An RC8's samples (a fresh row every 8 cycles, status_from_simulation's b-CAP form)
    are placed by the engine's cycle: 8 ms apart, 125 to a 1 s period. A reply a cycle
    late lands in its own slave cycle, and rows the logger dropped leave those samples
    missing without moving any other."""
    e, log = short
    st = ident.status_from_simulation(log, vp, current_readback=True, current_quantum=1e-3, sample_cycles=8)
    a = ident.run_from_status(st, e, vp)
    assert a.dt == 8e-3 and a.samples_per_period == 125 and a.torque_source.startswith("measured")
    assert a.present.all() and a.period_ok.all()
    rng = np.random.default_rng(3)
    late = dict(st)
    fresh = np.flatnonzero(st["drive_fresh"])
    k = rng.choice(fresh[5:-5], 20, replace=False)
    for f in ("drive_fresh", "q", "current_meas"):
        late[f] = st[f].copy()
        late[f][k + 1] = st[f][k]
    late["drive_fresh"][k] = False
    b = ident.run_from_status(late, e, vp)
    np.testing.assert_array_equal(b.q, a.q)
    np.testing.assert_array_equal(b.phase, a.phase)
    drop = np.ones(len(st["cycle"]), bool)
    drop[rng.choice(np.arange(16, len(drop) - 16), 300, replace=False)] = False
    c = ident.run_from_status({f: v[drop] for f, v in st.items()}, e, vp, allow_gaps=True)
    assert len(c.q) == len(a.q) and c.missing == int((~drop[fresh]).sum()) > 0
    np.testing.assert_array_equal(c.phase, a.phase)
    np.testing.assert_array_equal(c.q[c.present], a.q[c.present])


CURRENT_QUANTUM = 1e-3  # [A] the emulated RC8's readback resolution (docs/identification.md: about 12 bits over +-2 A)


def _bcap_rc8_run(procs, tmp_path, exc, name, emu_extra=()):
    """One excitation over b-CAP slave mode on an emulated RC8
    (engine_procs.bcap_rc8_identification_run, at CURRENT_QUANTUM): returns (the log file, the
    emulator's b-CAP stats), the emulator's speed check and error word asserted clean."""
    log_path, stats = bcap_rc8_identification_run(procs, tmp_path, exc, name, CURRENT_QUANTUM, emu_extra)
    assert stats["controller"] == "rc8" and stats["current_quantum"] == CURRENT_QUANTUM
    assert stats["speed_errors"] == 0 and stats["error"] == 0, (stats["speed_errors"], hex(stats["error"]))
    print(
        f"  {name}: {stats['moves']} targets, {stats['stall_steps']} across an emulator stall, "
        f"{stats['predicted_steps']} cycles without a target that took the last step"
    )
    return log_path, stats


def _stamped(st: dict, lose_every_s: float, lose_ms: int) -> dict:
    """st (status_from_simulation's b-CAP form) with the controller's time stamps of a
    controller that lost lose_ms of its time every lose_every_s: its stamps step short there,
    and the arm is on the engine's clock after each (as after the emulated RC8's catch-up)."""
    out = dict(st)
    cyc = np.asarray(st["cycle"], np.int64)
    lost = (cyc // int(lose_every_s * 1000)) * lose_ms
    out["drive_stamp_us"] = np.where(st["drive_fresh"], (cyc + 5000 - lost) * 1000, -1).astype(np.int64)
    return out


@pytest.mark.slow
def test_stamps_of_a_controller_that_lost_time_neither_rescale_nor_shift_the_samples(short, vp):
    """The controller's stamps place the samples within their segments (between two slips),
    and the rate of its clock is fitted there, never across a slip: a controller that lost
    6 ms every 1.37 s (its host held it, as the emulated RC8's on a loaded machine) must
    not rescale the run's time. The rate was fitted across the whole run before: here
    0.9934, every qdd 1.44 % off; on a host that held the emulator 10 ms every 0.5 s, 0.982.
    Each segment sits on its slots, so replies read a cycle late (a loaded engine) move
    nothing either (an offset taken on the reply cycles moved segments by 0.5-1 ms: qdd 1.96 %
    off, review of the change). Left out: STAMP_GUARD slots before each slip, and after it
    STAMP_GUARD plus catch_up_cycles() per slave cycle lost, exactly."""
    e, log = short
    st = ident.status_from_simulation(log, vp, current_readback=True, current_quantum=1e-3, sample_cycles=8)
    a = ident.run_from_status(st, e, vp)
    sst = _stamped(st, 1.37, 6)
    b = ident.run_from_status(sst, e, vp)
    assert b.stamped == len(b.q) and a.unsteady == 0
    slips = int(st["cycle"].max() // 1370)  # inside the run, none near its ends
    _, qd_e, _ = e.trajectory().evaluate(np.arange(0.0, e.period, 8e-3))
    c = ident.catch_up_cycles(float((np.abs(qd_e) / vp.qd_max).max()))
    guard = 2 * ident.STAMP_GUARD + 2 + int(np.ceil(c * 6 / 8))  # the two slots of the slip, and the catch-up
    assert b.unsteady == slips * guard, (b.unsteady, slips, guard)
    a.good = a.good & b.good  # the same samples left out: what differs is the clock alone
    da, db = ident.process(a), ident.process(b)
    assert len(db.t) == len(da.t) and (db.count == da.count).all()
    rel = np.sqrt(np.mean((db.qdd - da.qdd) ** 2)) / np.sqrt(np.mean(da.qdd**2))
    print(f"stamps of a controller that lost 6 ms every 1.37 s: qdd {100 * rel:.3f} % off the stamp-free run")
    assert rel < 2e-3, rel
    # replies read one engine cycle late at random (the slot is the same): nothing moves
    rng = np.random.default_rng(4)
    late = {f: np.asarray(v).copy() for f, v in sst.items()}
    fresh = np.flatnonzero(sst["drive_fresh"])
    k = rng.choice(fresh[5:-5], len(fresh) // 3, replace=False)  # a minority: the residue of the replies stays 0
    for f in ("drive_fresh", "q", "current_meas", "drive_stamp_us"):
        late[f][k + 1] = sst[f][k]
    late["drive_fresh"][k] = False
    late["drive_stamp_us"][k] = -1
    c_ = ident.run_from_status(late, e, vp)
    np.testing.assert_array_equal(c_.q, b.q)
    np.testing.assert_array_equal(c_.good, b.good)


@pytest.mark.slow
def test_the_catch_up_guard_follows_the_time_the_controller_lost():
    """After a slip where the controller lost time (its stamps step short: its host held
    it), the arm is behind the targets sent meanwhile, and catch_up m more slots per slave
    cycle lost are not steady; where the engine lost time (the stamps step long) the arm
    is not behind, and only STAMP_GUARD is. The first version counted the loss the other
    way round (review). A glitch at the first sample loses nothing."""
    K, G, T = 600, ident.STAMP_GUARD, 8000
    slot = np.arange(K)
    q = np.sin(np.linspace(0, 6, K))[:, None] * np.ones((1, 6))
    for lose_ms, caught in ((6, True), (37, True), (-6, False)):
        s = slot * T + 10**6
        s[300:] -= lose_ms * 1000  # the controller's clock behind the slots by lose_ms from slot 300
        _, _, kept, steady = runs._on_stamps(s.astype(np.int64), slot, 8, q, q, catch_up=6.5)
        extra = int(np.ceil(6.5 * lose_ms / 8)) if caught else 0
        gap = 1 if lose_ms < 8 else 2  # 37 ms: the first stamp after it steps back, and is left out
        assert (~steady).sum() == 2 * G + gap + 1 + extra, (lose_ms, (~steady).sum(), 2 * G + gap + 1 + extra)
        assert steady[: 300 - G - 1].all() and steady[300 + gap + G + extra :].all()
    s = slot * T + 10**6
    s[0] -= 10**6  # a first stamp a second off
    _, _, kept, steady = runs._on_stamps(s.astype(np.int64), slot, 8, q, q, catch_up=6.5)
    assert not kept[0] and kept[1:].all() and steady.all()


@pytest.mark.slow
def test_broken_stamps_are_left_out_or_the_slots_alone_place_the_samples(short, vp):
    """Stamps that are not a clock do not crash the placement, move the run or drop its
    rest: no stamp at all (an RC7M, time_stamp false: -1) and stamps with no relation to
    the slots fall back to the slots; one stamp 1000 s off (a glitch) leaves that one sample
    out, and the rest are placed as without it."""
    e, log = short
    st = ident.status_from_simulation(log, vp, current_readback=True, current_quantum=1e-3, sample_cycles=8)
    a = ident.run_from_status(st, e, vp)
    none = dict(st, drive_stamp_us=np.full(len(st["cycle"]), -1, np.int64))
    b = ident.run_from_status(none, e, vp)
    assert b.stamped == 0 and b.unsteady == 0
    np.testing.assert_array_equal(b.q, a.q)
    rng = np.random.default_rng(5)
    noise = dict(
        st,
        drive_stamp_us=np.where(st["drive_fresh"], np.cumsum(rng.integers(1, 20000, len(st["cycle"]))), -1).astype(
            np.int64
        ),
    )
    c = ident.run_from_status(noise, e, vp)
    assert c.stamped == 0 and c.unsteady == 0  # not a clock: the slots alone
    np.testing.assert_array_equal(c.q, a.q)
    good = _stamped(st, 1000.0, 0)  # steady stamps, no loss
    g = ident.run_from_status(good, e, vp)
    fresh = np.flatnonzero(st["drive_fresh"])
    glitch = dict(good, drive_stamp_us=good["drive_stamp_us"].copy())
    glitch["drive_stamp_us"][fresh[300]] += 10**9
    h = ident.run_from_status(glitch, e, vp)
    assert g.stamped == len(g.q) and h.stamped == len(g.q) - 1 and h.unsteady == g.unsteady == 0
    ok = np.arange(len(g.q)) != 300 - (fresh[0] // 8)
    np.testing.assert_array_equal(h.q[ok], g.q[ok])


@pytest.mark.process
@need_netns
def test_a_stalled_emulator_neither_jumps_its_arm_nor_faults_the_engine(procs, tmp_path, vp):
    """The emulated RC8's host held for 10 ms every 0.5 s (--host-stall-every, its ticks
    lost as on a loaded machine) while the validation excitation (to 78 % of the speed
    limits) streams over b-CAP mode 1. Targets the engine sent meanwhile overwrite each
    other, and the next one is several steps on: the emulator takes that excess up over
    the next cycles within 90 % of the speed limits (BcapServer::catch_up), as a
    controller that does not stall would never have had it; the engine reads the arm's
    speed over the controller's stamps (ControlCycle::step). Asserted: stalls crossed,
    no speed-limit error on the emulator, no fault in the engine, the excitation played
    to its end, and the engine's |qd| within the velocity limits (measured: at most 0.90
    of them, the catch-up's ceiling; 32 stall steps). Before (the step exempted from the
    limit and taken at once), stalls of the loaded machine faulted the engine
    (velocity_limit at 5.25 rad/s on joint 1) in 2 of 11 identification runs. At 20 ms
    every 0.25 s the arm falls behind faster than 90 % takes it up, and the engine's
    following-error check faults (27): that is the safe state, not asserted here."""
    held = ident.Excitation.load(D("ident/validation.json"))
    held.periods = 1
    log, stats = _bcap_rc8_run(
        procs, tmp_path, held, "stalled", emu_extra=("--host-stall-every", "0.5", "--host-stall-ms", "10")
    )
    assert stats["stall_steps"] >= 5, stats["stall_steps"]  # about 12 injected in slave mode; measured 15, 32
    st = read_log(log)["DENSORT_STATUS"]
    assert (np.asarray(st["fault_code"]) == 0).all(), np.unique(st["fault_code"])
    run = ident.read_run(log, held, vp, allow_gaps=True)  # not cut short
    assert run.unsteady > 0  # the stalls show as slips of the stamps
    qd = np.abs(np.asarray(st["qd"], float)[:, :6]).max(0)
    qd_max = np.array([d.qd_max for d in vp.drives])
    print(f"  peak |qd| / limit {(qd / qd_max).round(3)}")
    assert (qd <= qd_max).all(), (qd, qd_max)  # measured <= 0.90 of them: the catch-up's ceiling


def _fit_errors(data, vp, base, prior, truth):
    fit = ident.estimate(data, vp, base=base, prior=prior)
    W = base.columns(ident.regressor_matrix(vp, data)).reshape(-1, base.rank)
    return fit, ident.parameter_errors(fit.beta_sdp, truth, W, data.tau.ravel())


@pytest.mark.process
@need_netns
def test_bcap_rc8_position_mode_identifies_the_emulators_plant(procs, tmp_path, vp, base, prior):
    """The pipeline end to end over b-CAP position mode: the shipped identification
    excitation streamed to an emulated RC8 (its own servo tracks it), lcm-logger's file, the
    fit on the motor currents the RC8 reads back (8 ms samples, the mean current of each
    slave cycle, 1 mA quantum, each reply time-stamped by the controller), and a held-out
    run of the validation excitation. The truth is the emulator's plant, scenario
    thesis_noise: 1 kg payload, friction, quantised encoders, and 0.002 A of white current
    noise, which the emulator applies as the engine's simulated drive does.

    The bounds: on the held-out run R >= 0.999 and RMS < 2 % of peak on every joint; the
    median of the base parameters that carry >= 1 % of some joint's torque within 1 %; and
    what the quantum and the 8 ms sampling explain, measured alongside
    (status_from_simulation at 8 ms, the same quantum and plant), within 1 %: measured
    0.62 % (0.30-0.65 % over 13 seeds of the current noise, docs/identification.md).

    The worst base parameter is asserted within 2 %, not the 1 %: it is not within 1 % in
    every loaded run. Measured with this clock (the stamps' rate fitted within the segments
    between slips, docs/identification.md): 0.38 % on a quiet host, and with the emulator's
    host held (--host-stall-every / --host-stall-ms) 6 ms every 1.7 s 0.65 %, 12 ms every
    2.3 s 1.00 %. On those two logs the clock before (the rate fitted across the slips)
    gave 3.2 % and 6.5 %, and clean-clone runs of it 1.69, 1.85 and 4.17 %. Above 1 % it
    is a weakly excited combination (Izz_3 - Ixx_3 + Iyy_3 + ...), from the samples the
    catch-ups leave out (docs/identification.md, "What is not held")."""
    exc = ident.Excitation.load(D("ident/identification.json"))
    exc.periods = 8
    held = ident.Excitation.load(D("ident/validation.json"))
    held.periods = 3
    truth = ident.true_base_parameters("thesis_noise", base)
    # what the quantum explains: in-process, the same plant, sampling and quantum
    st = ident.status_from_simulation(
        ident.run_in_process(exc, "thesis_noise"),
        vp,
        current_readback=True,
        current_quantum=CURRENT_QUANTUM,
        sample_cycles=8,
    )
    _, err_q = _fit_errors(ident.process(ident.run_from_status(st, exc, vp)), vp, base, prior, truth)
    # the emulator
    run = ident.read_run(_bcap_rc8_run(procs, tmp_path, exc, "ident")[0], exc, vp, allow_gaps=True)
    assert run.torque_source.startswith("measured current") and run.dt == 8e-3 and run.samples_per_period == 625
    assert run.stamped >= 0.95 * len(run.q), (run.stamped, len(run.q))  # placed by the controller's stamps
    data = ident.process(run)
    assert data.decimate == 1 and len(data.t) >= 0.9 * 625, (data.decimate, len(data.t))
    fit, err = _fit_errors(data, vp, base, prior, truth)
    assert fit.kept == 1.0  # every equation (min_speed 0, the default)
    hrun = ident.read_run(_bcap_rc8_run(procs, tmp_path, held, "held")[0], held, vp, allow_gaps=True)
    hdata = ident.process(hrun)
    m = ident.torque_metrics(ident.predict(fit.robot, hdata), hdata.tau)
    print(
        f"b-CAP RC8: worst base parameter {100 * err.max():.3f} % ({base.names[int(err.argmax())]}), in-process at "
        f"the same quantum {100 * err_q.max():.3f} %; {run.missing} samples missing, {run.unsteady} left out beside "
        f"clock slips, periods usable {run.period_ok.astype(int)}; "
        f"held out R {m['R'].round(6)}, RMS / peak {(100 * m['rms_over_peak']).round(3)} %"
    )
    assert err_q.max() < 0.01, err_q.max()  # the quantum at 8 ms explains no relaxation (measured 0.62 %)
    Wj = base.columns(ident.regressor_matrix(vp, data))
    sig = ident.significant_parameters(truth, Wj, data.tau)
    rel = np.abs(fit.beta_sdp - truth)[sig] / np.abs(truth[sig])
    print(
        f"  the {sig.sum()} base parameters that matter: median {100 * np.median(rel):.2f} %, worst "
        f"{100 * rel.max():.2f} % ({np.array(base.names)[sig][int(rel.argmax())]})"
    )
    assert sig.sum() >= 25 and np.median(rel) < 0.01, np.median(rel)
    # the 1 % is not held in every loaded run (the docstring): 2 % guards the clock (measured
    # 0.38-1.00 % under held hosts, 3.2 and 6.5 % on the same logs with the rate fitted across slips)
    assert err.max() < 0.02, (err.max(), base.names[int(err.argmax())])
    assert (m["R"] >= 0.999).all(), m["R"]
    assert (m["rms_over_peak"] < 0.02).all(), m["rms_over_peak"]


@pytest.mark.process
@need_netns
def test_stream_drive_torque_mode_run_fits(short, procs, tmp_path, vp, base, prior):
    """Torque mode over the RC7M stream drive against the emulator (CT + PID): the log
    reads with the stream's timing (the command acts a tick later: 1.5 periods), and
    the fit on it predicts that run's torque. Periods the VM disturbed (a lost RC7M
    tick, a stale sample) are dropped, not averaged."""
    e, _ = short
    e6 = ident.Excitation(e.q0, e.a, e.b, e.frequency_hz, 6, e.info)
    exc_path = tmp_path / "exc.json"
    e6.save(exc_path)
    cfg = tmp_path / "stream.yaml"
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {D("scenarios/thesis.yaml")}
        gains: {D("gains/ident.yaml")}
        controller: ctpid
        start_q_deg: {np.degrees(e6.start).tolist()}
        excitation: {{file: {exc_path.name}, start_s: 0.5}}
        drive: {{type: stream, transport: udp, host: 127.0.0.1, port: 5010}}
    """)
    )
    # One run: lcm-logger may drop messages under load and the VM may hold the RC7M's tick;
    # the samples missing or stale are dropped from the average, not the run.
    log_path = tmp_path / "stream.lcmlog"
    logger = _rt_logger(procs, log_path)
    emu, sport, _ = procs.emulator(cfg, extra=["--realtime", "--watchdog-ms", "100"], stream="udp", bcap="off")
    eng = procs.engine(cfg, duration=7.5, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    assert eng.wait(40) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    run = ident.read_run(log_path, e6, vp, allow_gaps=True)  # what the logger dropped is missing, not a rerun
    data = ident.process(run)
    print(
        f"stream: periods wholly usable {run.period_ok.astype(int)}, {run.missing} samples missing from the log, "
        f"{len(data.t)} of {1000 // data.decimate} samples of the period kept, averaged over "
        f"{data.count.min()}-{data.count.max()} periods"
    )
    assert len(data.t) >= 0.8 * (1000 // data.decimate) and np.median(data.count) >= 2
    fit = ident.estimate(data, vp, base=base, prior=prior)
    m = ident.torque_metrics(ident.predict(fit.robot, data), data.tau)
    print(f"stream fit: R {m['R'].round(5)}, RMS / peak {(100 * m['rms_over_peak']).round(2)} %")
    assert (m["R"] >= 0.999).all(), m["R"]


@pytest.mark.slow
def test_excitation_files_are_strict_json(short, tmp_path):
    """The engine reads the excitation with nlohmann-json (docs/identification.md):
    a key written twice, NaN, a harmonic that is not a number, YAML are refused,
    naming the file and the field."""
    e, _ = short
    good = tmp_path / "good.json"
    e.save(good)
    text = good.read_text()
    d = json.loads(text)
    bad_a = json.loads(text)
    bad_a["a"][2][1] = "0.1"
    cases = {
        "dup.json": (text.replace('"periods":', '"periods": 2, "periods":', 1), "field 'periods': written twice"),
        "nan.json": (json.dumps(dict(d, frequency_hz=float("nan"))), "malformed JSON"),
        "str.json": (json.dumps(bad_a), r"field 'a\[2\]\[1\]': expected a number"),
        "float_periods.json": (json.dumps(dict(d, periods=2.5)), "field 'periods': expected an integer"),
        "yaml.json": ("format: densort-excitation\nversion: 1\n", "malformed JSON"),
    }
    _core.ExcitationTrajectory.load(str(good), 6)
    for name, (body, message) in cases.items():
        p = tmp_path / name
        p.write_text(body)
        with pytest.raises(ValueError, match=message):
            _core.ExcitationTrajectory.load(str(p), 6)
