"""LMI design and verification of the variable-structure gains (SPEC §5, §4 of
the dissertation). Needs the ``lmi`` extra (cvxpy with the Clarabel solver);
the verifier needs only numpy/scipy.

The error system
----------------
Per joint, with the PID of (3.5) closed and an exact model, the error
x = [eps, e, ed] obeys (4.1)

    xdot = A x + B (u + w),   A = [[0, 1, 0], [0, 0, 1], [-ki, -kp, -kv]],
    B = [0, 0, 1]^T,  C = I,

where u is the variable-structure input and w the matched disturbance (model
error), ||w|| <= a ||x|| + b. The whole arm stacks six such blocks; densort
orders the 18 states as [eps(6); e(6); ed(6)], the ordering of the
dissertation's P (7.3).

The conditions densort solves, and why they suffice
---------------------------------------------------
With Y = F x and u = -alpha Y - beta sgn(Y) (§7.2), V = x^T P x gives

    Vdot = x^T (A^T P + P A) x - 2 alpha x^T P B F x - 2 x^T P B (beta sgn(Y) - w).

If **B^T P = F** (the SPR equality of Theorem 3 / (4.9)-(4.10)), the last term
is -2 Y (beta sgn(Y) - w) <= 0 whenever beta > |w| (C9), and the middle term is
-2 alpha Y^T Y, so V decreases if

    (L)   A^T P + P A - 2 alpha P B B^T P + 2 lam P < 0,   P > 0,

lam >= 0 being a guaranteed decay rate (V(t) <= V(0) e^{-2 lam t} for w = 0).
(L) is (4.10) with the dissertation's static output feedback K y0 folded into
alpha Y: the printed K = (F^T)^-1 R needs F square, i.e. as many outputs as
inputs, but with C = I there are three outputs per input and F^T is 3x1, so K
is not defined as printed. densort takes K = alpha F (rank one), the gain the
engine actually applies.

(L) is quadratic in P, but with Q = P^-1 (multiply by Q on both sides) it is
the LMI in (Q, alpha)

    (Q)   A Q + Q A^T - 2 alpha B B^T + 2 lam Q <= -margin * I,   Q >= I,

(Q >= I fixes the scale of this homogeneous problem). Then P = Q^-1 and
F = B^T P hold by construction. (L) is also monotone in alpha: a certificate
for alpha_min certifies every alpha >= alpha_min. Finally the triple
(P, F, alpha) is rescaled, (c P, c F, alpha / c), so that F's ed entry equals a
chosen value (default 0.90, the dissertation's), which fixes Y's units.

By Finsler's lemma, some alpha satisfies (L) iff A^T P + P A + 2 lam P < 0 on
the null space of B^T P — the check the verifier makes. The dissertation's P
(7.3) fails it: on that null space A^T P + P A has an eigenvalue of about
+2250 (the PID gains, in A's third row, do not enter there), so no alpha and no
K make it a certificate.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

B3 = np.array([[0.0], [0.0], [1.0]])


class GainsError(ValueError):
    """PID gains that the error system cannot be designed for."""


def check_routh(kp: float, kv: float, ki: float, joint: int = 1) -> None:
    """(3.21): s^3 + kv s^2 + kp s + ki is Hurwitz iff ki > 0, kp > 0, kv > 0, kp kv > ki."""
    if not (ki > 0 and kp > 0 and kv > 0 and kp * kv > ki):
        raise GainsError(
            f"PID gains of joint {joint} (kp={kp}, kv={kv}, ki={ki}) fail the Routh condition (3.21): "
            "need ki > 0, kp > 0, kv > 0 and kp*kv > ki; the error system would be unstable, no certificate exists")


def error_system(kp: float, kv: float, ki: float):
    """(A, B, C) of (4.1) for one joint, states [eps, e, ed]."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kv]])
    return A, B3.copy(), np.eye(3)


def arm_error_system(kp: Sequence[float], kv: Sequence[float], ki: Sequence[float]):
    """(A, B, C) for the whole arm, 3n states ordered [eps(n); e(n); ed(n)], n inputs."""
    kp, kv, ki = (np.asarray(v, float) for v in (kp, kv, ki))
    n = len(kp)
    Z, I = np.zeros((n, n)), np.eye(n)
    A = np.block([[Z, I, Z], [Z, Z, I], [-np.diag(ki), -np.diag(kp), -np.diag(kv)]])
    B = np.vstack([Z, Z, I])
    return A, B, np.eye(3 * n)


