"""LMI design and verification of the VS gains (SPEC §5, issue 5)."""
import numpy as np
import pytest

from densort import _core, lmi, experiments as ex
from densort.cli import main


def test_dissertation_certificate_is_rejected_for_the_stated_reason():
    P, F, alpha, A, B = lmi.thesis_certificate()
    v = lmi.verify(P, F, alpha, A, B)
    assert not v.ok
    assert v.min_eig_P > 0 and v.equality_residual == 0   # P > 0 and F = B^T P: the other conditions hold
    assert abs(v.finsler_max_eig - 2250) < 5, v.finsler_max_eig
    assert any("null space of B^T P" in r and "2249" in r for r in v.reasons), v.reasons
    # and no alpha rescues it: (L) stays indefinite however large alpha is
    for a in (1e2, 1e4, 1e6):
        assert not lmi.verify(P, F, np.full(6, a), A, B).ok


def test_200_random_stable_pid_sets_are_designed_and_verified():
    rng = np.random.default_rng(2026)
    for _ in range(200):
        kp, kv = rng.uniform(0.5, 200, 2)
        ki = rng.uniform(1e-3, 0.99) * kp * kv
        c = lmi.design_joint(kp, kv, ki, decay_rate=float(rng.uniform(0, 2)))
        v = lmi.verify(c.P, c.F, c.alpha, c.A, c.B, c.decay_rate, n_freq=300)
        assert v.ok, (kp, kv, ki, v.reasons)
        np.testing.assert_allclose(c.F, c.B.T @ c.P)
        assert abs(c.F[0, 2] - 0.90) < 1e-12   # the chosen scale


def test_sets_failing_routh_are_refused_with_a_clear_message():
    rng = np.random.default_rng(3)
    for _ in range(50):
        kp, kv = rng.uniform(0.5, 50, 2)
        ki = rng.uniform(1.01, 3) * kp * kv
        with pytest.raises(lmi.GainsError, match=r"Routh condition \(3\.21\)"):
            lmi.design_joint(kp, kv, ki)
    with pytest.raises(lmi.GainsError, match="ki > 0"):
        lmi.design_joint(80, 80, 0)
    with pytest.raises(lmi.GainsError, match="joint 3"):
        lmi.design_arm([80] * 6, [80] * 6, [4, 4, -1, 4, 4, 4])


def test_full_18_state_design_verifies_and_certifies_larger_alpha():
    c = lmi.design_arm([80, 60, 80, 40, 40, 30], [80, 70, 80, 50, 50, 40], [4, 3, 4, 2, 2, 1], per_joint=False)
    assert c.P.shape == (18, 18)
    assert lmi.verify(c.P, c.F, c.alpha, c.A, c.B, c.decay_rate).ok
    assert lmi.verify(c.P, c.F, 10 * c.alpha, c.A, c.B, c.decay_rate).ok   # (L) is monotone in alpha


def test_verifier_catches_tampered_certificates():
    c = lmi.design_joint(80, 80, 4)
    P = c.P.copy(); P[0, 1] += 1.0; P[1, 0] += 1.0
    assert not lmi.verify(P, c.F, c.alpha, c.A, c.B).ok                   # F != B^T P no longer
    assert "B^T P = F" in " ".join(lmi.verify(c.P, c.F * 1.5, c.alpha, c.A, c.B).reasons)
    assert not lmi.verify(-c.P, -c.F, c.alpha, c.A, c.B).ok               # not positive definite
    assert not lmi.verify(c.P, c.F, 0.0 * c.alpha, c.A, c.B, decay_rate=5.0).ok


def test_designed_gains_keep_the_vs_bounds_in_the_thesis_scenario(tmp_path):
    out = tmp_path / "designed.yaml"
    assert main(["lmi", "design", "-o", str(out)]) == 0
    assert main(["lmi", "verify", str(out)]) == 0
    peaks = {}
    for name in ("ctpid_vs_2s", "ctpid_vs_10s"):
        rows = ex.run_experiment(name, "thesis", gains=str(out))["metrics"]
        peaks[name] = max(r["peak_deg"] for r in rows)
    assert peaks["ctpid_vs_2s"] < 2.5 and peaks["ctpid_vs_10s"] < 1.0, peaks
    pid, vs, _ = _core.load_gains(str(out))   # the engine's C++ loader takes the file
    assert vs.F.shape == (6, 3)


def test_cli_verify_rejects_the_thesis_file_and_bad_files(tmp_path, capsys):
    from densort import data_path
    assert main(["lmi", "verify", str(data_path("gains/thesis.yaml"))]) == 1
    assert "REJECTED" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("pid: {kp: 80}\n")
    assert main(["lmi", "verify", str(bad)]) == 2


def test_beta_from_a_log_is_the_bound_times_the_margin():
    tau_err = np.array([[1.0, -3.0], [-2.0, 0.5]])
    np.testing.assert_allclose(lmi.size_beta_from_log(tau_err, 1.5), [3.0, 4.5])
    with pytest.raises(ValueError):
        lmi.size_beta_from_log(np.array([[np.nan, 1.0]]))
