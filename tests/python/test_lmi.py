"""LMI design, verification and certification of the VS gains (docs/lmi.md)."""

from fractions import Fraction

import numpy as np
import pytest
import yaml

import densort
from densort import _core
from densort.cli import main
from densort.design import lmi
from densort.study import experiments as ex


# ---------------------------------------------------------------- an independent verifier, exact arithmetic
def _exact_pd(M) -> bool:
    """Exact positive definiteness of a symmetric rational matrix: every LDL^T pivot > 0."""
    M = [row[:] for row in M]
    n = len(M)
    for k in range(n):
        if M[k][k] <= 0:
            return False
        for i in range(k + 1, n):
            f = M[i][k] / M[k][k]
            for j in range(k, n):
                M[i][j] -= f * M[k][j]
    return True


def exact_certificate(P, F, alpha, A, decay_rate) -> bool:
    """The certificate's definition, decided exactly on the given floats (no numpy,
    no tolerance): P = P^T > 0, F = B^T P (B = e_3), and
    -( (A - alpha B F)^T P + P (A - alpha B F) + 2 lam P ) > 0."""
    n = 3
    Pq = [[Fraction(float(P[i][j])) for j in range(n)] for i in range(n)]
    if any(Pq[i][j] != Pq[j][i] for i in range(n) for j in range(n)):
        return False
    if any(Fraction(float(F[0][j])) != Pq[2][j] for j in range(n)):
        return False
    a, lam = Fraction(float(alpha)), Fraction(float(decay_rate))
    Aq = [[Fraction(float(A[i][j])) for j in range(n)] for i in range(n)]
    Fq = Pq[2]
    Acl = [[Aq[i][j] - (a * Fq[j] if i == 2 else 0) for j in range(n)] for i in range(n)]
    L = [
        [
            -(
                sum(Acl[k][i] * Pq[k][j] for k in range(n))
                + sum(Pq[i][k] * Acl[k][j] for k in range(n))
                + 2 * lam * Pq[i][j]
            )
            for j in range(n)
        ]
        for i in range(n)
    ]
    return _exact_pd(Pq) and _exact_pd(L)


def _random_gains(rng):
    """Routh-stable (kp, kv, ki) spread over many decades: kp in 1e-3..1e6, kv in 1e-3..1e4,
    ki = r kp kv with r in 1e-6..0.99 (log-uniform)."""
    kp = 10 ** rng.uniform(-3, 6)
    kv = 10 ** rng.uniform(-3, 4)
    ki = 10 ** rng.uniform(-6, np.log10(0.99)) * kp * kv
    return kp, kv, ki


@pytest.mark.slow
def test_300_random_gain_sets_agree_with_an_exact_verifier():
    """Every design verifies with both verifiers; and on tampered candidates (free
    entries of P moved, alpha lowered, the decay rate raised) densort's verifier
    never accepts what the exact one rejects."""
    rng = np.random.default_rng(2026)
    accepted_tampered = rejected_tampered = 0
    for _k in range(300):
        kp, kv, ki = _random_gains(rng)
        lam = float(rng.choice([0.0, 10 ** rng.uniform(-3, 0.5)]))
        c = lmi.design_joint(kp, kv, ki, decay_rate=lam)
        v = lmi.verify(c.P, c.F, c.alpha, c.A, c.B, c.decay_rate, n_freq=200)
        assert v.ok and c.verdict.ok, (kp, kv, ki, lam, v.reasons)
        assert exact_certificate(c.P, c.F, c.alpha[0], c.A, c.decay_rate), (kp, kv, ki, lam)
        assert abs(c.F[0, 2] - 0.90) < 1e-12
        for _ in range(3):
            P = c.P.copy()
            i, j = [(0, 0), (0, 1), (1, 1)][rng.integers(3)]
            P[i, j] *= 1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-9, 0)
            P[j, i] = P[i, j]
            alpha = c.alpha[0] * (1 - rng.uniform(0, 1) * (rng.random() < 0.3))
            dr = c.verdict.decay_achieved * (1 + rng.uniform(-0.05, 0.05))
            ours = lmi.verify(P, c.F, alpha, c.A, c.B, max(dr, 0.0), n_freq=200).ok
            exact = exact_certificate(P, c.F, alpha, c.A, max(dr, 0.0))
            assert exact or not ours, ("accepted an invalid certificate", kp, kv, ki, P, alpha, dr)
            accepted_tampered += ours
            rejected_tampered += not ours
    assert accepted_tampered > 50 and rejected_tampered > 50  # both sides of the boundary were probed


