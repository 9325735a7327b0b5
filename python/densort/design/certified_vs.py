"""The certified variable-structure law: v inside the model, beta in
acceleration from the torque-error bound (docs/lmi.md).

Law 3 with model injection (``vs.injection: model``):

    tau = M_hat(q) (u + v) + N_hat(q, qd),   u = qdd_d - Kv ed - Kp e - Ki eps,
    v = -alpha Y - beta sgn_delta(Y),  Y = F x,  sgn_delta(y) = y / (|y| + delta).

Let tau_hat = M_hat(q) qdd + N_hat(q, qd) be the model's torque for the motion
that happens (qdd the plant's acceleration) and eta = tau - tau_hat the torque
error (what the dissertation measured, §7.2). Then tau - tau_hat =
M_hat (u + v - qdd), so

    qdd = u + v + w,   w = -M_hat(q)^-1 eta,

and with e'' = qdd - qdd_d each joint's error obeys (4.1) exactly,
x_i' = A_i x_i + B (v_i + w_i), v entering through B with unit gain, where the
LMI certificate of densort.lmi puts it. With B^T P_i = F_i and (L) for
alpha_i >= alpha_c,i:

    V_i' <= -2 lam V_i - 2 |Y_i| (beta_i sgn_delta(|Y_i|) - |w_i|),

so V_i decays whenever beta_i |Y_i| / (|Y_i| + delta) >= |w_i|, and in
particular outside the layer |Y_i| >= ystar_i = delta wbar_i / (beta_i - wbar_i)
if |w_i| <= wbar_i < beta_i. beta comes from the torque-error bound through
M_hat^-1 over the workspace W:

    wbar_i = max_{q in W} sum_j |(M_hat(q)^-1)_ij| etabar_j,   beta_i = margin * wbar_i,

etabar >= |eta| along the loop: the larger of the static model error over the
workspace, max |N_hat(q, qd) - N(q, qd)| (holds anywhere in W at rest; q in a
box, |qd| up to the reference bound plus an error allowance), and the torque
error measured along the scenario's 2 s moves with this law (as the
dissertation sized beta on the hardware), re-measured until beta no longer
changes. That bound is the certificate's one assumption besides the workspace
and no torque saturation; the closed-loop check (densort.lyapunov) verifies it
along the real loop, with the sampling, the velocity estimate and the encoders'
quantum the continuous-time argument does not see.

A worst-case bound of eta over the workspace (the coupling of M^-1 M_hat with
every joint's switching term at its worst, a linear programme in beta) was
tried too: it asks a switching gain beta / delta on the wrist that the 1 kHz
loop cannot carry without a limit cycle (docs/lmi.md has the numbers).
"""

from __future__ import annotations

import dataclasses
from typing import List, Optional

import numpy as np

from densort import _core
from densort.control.gains import BOUNDARY_LAYER
from densort.design import lmi
from densort.sim.lockstep import simulate
from densort.sim.scenarios import scenario_path

MARGIN = 1.2  # beta = MARGIN * wbar; etabar = MARGIN * measured (the dissertation's 1.2)
QD_REF_MAX_DEG = 45.0  # default reference bound of the workspace: the §7.2 2 s moves peak at 42 deg/s
QD_ERROR_DEG = 10.0  # velocity error allowance in the static model-error bound [deg/s]


@dataclasses.dataclass
class Workspace:
    """Where the bounds hold: joint positions and the reference velocity."""

    q_min: np.ndarray  # [rad]
    q_max: np.ndarray  # [rad]
    qd_max: np.ndarray  # [rad/s], reference plus error allowance

    def to_dict(self) -> dict:
        d = np.degrees
        return {
            "q_min_deg": d(self.q_min).tolist(),
            "q_max_deg": d(self.q_max).tolist(),
            "qd_max_deg_s": d(self.qd_max).tolist(),
        }

    @staticmethod
    def from_dict(w, n: int) -> Workspace:
        if not isinstance(w, dict):
            raise lmi.CertificateError("certificate.robust.workspace: expected a mapping")
        try:
            vals = [
                np.radians(lmi._finite(w[k], f"certificate.robust.workspace.{k}"))
                for k in ("q_min_deg", "q_max_deg", "qd_max_deg_s")
            ]
        except KeyError as e:
            raise lmi.CertificateError(f"certificate.robust.workspace: missing field {e}") from None
        try:
            vals = [np.broadcast_to(v, (n,)).astype(float) for v in vals]
        except ValueError:
            raise lmi.CertificateError(f"certificate.robust.workspace: expected 1 or {n} values per field") from None
        ws = Workspace(*vals)
        ws.check()
        return ws

    def check(self):
        if not (self.q_min < self.q_max).all():
            raise lmi.CertificateError("workspace: need q_min < q_max on every joint")
        if not (self.qd_max >= 0).all():
            raise lmi.CertificateError("workspace: the velocity bound must be >= 0")