@dataclasses.dataclass
class Certificate:
    """A variable-structure design: Y = F x, u = -alpha Y - beta sgn(Y), V = x^T P x."""
    P: np.ndarray
    F: np.ndarray          # (m, nx) = B^T P
    alpha: np.ndarray      # (m,) certified (any larger alpha is certified too)
    decay_rate: float      # lam of (L)
    A: np.ndarray
    B: np.ndarray


@dataclasses.dataclass
class Verdict:
    ok: bool
    reasons: List[str]
    min_eig_P: float
    equality_residual: float
    lyapunov_max_eig: float          # of (A - B alpha F)^T P + P (A - B alpha F) + 2 lam P
    finsler_max_eig: float           # of N^T (A^T P + P A + 2 lam P) N, N = null(B^T P)
    spr_min_eig: float               # min over the grid of eig(G(jw) + G(jw)^H)
    closed_loop_max_real: float

    def __str__(self) -> str:
        head = "VERIFIED" if self.ok else "REJECTED"
        lines = [f"{head}",
                 f"  P > 0:                      min eig P = {self.min_eig_P:.6g}",
                 f"  B^T P = F:                  residual = {self.equality_residual:.3g}",
                 f"  Lyapunov inequality (L):    max eig = {self.lyapunov_max_eig:.6g}",
                 f"  on null(B^T P) (Finsler):   max eig = {self.finsler_max_eig:.6g}",
                 f"  closed loop A - B alpha F:  max Re(eig) = {self.closed_loop_max_real:.6g}",
                 f"  SPR of F (sI - A_cl)^-1 B:  min (1+w^2) eig(G + G^H) on the grid = {self.spr_min_eig:.6g}"]
        lines += [f"  reason: {r}" for r in self.reasons]
        return "\n".join(lines)


def verify(P, F, alpha, A, B, decay_rate: float = 0.0, tol: float = 1e-9, n_freq: int = 2000) -> Verdict:
    """Check a certificate numerically, independently of any solver."""
    P = np.asarray(P, float); F = np.atleast_2d(np.asarray(F, float)); A = np.asarray(A, float)
    B = np.asarray(B, float); alpha = np.atleast_1d(np.asarray(alpha, float))
    from scipy.linalg import null_space

    reasons = []
    Ps = 0.5 * (P + P.T)
    if np.abs(P - P.T).max() > 1e-9 * max(1.0, np.abs(P).max()):
        reasons.append("P is not symmetric")
    scale = max(1.0, np.abs(Ps).max())
    min_eig = float(np.linalg.eigvalsh(Ps).min())
    if min_eig <= tol * scale:
        reasons.append(f"P is not positive definite (min eigenvalue {min_eig:.6g})")
    resid = float(np.abs(B.T @ Ps - F).max())
    if resid > 1e-6 * scale:
        reasons.append(f"the SPR equality B^T P = F fails (residual {resid:.3g})")
    lam = float(decay_rate)
    L0 = A.T @ Ps + Ps @ A + 2 * lam * Ps
    ltol = tol * max(1.0, np.linalg.norm(L0, 2))  # round-off level of the matrices tested
    N = null_space(B.T @ Ps)
    fins = float(np.linalg.eigvalsh(N.T @ L0 @ N).max()) if N.size else -np.inf
    if fins >= -ltol:
        reasons.append(f"A^T P + P A{' + 2 lam P' if lam else ''} is not negative on the null space of B^T P "
                       f"(eigenvalue {fins:.6g}): no alpha (nor K) can satisfy (4.9)/(4.10) with this P")
    Acl = A - B @ (alpha[:, None] * F) if alpha.size == F.shape[0] else A - alpha[0] * B @ F
    Lcl = Acl.T @ Ps + Ps @ Acl + 2 * lam * Ps
    lyap = float(np.linalg.eigvalsh(0.5 * (Lcl + Lcl.T)).max())
    if lyap >= -ltol and not any("null space" in r for r in reasons):
        reasons.append(f"the Lyapunov inequality (4.10) fails for the given alpha (max eigenvalue {lyap:.6g}); "
                       "a larger alpha may satisfy it")
    cl_real = float(np.linalg.eigvals(Acl).real.max())
    if cl_real >= 0:
        reasons.append(f"the closed loop A - B alpha F is not Hurwitz (max Re {cl_real:.6g})")
    # Frequency-domain SPR check of G(s) = F (sI - A_cl)^-1 B on a dense log grid:
    # G(jw) + G(jw)^H > 0 for all w, weighted by (1 + w^2) so that the strictly
    # proper tail (lim w^2 Re G > 0) is tested at the same scale.
    w = np.concatenate([[0.0], np.logspace(-4, 6, n_freq)])
    I = np.eye(A.shape[0])
    spr = np.inf
    for wk in w:
        G = F @ np.linalg.solve(1j * wk * I - Acl, B)
        spr = min(spr, float((1 + wk * wk) * np.linalg.eigvalsh(G + G.conj().T).min()))
    if not (spr > 0):
        reasons.append(f"F (sI - A_cl)^-1 B is not positive real on the grid (min eig {spr:.6g})")
    return Verdict(not reasons, reasons, min_eig, resid, lyap, fins, spr, cl_real)


