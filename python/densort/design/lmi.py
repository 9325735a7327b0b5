"""LMI design and verification of the variable-structure gains (§4 of the
dissertation; docs/lmi.md). Needs the ``lmi`` extra (cvxpy with the Clarabel
solver); the verifier needs only numpy/scipy.

The error system
----------------
Per joint, with the PID of (3.5) closed and an exact model, the error
x = [eps, e, ed] obeys (4.1)

    xdot = A x + B (v + w),   A = [[0, 1, 0], [0, 0, 1], [-ki, -kp, -kv]],
    B = [0, 0, 1]^T,  C = I,

where v is the variable-structure input and w the matched disturbance, both
accelerations [rad/s^2]. The whole arm stacks six such blocks; densort
orders the 18 states as [eps(6); e(6); ed(6)], the ordering of the
dissertation's P (7.3). Where v enters the loop that runs, and what w then is,
is the subject of :mod:`densort.certified_vs` and docs/lmi.md.

The conditions densort solves, and why they suffice
---------------------------------------------------
With Y = F x and v = -alpha Y - beta sgn(Y) (§7.2), V = x^T P x gives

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

The solver sees a normalised problem whatever the gains: time is scaled by
w0 = max(kv, kp^1/2, ki^1/3) and the states by T = diag(1, w0, w0^2), so the
characteristic polynomial s^3 + kv s^2 + kp s + ki becomes one with
coefficients <= 1; the solution maps back exactly (P = T^-1 P~ T^-1,
alpha = w0^5 alpha~, lam = w0 lam~). A given F (``certify``) fixes P's last
row, and (L) is then an LMI in P's other entries and alpha for each lam:
bisection on lam gives the largest decay rate that F and alpha certify.

By Finsler's lemma, some alpha satisfies (L) iff A^T P + P A + 2 lam P < 0 on
the null space of B^T P — the check the verifier makes. The dissertation's P
(7.3) fails it: on that null space A^T P + P A has an eigenvalue of about
+2250 (the PID gains, in A's third row, do not enter there), so no alpha and no
K make it a certificate.

Soundness of the verifier
-------------------------
Every input is checked first (finite, shapes, decay rate >= 0, alpha >= 0):
a malformed certificate raises :class:`CertificateError`, it is never
"verified". The checks then run in equilibrated coordinates x = D z,
D = diag(P)^-1/2 (P~ = D P D has a unit diagonal), so that every tolerance is
relative: to the scale of P (a P scaled by 1e-12 verifies as P does) and to
the rates of the closed loop (gains from 1e-3 to 1e8). Decay rates are the
generalised eigenvalues of (L) against P, in 1/s. No API returns a
certificate that this verifier has not passed, whatever the solver's status.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

from densort import _core
from densort.errors import ConfigError
from densort.link.logs import read_log
from densort.sim.lockstep import simulate
from densort.sim.scenarios import scenario_path

B3 = np.array([[0.0], [0.0], [1.0]])
_EPS = np.finfo(float).eps


class GainsError(ConfigError):
    """PID gains that the error system cannot be designed for, or a design that fails."""


class CertificateError(ConfigError):
    """A malformed certificate (non-finite, wrong shape, negative decay rate, ...)."""


# ------------------------------------------------------------------ input checks
def _finite(x, name: str, shape=None, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    """x as a float array, or CertificateError naming `name` and what is wrong."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise CertificateError(f"{name}: not a number or array of numbers ({e})") from None
    if shape is not None and a.shape != tuple(shape):
        raise CertificateError(f"{name}: expected shape {tuple(shape)}, got {a.shape}")
    if not np.isfinite(a).all():
        raise CertificateError(f"{name}: every entry must be finite (got {a.ravel()[~np.isfinite(a.ravel())][:3]})")
    if positive and not (a > 0).all():
        raise CertificateError(f"{name}: every entry must be > 0 (got {a.ravel()[a.ravel() <= 0][:3]})")
    if nonneg and not (a >= 0).all():
        raise CertificateError(f"{name}: every entry must be >= 0 (got {a.ravel()[a.ravel() < 0][:3]})")
    return a


def check_routh(kp: float, kv: float, ki: float, joint: int = 1) -> None:
    """(3.21): s^3 + kv s^2 + kp s + ki is Hurwitz iff ki > 0, kp > 0, kv > 0, kp kv > ki.
    Finite gains first; the product is compared as kp > ki / kv (no overflow)."""
    for name, v in (("kp", kp), ("kv", kv), ("ki", ki)):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise GainsError(f"PID gain {name} of joint {joint} is not a number: {v!r}") from None
        if not np.isfinite(f):
            raise GainsError(f"PID gain {name} of joint {joint} must be finite, got {f}")
    kp, kv, ki = float(kp), float(kv), float(ki)
    if not (ki > 0 and kp > 0 and kv > 0 and kp > ki / kv):
        raise GainsError(
            f"PID gains of joint {joint} (kp={kp}, kv={kv}, ki={ki}) fail the Routh condition (3.21): "
            "need ki > 0, kp > 0, kv > 0 and kp*kv > ki; the error system would be unstable, no certificate exists"
        )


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


def joint_rows(F: np.ndarray, n: int) -> np.ndarray:
    """The per-joint rows [F_eps, F_e, F_ed] of a block-diagonal arm F (n x 3n)."""
    return np.array([F[j, [j, n + j, 2 * n + j]] for j in range(n)])