def task_workspace(
    q_from_deg,
    q_to_deg,
    pad_deg: float = 5.0,
    qd_ref_max_deg: float = QD_REF_MAX_DEG,
    qd_error_deg: float = QD_ERROR_DEG,
) -> Workspace:
    """The box a task visits (every joint between its start and end), padded."""
    a, b = np.asarray(q_from_deg, float), np.asarray(q_to_deg, float)
    lo, hi = np.minimum(a, b) - pad_deg, np.maximum(a, b) + pad_deg
    return Workspace(np.radians(lo), np.radians(hi), np.full(len(a), np.radians(qd_ref_max_deg + qd_error_deg)))


def thesis_workspace() -> Workspace:
    """The §7.2 experiments: every joint from [0, 0, 90, 0, 0, 0] deg to +45 deg, 5 deg padding."""
    q0 = np.array([0, 0, 90, 0, 0, 0.0])
    return task_workspace(q0, q0 + 45.0)


def plant_and_model(scenario):
    sc = _core.load_scenario(str(scenario_path(scenario)))
    plant = _core.Dynamics(sc.plant)
    p = sc.payload
    plant.set_payload(p.mass, p.com, p.inertia)
    model = _core.Dynamics(sc.model)
    return sc, plant, model


def sample(scenario, ws: Workspace, n_q: int = 20000, n_v: int = 16, seed: int = 0):
    """M_hat(q)^-1 at n_q positions drawn uniformly in the workspace, and the
    static model error |N_hat - N| at n_v velocities each in the box |qd| <= qd_max
    (two thirds corners of the box, where friction and the velocity products peak)."""
    _, plant, model = plant_and_model(scenario)
    rng = np.random.default_rng(seed)
    n = len(ws.q_min)
    Q = rng.uniform(ws.q_min, ws.q_max, size=(n_q, n))
    Mh = model.mass_matrix_batch(Q)
    Minv = np.linalg.inv(Mh)
    n_corner = (2 * n_v) // 3
    V = np.empty((n_q, n_v, n))
    V[:, :n_corner] = rng.choice([-1.0, 1.0], size=(n_q, n_corner, n))
    V[:, n_corner:] = rng.uniform(-1, 1, size=(n_q, n_v - n_corner, n))
    V *= ws.qd_max
    Qr = np.repeat(Q, n_v, axis=0)
    Vr = V.reshape(-1, n)
    dN = np.abs(model.nonlinear_effects_batch(Qr, Vr) - plant.nonlinear_effects_batch(Qr, Vr))
    return Minv, dN.max(axis=0), np.abs(Mh).max(axis=0)


def wbar(Minv: np.ndarray, etabar: np.ndarray) -> np.ndarray:
    """max over the samples of sum_j |(M_hat^-1)_ij| etabar_j [rad/s^2]."""
    return (np.abs(Minv) @ etabar).max(axis=0)


def measured_eta(scenario, F_rows, alpha, beta, delta, move_s: float = 2.0) -> np.ndarray:
    """max |tau - tau_hat| [N m] along the scenario's moves with the model-injection law."""
    vs = _core.VsGains(
        F=np.asarray(F_rows, float),
        alpha=np.asarray(alpha, float),
        beta=np.asarray(beta, float),
        boundary_layer=float(delta),
        injection="model",
    )
    log = simulate(scenario, "ctpid_vs", move_s, _core.PidGains(), vs)
    if log["faulted"]:
        raise lmi.GainsError("the simulated run faulted while measuring the torque error")
    return np.abs(log["tau_error"]).max(axis=0)