_PROBLEMS: dict = {}


def _build(n: int, m: int, B: np.ndarray):
    import cvxpy as cp

    A = cp.Parameter((n, n), name="A")
    lam = cp.Parameter(nonneg=True, name="decay_rate")
    mar = cp.Parameter(nonneg=True, name="margin")
    Q = cp.Variable((n, n), symmetric=True)
    a = cp.Variable(m, nonneg=True)
    lmi = A @ Q + Q @ A.T - 2 * B @ cp.diag(a) @ B.T + 2 * lam * Q
    cons = [0.5 * (lmi + lmi.T) << -mar * np.eye(n), Q >> np.eye(n)]
    prob = cp.Problem(cp.Minimize(cp.sum(a) + 1e-3 * cp.trace(Q)), cons)
    return (prob, A, lam, mar, Q, a)


def _problem(n: int, m: int, B: np.ndarray):
    """(Q) as a parametrised cvxpy problem (DPP), compiled once per shape and reused."""
    key = (n, m, B.tobytes())
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _build(n, m, B)
    return _PROBLEMS[key]


def _solve_block(A, B, decay_rate, margin):
    import cvxpy as cp
    import warnings

    n, m = B.shape
    last = "not solved"
    # The cached, compiled problem first; if Clarabel fails on it (seen rarely on
    # ill-conditioned A, e.g. ki ~ 1e4), a freshly built one, then Clarabel with
    # more iterations. Whatever comes out is judged by verify(), not by the solver.
    attempts = [(lambda: _problem(n, m, B), {}), (lambda: _build(n, m, B), {}),
                (lambda: _build(n, m, B), {"max_iter": 1000, "tol_feas": 1e-7, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7})]
    for make, opts in attempts:
        prob, Ap, lam, mar, Q, a = make()
        Ap.value, lam.value, mar.value = A, float(decay_rate), float(margin)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                prob.solve(solver=cp.CLARABEL, **opts)
            except cp.error.SolverError as e:
                last = str(e)
                continue
        if prob.status in ("optimal", "optimal_inaccurate") and Q.value is not None:
            Qv = 0.5 * (Q.value + Q.value.T)
            return Qv, np.atleast_1d(a.value).astype(float)
        last = prob.status
    raise GainsError(f"LMI (Q) not solved for decay rate {decay_rate}: {last}")


def design_joint(kp: float, kv: float, ki: float, decay_rate: float = 0.5, alpha_max: Optional[float] = None,
                 f_ed: float = 0.90, margin: float = 0.05, joint: int = 1) -> Certificate:
    """Per-joint design of SPEC §5: solve (Q), then P = Q^-1, F = B^T P, scaled so F[2] = f_ed.

    alpha_max bounds the certified alpha *after* that scaling."""
    check_routh(kp, kv, ki, joint)
    A, B, _ = error_system(kp, kv, ki)
    # Strictness as a real margin: solve for decay rate lam + mu, certify lam.
    # By congruence, L_Q <= -2 mu Q  <=>  L_P <= -2 mu P, a margin relative to P.
    mu = margin * max(decay_rate, 0.1)
    Q, a = _solve_block(A, B, decay_rate + mu, 1e-9)  # alpha_max applies after the scaling below
    P = np.linalg.inv(Q)
    P = 0.5 * (P + P.T)
    c = f_ed / P[2, 2]
    P, alpha = c * P, a / c
    if alpha_max is not None and alpha[0] > alpha_max:
        raise GainsError(f"joint {joint}: the certified alpha {alpha[0]:.4g} exceeds alpha_max {alpha_max} "
                         f"for decay rate {decay_rate}; lower the decay rate or raise the bound")
    return Certificate(P, B.T @ P, alpha, decay_rate, A, B)