@dataclasses.dataclass
class Certificate:
    """A variable-structure design: Y = F x, v = -alpha Y - beta sgn(Y), V = x^T P x.
    Built only by this module's designers, after :func:`verify` passed it."""

    P: np.ndarray
    F: np.ndarray  # (m, nx) = B^T P
    alpha: np.ndarray  # (m,) certified (any larger alpha is certified too)
    decay_rate: float  # lam of (L)
    A: np.ndarray
    B: np.ndarray
    verdict: Optional[Verdict] = None
    solver_status: str = ""


@dataclasses.dataclass
class Verdict:
    ok: bool
    reasons: List[str]
    min_eig_P: float  # of P as given
    equality_residual: float  # max |B^T P - F|, relative to F's scale (per row)
    lyapunov_max_eig: float  # max eig of (A - B alpha F)^T P + P (A - B alpha F) + 2 lam P (equilibrated)
    finsler_max_eig: float  # of N^T (A^T P + P A + 2 lam P) N, N = orthonormal null(B^T P), as given
    spr_min_eig: float  # min over the grid of (1 + (w/w_max)^2) eig(G(jw) + G(jw)^H), relative
    closed_loop_max_real: float
    decay_achieved: float = float("nan")  # largest lam this P certifies with this alpha [1/s]
    decay_possible: float = float("nan")  # largest lam any alpha certifies with this P (Finsler) [1/s]
    min_eig_P_rel: float = float("nan")  # min eig of the equilibrated P (unit diagonal)

    def __str__(self) -> str:
        head = "VERIFIED" if self.ok else "REJECTED"
        lines = [
            f"{head}",
            f"  P > 0:                      min eig P = {self.min_eig_P:.6g} (equilibrated: {self.min_eig_P_rel:.3g})",
            f"  B^T P = F:                  relative residual = {self.equality_residual:.3g}",
            f"  Lyapunov inequality (L):    decay rate certified with this alpha = {self.decay_achieved:.6g} 1/s",
            f"  on null(B^T P) (Finsler):   max eig = {self.finsler_max_eig:.6g} "
            f"(largest decay rate any alpha gives: {self.decay_possible:.6g} 1/s)",
            f"  closed loop A - B alpha F:  max Re(eig) = {self.closed_loop_max_real:.6g}",
            f"  SPR of F (sI - A_cl)^-1 B:  min weighted eig(G + G^H) on the grid = {self.spr_min_eig:.6g}",
        ]
        lines += [f"  reason: {r}" for r in self.reasons]
        return "\n".join(lines)


def _inputs(P, F, alpha, A, B, decay_rate):
    A = _finite(A, "A")
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise CertificateError(f"A: expected a square matrix, got shape {A.shape}")
    nx = A.shape[0]
    B = _finite(B, "B")
    if B.ndim != 2 or B.shape[0] != nx or B.shape[1] == 0:
        raise CertificateError(f"B: expected shape ({nx}, m), got {B.shape}")
    m = B.shape[1]
    P = _finite(P, "P", (nx, nx))
    F = np.atleast_2d(_finite(F, "F"))
    if F.shape != (m, nx):
        raise CertificateError(f"F: expected shape ({m}, {nx}), got {F.shape}")
    alpha = np.atleast_1d(_finite(alpha, "alpha", nonneg=True)).ravel()
    if alpha.size == 1:
        alpha = np.full(m, float(alpha[0]))
    if alpha.size != m:
        raise CertificateError(f"alpha: expected 1 or {m} values, got {alpha.size}")
    lam = _finite(decay_rate, "decay_rate", nonneg=True)
    if lam.ndim != 0:
        raise CertificateError("decay_rate: expected one number")
    return P, F, alpha, A, B, float(lam)


def _spr_margin(Ft: np.ndarray, Bt: np.ndarray, Acl: np.ndarray, eig_cl: np.ndarray, n_freq: int) -> float:
    """Frequency-domain SPR check of G(s) = F (sI - A_cl)^-1 B (coordinate-free) on a log grid
    spanning the closed loop's poles, weighted by 1 + (w / w_max)^2 so the strictly proper tail
    (lim w^2 Re G > 0) is tested at the same scale: the least eigenvalue of G + G^H, relative."""
    nx, m = Bt.shape
    mag = np.abs(eig_cl)
    mag = mag[mag > 0] if (mag > 0).any() else np.array([1.0])
    w_lo, w_hi = float(mag.min()), float(mag.max())
    w = np.concatenate([[0.0], np.logspace(np.log10(w_lo) - 3, np.log10(w_hi) + 3, n_freq)])
    I = np.eye(nx)
    Gs = Ft[None] @ np.linalg.solve(1j * w[:, None, None] * I[None] - Acl[None], np.broadcast_to(Bt, (len(w), nx, m)))
    H = Gs + np.conj(np.swapaxes(Gs, 1, 2))
    wt = 1 + (w / w_hi) ** 2
    eigs = np.linalg.eigvalsh(H) * wt[:, None]
    spr_scale = float(np.abs(eigs).max()) or 1.0
    return float(eigs.min() / spr_scale)


