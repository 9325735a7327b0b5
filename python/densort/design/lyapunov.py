"""The certificate along the real closed loop (docs/lmi.md, "Checked along the loop").

The simulated full arm (coupled M(q), friction, payload, quantised encoders,
estimated velocity) is run with a VS law; from the plant's true state
x_i = [eps_i, e_i, ed_i] (eps the controller's integral, e = q - q_d and
ed = qd - qd_d of the plant) each joint's V_i = x_i^T P_i x_i is formed, and
its change per cycle compared with what the law's argument claims:

* certified law (model injection): V_i' <= -2 lam V_i - 2 |Y_i| (beta_i s_i - |w_i|),
  s_i = |Y_i| / (|Y_i| + delta), w = -M_hat(q)^-1 (tau - tau_hat) computed from the
  plant's motion; so V_i must not increase wherever beta_i s_i >= |w_i|, in
  particular outside the layer |Y_i| >= ystar_i;
* the dissertation's law (torque injection, §7.2): its argument (C9) claims the same
  with beta and the torque error tau - tau_hat in N m, i.e. wherever
  beta_i s_i >= |tau_i - tau_hat_i| — but its switching term reaches the error
  system through M^-1, which the argument leaves out.

V_i is tested between consecutive cycles where the claim holds at both; an
increase beyond round-off (relative 1e-9 of V_i) is a violation.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Optional

import numpy as np

from densort import _core
from densort._figures import figures
from densort.control.trajectory import START_DEG
from densort.design import lmi
from densort.design.certified_vs import plant_and_model
from densort.sim.scenarios import scenario_path


@dataclasses.dataclass
class LoopCheck:
    law: str
    t: np.ndarray
    V: np.ndarray  # (k, n)
    Y: np.ndarray  # (k, n), from the true state
    claim: np.ndarray  # (k, n) bool: the law's argument says V_i decreases here
    violations: np.ndarray  # (k - 1, n) bool: claimed at k and k+1, and V_i increased
    outside: np.ndarray  # (k, n) bool: outside the layer |Y_i| >= ystar_i (certified) or >= 9 delta

    def summary(self) -> Dict[str, np.ndarray]:
        c = self.claim[:-1] & self.claim[1:]
        dV = np.diff(self.V, axis=0)
        rel = np.where(self.violations, dV / np.maximum(self.V.max(axis=0), 1e-300)[None, :], 0.0)
        return {
            "claimed": c.sum(axis=0),
            "violations": self.violations.sum(axis=0),
            "largest_rise": rel.max(axis=0),
            "outside": self.outside.sum(axis=0),
            "violations_outside": (self.violations & self.outside[:-1] & self.outside[1:]).sum(axis=0),
        }


def true_state(log: dict, n: int) -> np.ndarray:
    """(k, n, 3): [eps, e, ed] per joint from the plant's true state."""
    e = log["q_true"] - log["q_ref"]
    ed = log["qd_true"] - log["qd_ref"]
    return np.stack([log["eps"], e, ed], axis=2)


def joint_blocks(P: np.ndarray, n: int) -> np.ndarray:
    return np.array([P[np.ix_([j, n + j, 2 * n + j], [j, n + j, 2 * n + j])] for j in range(n)])


def thesis_lyapunov(alpha: float = 64.0, kp: float = 80.0, kv: float = 80.0, ki: float = 4.0, n: int = 6) -> np.ndarray:
    """A P with B^T P = the dissertation's F (1.73, 2.05, 0.90) that satisfies (L)
    (``densort lmi certify``; the printed P (7.3) does not), as (n, 3, 3)."""
    c = lmi.certify([1.73, 2.05, 0.90], kp, kv, ki, alpha=alpha)
    return np.repeat(c.P[None], n, axis=0)


def check(
    log: dict, P_blocks: np.ndarray, F_rows: np.ndarray, beta, delta: float, injection: str, scenario: str, ystar=None
) -> LoopCheck:
    """The check of the module docstring on a simulation log."""

    n = F_rows.shape[0]
    x = true_state(log, n)
    Y = np.einsum("kjs,js->kj", x, F_rows)
    V = np.einsum("kjs,jst,kjt->kj", x, P_blocks, x)
    s = np.abs(Y) / (np.abs(Y) + delta)
    beta = np.asarray(beta, float)
    if injection == "model":
        _, _, model = plant_and_model(scenario)
        Mh = model.mass_matrix_batch(np.ascontiguousarray(log["q_true"]))
        w = -np.linalg.solve(Mh, log["tau_error"][..., None])[..., 0]
        claim = beta * s >= np.abs(w)
        outside = np.abs(Y) >= (np.inf if ystar is None else np.asarray(ystar, float))
    else:
        claim = beta * s >= np.abs(log["tau_error"])
        outside = np.abs(Y) >= 9.0 * delta
    dV = np.diff(V, axis=0)
    tol = 1e-9 * np.maximum(V[:-1], V[1:]) + 1e-12 * V.max(axis=0)[None, :] + 1e-300  # round-off
    both = claim[:-1] & claim[1:]
    return LoopCheck(injection, log["t"], V, Y, claim, both & (dV > tol), outside)