def design_arm(kp, kv, ki, decay_rate: float = 0.5, per_joint: bool = True, f_ed: float = 0.90,
               alpha_max: Optional[float] = None, margin: float = 0.05) -> Certificate:
    """The 18-state design: six per-joint blocks (per_joint=True, block-diagonal P),
    or one full LMI over all 18 states (per_joint=False; P and F may couple joints)."""
    kp, kv, ki = (np.asarray(v, float) for v in (kp, kv, ki))
    n = len(kp)
    for j in range(n):
        check_routh(kp[j], kv[j], ki[j], j + 1)
    A, B, _ = arm_error_system(kp, kv, ki)
    if per_joint:
        P = np.zeros((3 * n, 3 * n))
        alpha = np.zeros(n)
        for j in range(n):
            c = design_joint(kp[j], kv[j], ki[j], decay_rate, alpha_max, f_ed, margin, j + 1)
            idx = [j, n + j, 2 * n + j]
            P[np.ix_(idx, idx)] = c.P
            alpha[j] = c.alpha[0]
        return Certificate(P, B.T @ P, alpha, decay_rate, A, B)
    mu = margin * max(decay_rate, 0.1)
    Q, a = _solve_block(A, B, decay_rate + mu, 1e-9)
    P = np.linalg.inv(Q)
    P = 0.5 * (P + P.T)
    # One scale for the whole certificate (a per-joint scale would break B^T P = F's symmetry).
    c = f_ed / float(np.mean(np.diag(P)[2 * n:]))
    return Certificate(c * P, B.T @ (c * P), a / c, decay_rate, A, B)


def thesis_certificate():
    """The dissertation's (7.3) P for the arm, F = B^T P, alpha (7.2), and the §7.1 PID."""
    n = 6
    d = lambda v: np.diag(v)
    P11 = d([157.1] * 3 + [160.6] * 2 + [160.1]); P12 = d([85.2] * 3 + [74.5] * 2 + [84.6])
    P22 = d([5631.7] * 3 + [1716.5] * 2 + [1021.8]); P13 = d([1.73] * n); P23 = d([2.05] * n); P33 = d([0.90] * n)
    P = np.block([[P11, P12, P13], [P12, P22, P23], [P13, P23, P33]])
    A, B, _ = arm_error_system([80] * n, [80] * n, [4] * n)
    return P, B.T @ P, np.array([64, 64, 64, 16, 16, 8.0]), A, B


def certificate_to_gains(cert: Certificate, kp, kv, ki, beta, boundary_layer: float = 1e-13,
                         alpha_applied=None) -> dict:
    """A gains file (data/gains/*.yaml schema) for a per-joint (block-diagonal) certificate."""
    n = len(kp)
    F = cert.F
    rows = []
    for j in range(n):
        f = F[j, [j, n + j, 2 * n + j]]
        if np.abs(np.delete(F[j], [j, n + j, 2 * n + j])).max(initial=0) > 1e-9 * np.abs(F[j]).max():
            raise ValueError("the certificate couples joints (full design); the engine's VS term is per joint")
        rows.append([float(x) for x in f])
    alpha = np.maximum(cert.alpha, 0 if alpha_applied is None else np.asarray(alpha_applied, float))
    return {"pid": {"kp": [float(x) for x in kp], "kv": [float(x) for x in kv], "ki": [float(x) for x in ki]},
            "vs": {"F": rows, "alpha": [float(x) for x in alpha], "beta": [float(x) for x in beta],
                   "boundary_layer": float(boundary_layer)},
            "certificate": {"P": cert.P.tolist(), "alpha_certified": [float(x) for x in cert.alpha],
                            "decay_rate": cert.decay_rate,
                            "state_order": "[eps(n); e(n); ed(n)]"}}


def write_gains(path, gains: dict) -> None:
    import yaml

    header = ("# densort gains, designed by `densort lmi design` (SPEC §5).\n"
              "# vs.F rows are [F_eps, F_e, F_ed] per joint; certificate.P is the Lyapunov matrix,\n"
              "# verified with `densort lmi verify` (alpha >= alpha_certified keeps the certificate).\n")
    Path(path).write_text(header + yaml.safe_dump(gains, sort_keys=False, default_flow_style=None))