def verify(P, F, alpha, A, B, decay_rate: float = 0.0, tol: float = 1e-9, n_freq: int = 2000) -> Verdict:
    """Check a certificate numerically, independently of any solver. Raises
    CertificateError for malformed input; returns a Verdict (ok or the reasons)."""
    from scipy.linalg import eigh, null_space

    P, F, alpha, A, B, lam = _inputs(P, F, alpha, A, B, decay_rate)
    nx = B.shape[0]
    nan = float("nan")
    reasons: List[str] = []
    scale = float(np.abs(P).max())
    if scale == 0.0:
        return Verdict(False, ["P is zero"], 0.0, nan, nan, nan, nan, nan)
    if np.abs(P - P.T).max() > 1e-9 * scale:
        reasons.append("P is not symmetric")
    Ps = 0.5 * (P + P.T)
    min_eig = float(np.linalg.eigvalsh(Ps).min())
    d = np.diag(Ps).copy()
    if not (d > 0).all():
        reasons.append(f"P is not positive definite (a diagonal entry is {d.min():.6g})")
        return Verdict(False, reasons, min_eig, nan, nan, nan, nan, nan)
    # equilibrated coordinates x = D z, D = diag(s), s = diag(P)^-1/2
    s = 1.0 / np.sqrt(d)
    Pt = Ps * np.outer(s, s)
    At = A * (s[None, :] / s[:, None])
    Bt = B / s[:, None]
    Ft = F * s[None, :]
    ev = np.linalg.eigvalsh(Pt)
    min_rel = float(ev.min() / ev.max())
    if min_rel <= 100 * nx * _EPS:
        reasons.append(
            f"P is not positive definite (min eigenvalue {min_eig:.6g}, {min_rel:.3g} of the largest "
            "after equilibration)"
        )
        return Verdict(False, reasons, min_eig, nan, nan, nan, nan, nan, min_eig_P_rel=min_rel)
    # B^T P = F, row by row relative to the row's scale (in the given coordinates: B is
    # usually a selection, so this is exact)
    BPraw = B.T @ Ps
    row_scale = np.maximum(np.abs(F).max(axis=1), np.abs(BPraw).max(axis=1))
    row_scale[row_scale == 0] = 1.0
    resid = float((np.abs(BPraw - F).max(axis=1) / row_scale).max())
    BP = Bt.T @ Pt
    if resid > 1e-8:
        reasons.append(f"the SPR equality B^T P = F fails (relative residual {resid:.3g})")
    Acl = At - Bt @ (alpha[:, None] * Ft)
    rate_scale = max(float(np.linalg.norm(Acl, 2)), float(np.linalg.norm(At, 2)), lam, 1e-300)
    rtol = tol * rate_scale  # round-off level of a decay rate [1/s]
    # Finsler: the best decay any alpha can give, on null(B^T P) (generalised eigenvalues against P)
    L0 = At.T @ Pt + Pt @ At
    N = null_space(BP)
    decay_possible = float(-0.5 * eigh(N.T @ L0 @ N, N.T @ Pt @ N, eigvals_only=True).max()) if N.size else float("inf")
    N0 = null_space(B.T @ Ps)  # as given, for the report (the dissertation's 2249.85)
    L0raw = A.T @ Ps + Ps @ A + 2 * lam * Ps
    fins = float(np.linalg.eigvalsh(N0.T @ L0raw @ N0).max()) if N0.size else -np.inf
    if not decay_possible > lam + rtol:
        reasons.append(
            f"A^T P + P A{' + 2 lam P' if lam else ''} is not negative on the null space of B^T P "
            f"(eigenvalue {fins:.6g}; best decay rate any alpha gives {decay_possible:.6g} 1/s): "
            "no alpha (nor K) can satisfy (4.9)/(4.10) with this P"
        )
    # (L) with the applied alpha: V' <= -2 lam_achieved V
    Lcl = Acl.T @ Pt + Pt @ Acl
    Lcl = 0.5 * (Lcl + Lcl.T)
    decay = float(-0.5 * eigh(Lcl, Pt, eigvals_only=True).max())
    lyap = float(np.linalg.eigvalsh(Lcl + 2 * lam * Pt).max())
    if not decay > lam + rtol and not any("null space" in r for r in reasons):
        reasons.append(
            f"the Lyapunov inequality (4.10) fails for the given alpha (decay rate {decay:.6g} 1/s "
            f"certified, {lam:.6g} claimed); a larger alpha may satisfy it"
        )
    eig_cl = np.linalg.eigvals(Acl)
    cl_real = float(eig_cl.real.max())
    if not cl_real < -rtol * 1e-3:
        reasons.append(f"the closed loop A - B alpha F is not Hurwitz (max Re {cl_real:.6g})")
    spr = _spr_margin(Ft, Bt, Acl, eig_cl, n_freq)
    if not spr > -tol:
        reasons.append(f"F (sI - A_cl)^-1 B is not positive real on the grid (relative min eig {spr:.6g})")
    return Verdict(not reasons, reasons, min_eig, resid, lyap, fins, spr, cl_real, decay, decay_possible, min_rel)


# ------------------------------------------------------------------ solving
_PROBLEMS: dict = {}


