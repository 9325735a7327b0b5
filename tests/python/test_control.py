"""Trajectories, estimator, controllers, plant and the SPEC §7 experiments."""
import numpy as np
import pytest

import densort
from densort import _core, experiments as ex

LIM = (np.radians([-160, -120, 20, -160, -120, -360]), np.radians([160, 120, 160, 160, 120, 360]))


# ---------------------------------------------------------------- quintic (SPEC §3)
def test_quintic_boundary_conditions_exact():
    tr = _core.QuinticTrajectory(*LIM)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    qf = q0 + np.radians([45, -30, 20, 10, 5, -60])
    tr.reset(q0)
    T, N = 2.0, 2000
    tr.set_target(qf, T)
    samples = [tr.step(T / N) for _ in range(N + 1)]   # sample k is q_d(k T / N)
    np.testing.assert_array_equal(samples[0][0], q0)    # starts exactly at the start state
    np.testing.assert_array_equal(samples[0][1], 0)
    np.testing.assert_array_equal(samples[0][2], 0)
    samples = samples[1:]
    q, qd, qdd = samples[-1]
    np.testing.assert_allclose(q, qf, atol=1e-12)
    np.testing.assert_array_equal(qd, 0)
    np.testing.assert_array_equal(qdd, 0)
    # Just after the start: q ~ q0, qd ~ 0, qdd ~ 0 (the closed form is O(t^3), O(t^2), O(t)).
    q1, qd1, qdd1 = samples[0]
    t = T / N
    dq = qf - q0
    np.testing.assert_allclose(q1, q0 + dq * (10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5), atol=1e-15)
    np.testing.assert_allclose(qdd1, dq / T**2 * (60 * t / T - 180 * (t / T) ** 2 + 120 * (t / T) ** 3), atol=1e-12)
    # Just before the end the acceleration is small and tends to 0 (boundary qdd(T) = 0 of the closed form).
    s = (N - 1) / N
    np.testing.assert_allclose(samples[-2][2], dq / T**2 * (60 * s - 180 * s**2 + 120 * s**3), atol=1e-9)
    # Holds afterwards.
    q2, qd2, _ = tr.step(0.5)
    np.testing.assert_array_equal(q2, qf)
    assert not tr.moving


def test_quintic_random_retargets_are_c2_continuous(rng):
    tr = _core.QuinticTrajectory(*LIM)
    tr.reset(np.radians([0, 0, 90, 0, 0, 0]))
    q, qd, qdd = tr.step(0.001)
    for k in range(300):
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
    assert np.abs(qn - q).max() < 1e-3          # continuous
    assert np.abs((q0 + 0.5) - q).max() > 0.2   # App. B would have jumped this far


@pytest.mark.parametrize("target,duration,reason", [
    (np.radians([0, 0, 10, 0, 0, 0]), 2.0, "outside the joint limits"),
    (np.radians([170, 0, 90, 0, 0, 0]), 2.0, "outside the joint limits"),
    ([0, 0, np.nan, 0, 0, 0], 2.0, "not finite"),
    (np.radians([0, 0, 90, 0, 0, 0]), -1.0, "duration"),
    (np.radians([0, 0, 90, 0, 0, 0]), 0.0, "duration"),
    (np.radians([0, 0, 90, 0, 0]), 2.0, "wrong number of joints"),
])
def test_bad_targets_are_refused_with_a_reason(target, duration, reason):
    tr = _core.QuinticTrajectory(*LIM)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    tr.reset(q0)
    with pytest.raises(ValueError, match=reason):
        tr.set_target(target, duration)
    q, qd, _ = tr.step(0.01)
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


def test_velocity_estimator_step_response_has_the_documented_cutoff():
    fc, dt = 100.0, 1e-3
    est = _core.VelocityEstimator(1, fc)
    est.reset([0.0])
    out = [est.update([k * dt * 1.0], dt)[0] for k in range(1, 50)]
    a = dt / (dt + 1 / (2 * np.pi * fc))
    np.testing.assert_allclose(out[:10], 1 - (1 - a) ** np.arange(1, 11), atol=1e-12)