def read_certificate(path):
    """(P, F, alpha, A, B, decay_rate) from a gains file written by write_gains."""
    import yaml

    try:
        g = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"{path}: cannot read gains file: {e}") from e
    try:
        pid, vs, cert = g["pid"], g["vs"], g["certificate"]
        P = np.asarray(cert["P"], float)
        n = P.shape[0] // 3
        kp, kv, ki = (np.broadcast_to(np.asarray(pid[k], float), (n,)).copy() for k in ("kp", "kv", "ki"))
        F_rows = np.asarray(vs["F"], float)
        if F_rows.shape == (3,):
            F_rows = np.tile(F_rows, (n, 1))
        alpha = np.broadcast_to(np.asarray(vs["alpha"], float), (n,)).copy()
        lam = float(cert.get("decay_rate", 0.0))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: missing or malformed field ({e}); need pid.kp/kv/ki, vs.F/alpha, certificate.P") from e
    if P.shape != (3 * n, 3 * n) or F_rows.shape != (n, 3):
        raise ValueError(f"{path}: certificate.P must be {3*n}x{3*n} and vs.F {n}x3 for {n} joints")
    for j in range(n):
        check_routh(kp[j], kv[j], ki[j], j + 1)
    A, B, _ = arm_error_system(kp, kv, ki)
    F = np.zeros((n, 3 * n))
    for j in range(n):
        F[j, [j, n + j, 2 * n + j]] = F_rows[j]
    return P, F, alpha, A, B, lam


def size_beta_from_log(tau_error: np.ndarray, margin: float = 1.2) -> np.ndarray:
    """beta as the dissertation sized it: the per-joint bound of |tau - tau_hat| in
    a run (simulation log or engine log; rows = cycles), times `margin`."""
    tau_error = np.asarray(tau_error, float)
    if tau_error.ndim != 2 or not np.isfinite(tau_error).all():
        raise ValueError("tau_error must be a finite (cycles, joints) array")
    return margin * np.abs(tau_error).max(axis=0)


def beta_from_simulation(scenario: str, F_rows, alpha, margin: float = 1.2, provisional_beta=None) -> np.ndarray:
    """Size beta from data (§7.2): run the 2 s moves of the scenario with these
    VS gains (provisional beta: the printed one), take the per-joint bound of
    tau - tau_hat, times `margin`."""
    from . import _core, experiments

    beta0 = np.array([2, 20, 20, 2, 20 / 3, 4.0]) if provisional_beta is None else np.asarray(provisional_beta, float)
    vs = _core.VsGains(F=np.asarray(F_rows, float), alpha=np.asarray(alpha, float), beta=beta0, boundary_layer=0.1)
    log = experiments.simulate(scenario, "ctpid_vs", 2.0, _core.PidGains(), vs)
    return size_beta_from_log(log["tau_error"], margin)


# ---------------------------------------------------------------- command line
def add_cli(sub) -> None:
    p = sub.add_parser("lmi", help="design / verify variable-structure gains with LMIs (SPEC §5)")
    s2 = p.add_subparsers(dest="lmi_command", required=True)
    d = s2.add_parser("design", help="design F, alpha (and P) for given PID gains; write a gains file")
    d.add_argument("--kp", type=float, nargs="+", default=[80.0], help="per joint, or one value for all")
    d.add_argument("--kv", type=float, nargs="+", default=[80.0])
    d.add_argument("--ki", type=float, nargs="+", default=[4.0])
    d.add_argument("--joints", type=int, default=6)
    d.add_argument("--decay-rate", type=float, default=0.5, help="guaranteed decay rate lam of V [1/s]")
    d.add_argument("--alpha-max", type=float, default=None, help="refuse designs needing a larger alpha")
    d.add_argument("--alpha", type=float, nargs="+", default=None,
                   help="alpha to apply (>= the certified one; default: the certified alpha)")
    d.add_argument("--f-ed", type=float, default=0.90, help="scale: F's ed entry (the dissertation's 0.90)")
    d.add_argument("--full", action="store_true", help="also solve and verify the coupled 18-state LMI")
    d.add_argument("--beta", type=float, nargs="+", default=None, help="beta [N m]; default: sized from --scenario")
    d.add_argument("--scenario", default="thesis", help="scenario for sizing beta from simulation")
    d.add_argument("--beta-from-log", default=None, help="size beta from an engine log (lcm-logger file) instead")
    d.add_argument("--boundary-layer", type=float, default=1e-13)
    d.add_argument("-o", "--output", required=True, help="gains file to write (YAML)")
    d.set_defaults(func=_cli_design)
    v = s2.add_parser("verify", help="verify the certificate in a gains file; exit 1 if it fails")
    v.add_argument("file")
    v.set_defaults(func=_cli_verify)