@pytest.mark.slow
def test_tolerances_are_relative_to_the_scale():
    c = lmi.design_joint(80, 80, 4)
    for s in (1e-12, 1e12):  # (c P, c F, alpha / c) is the same certificate
        assert lmi.verify(c.P * s, c.F * s, c.alpha / s, c.A, c.B, c.decay_rate).ok
    big = lmi.design_joint(1e6, 1e4, 1e8)
    assert lmi.verify(big.P, big.F, big.alpha, big.A, big.B, big.decay_rate).ok
    assert exact_certificate(big.P, big.F, big.alpha[0], big.A, big.decay_rate)


def test_dissertation_certificate_is_rejected_for_the_stated_reason():
    P, F, alpha, A, B = lmi.thesis_certificate()
    v = lmi.verify(P, F, alpha, A, B)
    assert not v.ok
    assert v.min_eig_P > 0 and v.equality_residual == 0  # P > 0 and F = B^T P: the other conditions hold
    assert abs(v.finsler_max_eig - 2250) < 5, v.finsler_max_eig
    assert any("null space of B^T P" in r and "2249" in r for r in v.reasons), v.reasons
    for a in (1e2, 1e4, 1e6):  # and no alpha rescues it
        assert not lmi.verify(P, F, np.full(6, a), A, B).ok


@pytest.mark.slow
def test_the_printed_F_is_certified_by_another_P_with_its_margin(capsys):
    """F = (1.73, 2.05, 0.90) with alpha = 64: a P exists (the printed one does not);
    densort finds the largest decay rate (measured 0.680 1/s) and the least alpha for 0.38."""
    c = lmi.certify([1.73, 2.05, 0.90], 80, 80, 4, alpha=64)
    assert c.verdict.ok and np.allclose(c.F[0], [1.73, 2.05, 0.90], rtol=1e-12)
    assert c.decay_rate > 0.54, c.decay_rate
    assert exact_certificate(c.P, c.F, 64.0, c.A, c.decay_rate)
    assert not lmi.verify(c.P, c.F, 64, c.A, c.B, 1.25 * c.decay_rate).ok  # the margin is real: 25 % more fails
    m = lmi.certify([1.73, 2.05, 0.90], 80, 80, 4, decay_rate=0.38)
    assert m.verdict.ok and m.alpha[0] < 26, m.alpha  # measured 20.9
    assert main(["lmi", "certify", "--F", "1.73", "2.05", "0.90", "--alpha", "64", "--joints", "1"]) == 0
    out = capsys.readouterr().out
    assert "largest decay rate certified 0.68" in out and "VERIFIED" in out, out
    with pytest.raises(lmi.GainsError, match="not Hurwitz"):
        lmi.certify([-5.0, -5.0, 0.9], 80, 80, 4, alpha=1.0)


@pytest.mark.slow
def test_full_18_state_design_verifies_and_certifies_larger_alpha():
    c = lmi.design_arm([80, 60, 80, 40, 40, 30], [80, 70, 80, 50, 50, 40], [4, 3, 4, 2, 2, 1], per_joint=False)
    assert c.P.shape == (18, 18) and c.verdict.ok
    assert lmi.verify(c.P, c.F, 10 * c.alpha, c.A, c.B, c.decay_rate).ok  # (L) is monotone in alpha