def test_velocity_estimator_uses_the_real_step_after_lost_samples():
    """After lost frames or refused cycles the next sample comes h_k = age * dt
    later. Order 2 is the three-point backward difference for unequal steps,
    exact on a parabola; order 1 is the secant over h_k. Reading such a sample
    as one period later is what tripped the velocity limit (a 6 ms gap gave a
    2.7x spike through the 100 Hz filter on b-CAP, CI run 9)."""
    a, b = 3.0, -0.4                                    # q(t) = a t^2 + b t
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
    g = _core.PidGains(kp=[1] * 6, kv=[1] * 6, ki=[4] * 6, force=True)   # forced: accepted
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
    """SPEC §4.3: with e = q - q_d the VS term must oppose Y (subtracted)."""
    m = robot.model
    pid, vs = _core.PidGains(), _core.VsGains()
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
        c = _core.Controller(_core.ControllerKind.CTPID, m, pid, vs, point)   # default: half a period ahead
        out = c.compute(q, qd, q_d, qd_d, qdd_d, dt)
        np.testing.assert_allclose(out["tau"], robot.inverse_dynamics(qm + qdm * dt / 2, qdm + u * dt / 2, u),
                                   rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- scenarios, plant
def test_invalid_scenario_names_the_field(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: s\nplant: {robot: vp6242.urdf}\n")
    with pytest.raises(ValueError, match="vp6242.urdf: cannot open file"):
        _core.load_scenario(str(p))
    src = densort.data_path("scenarios/thesis.yaml").read_text()
    p.write_text(src.replace("robot: vp6242.urdf", f"robot: {densort.data_path('vp6242.urdf')}")
                 .replace("drive: vp6242_drive.yaml", f"drive: {densort.data_path('vp6242_drive.yaml')}")
                 .replace("mass_scale: [0.85, 1.15, 0.80, 1.20, 0.90, 1.10]", "mass_scale: [1, 1]"))
    with pytest.raises(ValueError, match=r"s.yaml:\d+: field 'model.mass_scale': expected 6 numbers, got 2"):
        _core.load_scenario(str(p))
    p.write_text(src.replace("mass: 1.0,", "mass: -1.0,").replace("robot: vp6242.urdf", f"robot: {densort.data_path('vp6242.urdf')}")
                 .replace("drive: vp6242_drive.yaml", f"drive: {densort.data_path('vp6242_drive.yaml')}"))
    with pytest.raises(ValueError, match="payload.mass|field 'payload'"):
        _core.load_scenario(str(p))
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        ex.scenario_path("nope")


def test_non_finite_plant_reports_a_fault_not_garbage():
    sc = _core.load_scenario(str(ex.scenario_path("thesis")))
    pid = _core.PidGains(kp=[1e12] * 6, kv=[1e12] * 6, ki=[1e12] * 6, force=True)
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, _core.VsGains(), force=True)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    # The 1e12 gains saturate at the torque limits, so the plant stays finite;
    # a plant that does go non-finite is tested in C++ (Safety.PlantGoingNonFinite...).
    sim.reset(q0 + 0.01, q0)
    log = sim.run([], 0.5)
    for k in ("q", "tau_cmd", "current"):
        assert np.isfinite(log[k]).all()
    assert np.abs(log["tau_cmd"]).max() <= sc.plant.tau_max.max() + 1e-9   # limits held
    assert log["saturated"].any()


def test_simulation_reset_refuses_non_finite_states():
    sc = _core.load_scenario(str(ex.scenario_path("thesis")))
    sim = _core.Simulation(sc, _core.ControllerKind.CT, _core.PidGains(), _core.VsGains())
    q_bad = np.radians([0, 0, 90, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        sim.reset(q_bad * np.nan, q_bad)


# ---------------------------------------------------------------- SPEC §7 in simulation
@pytest.fixture(scope="module")
def thesis_runs():
    beta = ex.size_beta("thesis")["beta"]
    return {name: ex.run_experiment(name, "thesis", beta=beta)["metrics"]
            for name in ("ctpid_2s", "ctpid_vs_2s", "ctpid_vs_10s", "ct_open_loop")}


def _peaks(rows):
    return np.array([r["peak_deg"] for r in rows])


def test_thesis_vs_peaks_within_the_dissertations_bounds(thesis_runs):
    assert _peaks(thesis_runs["ctpid_vs_2s"]).max() < 2.5
    assert _peaks(thesis_runs["ctpid_vs_10s"]).max() < 1.0


def test_thesis_vs_is_at_least_five_times_better_than_ctpid(thesis_runs):
    assert np.all(_peaks(thesis_runs["ctpid_vs_2s"]) <= _peaks(thesis_runs["ctpid_2s"]) / 5)


def test_thesis_open_loop_ct_error_exceeds_10_deg_within_10_s(thesis_runs):
    assert _peaks(thesis_runs["ct_open_loop"]).max() > 10.0


def test_beta_is_sized_from_the_measured_torque_error():
    s = ex.size_beta("thesis")
    assert np.all(s["beta"] >= s["printed"])
    assert np.all(s["beta"] >= s["margin"] * s["measured_bound"] - 1e-12)
    assert s["raised"].any()   # this scenario's joint-1 friction exceeds the printed 2 N m


def test_exact_scenario_ctpid_tracks_within_0_01_deg():
    log = ex.simulate("exact", "ctpid", 2.0)
    e = np.degrees(np.abs(log["q"] - log["q_ref"])).max(axis=0)
    assert np.all(e < 0.01), e


def test_simulation_is_deterministic():
    a = ex.simulate("thesis", "ctpid_vs", 2.0)
    b = ex.simulate("thesis", "ctpid_vs", 2.0)
    np.testing.assert_array_equal(a["q"], b["q"])
    np.testing.assert_array_equal(a["tau_cmd"], b["tau_cmd"])


def test_cli_experiment_writes_table_and_figure(tmp_path):
    from densort.cli import main
    assert main(["experiment", "ctpid_2s", "--out", str(tmp_path)]) == 0
    out = tmp_path / "thesis"
    assert "| 1 |" in (out / "metrics.md").read_text()
    assert (out / "ctpid_2s.png").stat().st_size > 10_000
    assert main(["experiment", "nope", "--out", str(tmp_path)]) == 2