def _build(n: int, m: int, B: np.ndarray):
    """(Q) in the scaled coordinates, with its objective and Q's lower bound as
    parameters: minimise ca . alpha~ + cq . diag(Q~) subject to (Q) and Q~ >= diag(lb)."""
    import cvxpy as cp

    A = cp.Parameter((n, n), name="A")
    lam = cp.Parameter(nonneg=True, name="decay_rate")
    mar = cp.Parameter(nonneg=True, name="margin")
    lb = cp.Parameter(n, nonneg=True, name="lower_bound")
    ca = cp.Parameter(m, nonneg=True, name="alpha_weight")
    cq = cp.Parameter(n, nonneg=True, name="trace_weight")
    Q = cp.Variable((n, n), symmetric=True)
    a = cp.Variable(m, nonneg=True)
    lmi = A @ Q + Q @ A.T - 2 * B @ cp.diag(a) @ B.T + 2 * lam * Q
    cons = [0.5 * (lmi + lmi.T) << -mar * np.eye(n), Q - cp.diag(lb) >> 0]
    prob = cp.Problem(cp.Minimize(ca @ a + cq @ cp.diag(Q)), cons)
    return (prob, A, lam, mar, lb, ca, cq, Q, a)


def _problem(n: int, m: int, B: np.ndarray):
    """(Q) as a parametrised cvxpy problem (DPP), compiled once per shape and reused."""
    key = (n, m, B.tobytes())
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _build(n, m, B)
    return _PROBLEMS[key]


def _scaling(A: np.ndarray, B: np.ndarray, w: float, t: np.ndarray):
    """x = T z, tau = w t, v = S v~: (A~, B~, S) with A~ = T^-1 A T / w and
    B~ = T^-1 B S / w of unit column norm."""
    At = (A * t[None, :]) / t[:, None] / w
    TB = B / t[:, None]
    S = w / np.linalg.norm(TB, axis=0)
    Bt = TB * S[None, :] / w
    return At, Bt, S


def _unscale(Pt: np.ndarray, at: np.ndarray, w: float, t: np.ndarray, S: np.ndarray):
    """P = T^-1 P~ T^-1 and alpha_j = S_j^2 alpha~_j / w (docs/lmi.md)."""
    P = Pt / np.outer(t, t)
    return 0.5 * (P + P.T), S**2 * at / w


def _omega(kp: float, kv: float, ki: float) -> float:
    """The time scale that brings s^3 + kv s^2 + kp s + ki to coefficients <= 1."""
    return max(kv, np.sqrt(kp), np.cbrt(ki))