@pytest.mark.slow
def test_no_api_returns_an_unverified_certificate(monkeypatch):
    """The designers pass their result to verify(); a result it rejects (whatever the
    solver's status, optimal_inaccurate included) is refused, not returned."""
    real = lmi.verify
    monkeypatch.setattr(lmi, "verify", lambda *a, **k: lmi.Verdict(False, ["rejected for the test"], *[np.nan] * 6))
    for f in (
        lambda: lmi.design_joint(80, 80, 4),
        lambda: lmi.design_arm([80] * 6, [80] * 6, [4] * 6),
        lambda: lmi.design_arm([80] * 2, [80] * 2, [4] * 2, per_joint=False),
        lambda: lmi.certify([1.73, 2.05, 0.9], 80, 80, 4, alpha=64),
    ):
        with pytest.raises(lmi.GainsError, match="rejected for the test|does not verify|no verified"):
            f()
    monkeypatch.setattr(lmi, "verify", real)
    unverified = lmi.Certificate(*lmi.thesis_certificate()[:3], 0.0, *lmi.thesis_certificate()[3:])
    with pytest.raises(lmi.CertificateError, match="not been verified"):
        lmi.certificate_to_gains(unverified, [80] * 6, [80] * 6, [4] * 6, [1] * 6)


def test_verify_refuses_malformed_input_clearly():
    c = lmi.design_joint(80, 80, 4)
    good = dict(P=c.P, F=c.F, alpha=c.alpha, A=c.A, B=c.B, decay_rate=0.5)
    P_nan = c.P.copy()
    P_nan[0, 1] = np.nan
    for change, msg in [
        ({"P": P_nan}, "P: every entry must be finite"),
        ({"P": np.full((3, 3), np.inf)}, "P: every entry must be finite"),
        ({"P": c.P[:2, :2]}, r"P: expected shape \(3, 3\)"),
        ({"F": c.F[:, :2]}, r"F: expected shape"),
        ({"decay_rate": -100}, "decay_rate: every entry must be >= 0"),
        ({"decay_rate": np.nan}, "decay_rate: every entry must be finite"),
        ({"alpha": -1.0}, "alpha: every entry must be >= 0"),
        ({"alpha": [np.nan]}, "alpha: every entry must be finite"),
        ({"A": "x"}, "A: not a number"),
    ]:
        with pytest.raises(lmi.CertificateError, match=msg):
            lmi.verify(**{**good, **change})


def test_sets_failing_routh_or_not_finite_are_refused_with_a_clear_message():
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
    with pytest.raises(lmi.GainsError, match="kv of joint 1 must be finite"):
        lmi.design_joint(80, np.inf, 4)
    with pytest.raises(lmi.CertificateError, match="f_ed .* must be > 0"):
        lmi.design_joint(80, 80, 4, f_ed=0)
    lmi.check_routh(1e200, 1e200, 1e300)  # kp kv overflows to inf; kp > ki / kv does not


@pytest.mark.parametrize(
    "args,message",
    [
        (["--beta", "nan"], "--beta: every entry must be finite"),
        (["--beta", "-5"], "--beta: every entry must be >= 0"),
        (["--alpha", "nan"], "--alpha: every entry must be finite"),
        (["--boundary-layer", "-1"], "--boundary-layer: every entry must be > 0"),
        (["--kv", "inf"], "--kv: every entry must be finite"),
        (["--f-ed", "0"], r"f_ed \(F's ed entry, Y's scale\): every entry must be > 0"),
        (["--decay-rate", "-1"], "decay rate: every entry must be >= 0"),
        (["--alpha", "0.1"], "alpha of joint 1 .* is below the certified"),
    ],
)
def test_cli_design_refuses_bad_arguments_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "g.yaml"
    assert main(["lmi", "design", "-o", str(out), "--samples", "200"] + args) == 2
    assert __import__("re").search(message, capsys.readouterr().err)
    assert not out.exists()


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    out = tmp_path_factory.mktemp("lmi") / "designed.yaml"
    assert main(["lmi", "design", "-o", str(out), "--samples", "2000"]) == 0
    return out