def _per_joint(v, n, name):
    v = list(v)
    if len(v) == 1:
        return np.full(n, v[0])
    if len(v) != n:
        raise ValueError(f"--{name}: give 1 or {n} values, got {len(v)}")
    return np.asarray(v, float)


def _cli_design(args) -> int:
    n = args.joints
    kp, kv, ki = (_per_joint(getattr(args, k), n, k) for k in ("kp", "kv", "ki"))
    t0 = time.perf_counter()
    cert = design_arm(kp, kv, ki, decay_rate=args.decay_rate, per_joint=True, f_ed=args.f_ed, alpha_max=args.alpha_max)
    verdict = verify(cert.P, cert.F, cert.alpha, cert.A, cert.B, cert.decay_rate)
    print(f"per-joint design ({time.perf_counter() - t0:.2f} s): {verdict}")
    if not verdict.ok:
        return 1
    if args.full:
        full = design_arm(kp, kv, ki, decay_rate=args.decay_rate, per_joint=False, f_ed=args.f_ed)
        vf = verify(full.P, full.F, full.alpha, full.A, full.B, full.decay_rate)
        print(f"18-state design: {'VERIFIED' if vf.ok else 'REJECTED'} (alpha {np.round(full.alpha, 3)})")
    alpha = cert.alpha if args.alpha is None else np.maximum(cert.alpha, _per_joint(args.alpha, n, "alpha"))
    F_rows = np.array([cert.F[j, [j, n + j, 2 * n + j]] for j in range(n)])
    if args.beta is not None:
        beta = _per_joint(args.beta, n, "beta")
    elif args.beta_from_log:
        beta = beta_from_engine_log(args.beta_from_log, args.scenario)
        print(f"beta sized from engine log {args.beta_from_log} (1.2 x max |tau - tau_hat|): {np.round(beta, 3)}")
    else:
        beta = beta_from_simulation(args.scenario, F_rows, alpha)
        print(f"beta sized from scenario '{args.scenario}' (1.2 x max |tau - tau_hat|): {np.round(beta, 3)}")
    gains = certificate_to_gains(cert, kp, kv, ki, beta, args.boundary_layer, alpha)
    write_gains(args.output, gains)
    print(f"wrote {args.output}")
    return 0


def _cli_verify(args) -> int:
    P, F, alpha, A, B, lam = read_certificate(args.file)
    v = verify(P, F, alpha, A, B, lam)
    print(f"{args.file}: {v}")
    return 0 if v.ok else 1


def beta_from_engine_log(log_path, scenario: str = "thesis", margin: float = 1.2) -> np.ndarray:
    """Size beta from an engine log (lcm-logger file), as the dissertation did on
    hardware: tau is the commanded torque (what the drive applied, the engine's
    limits included), tau_hat the controller model's inverse dynamics at the
    logged state (q, qd estimated) and an acceleration differentiated from qd
    (central difference over the status timestamps). Samples with the motors on
    and not saturated; bound times `margin`."""
    from . import _core
    from .experiments import scenario_path
    from .logs import read_log

    log = read_log(log_path)
    if "DENSORT_STATUS" not in log:
        raise ValueError(f"{log_path}: no DENSORT_STATUS messages")
    st = log["DENSORT_STATUS"]
    keep = (st["state"] <= 2) & ~st["saturated"].astype(bool)
    t = st["utime"] * 1e-6
    if keep.sum() < 100:
        raise ValueError(f"{log_path}: fewer than 100 usable status samples")
    qdd = np.gradient(st["qd"], t, axis=0)
    sc = _core.load_scenario(str(scenario_path(scenario)))
    model = _core.Dynamics(sc.model)
    idx = np.nonzero(keep)[0]
    tau_hat = np.array([model.inverse_dynamics(st["q"][k], st["qd"][k], qdd[k]) for k in idx])
    return size_beta_from_log(st["tau_cmd"][idx] - tau_hat, margin)