@dataclasses.dataclass
class Design:
    scenario: str
    workspace: Workspace
    alpha_certified: np.ndarray
    decay_rate: float
    alpha: np.ndarray
    beta: np.ndarray
    boundary_layer: float
    eta_static: np.ndarray
    eta_measured: np.ndarray
    etabar: np.ndarray
    wbar: np.ndarray
    ystar: np.ndarray
    margin: float
    samples: int
    iterations: int
    notes: List[str] = dataclasses.field(default_factory=list)

    def to_dict(self) -> dict:
        f = lambda a: [float(x) for x in np.atleast_1d(a)]
        return {
            "scenario": self.scenario,
            "workspace": self.workspace.to_dict(),
            "torque_error_bound_Nm": f(self.etabar),
            "eta_static_Nm": f(self.eta_static),
            "eta_measured_Nm": f(self.eta_measured),
            "w_bound": f(self.wbar),
            "layer_ystar": f(self.ystar),
            "margin": self.margin,
            "samples": int(self.samples),
            "layer": "V_i non-increasing where |Y_i| >= ystar_i = delta w_bound_i / (beta_i - w_bound_i)",
        }

    def report(self) -> str:
        r2 = lambda a: np.array2string(np.asarray(a), precision=3, separator=", ")
        lines = [
            f"model injection, scenario '{self.scenario}', {self.samples} workspace samples, margin {self.margin}:",
            f"  torque error |tau - tau_hat|: static over the workspace {r2(self.eta_static)} N m, measured "
            f"along the 2 s moves {r2(self.eta_measured)} N m -> bound {r2(self.etabar)} N m",
            f"  |w| = |M_hat^-1 (tau - tau_hat)| <= {r2(self.wbar)} rad/s^2 over the workspace",
            f"  beta = {self.margin} x that = {r2(self.beta)} rad/s^2; alpha = {r2(self.alpha)} 1/s "
            f"(certified {r2(self.alpha_certified)})",
            f"  delta = {self.boundary_layer:.4g}: V_i non-increasing where |Y_i| >= {r2(self.ystar)} "
            f"({self.iterations} sizing runs)",
        ]
        lines += [f"  note: {x}" for x in self.notes]
        return "\n".join(lines)


def _applied_alpha(cert: lmi.Certificate, alpha, n: int) -> np.ndarray:
    """The alpha to apply: the certified one, or `alpha` if no joint's is below it."""
    if alpha is None:
        return cert.alpha.copy()
    alpha = lmi._finite(alpha, "alpha", (n,), nonneg=True)
    low = np.nonzero(alpha < cert.alpha * (1 - 1e-12))[0]
    if low.size:
        j = int(low[0])
        raise lmi.CertificateError(
            f"alpha of joint {j + 1} ({alpha[j]:.6g}) is below the certified {cert.alpha[j]:.6g}"
        )
    return alpha


def design(
    scenario,
    cert: lmi.Certificate,
    error_allowance=None,
    samples: int = 20000,
    alpha=None,
    beta=None,
    boundary_layer: Optional[float] = None,
    workspace: Optional[Workspace] = None,
    margin: float = MARGIN,
    seed: int = 0,
    max_iter: int = 4,
) -> Design:
    """alpha, beta and delta of the certified law for a verified per-joint certificate (module docstring)."""
    if cert.verdict is None or not cert.verdict.ok:
        raise lmi.CertificateError("design needs a verified certificate")
    margin = float(lmi._finite(margin, "margin", positive=True))
    if margin <= 1:
        raise lmi.CertificateError("margin: must be > 1 (beta must exceed the disturbance bound)")
    if samples < 100:
        raise lmi.CertificateError("samples: at least 100")
    sc, _, _ = plant_and_model(scenario)
    n = sc.plant.dof
    ws = workspace or thesis_workspace()
    ws.check()
    F_rows = lmi.joint_rows(cert.F, n)
    alpha = _applied_alpha(cert, alpha, n)
    delta = (
        BOUNDARY_LAYER
        if boundary_layer is None
        else float(lmi._finite(boundary_layer, "boundary layer", positive=True))
    )
    Minv, eta_static, _ = sample(scenario, ws, n_q=samples, seed=seed)
    notes = []
    if beta is not None:
        beta = lmi._finite(beta, "beta", (n,), nonneg=True)
        eta_meas = measured_eta(scenario, F_rows, alpha, beta, delta)
        etabar = margin * np.maximum(eta_static, eta_meas)
        it = 1
    else:
        etabar = margin * eta_static
        eta_meas = np.zeros(n)
        beta = margin * wbar(Minv, etabar)
        for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
            eta_meas = measured_eta(scenario, F_rows, alpha, beta, delta)
            need = margin * np.maximum(eta_static, eta_meas)
            if (need <= etabar * (1 + 1e-9)).all():
                break
            etabar = np.maximum(etabar, need)
            beta = margin * wbar(Minv, etabar)
        else:
            notes.append(f"the measured torque error still grew after {max_iter} sizing runs")
    wb = wbar(Minv, etabar)
    if not (beta > wb).all():
        j = int(np.argmin(beta - wb))
        raise lmi.CertificateError(
            f"beta of joint {j + 1} ({beta[j]:.6g} rad/s^2) does not exceed the disturbance "
            f"bound |M_hat^-1 (tau - tau_hat)| <= {wb[j]:.6g} over the workspace"
        )
    ystar = delta * wb / (beta - wb)
    return Design(
        str(scenario),
        ws,
        cert.alpha.copy(),
        cert.decay_rate,
        np.asarray(alpha, float),
        np.asarray(beta, float),
        delta,
        eta_static,
        eta_meas,
        etabar,
        wb,
        ystar,
        margin,
        samples,
        it,
        notes,
    )