@dataclasses.dataclass
class Reaching:
    t: np.ndarray
    Y: np.ndarray  # (k, n) true
    ystar: np.ndarray
    t_reached: np.ndarray  # first time |Y_i| < ystar_i [s] (inf if never)
    t_predicted: np.ndarray  # the certificate's bound [s]
    check: LoopCheck  # V_i along the run
    left_after: np.ndarray  # (n,) samples with |Y_i| >= ystar_i after reaching
    eta_exceeded: np.ndarray  # (n,) samples where |tau - tau_hat| exceeded the file's bound


def reaching_run(scenario: str, gains_file: str, initial_error_deg: float = 5.0, duration: float = 1.0) -> Reaching:
    """Start the arm initial_error_deg off its hold (every joint), certified law:
    the sliding variable must enter the layer |Y_i| < ystar_i no later than the
    certificate's bound, V_i = x_i^T P_i x_i decaying at rate lam outside it:
    V_i(t) <= V_i(0) e^{-2 lam t} and |Y_i| <= sqrt(V_i P_i,33) (B^T P = F), so
    t_reach <= ln(sqrt(V_i(0) P_i,33) / ystar_i) / lam; and V_i must not rise
    outside the layer wherever beta_i s_i >= |w_i|."""
    cf = lmi.read_certificate(gains_file)
    if cf.injection != "model" or not cf.robust or "layer_ystar" not in cf.robust:
        raise lmi.CertificateError(f"{gains_file}: not a certified model-injection file with its layer")
    n = len(cf.kp)
    ystar = np.broadcast_to(np.asarray(cf.robust["layer_ystar"], float), (n,))
    etabar = np.broadcast_to(np.asarray(cf.robust["torque_error_bound_Nm"], float), (n,))
    pid, vs, _ = _core.load_gains(str(gains_file))
    sc = _core.load_scenario(str(scenario_path(scenario)))
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID_VS, pid, vs)
    q0 = np.radians(START_DEG)
    sim.reset(q0 + np.radians(initial_error_deg), q0)
    log = sim.run([], duration)
    Pb = joint_blocks(cf.P, n)
    F_rows = lmi.joint_rows(cf.F, n)
    chk = check(log, Pb, F_rows, cf.beta, cf.boundary_layer, "model", scenario, ystar)
    V = chk.V
    lam = cf.decay_rate
    pred = np.log(np.sqrt(V[0] * Pb[:, 2, 2]) / ystar) / lam if lam > 0 else np.full(n, np.inf)
    t_r = np.full(n, np.inf)
    left = np.zeros(n, int)
    for j in range(n):
        inside = np.nonzero(np.abs(chk.Y[:, j]) < ystar[j])[0]
        if inside.size:
            t_r[j] = log["t"][inside[0]]
            left[j] = int((np.abs(chk.Y[inside[0] :, j]) >= ystar[j]).sum())
    exceeded = (np.abs(log["tau_error"]) > etabar).sum(axis=0)
    return Reaching(log["t"], chk.Y, ystar, t_r, pred, chk, left, exceeded)


def figure(path, checks: List[LoopCheck], titles: List[str], reaching: Optional[Reaching] = None) -> None:
    """V_i along the loop for each law, the claimed-decrease samples where V_i rose marked."""
    plt = figures()

    n = checks[0].V.shape[1]
    cols = len(checks) + (1 if reaching is not None else 0)
    fig, ax = plt.subplots(n, cols, figsize=(4.2 * cols, 1.7 * n), sharex="col", squeeze=False)
    for c, (chk, title) in enumerate(zip(checks, titles)):
        for j in range(n):
            a = ax[j, c]
            a.semilogy(chk.t, np.maximum(chk.V[:, j], 1e-16), "C0", lw=0.8)
            bad = np.nonzero(chk.violations[:, j])[0]
            if bad.size:
                a.semilogy(
                    chk.t[bad],
                    np.maximum(chk.V[bad, j], 1e-16),
                    "r.",
                    ms=2,
                    label=f"V rose where claimed to fall: {bad.size}",
                )
                a.legend(loc="upper right", fontsize=6)
            a.set_ylabel(f"V{j + 1}", fontsize=8)
            a.grid(alpha=0.3)
        ax[0, c].set_title(title, fontsize=8)
        ax[-1, c].set_xlabel("t [s]")
    if reaching is not None:
        c = cols - 1
        for j in range(n):
            a = ax[j, c]
            a.plot(reaching.t, np.maximum(np.abs(reaching.Y[:, j]), 1e-6), "C2", lw=0.8)
            a.axhline(reaching.ystar[j], color="k", ls="--", lw=0.7)
            a.axvline(reaching.t_predicted[j], color="C3", ls=":", lw=0.8)
            a.set_yscale("log")
            a.set_ylabel(f"|Y{j + 1}|", fontsize=8)
            a.grid(alpha=0.3)
        ax[0, c].set_title("certified law, 5° initial error: |Y| (layer dashed, bound dotted)", fontsize=8)
        ax[-1, c].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
