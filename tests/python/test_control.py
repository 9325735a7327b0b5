"""Trajectories, estimator, controllers, plant and the dissertation's experiments (§3.2, §7)."""

import numpy as np
import pytest

import densort
from densort import _core
from densort.sim import scenario_path, simulate
from densort.study import experiments as ex

LIM = (np.radians([-160, -120, 20, -160, -120, -360]), np.radians([160, 120, 160, 160, 120, 360]))


# ---------------------------------------------------------------- quintic (dissertation §2.4, App. B)
def test_quintic_boundary_conditions_exact():
    tr = _core.QuinticTrajectory(*LIM)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    qf = q0 + np.radians([45, -30, 20, 10, 5, -60])
    tr.reset(q0)
    T, N = 2.0, 2000
    tr.set_target(qf, T)
    samples = [tr.step(T / N) for _ in range(N + 1)]  # sample k is q_d(k T / N)
    np.testing.assert_array_equal(samples[0][0], q0)  # starts exactly at the start state
    np.testing.assert_array_equal(samples[0][1], 0)
    np.testing.assert_array_equal(samples[0][2], 0)
    samples = samples[1:]
    q, qd, qdd = samples[-1]
    np.testing.assert_allclose(q, qf, atol=1e-12)
    np.testing.assert_array_equal(qd, 0)
    np.testing.assert_array_equal(qdd, 0)
    # Just after the start: q ~ q0, qd ~ 0, qdd ~ 0 (the closed form is O(t^3), O(t^2), O(t)).
    q1, _qd1, qdd1 = samples[0]
    t = T / N
    dq = qf - q0
    np.testing.assert_allclose(q1, q0 + dq * (10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5), atol=1e-15)
    np.testing.assert_allclose(qdd1, dq / T**2 * (60 * t / T - 180 * (t / T) ** 2 + 120 * (t / T) ** 3), atol=1e-12)
    # Just before the end the acceleration is small and tends to 0 (boundary qdd(T) = 0 of the closed form).
    s = (N - 1) / N
    np.testing.assert_allclose(samples[-2][2], dq / T**2 * (60 * s - 180 * s**2 + 120 * s**3), atol=1e-9)
    # Holds afterwards.
    q2, _qd2, _ = tr.step(0.5)
    np.testing.assert_array_equal(q2, qf)
    assert not tr.moving


def test_quintic_random_retargets_are_c2_continuous(rng):
    tr = _core.QuinticTrajectory(*LIM)
    tr.reset(np.radians([0, 0, 90, 0, 0, 0]))
    q, qd, qdd = tr.step(0.001)
    for _k in range(300):
        for _ in range(rng.integers(1, 200)):
            q, qd, qdd = tr.step(0.001)
        target = rng.uniform(LIM[0] * 0.8 + LIM[1] * 0.2, LIM[0] * 0.2 + LIM[1] * 0.8)
        tr.set_target(target, float(rng.uniform(0.2, 3.0)))
        qn, qdn, qddn = tr.step(1e-12)  # the new polynomial at tau -> 0
        assert np.abs(qn - q).max() <= 1e-9
        assert np.abs(qdn - qd).max() <= 1e-9
        assert np.abs(qddn - qdd).max() <= 1e-9
        q, qd, qdd = qn, qdn, qddn


def test_app_b_would_jump_but_densort_does_not():
    """App. B restarts from the previous target: mid-move that jumps by the distance still to go."""
    tr = _core.QuinticTrajectory(*LIM)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    tr.reset(q0)
    tr.set_target(q0 + 0.5, 2.0)
    for _ in range(1000):
        q, *_ = tr.step(0.001)
    tr.set_target(q0 - 0.2, 2.0)
    qn, *_ = tr.step(0.001)
    assert np.abs(qn - q).max() < 1e-3  # continuous
    assert np.abs((q0 + 0.5) - q).max() > 0.2  # App. B would have jumped this far