@dataclasses.dataclass
class Check:
    ok: bool
    lines: List[str]

    def __str__(self) -> str:
        return "\n".join(self.lines)


def check_file(
    cf: lmi.CertificateFile, scenario: Optional[str] = None, samples: int = 20000, seed: int = 12345
) -> Check:
    """Re-check a model-injection file on FRESH workspace samples (another seed
    than the design's): alpha >= alpha_c, the stated torque-error bound covers the
    static model error, and beta exceeds |M_hat^-1| times that bound."""
    rb = cf.robust or {}
    scenario = scenario or rb.get("scenario")
    if not scenario:
        raise lmi.CertificateError(
            "no scenario to check the workspace bounds against (certificate.robust.scenario or --scenario)"
        )
    n = len(cf.kp)
    ws = Workspace.from_dict(rb["workspace"], n) if "workspace" in rb else thesis_workspace()
    if "torque_error_bound_Nm" not in rb:
        raise lmi.CertificateError("certificate.robust: missing field 'torque_error_bound_Nm'")
    etabar = np.broadcast_to(
        lmi._finite(rb["torque_error_bound_Nm"], "certificate.robust.torque_error_bound_Nm", nonneg=True), (n,)
    ).astype(float)
    Minv, eta_static, _ = sample(scenario, ws, n_q=samples, seed=seed)
    lines = [f"  workspace bounds ('{scenario}', {samples} fresh samples):"]
    ok = True
    if cf.alpha_certified is None:
        ok = False
        lines.append("    reason: the file has no certificate.alpha_certified to check alpha against")
    elif (cf.alpha < cf.alpha_certified * (1 - 1e-9)).any():
        ok = False
        lines.append("    reason: alpha is below the certified alpha")
    if (eta_static > etabar).any():
        ok = False
        lines.append(
            f"    reason: the static model error {np.round(eta_static, 3).tolist()} N m exceeds the stated "
            f"torque-error bound on joints {(np.nonzero(eta_static > etabar)[0] + 1).tolist()}"
        )
    wb = wbar(Minv, etabar)
    lines.append(
        f"    |M_hat^-1 (tau - tau_hat)| <= {np.array2string(wb, precision=3, separator=', ')} rad/s^2; "
        f"beta = {np.array2string(cf.beta, precision=3, separator=', ')}"
    )
    if not (cf.beta > wb).all():
        ok = False
        lines.append(
            f"    reason: beta does not exceed that bound on joints {(np.nonzero(cf.beta <= wb)[0] + 1).tolist()}"
        )
    else:
        ystar = cf.boundary_layer * wb / (cf.beta - wb)
        lines.append(f"    V_i non-increasing where |Y_i| >= {np.array2string(ystar, precision=4, separator=', ')}")
    lines.append("    WORKSPACE BOUNDS HOLD" if ok else "    WORKSPACE BOUNDS FAIL")
    return Check(ok, lines)