@pytest.mark.slow
def test_verify_refuses_edited_files(designed, tmp_path, capsys):
    g = yaml.safe_load(designed.read_text())
    cases = [
        (("certificate", "decay_rate"), -100, 2, "decay_rate'?: every entry must be >= 0"),
        (("certificate", "decay_rate"), 100, 1, "REJECTED"),
        (("vs", "beta"), [float("nan")] * 6, 2, "vs.beta'?: every entry must be finite"),
        (("vs", "alpha"), [-1.0] * 6, 2, "vs.alpha'?: every entry must be >= 0"),
        (("vs", "boundary_layer"), -1, 2, "boundary_layer'?: every entry must be > 0"),
        (("vs", "injection"), "sideways", 2, "injection"),
        (("vs", "beta"), [1.0] * 6, 1, "beta does not exceed that bound"),
        (("vs", "alpha"), [0.01] * 6, 1, "REJECTED"),
    ]
    for (sec, key), value, code, message in cases:
        h = yaml.safe_load(designed.read_text())
        h[sec][key] = value
        p = tmp_path / "edited.yaml"
        p.write_text(yaml.safe_dump(h))
        assert main(["lmi", "verify", str(p), "--samples", "1000"]) == code, (key, value)
        io = capsys.readouterr()
        assert __import__("re").search(message, io.out + io.err), (key, value, io.out, io.err)
    P = np.array(g["certificate"]["P"])
    P[0, 0] = np.nan
    g["certificate"]["P"] = P.tolist()
    (tmp_path / "nan.yaml").write_text(yaml.safe_dump(g))
    assert main(["lmi", "verify", str(tmp_path / "nan.yaml")]) == 2
    assert "field 'certificate.P': every entry must be finite" in capsys.readouterr().err


@pytest.mark.slow
def test_designed_gains_are_the_certified_law_and_keep_the_bounds(designed):
    assert main(["lmi", "verify", str(designed), "--samples", "2000"]) == 0
    _pid, vs, _ = _core.load_gains(str(designed))  # the engine's C++ loader takes the file
    assert vs.injection == "model" and vs.F.shape == (6, 3)
    peaks = {
        name: max(r["peak_deg"] for r in ex.run_experiment(name, "thesis", gains=str(designed))["metrics"])
        for name in ("ctpid_vs_2s", "ctpid_vs_10s")
    }
    # measured 0.53 and 0.24 deg
    assert peaks["ctpid_vs_2s"] < 2.5 and peaks["ctpid_vs_10s"] < 1.0, peaks


def test_shipped_certified_gains_verify_on_fresh_samples(capsys):
    assert main(["lmi", "verify", str(densort.data_path("gains/certified.yaml")), "--samples", "3000"]) == 0
    out = capsys.readouterr().out
    assert "VERIFIED" in out and "WORKSPACE BOUNDS HOLD" in out, out


def test_cli_verify_rejects_the_thesis_file_and_bad_files(tmp_path, capsys):
    assert main(["lmi", "verify", str(densort.data_path("gains/thesis.yaml"))]) == 1
    out = capsys.readouterr().out
    assert "REJECTED" in out and "injection: torque" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("pid: {kp: 80}\n")
    assert main(["lmi", "verify", str(bad)]) == 2
    bad.write_text("[1, 2")
    assert main(["lmi", "verify", str(bad)]) == 2
    assert "cannot read gains file" in capsys.readouterr().err


def test_beta_from_a_log_is_the_bound_times_the_margin():
    tau_err = np.array([[1.0, -3.0], [-2.0, 0.5]])
    np.testing.assert_allclose(lmi.size_beta_from_log(tau_err, 1.5), [3.0, 4.5])
    with pytest.raises(ValueError):
        lmi.size_beta_from_log(np.array([[np.nan, 1.0]]))