@pytest.mark.parametrize(
    "target,duration,reason",
    [
        (np.radians([0, 0, 10, 0, 0, 0]), 2.0, "outside the joint limits"),
        (np.radians([170, 0, 90, 0, 0, 0]), 2.0, "outside the joint limits"),
        ([0, 0, np.nan, 0, 0, 0], 2.0, "not finite"),
        (np.radians([0, 0, 90, 0, 0, 0]), -1.0, "duration"),
        (np.radians([0, 0, 90, 0, 0, 0]), 0.0, "duration"),
        (np.radians([0, 0, 90, 0, 0]), 2.0, "wrong number of joints"),
    ],
)
def test_bad_targets_are_refused_with_a_reason(target, duration, reason):
    tr = _core.QuinticTrajectory(*LIM)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    tr.reset(q0)
    with pytest.raises(ValueError, match=reason):
        tr.set_target(target, duration)
    q, _qd, _ = tr.step(0.01)
    np.testing.assert_array_equal(q, q0)  # unchanged, not clamped
    assert not tr.moving


# ---------------------------------------------------------------- estimator
def test_velocity_estimator_tracks_a_ramp_through_quantisation():
    quantum = np.radians(1 / 43690.66667)
    est = _core.VelocityEstimator(1, 100.0)
    est.reset([0.0])
    v = 0.7
    for k in range(1, 200):
        qd = est.update([np.round(v * k * 1e-3 / quantum) * quantum], 1e-3)
    assert abs(qd[0] - v) < 2 * quantum / 1e-3


def test_velocity_estimator_low_pass_is_the_exact_discretisation_of_its_cutoff():
    """A constant raw velocity (a ramp in q) through the low-pass: the output is the
    continuous first-order response 1 - exp(-2 pi f_c t) sampled exactly, for any
    steps (docs/model.md): the pole is at f_c, not at the backward-Euler 77.6 Hz."""
    fc, dt = 100.0, 1e-3
    est = _core.VelocityEstimator(1, fc, 1)
    est.reset([0.0])
    out = [est.update([k * dt * 1.0], dt)[0] for k in range(1, 50)]
    np.testing.assert_allclose(out, 1 - np.exp(-2 * np.pi * fc * dt * np.arange(1, 50)), rtol=0, atol=1e-12)
    steps = np.array([1, 1, 3, 1, 5, 2, 1, 8]) * 1e-3  # lost samples: the same continuous response
    est = _core.VelocityEstimator(1, fc, 1)
    est.reset([0.0])
    t = np.cumsum(steps)
    out = [est.update([tk], h)[0] for tk, h in zip(t, steps)]
    np.testing.assert_allclose(out, 1 - np.exp(-2 * np.pi * fc * t), rtol=0, atol=1e-12)
    # the backward-Euler gain dt / (dt + tau) it replaced had its pole at 77.6 Hz
    a_be = dt / (dt + 1 / (2 * np.pi * fc))
    assert abs(-np.log(1 - a_be) / (2 * np.pi * dt) - 77.6) < 0.05


def test_velocity_estimator_uses_the_real_step_after_lost_samples():
    """After lost frames or refused cycles the next sample comes h_k = age * dt
    later. Order 2 is the three-point backward difference for unequal steps,
    exact on a parabola; order 1 is the secant over h_k. Reading such a sample
    as one period later is what tripped the velocity limit (a 6 ms gap gave a
    2.7x spike through the 100 Hz filter on b-CAP, CI run 9)."""
    a, b = 3.0, -0.4  # q(t) = a t^2 + b t
    steps = np.array([1, 1, 3, 1, 5, 2, 1, 8, 1]) * 1e-3
    t = np.concatenate([[0.0], np.cumsum(steps)])
    for order in (1, 2):
        est = _core.VelocityEstimator(1, 0.0, order)
        est.reset([0.0])
        for k in range(1, len(t)):
            qd = est.update([a * t[k] ** 2 + b * t[k]], steps[k - 1])[0]
            if order == 2 and k >= 2:
                assert qd == pytest.approx(2 * a * t[k] + b, rel=1e-9, abs=1e-12)
            if order == 1:
                assert qd == pytest.approx(a * (t[k] + t[k - 1]) + b, rel=1e-9, abs=1e-12)
    # the equal-step case is still (3 q_k - 4 q_k-1 + q_k-2) / 2 dt
    est = _core.VelocityEstimator(1, 0.0, 2)
    est.reset([0.0])
    est.update([0.001], 1e-3)
    assert est.update([0.004], 1e-3)[0] == pytest.approx((3 * 0.004 - 4 * 0.001 + 0) / 2e-3, rel=1e-12)