def _design(A, B, lam, margin, w, t, f_scale):
    """Solve (Q), map back, fix Y's units; verify. Returns a Certificate.

    (Q) is min sum(alpha) + 1e-3 trace(Q) subject to (Q) and Q >= I, first in the
    states' own units (rad s, rad, rad/s): the certified region {V <= c} then comes
    out round in those units, which keeps the velocity range the workspace bounds
    must cover small (docs/lmi.md); then, if that does not verify (extreme gains),
    in the scaled coordinates (time scale w, states T = diag(t)), where the problem
    is well conditioned whatever the gains. Each on the cached compiled problem,
    then on a fresh one with more iterations; the first that the verifier passes
    is returned, whatever the solver's status said ('optimal_inaccurate' only if
    it verifies)."""
    import warnings

    import cvxpy as cp

    n, m = B.shape
    more = {"max_iter": 1000, "tol_feas": 1e-7, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7}
    attempts = []
    for ww, tt in ((1.0, np.ones(n)), (w, t)):
        At, Bt, S = _scaling(A, B, ww, tt)
        for make, opts in ((lambda Bt=Bt: _problem(n, m, Bt), {}), (lambda Bt=Bt: _build(n, m, Bt), more)):
            attempts.append((ww, tt, At, Bt, S, make, opts))
    last, last_reasons = "not solved", []
    for ww, tt, At, _Bt, S, make, opts in attempts:
        lam_t = lam / ww
        # the strict inequality as a real margin relative to P (congruence): a fraction of
        # the decay rate (of 1e-3 of the time scale for decay rate 0)
        mu = margin * (lam_t if lam_t > 0 else 1e-3 * (w if ww == 1.0 else 1.0))
        prob, Ap, lp, mar, lb, ca, cq, Q, a = make()
        Ap.value, lp.value, mar.value = At, float(lam_t + mu), 1e-9
        lb.value, ca.value, cq.value = np.ones(n), np.ones(m), np.full(n, 1e-3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                prob.solve(solver=cp.CLARABEL, **opts)
            except cp.error.SolverError as e:
                last = str(e)
                continue
        last = prob.status
        if prob.status not in ("optimal", "optimal_inaccurate") or Q.value is None or a.value is None:
            continue
        Qv = 0.5 * (Q.value + Q.value.T)
        try:
            Ptil = np.linalg.inv(Qv)
        except np.linalg.LinAlgError:
            continue
        P, alpha = _unscale(0.5 * (Ptil + Ptil.T), np.maximum(np.atleast_1d(a.value).astype(float), 0.0), ww, tt, S)
        c = f_scale(P)
        if not (np.isfinite(c) and c > 0):
            continue
        P, alpha = c * P, alpha / c
        F = B.T @ P
        try:
            v = verify(P, F, alpha, A, B, lam)
        except CertificateError as e:
            last_reasons = [str(e)]
            continue
        if v.ok:
            return Certificate(P, F, alpha, lam, A, B, v, prob.status)
        last_reasons = v.reasons
    raise GainsError(
        f"LMI (Q) gave no verified certificate for decay rate {lam} (solver: {last}"
        + (f"; verifier: {'; '.join(last_reasons)}" if last_reasons else "")
        + ")"
    )


def _check_design_args(decay_rate, f_ed, margin, alpha_max):
    lam = float(_finite(decay_rate, "decay rate", nonneg=True))
    f = float(_finite(f_ed, "f_ed (F's ed entry, Y's scale)", positive=True))
    mg = float(_finite(margin, "margin", positive=True))
    am = None if alpha_max is None else float(_finite(alpha_max, "alpha_max", positive=True))
    return lam, f, mg, am


def design_joint(
    kp: float,
    kv: float,
    ki: float,
    decay_rate: float = 0.5,
    alpha_max: Optional[float] = None,
    f_ed: float = 0.90,
    margin: float = 0.05,
    joint: int = 1,
) -> Certificate:
    """Per-joint design: solve (Q) (normalised), P = Q^-1, F = B^T P, scaled so F[2] = f_ed;
    verified before it is returned. alpha_max bounds the certified alpha *after* that scaling."""
    check_routh(kp, kv, ki, joint)
    lam, f_ed, margin, alpha_max = _check_design_args(decay_rate, f_ed, margin, alpha_max)
    A, B, _ = error_system(kp, kv, ki)
    w0 = _omega(kp, kv, ki)
    try:
        c = _design(A, B, lam, margin, w0, np.array([1.0, w0, w0 * w0]), lambda P: f_ed / P[2, 2])
    except GainsError as e:
        raise GainsError(f"joint {joint}: {e}") from None
    if alpha_max is not None and c.alpha[0] > alpha_max:
        raise GainsError(
            f"joint {joint}: the certified alpha {c.alpha[0]:.4g} exceeds alpha_max {alpha_max} "
            f"for decay rate {lam}; lower the decay rate or raise the bound"
        )
    return c


def design_arm(
    kp,
    kv,
    ki,
    decay_rate: float = 0.5,
    per_joint: bool = True,
    f_ed: float = 0.90,
    alpha_max: Optional[float] = None,
    margin: float = 0.05,
) -> Certificate:
    """The 18-state design: six per-joint blocks (per_joint=True, block-diagonal P),
    or one full LMI over all 18 states (per_joint=False; P and F may couple joints).
    The assembled certificate is verified before it is returned."""
    kp, kv, ki = (np.atleast_1d(np.asarray(v, float)) for v in (kp, kv, ki))
    if not (kp.shape == kv.shape == ki.shape and kp.ndim == 1 and kp.size >= 1):
        raise GainsError(f"kp, kv, ki need one value per joint each (got {kp.size}, {kv.size}, {ki.size})")
    n = len(kp)
    for j in range(n):
        check_routh(kp[j], kv[j], ki[j], j + 1)
    lam, f_ed, margin, alpha_max = _check_design_args(decay_rate, f_ed, margin, alpha_max)
    A, B, _ = arm_error_system(kp, kv, ki)
    if per_joint:
        P = np.zeros((3 * n, 3 * n))
        alpha = np.zeros(n)
        for j in range(n):
            c = design_joint(kp[j], kv[j], ki[j], lam, alpha_max, f_ed, margin, j + 1)
            idx = [j, n + j, 2 * n + j]
            P[np.ix_(idx, idx)] = c.P
            alpha[j] = c.alpha[0]
        v = verify(P, B.T @ P, alpha, A, B, lam)
        if not v.ok:
            raise GainsError("the assembled per-joint certificate does not verify: " + "; ".join(v.reasons))
        return Certificate(P, B.T @ P, alpha, lam, A, B, v, "optimal (per joint)")
    w = [_omega(kp[j], kv[j], ki[j]) for j in range(n)]
    wbar = float(np.exp(np.mean(np.log(w))))
    t = np.concatenate([np.ones(n), np.full(n, wbar), np.full(n, wbar * wbar)])
    # One scale for the whole certificate (a per-joint scale would break B^T P = F's symmetry).
    return _design(A, B, lam, margin, wbar, t, lambda P: f_ed / float(np.mean(np.diag(P)[2 * n :])))


def certify(
    F_row,
    kp: float,
    kv: float,
    ki: float,
    alpha: Optional[float] = None,
    decay_rate: Optional[float] = None,
    joint: int = 1,
    rel_tol: float = 1e-4,
) -> Certificate:
    """Find a P for a GIVEN surface F = (F_eps, F_e, F_ed) of one joint (B^T P = F fixes
    P's last row), verified, with its margin:

    - alpha given: the largest decay rate lam that (F, alpha) certify (bisection on lam,
      an LMI in P's free entries for each lam); the certificate is for lam * (1 - rel_tol);
    - alpha None: the least alpha certifying ``decay_rate`` (default 0).

    Raises GainsError if no P exists (e.g. A - alpha B F not Hurwitz)."""
    check_routh(kp, kv, ki, joint)
    f = _finite(F_row, f"F of joint {joint}", (3,))
    if not f[2] > 0:
        raise GainsError(f"F of joint {joint}: its ed entry must be > 0 (it is P's (3,3) entry), got {f[2]}")
    if alpha is not None:
        alpha = float(_finite(alpha, "alpha", positive=True))
    if decay_rate is not None:
        decay_rate = float(_finite(decay_rate, "decay rate", nonneg=True))
    A, B, _ = error_system(kp, kv, ki)
    w0 = _omega(kp, kv, ki)
    t = np.array([1.0, w0, w0 * w0])
    # balance the given row too (half way, in a geometric sense), so that no entry of
    # P~'s fixed row is lost in the solver's tolerances
    g = np.abs(f * t)
    g = np.where(g > 0, g, g.max())
    t = t / np.sqrt(g / g[2])
    At, Bt, S = _scaling(A, B, w0, t)
    # B~^T P~ = (S / w) F T (docs/lmi.md); (L) is homogeneous in (P~, 1/alpha~), so the
    # solver gets the unit row ft / k and the solution maps back as (k P~, alpha~ / k)
    ft = (S[0] / w0) * f * t
    k = float(np.linalg.norm(ft))
    ft = ft / k
    if alpha is None:
        lam = 0.0 if decay_rate is None else decay_rate
        P, a, status = _certify_min_alpha(At, Bt, ft, lam / w0)
        P, al = _unscale(k * P, np.array([a / k]), w0, t, S)
        c = _checked(P, f, al, A, B, lam, joint, status)
        return c
    at = alpha * w0 / S[0] ** 2 * k
    Acl = At - at * Bt @ ft[None, :]
    hi = float(-np.linalg.eigvals(Acl).real.max())
    if not hi > 0:
        raise GainsError(
            f"joint {joint}: A - alpha B F is not Hurwitz with F = {f.tolist()}, alpha = {alpha}: "
            "no P certifies this surface (try a larger alpha)"
        )
    ok0 = _certify_fixed(At, Bt, ft, at, 0.0)
    if ok0 is None:
        raise GainsError(
            f"joint {joint}: no P with B^T P = F = {f.tolist()} satisfies (4.10) with alpha = {alpha}, "
            "even for decay rate 0 (try a larger alpha)"
        )
    lo, best = 0.0, ok0
    for _ in range(60):
        if hi - lo <= rel_tol * max(hi, 1e-300):
            break
        mid = 0.5 * (lo + hi)
        r = _certify_fixed(At, Bt, ft, at, mid)
        if r is None:
            hi = mid
        else:
            lo, best = mid, r
    lam = lo * w0 * (1 - rel_tol)
    P, al = _unscale(k * best[0], np.array([at / k]), w0, t, S)
    return _checked(P, f, al, A, B, lam, joint, best[1])


def _checked(P, f, alpha, A, B, lam, joint, status) -> Certificate:
    # P's last row is F by construction; set it exactly (the solver's round-off aside)
    c = f[2] / P[2, 2]
    P = P * c
    alpha = alpha / c
    F = B.T @ P
    v = verify(P, F, alpha, A, B, lam)
    if not v.ok:
        raise GainsError(f"joint {joint}: the P found for F = {f.tolist()} does not verify: " + "; ".join(v.reasons))
    return Certificate(P, F, alpha, lam, A, B, v, status)


def _certify_fixed(At, Bt, ft, at, lam_t):
    """P~ with last row ft satisfying (L) at alpha~ = at, decay lam_t (strictly), or None."""
    import warnings

    import cvxpy as cp

    x = cp.Variable(3)
    tvar = cp.Variable()
    Pm = cp.bmat([[x[0], x[1], ft[0]], [x[1], x[2], ft[1]], [ft[0], ft[1], ft[2]]])
    L = At.T @ Pm + Pm @ At - 2 * at * np.outer(ft, ft) + 2 * lam_t * Pm
    cons = [0.5 * (L + L.T) << -tvar * np.eye(3), Pm >> tvar * np.eye(3), tvar <= 1]
    prob = cp.Problem(cp.Maximize(tvar), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
    if prob.status not in ("optimal", "optimal_inaccurate") or x.value is None or not tvar.value > 1e-9:
        return None
    P = np.array([[x.value[0], x.value[1], ft[0]], [x.value[1], x.value[2], ft[1]], [ft[0], ft[1], ft[2]]])
    # judged exactly, not by the solver: (L) strictly negative relative to P
    from scipy.linalg import eigh

    Lv = At.T @ P + P @ At - 2 * at * np.outer(ft, ft) + 2 * lam_t * P
    try:
        if not np.linalg.eigvalsh(P).min() > 0 or not eigh(0.5 * (Lv + Lv.T), P, eigvals_only=True).max() < 0:
            return None
    except np.linalg.LinAlgError:
        return None
    return P, prob.status


def _certify_min_alpha(At, Bt, ft, lam_t):
    import warnings

    import cvxpy as cp

    x = cp.Variable(3)
    a = cp.Variable(nonneg=True)
    Pm = cp.bmat([[x[0], x[1], ft[0]], [x[1], x[2], ft[1]], [ft[0], ft[1], ft[2]]])
    mu = 0.05 * (lam_t if lam_t > 0 else 1e-3)
    L = At.T @ Pm + Pm @ At - 2 * a * np.outer(ft, ft) + 2 * (lam_t + mu) * Pm
    cons = [0.5 * (L + L.T) << -1e-9 * np.eye(3), Pm >> 1e-9 * np.eye(3)]
    prob = cp.Problem(cp.Minimize(a), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as e:
            raise GainsError(f"no alpha certifies this F for decay rate {lam_t}: {e}") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or x.value is None:
        raise GainsError(f"no alpha certifies this F for the decay rate asked (solver: {prob.status})")
    P = np.array([[x.value[0], x.value[1], ft[0]], [x.value[1], x.value[2], ft[1]], [ft[0], ft[1], ft[2]]])
    return P, float(a.value), prob.status


def thesis_certificate():
    """The dissertation's (7.3) P for the arm, F = B^T P, alpha (7.2), and the §7.1 PID."""
    n = 6
    d = lambda v: np.diag(v)
    P11 = d([157.1] * 3 + [160.6] * 2 + [160.1])
    P12 = d([85.2] * 3 + [74.5] * 2 + [84.6])
    P22 = d([5631.7] * 3 + [1716.5] * 2 + [1021.8])
    P13 = d([1.73] * n)
    P23 = d([2.05] * n)
    P33 = d([0.90] * n)
    P = np.block([[P11, P12, P13], [P12, P22, P23], [P13, P23, P33]])
    A, B, _ = arm_error_system([80] * n, [80] * n, [4] * n)
    return P, B.T @ P, np.array([64, 64, 64, 16, 16, 8.0]), A, B


# ------------------------------------------------------------------ gains files
def certificate_to_gains(
    cert: Certificate,
    kp,
    kv,
    ki,
    beta,
    boundary_layer: float = 1e-13,
    alpha_applied=None,
    injection: str = "model",
    robust: Optional[dict] = None,
) -> dict:
    """A gains file (data/gains/*.yaml schema) for a verified per-joint (block-diagonal) certificate."""
    if cert.verdict is None or not cert.verdict.ok:
        raise CertificateError("refusing to write a certificate that has not been verified")
    if injection not in ("model", "torque"):
        raise CertificateError(f"injection: expected 'model' or 'torque', got {injection!r}")
    n = len(kp)
    F = cert.F
    for j in range(n):
        if np.abs(np.delete(F[j], [j, n + j, 2 * n + j])).max(initial=0) > 1e-9 * np.abs(F[j]).max():
            raise ConfigError("the certificate couples joints (full design); the engine's VS term is per joint")
    rows = joint_rows(F, n)
    beta = _finite(beta, "beta", (n,), nonneg=True)
    bl = float(_finite(boundary_layer, "boundary layer", positive=True))
    alpha = cert.alpha.copy()
    if alpha_applied is not None:
        aa = _finite(alpha_applied, "alpha", (n,), nonneg=True)
        low = np.nonzero(aa < cert.alpha * (1 - 1e-12))[0]
        if low.size:
            j = int(low[0])
            raise CertificateError(
                f"alpha of joint {j + 1} ({aa[j]:.6g}) is below the certified {cert.alpha[j]:.6g}; "
                "(4.10) holds for alpha >= the certified one only"
            )
        alpha = aa
    out = {
        "pid": {"kp": [float(x) for x in kp], "kv": [float(x) for x in kv], "ki": [float(x) for x in ki]},
        "vs": {
            "F": rows.tolist(),
            "alpha": [float(x) for x in alpha],
            "beta": [float(x) for x in beta],
            "boundary_layer": bl,
            "injection": injection,
        },
        "certificate": {
            "P": cert.P.tolist(),
            "alpha_certified": [float(x) for x in cert.alpha],
            "decay_rate": float(cert.decay_rate),
            "state_order": "[eps(n); e(n); ed(n)]",
        },
    }
    if robust is not None:
        out["certificate"]["robust"] = robust
    return out


def write_gains(path, gains: dict, header: Optional[str] = None) -> None:
    import yaml

    header = header or (
        "# densort gains, designed by `densort lmi design` (docs/lmi.md).\n"
        "# vs.F rows are [F_eps, F_e, F_ed] per joint; certificate.P is the Lyapunov matrix,\n"
        "# verified with `densort lmi verify` (alpha >= alpha_certified keeps the certificate).\n"
    )
    Path(path).parent.mkdir(parents=True, exist_ok=True)  # `-o out/gains.yaml` on a fresh checkout
    Path(path).write_text(header + yaml.safe_dump(gains, sort_keys=False, default_flow_style=None))


@dataclasses.dataclass
class CertificateFile:
    P: np.ndarray
    F: np.ndarray
    alpha: np.ndarray
    A: np.ndarray
    B: np.ndarray
    decay_rate: float
    kp: np.ndarray
    kv: np.ndarray
    ki: np.ndarray
    beta: np.ndarray
    boundary_layer: float
    injection: str
    robust: Optional[dict]
    alpha_certified: Optional[np.ndarray] = None

    def __iter__(self):  # (P, F, alpha, A, B, decay_rate), as read_certificate returned before
        return iter((self.P, self.F, self.alpha, self.A, self.B, self.decay_rate))


def read_certificate(path) -> CertificateFile:
    """A gains file's certificate, every field checked: a clear CertificateError
    (a ValueError) names the file and the field that is missing or malformed."""
    import yaml

    try:
        g = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise CertificateError(f"{path}: cannot read gains file: {e}") from None
    if not isinstance(g, dict):
        raise CertificateError(f"{path}: expected a mapping with pid, vs and certificate")

    def field(d, key, where):
        if not isinstance(d, dict) or key not in d:
            raise CertificateError(f"{path}: missing field '{where}'")
        return d[key]

    def num(x, where, **kw):
        try:
            return _finite(x, where, **kw)
        except CertificateError as e:
            raise CertificateError(f"{path}: field {e}") from None

    pid, vs, cert = field(g, "pid", "pid"), field(g, "vs", "vs"), field(g, "certificate", "certificate")
    P = num(field(cert, "P", "certificate.P"), "'certificate.P'")
    if P.ndim != 2 or P.shape[0] != P.shape[1] or P.shape[0] % 3 or P.shape[0] == 0:
        raise CertificateError(f"{path}: field 'certificate.P': expected a square 3n x 3n matrix, got shape {P.shape}")
    n = P.shape[0] // 3

    def per_joint(x, where, **kw):
        a = np.atleast_1d(num(x, f"'{where}'", **kw)).astype(float)
        if a.size == 1:
            a = np.full(n, float(a[0]))
        if a.shape != (n,):
            raise CertificateError(f"{path}: field '{where}': expected 1 or {n} numbers, got {a.size}")
        return a

    kp, kv, ki = (per_joint(field(pid, k, f"pid.{k}"), f"pid.{k}") for k in ("kp", "kv", "ki"))
    F_rows = num(field(vs, "F", "vs.F"), "'vs.F'")
    if F_rows.shape == (3,):
        F_rows = np.tile(F_rows, (n, 1))
    if F_rows.shape != (n, 3):
        raise CertificateError(
            f"{path}: field 'vs.F': expected [F_eps, F_e, F_ed] or {n} such rows, got shape {F_rows.shape}"
        )
    alpha = per_joint(field(vs, "alpha", "vs.alpha"), "vs.alpha", nonneg=True)
    beta = per_joint(vs.get("beta", 0.0), "vs.beta", nonneg=True)
    bl = float(num(vs.get("boundary_layer", 1e-13), "'vs.boundary_layer'", positive=True))
    inj = vs.get("injection", "torque")
    if inj not in ("model", "torque"):
        raise CertificateError(f"{path}: field 'vs.injection': expected 'model' or 'torque', got {inj!r}")
    lam = num(cert.get("decay_rate", 0.0), "'certificate.decay_rate'", nonneg=True)
    if lam.ndim != 0:
        raise CertificateError(f"{path}: field 'certificate.decay_rate': expected one number")
    for j in range(n):
        try:
            check_routh(kp[j], kv[j], ki[j], j + 1)
        except GainsError as e:
            raise CertificateError(f"{path}: {e}") from None
    A, B, _ = arm_error_system(kp, kv, ki)
    F = np.zeros((n, 3 * n))
    for j in range(n):
        F[j, [j, n + j, 2 * n + j]] = F_rows[j]
    robust = cert.get("robust")
    if robust is not None and not isinstance(robust, dict):
        raise CertificateError(f"{path}: field 'certificate.robust': expected a mapping")
    ac = None
    if "alpha_certified" in cert:
        ac = per_joint(cert["alpha_certified"], "certificate.alpha_certified", nonneg=True)
    return CertificateFile(P, F, alpha, A, B, float(lam), kp, kv, ki, beta, bl, inj, robust, ac)


# ------------------------------------------------------------------ beta from data (torque injection)
def size_beta_from_log(tau_error: np.ndarray, margin: float = 1.2) -> np.ndarray:
    """beta as the dissertation sized it: the per-joint bound of |tau - tau_hat| in
    a run (simulation log or engine log; rows = cycles), times `margin`."""
    tau_error = np.asarray(tau_error, float)
    if tau_error.ndim != 2 or not np.isfinite(tau_error).all():
        raise ConfigError("tau_error must be a finite (cycles, joints) array")
    return margin * np.abs(tau_error).max(axis=0)


def beta_from_simulation(scenario: str, F_rows, alpha, margin: float = 1.2, provisional_beta=None) -> np.ndarray:
    """Size a torque-injection beta from data (§7.2): run the 2 s moves of the
    scenario with these VS gains (provisional beta: the printed one), take the
    per-joint bound of tau - tau_hat, times `margin`."""
    beta0 = np.array([2, 20, 20, 2, 20 / 3, 4.0]) if provisional_beta is None else np.asarray(provisional_beta, float)
    vs = _core.VsGains(F=np.asarray(F_rows, float), alpha=np.asarray(alpha, float), beta=beta0, boundary_layer=0.1)
    log = simulate(scenario, "ctpid_vs", 2.0, _core.PidGains(), vs)
    return size_beta_from_log(log["tau_error"], margin)


def beta_from_engine_log(log_path, scenario: str = "thesis", margin: float = 1.2) -> np.ndarray:
    """Size beta from an engine log (lcm-logger file), as the dissertation did on
    hardware: tau is the commanded torque (what the drive applied, the engine's
    limits included), tau_hat the controller model's inverse dynamics at the
    logged state (q, qd estimated) and an acceleration differentiated from qd
    (central difference over the status timestamps). Samples with the motors on
    and not saturated; bound times `margin`."""
    log = read_log(log_path)
    if "DENSORT_STATUS" not in log:
        raise ConfigError(f"{log_path}: no DENSORT_STATUS messages")
    st = log["DENSORT_STATUS"]
    keep = (st["state"] <= 2) & ~st["saturated"].astype(bool)
    t = st["utime"] * 1e-6
    if keep.sum() < 100:
        raise ConfigError(f"{log_path}: fewer than 100 usable status samples")
    qdd = np.gradient(st["qd"], t, axis=0)
    sc = _core.load_scenario(str(scenario_path(scenario)))
    model = _core.Dynamics(sc.model)
    idx = np.nonzero(keep)[0]
    tau_hat = np.array([model.inverse_dynamics(st["q"][k], st["qd"][k], qdd[k]) for k in idx])
    return size_beta_from_log(st["tau_cmd"][idx] - tau_hat, margin)