# ---------------------------------------------------------------- controllers
def test_pid_gains_failing_routh_are_refused():
    with pytest.raises(ValueError, match=r"joint 1 .*Routh condition \(3\.21\)"):
        _core.PidGains(kp=[1] * 6, kv=[1] * 6, ki=[4] * 6)
    with pytest.raises(ValueError, match="Routh"):
        _core.PidGains(ki=[0] * 6)
    g = _core.PidGains(kp=[1] * 6, kv=[1] * 6, ki=[4] * 6, force=True)  # forced: accepted
    assert g.ki[0] == 4


def test_gains_file_errors_name_the_field(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("pid: {kp: 1, kv: 1, ki: 4}\n")
    with pytest.raises(ValueError, match="g.yaml: pid gains of joint 1"):
        _core.load_gains(str(p))
    p.write_text("vs: {alpha: [1, 2, 3]}\n")
    with pytest.raises(ValueError, match=r"g.yaml:\d+: field 'vs.alpha': expected 6 numbers, got 3"):
        _core.load_gains(str(p))
    p.write_text("vs: {boundary_layer: -1}\n")
    with pytest.raises(ValueError, match="boundary_layer' must be > 0"):
        _core.load_gains(str(p))


def test_vs_correction_opposes_Y(robot):
    """§7.2: with e = q - q_d the VS term must oppose Y (subtracted); the dissertation's
    law adds it to the torque."""
    m = robot.model
    pid, vs = _core.PidGains(), _core.VsGains()
    assert vs.injection == "torque"  # the dissertation's gains are its law's
    ct = _core.Controller(_core.ControllerKind.CTPID, m, pid, vs)
    cv = _core.Controller(_core.ControllerKind.CTPID_VS, m, pid, vs)
    q_d = np.radians([0, 0, 90, 0, 0, 0])
    q = q_d + np.radians(0.5)
    a = ct.compute(q, np.zeros(6), q_d, np.zeros(6), np.zeros(6))
    b = cv.compute(q, np.zeros(6), q_d, np.zeros(6), np.zeros(6))
    Y = b["Y"]
    np.testing.assert_allclose(Y, 1.73 * b["eps"] + 2.05 * b["e"], rtol=1e-12)
    assert np.all(Y > 0)
    expected = a["tau"] - vs.alpha * Y - vs.beta * Y / (np.abs(Y) + vs.boundary_layer)
    np.testing.assert_allclose(b["tau"], expected, rtol=1e-12, atol=1e-12)
    assert np.all(b["tau"] < a["tau"])


def test_model_injection_puts_the_vs_term_inside_M_hat(robot):
    """Certified law (docs/lmi.md): tau = M_hat (u + v) + N_hat = rne_hat(x, u + v),
    v = -alpha Y - beta sgn_delta(Y) an acceleration, at the half-step point of u + v."""
    m = robot.model
    pid = _core.PidGains()
    vs = _core.VsGains(
        F=[19.3, 20.8, 0.9], alpha=[1.9] * 6, beta=[70, 70, 160, 160, 230, 70], boundary_layer=0.2, injection="model"
    )
    assert vs.injection == "model"
    c = _core.Controller(_core.ControllerKind.CTPID_VS, m, pid, vs)
    q_d, qd_d, qdd_d = np.radians([10, 20, 90, 0, 30, 0]), np.full(6, 0.2), np.full(6, 0.5)
    q, qd = q_d + 0.01, qd_d - 0.03
    dt = 1e-3
    out = c.compute(q, qd, q_d, qd_d, qdd_d, dt)
    eps = (q - q_d) * dt
    u = qdd_d - 80 * (qd - qd_d) - 80 * (q - q_d) - 4 * eps
    Y = 19.3 * eps + 20.8 * (q - q_d) + 0.9 * (qd - qd_d)
    v = -vs.alpha * Y - vs.beta * Y / (np.abs(Y) + 0.2)
    np.testing.assert_allclose(out["Y"], Y, rtol=1e-12)
    w = u + v
    np.testing.assert_allclose(
        out["tau"], robot.inverse_dynamics(q + qd * dt / 2, qd + w * dt / 2, w), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(out["tau"], out["tau_model"], rtol=0, atol=0)  # nothing added outside the model
    with pytest.raises(ValueError, match="injection: expected 'model'"):
        _core.VsGains(injection="sideways")


def test_gains_file_injection_is_read_and_checked(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("vs: {injection: model}\n")
    assert _core.load_gains(str(p))[1].injection == "model"
    p.write_text("vs: {alpha: 1}\n")
    assert _core.load_gains(str(p))[1].injection == "torque"  # absent: the dissertation's, as every absent field
    p.write_text("vs: {injection: inside}\n")
    with pytest.raises(ValueError, match=r"g.yaml:\d+: field 'vs.injection': expected 'model'"):
        _core.load_gains(str(p))
    assert _core.load_gains(str(densort.data_path("gains/thesis.yaml")))[1].injection == "torque"
    assert _core.load_gains(str(densort.data_path("gains/certified.yaml")))[1].injection == "model"


def test_ct_pid_is_one_rne_call_at_the_chosen_point(robot):
    m = robot.model
    pid, vs = _core.PidGains(), _core.VsGains()
    q_d, qd_d, qdd_d = np.radians([10, 20, 90, 0, 30, 0]), np.full(6, 0.2), np.full(6, 0.5)
    q, qd = q_d + 0.01, qd_d - 0.03
    for point, (qm, qdm) in [(_core.ModelPoint.ACTUAL, (q, qd)), (_core.ModelPoint.DESIRED, (q_d, qd_d))]:
        dt = 1e-3
        u = qdd_d - 80 * (qd - qd_d) - 80 * (q - q_d) - 4 * (q - q_d) * dt
        c = _core.Controller(_core.ControllerKind.CTPID, m, pid, vs, point)
        c.half_step_prediction = False
        out = c.compute(q, qd, q_d, qd_d, qdd_d, dt)
        np.testing.assert_allclose(out["tau"], robot.inverse_dynamics(qm, qdm, u), rtol=1e-12, atol=1e-12)
        c = _core.Controller(_core.ControllerKind.CTPID, m, pid, vs, point)  # default: half a period ahead
        out = c.compute(q, qd, q_d, qd_d, qdd_d, dt)
        np.testing.assert_allclose(
            out["tau"], robot.inverse_dynamics(qm + qdm * dt / 2, qdm + u * dt / 2, u), rtol=1e-12, atol=1e-12
        )


# ---------------------------------------------------------------- scenarios, plant
def test_invalid_scenario_names_the_field(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: s\nplant: {robot: vp6242.urdf}\n")
    with pytest.raises(ValueError, match="vp6242.urdf: cannot open file"):
        _core.load_scenario(str(p))
    src = densort.data_path("scenarios/thesis.yaml").read_text()
    p.write_text(
        src.replace("robot: vp6242.urdf", f"robot: {densort.data_path('vp6242.urdf')}")
        .replace("drive: vp6242_drive.yaml", f"drive: {densort.data_path('vp6242_drive.yaml')}")
        .replace("mass_scale: [0.85, 1.15, 0.80, 1.20, 0.90, 1.10]", "mass_scale: [1, 1]")
    )
    with pytest.raises(ValueError, match=r"s.yaml:\d+: field 'model.mass_scale': expected 6 numbers, got 2"):
        _core.load_scenario(str(p))
    p.write_text(
        src.replace("mass: 1.0,", "mass: -1.0,")
        .replace("robot: vp6242.urdf", f"robot: {densort.data_path('vp6242.urdf')}")
        .replace("drive: vp6242_drive.yaml", f"drive: {densort.data_path('vp6242_drive.yaml')}")
    )
    with pytest.raises(ValueError, match="payload.mass|field 'payload'"):
        _core.load_scenario(str(p))
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        scenario_path("nope")


def test_non_finite_plant_reports_a_fault_not_garbage():
    sc = _core.load_scenario(str(scenario_path("thesis")))
    pid = _core.PidGains(kp=[1e12] * 6, kv=[1e12] * 6, ki=[1e12] * 6, force=True)
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, _core.VsGains(), force=True)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    # The 1e12 gains saturate at the torque limits, so the plant stays finite;
    # a plant that does go non-finite is tested in C++ (Safety.PlantGoingNonFinite...).
    sim.reset(q0 + 0.01, q0)
    log = sim.run([], 0.5)
    for k in ("q", "q_true", "tau_cmd", "current_cmd"):
        assert np.isfinite(log[k]).all()
    assert np.abs(log["tau_cmd"]).max() <= sc.plant.tau_max.max() + 1e-9  # limits held
    assert log["saturated"].any()


def test_simulation_reset_refuses_non_finite_states():
    sc = _core.load_scenario(str(scenario_path("thesis")))
    sim = _core.Simulation(sc, _core.ControllerKind.CT, _core.PidGains(), _core.VsGains())
    q_bad = np.radians([0, 0, 90, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        sim.reset(q_bad * np.nan, q_bad)


# ---------------------------------------------------------------- the dissertation's experiments in simulation
@pytest.fixture(scope="module")
def thesis_runs():
    beta = ex.size_beta("thesis")["beta"]
    names = (
        "ctpid_2s",
        "ctpid_10s",
        "ctpid_vs_2s",
        "ctpid_vs_10s",
        "ctpid_vs_thesis_2s",
        "ctpid_vs_thesis_10s",
        "ctpid_vs_app_e_2s",
        "ctpid_vs_app_e_10s",
    )
    return {
        name: ex.run_experiment(name, "thesis", beta=beta if ex.EXPERIMENTS[name].law == "thesis" else None)
        for name in names
    }


def _col(res, key="peak_deg"):
    return np.array([r[key] for r in res["metrics"]])


@pytest.mark.slow
def test_certified_law_meets_the_thesis_bounds_with_less_chatter_in_one_run(thesis_runs):
    """The certified law (VS term inside M_hat): every peak <= 1/5 of CT + PID's, < 2.5 deg
    on 2 s moves and < 1 deg on 10 s moves (measured max 0.53 and 0.24 deg), and a torque
    chatter (RMS of the cycle-to-cycle torque change in the holds) no larger than the
    dissertation's law's: per joint far below its App. E run (delta = 1e-13: 6-35 N m,
    certified 0.0005-0.014 N m), and over the arm below it at the same delta = 0.2."""
    r = thesis_runs
    for move in ("2s", "10s"):
        assert np.all(_col(r[f"ctpid_vs_{move}"]) <= _col(r[f"ctpid_{move}"]) / 5)
    assert _col(r["ctpid_vs_2s"]).max() < 2.5
    assert _col(r["ctpid_vs_10s"]).max() < 1.0
    for move in ("2s", "10s"):
        cert = _col(r[f"ctpid_vs_{move}"], "chatter_Nm")
        assert np.all(cert <= _col(r[f"ctpid_vs_app_e_{move}"], "chatter_Nm") / 100)
        arm = lambda c: float(np.sqrt(np.mean(c**2)))
        assert arm(cert) <= arm(_col(r[f"ctpid_vs_thesis_{move}"], "chatter_Nm")), move
    assert all(
        not (res["log"]["saturated"].any()) for k, res in r.items() if k.startswith("ctpid_vs_") and "app_e" not in k
    )


@pytest.mark.slow
def test_dissertations_law_at_the_chosen_layer_keeps_its_bounds(thesis_runs):
    """Measured 1.03 and 0.43 deg."""
    r = thesis_runs
    assert _col(r["ctpid_vs_thesis_2s"]).max() < 2.5 and _col(r["ctpid_vs_thesis_10s"]).max() < 1.0
    assert np.all(_col(r["ctpid_vs_thesis_2s"]) <= _col(r["ctpid_2s"]) / 5)


@pytest.mark.slow
def test_beta_is_sized_from_the_measured_torque_error():
    s = ex.size_beta("thesis")
    assert np.all(s["beta"] >= s["printed"])
    assert np.all(s["beta"] >= s["margin"] * s["measured_bound"] - 1e-12)
    assert s["raised"].any()  # this scenario's joint-1 friction exceeds the printed 2 N m


# ---------------------------------------------------------------- the open loop (§3.2) and the hard stops
@pytest.fixture(scope="module")
def open_loop():
    return {e: ex.run_experiment(name)["log"] for e, name in ((1.0, "ct_open_loop"), (0.0, "ct_open_loop_no_error"))}


def test_open_loop_ct_stays_on_track_only_without_initial_error(open_loop):
    """§3.2's claim, exact model: with no initial error CT follows the trajectory; a 1°
    initial error grows. Over the first 3 s of the 10 s move the error-free run stays
    within 0.01° (measured 0.0014°) while the 1° run's error passes 5° (measured 114°:
    joint 2 falls onto its 120° stop) on a joint that really moved (not held by
    friction: the exact model compensates it)."""
    t = open_loop[0.0]["t"]
    k = np.searchsorted(t, 3.0)
    err = {e: np.degrees(np.abs(L["q_true"] - L["q_ref"]))[:k] for e, L in open_loop.items()}
    assert err[0.0].max() < 0.01, err[0.0].max()
    j = int(np.argmax(err[1.0][-1]))
    assert err[1.0][-1, j] > 5.0, err[1.0][-1]
    moved = np.degrees(np.abs(open_loop[1.0]["q_true"][k] - open_loop[1.0]["q_true"][0]))
    assert moved[j] > 5.0, moved
    # the 1 deg error plays its part: the same joint without it is 1000x closer to its path
    assert err[0.0][-1, j] * 1000 < err[1.0][-1, j]
    # after that the unstable open loop (joint 2 upright is an inverted pendulum) departs
    # from its path even without an initial error: docs/experiments.md
    assert np.degrees(np.abs(open_loop[0.0]["q_true"] - open_loop[0.0]["q_ref"])).max() > 1.0


def test_no_simulated_joint_passes_its_hard_stop(open_loop):
    """The 1° open-loop run drives joint 2 into its 120° stop (before the stops it ended
    160° from its start): it rests on the stop, never beyond."""
    L = open_loop[1.0]
    sc = _core.load_scenario(str(scenario_path("exact")))
    lo, hi = sc.plant.q_min, sc.plant.q_max
    assert L["stop_impacts"] >= 1
    assert np.all(L["q_true"] >= lo) and np.all(L["q_true"] <= hi)
    on = np.isclose(L["q_true"][:, 1], hi[1], rtol=0, atol=1e-12)
    assert on.sum() > 1000  # rests on it for more than a second
    assert np.all(np.abs(L["qd_true"][on, 1]) < 1e-9)  # at rest there


@pytest.mark.slow
def test_simulation_is_bit_identical_on_one_build():
    a = simulate("thesis", "ctpid_vs", 2.0)
    b = simulate("thesis", "ctpid_vs", 2.0)
    np.testing.assert_array_equal(a["q"], b["q"])
    np.testing.assert_array_equal(a["tau_cmd"], b["tau_cmd"])


# ---------------------------------------------------------------- reproducible results
@pytest.fixture(scope="module")
def fresh_metrics():
    beta = ex.size_beta("thesis")["beta"]
    beta_nn = ex.size_beta_nn("thesis")["beta"]
    out = {}
    for name, e in ex.EXPERIMENTS.items():
        b = beta_nn if e.controller == "nn_vs" else (beta if e.law == "thesis" else None)
        out[name] = (
            ex.run_experiment(name, "thesis", beta=b)["metrics"],
            ex.run_experiment(name, "thesis", beta=b, perturb=1e-11)["metrics"],
        )
    return out


@pytest.mark.slow
def test_fresh_run_reproduces_the_shipped_metrics_within_the_stated_tolerance(fresh_metrics):
    """docs/experiments/thesis/metrics.csv, shipped, against this build's run: every
    experiment, every metric within experiments.TOLERANCE (TOLERANCE_CHATTERING for the
    delta = 1e-13 runs, whose settling time is not compared)."""
    shipped = ex.read_metrics_csv(_docs_csv())
    assert set(shipped) == set(ex.EXPERIMENTS)
    bad = {
        name: ex.compare_metrics(fresh_metrics[name][0], shipped[name], ex.EXPERIMENTS[name].chattering)
        for name in ex.EXPERIMENTS
    }
    assert not any(bad.values()), {k: v for k, v in bad.items() if v}


@pytest.mark.slow
def test_metrics_are_robust_to_round_off_sized_changes(fresh_metrics):
    """A 1e-11 rad change of the start (another build's floating point does less) moves
    no metric beyond the stated tolerance: the reason one may hold any build to it."""
    for name, (a, b) in fresh_metrics.items():
        assert not ex.compare_metrics(b, a, ex.EXPERIMENTS[name].chattering), name


def _docs_csv():
    from pathlib import Path

    p = Path(__file__).resolve().parents[2] / "docs" / "experiments" / "thesis" / "metrics.csv"
    assert p.exists(), p
    return p


@pytest.mark.slow
def test_exact_scenario_ctpid_tracks_within_0_01_deg():
    log = simulate("exact", "ctpid", 2.0)
    e = np.degrees(np.abs(log["q_true"] - log["q_ref"])).max(axis=0)
    assert np.all(e < 0.01), e


@pytest.mark.slow
def test_cli_experiment_writes_table_and_figure(tmp_path):
    from densort.cli import main

    assert main(["experiment", "ctpid_2s", "--out", str(tmp_path)]) == 0
    out = tmp_path / "thesis"
    assert "| 1 |" in (out / "metrics.md").read_text()
    assert (out / "ctpid_2s.png").stat().st_size > 10_000
    assert main(["experiment", "nope", "--out", str(tmp_path)]) == 2


# ---------------------------------------------------------------- PD + gravity (a law added by the recipe)
def test_pd_gravity_is_registered_and_regulates_to_a_constant_target():
    """Takegaki and Arimoto (1981): tau = G_hat(q) - Kp e - Kd ed. With an
    exact model it regulates any constant target with zero steady-state error
    (the Lyapunov function is the kinetic energy plus e^T Kp e / 2), and at the
    target at rest its torque is exactly the model's gravity."""
    from densort.control import reasons

    assert reasons.CONTROLLERS["pd_gravity"] == 6
    assert any(name == "pd_gravity" and iface == "torque" for _, name, _, iface, _ in _core.controller_table())
    m = densort.vp6242()
    robot = densort.Dynamics(m)
    pid, vs = _core.PidGains(), _core.VsGains()
    c = _core.Controller(_core.ControllerKind.PD_GRAVITY, m, pid, vs)
    q = np.radians([10, 40, 100, -20, 30, 15])
    z = np.zeros(6)
    out = c.compute(q, z, q, z, z)
    np.testing.assert_allclose(out["tau"], robot.inverse_dynamics(q, z, z), atol=1e-12)  # = G(q)
    out2 = c.compute(q + 0.01, z, q, z, z)
    assert np.all(np.sign(out2["tau"] - robot.inverse_dynamics(q + 0.01, z, z)) == -1)  # pushes back
    with pytest.raises(ValueError, match="kp > 0 and kv > 0"):
        bad = _core.PidGains(kp=np.full(6, 80.0), kv=np.zeros(6), ki=np.full(6, 4.0), force=True)
        _core.Controller(_core.ControllerKind.PD_GRAVITY, m, bad, vs)


@pytest.mark.slow
def test_pd_gravity_in_the_engine_reaches_a_target_at_rest(tmp_path):
    """In the engine, on the exact model: the target is reached up to the
    Coulomb-friction dead band |e_i| <= tau_c,i / Kp,i (the law has no
    friction compensation), and exactly on a plant without friction."""
    import yaml

    d = densort.data_path
    drive = yaml.safe_load(d("vp6242_drive.yaml").read_text())
    for j in drive["joints"]:
        j["coulomb_friction"] = 0.0
    (tmp_path / "nofric_drive.yaml").write_text(yaml.safe_dump(drive))
    sc = yaml.safe_load(d("scenarios/exact.yaml").read_text())
    for part in ("plant", "model"):
        sc[part]["robot"] = str(d("vp6242.urdf"))
        sc[part]["drive"] = str(tmp_path / "nofric_drive.yaml")
    (tmp_path / "nofric.yaml").write_text(yaml.safe_dump(sc))
    target = np.radians([20, 30, 110, 10, 20, 10])
    robot = densort.Dynamics(densort.vp6242())
    kp = 80.0 * np.array([robot.mass_matrix(np.zeros(6))[i, i] for i in range(6)])  # Kp = M_ii(0) kp, the law's gains
    tau_c = np.array([j["coulomb_friction"] for j in yaml.safe_load(d("vp6242_drive.yaml").read_text())["joints"]])
    for scenario, bound in (
        (d("scenarios/exact.yaml"), np.degrees(tau_c / kp) * 1.05 + 0.01),
        (tmp_path / "nofric.yaml", np.full(6, 0.01)),
    ):
        with densort.Engine("engine/thesis.yaml", scenario=scenario) as eng:
            eng.select_controller("pd_gravity")
            eng.move(target, 2.0)
            eng.run(8.0)
            s = eng.status()
            assert s["controller"] == 6 and s["state"] == 1
            err = np.degrees(np.abs(s["q"] - target))
            assert np.all(err <= bound), (scenario, err, bound)
            assert np.degrees(np.abs(eng.log()["e"])).max() > 0.5  # it lags while moving (no feed-forward)


# ---------------------------------------------------------------- switching carries the integral's action
def _settled_ctpid(seconds=3.0):
    """CT + PID (3.5) on the thesis scenario (model 15-20 % off on purpose), after a move
    and `seconds` at rest: the integral holds the model error, with degrees of error left."""
    eng = densort.Engine("engine/thesis.yaml")
    eng.move([30, 20, 110, 10, 30, 0], 2.0, degrees=True)
    eng.run(seconds)
    return eng


def _err(eng):
    s = eng.status()
    return np.degrees(np.abs(s["q"] - s["q_ref"]))


@pytest.mark.parametrize("law, law_name", [(3, "ctpid_vs"), (2, "ctpid")])
def test_a_switch_at_rest_carries_the_model_error_the_integral_holds(law, law_name):
    """Switching laws carries the integral's action (docs/engine.md, "Switching laws and
    gains"), not eps: CT + PID held 6-8 deg of error with eps = error / ki, and the certified
    VS law took that eps to its sliding surface Y = F_eps eps + F_e e + F_ed ed = 0, i.e. to
    e = -0.93 eps: 33 deg. Now the error only shrinks after the switch."""
    eng = _settled_ctpid()
    if law_name == "ctpid":  # CT + PID -> open-loop CT -> CT + PID: CT has no integral, CT + PID starts at 0
        eng.select_controller("ct")
        eng.run(0.5)
    before = _err(eng)
    eng.log(clear=True)
    eng.select_controller(law_name)
    eng.run(1.5)
    log = eng.log()
    assert int(log["controller"][-1]) == law
    peak = np.degrees(np.abs(log["q"] - log["q_ref"])).max(axis=0)
    print(f"{law_name}: |e| at the switch {before.round(2)}, peak after {peak.round(2)} deg")
    if law_name == "ctpid_vs":
        assert before.max() > 4.0  # there was an error to carry (measured 6-8 deg)
        assert (peak <= before + 0.05).all(), (before, peak)  # it only shrinks (33 deg before the fix)
        assert _err(eng).max() < 1.0  # and the VS law takes it out (measured 0.4 deg)
    else:
        assert (peak < 45).all() and eng.state == "HOLDING"  # CT left a drift; PID takes over without a fault


def test_a_gain_change_at_rest_keeps_the_integrals_action():
    """ki / 4 at rest: eps x 4, so the integral still holds the model error and the arm goes
    on as it would have with the old gains; with eps kept, three quarters of what it held
    would be gone and the arm would sag."""
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/certified.yaml")))
    peaks = {}
    for change in (False, True):
        eng = _settled_ctpid()
        eng.log(clear=True)
        if change:
            eng.set_gains(_core.PidGains(np.asarray(pid.kp), np.asarray(pid.kv), np.asarray(pid.ki) / 4), vs)
        eng.run(0.5)
        log = eng.log()
        peaks[change] = np.degrees(np.abs(log["q"] - log["q_ref"])).max(axis=0)
    print(f"ki/4: peak |e| over the next 0.5 s {peaks[True].round(3)} deg, with the old gains {peaks[False].round(3)}")
    assert np.abs(peaks[True] - peaks[False]).max() < 0.1, peaks
