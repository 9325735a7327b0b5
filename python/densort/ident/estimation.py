"""The estimation: OLS, weighted LS and the physically consistent SDP (every link's pseudo-inertia PSD),
and the identified model's prediction and torque metrics. (docs/identification.md)"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from densort import _core
from densort.ident.excitation import Excitation
from densort.ident.parameters import (
    COULOMB_SMOOTHING,
    CUTOFF_HZ,
    MAX_CONDITION,
    NP,
    BaseParameters,
    IdentError,
    base_parameters,
    standard_parameters,
)
from densort.ident.processing import COULOMB_SUBSAMPLES, Data, _window_times, process
from densort.ident.runs import read_run
from densort.model.robots import vp6242


# ---------------------------------------------------------------- estimation
def _window_mean_regressor(reg, data: Data, sub: int = 2 * COULOMB_SUBSAMPLES) -> np.ndarray:
    """Y averaged over the window the measured torque is a mean over: [t_k - T, t_k + T]
    around each sample (T the sample period; see _window_mean_tanh for why two periods).
    At 8 ms samples, Y at the centre is off that mean by about (T^2 / 6) d^2Y/dt^2,
    a few per mille of the torque's harmonics at 3-5 Hz; on noise-free data it put the
    worst base parameter at 0.96 %, against 0.31 % with the mean (docs/identification.md,
    in-process at 8 ms, 4 periods). q, qd and qdd
    are interpolated (scipy's CubicSpline, within each run of consecutive samples) at
    `sub` points across the window, Y evaluated there (the C++ regressor, batched) and
    averaged."""
    from scipy.interpolate import CubicSpline

    S, n = data.q.shape
    Y = np.empty((S, n, NP * n))
    step = np.rint(np.diff(data.t) / (data.dt * data.decimate)).astype(int)
    # runs of consecutive samples: a new run starts where the step is not one sample
    starts = np.r_[0, np.flatnonzero(step != 1) + 1, S]
    for a, b in zip(starts[:-1], starts[1:]):
        if b - a < 4:
            Y[a:b] = reg.matrix_batch(data.q[a:b], data.qd[a:b], data.qdd[a:b])
            continue
        k, t = np.arange(b - a, dtype=float), _window_times(b - a, sub)
        x = [CubicSpline(k, v[a:b], axis=0)(t) for v in (data.q, data.qd, data.qdd)]
        Y[a:b] = reg.matrix_batch(*x).reshape(b - a, sub, n, NP * n).mean(axis=1)
    return Y


def regressor_matrix(robot, data: Data) -> np.ndarray:
    """Y at the processed states (S, n, 13 n), its Coulomb columns the filtered s(qd) of process().
    On samples slower than 2 ms (an RC8's 8 ms), each row is the mean over the torque's own
    window (_window_mean_regressor); at 1 kHz it is Y at the sample."""
    reg = _core.Regressor(robot, COULOMB_SMOOTHING)
    if data.dt > 2e-3 and data.decimate == 1:
        Y = _window_mean_regressor(reg, data)
    else:
        Y = reg.matrix_batch(data.q, data.qd, data.qdd)
    for j in range(robot.dof):
        Y[:, j, NP * j + 12] = data.coulomb[:, j]
    return Y


@dataclasses.dataclass
class Fit:
    robot: object  # the identified RobotModel (physically consistent)
    pi: np.ndarray  # its standard parameters (SDP)
    base: BaseParameters
    beta_ols: np.ndarray
    beta_wls: np.ndarray
    beta_sdp: np.ndarray
    std_wls: np.ndarray  # standard deviation of each base parameter (WLS)
    condition: float  # cond(Y_b) of the data used
    residual_rms: np.ndarray  # per joint, WLS [N m]
    weights: np.ndarray  # per joint 1 / sigma_j
    data: Data
    sdp_status: str
    min_speed: float = 0.0  # [rad/s] equations of joints slower than this were left out
    kept: float = 1.0  # the share of the equations used

    def summary(self) -> dict:
        return {
            "rank": self.base.rank,
            "condition": self.condition,
            "periods": self.data.periods,
            "torque_source": self.data.torque_source,
            "cutoff_hz": self.data.cutoff_hz,
            "residual_rms": [None if not np.isfinite(x) else float(x) for x in self.residual_rms],
            "sdp": self.sdp_status,
            "min_speed": self.min_speed,
            "equations_used": self.kept,
            "base": [
                {"name": nm, "ols": float(o), "wls": float(w), "std": float(s), "sdp": float(d)}
                for nm, o, w, s, d in zip(self.base.names, self.beta_ols, self.beta_wls, self.std_wls, self.beta_sdp)
            ],
        }


def _least_excited(W: np.ndarray, names: Sequence[str], k: int = 3) -> str:
    norm = np.linalg.norm(W, axis=0)
    if not np.all(norm > 0):  # a column the data never excite (all its equations left out, or none)
        return ", ".join(names[i] for i in np.flatnonzero(~(norm > 0))[:k])
    _, _s, Vt = np.linalg.svd(W / norm, full_matrices=False)
    v = np.abs(Vt[-1])
    return ", ".join(names[i] for i in np.argsort(v)[::-1][:k])


def _pseudo_inertia(cp, p):
    """Wensing, Kim & Slotine (2017): J = [[tr(I)/2 1 - I, h], [h^T, m]], I about the frame origin."""
    m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (p[k] for k in range(10))
    tr = (Ixx + Iyy + Izz) / 2
    return cp.bmat(
        [[tr - Ixx, -Ixy, -Ixz, hx], [-Ixy, tr - Iyy, -Iyz, hy], [-Ixz, -Iyz, tr - Izz, hz], [hx, hy, hz, m]]
    )


def _rms_per_joint(r: np.ndarray, joint: np.ndarray, n: int, empty: float) -> np.ndarray:
    """RMS of the residuals r per joint (joint: the joint of each equation); `empty` for a
    joint with no equation left."""
    return np.array([np.sqrt(np.mean(r[joint == j] ** 2)) if (joint == j).any() else empty for j in range(n)])


def estimate(
    data: Data,
    robot=None,
    base: Optional[BaseParameters] = None,
    prior=None,
    regularisation: float = 1e-9,
    max_condition: float = MAX_CONDITION,
    min_speed: float = 0.0,
) -> Fit:
    """OLS, weighted LS and the physically consistent SDP on one averaged period.

    WLS weights joint j by 1/sigma_j, sigma_j its torque noise (spread over periods
    divided by sqrt(periods), or the OLS residual with one period); the base
    parameters' standard deviations are sqrt(diag(s^2 (W^T W)^-1)) of the weighted
    problem (s^2 its residual variance). The SDP finds standard parameters pi with
    every link's pseudo-inertia J_i >= 1e-8 1 (Wensing et al. 2017, Thm. 1: a
    density exists), Ia, fv, fc >= 0, minimising the weighted residual of Y_b K pi
    plus `regularisation` ||pi - pi_prior||^2 (the residual scaled so that ||R|| = 1) for the
    parts the data cannot see (prior: the a-priori model). Refuses rank-deficient
    data (cond(Y_b) > max_condition), naming the least excited base parameters.

    `min_speed` [rad/s] > 0 leaves out joint j's equation at a sample where
    |qd_j| < min_speed, in all three. There the Coulomb law switches, and on a real
    arm Stribeck friction and stiction, which the law does not describe, live there
    (about 0.15 rad/s, 7.5 x the law's smoothing, leaves out 19 % of the equations of
    the shipped excitation). On the simulated plants, whose friction is that law, it
    does not help: 0 by default (docs/identification.md)."""
    import cvxpy as cp

    robot = robot or vp6242()
    base = base or base_parameters(robot)
    prior = prior or robot
    n = robot.dof
    Y = regressor_matrix(robot, data)  # (S, n, p)
    Wb = base.columns(Y)  # (S, n, r)
    min_speed = float(min_speed)
    keep = (np.abs(data.qd) >= min_speed).reshape(-1)
    W = Wb.reshape(-1, base.rank)[keep]
    y = data.tau.reshape(-1)[keep]
    cond = float(np.linalg.cond(W))
    if not np.isfinite(cond) or cond > max_condition:
        raise IdentError(
            f"too little excitation: the base regressor is rank-deficient or nearly so "
            f"(condition number {cond:.3g} > {max_condition:.3g}"
            + (f", with the equations of joints slower than {min_speed:g} rad/s left out" if min_speed else "")
            + "); least excited: "
            f"{_least_excited(W, base.names)}; record a richer excitation (densort ident excite)"
        )
    joint = np.tile(np.arange(n), len(data.q))[keep]  # the joint of each equation kept
    beta_ols, *_ = np.linalg.lstsq(W, y, rcond=None)
    r_ols = y - W @ beta_ols
    P = len(data.periods)
    if P > 1 and np.all(np.isfinite(data.tau_std)) and np.all(data.tau_std > 0):
        sigma = data.tau_std / np.sqrt(P)
    else:
        sigma = _rms_per_joint(r_ols, joint, n, empty=1.0)
    # a floor: 1e-4 of each joint's RMS torque (noise-free simulated data would give weights of 1e5 / N m)
    sigma = np.maximum(sigma, 1e-4 * np.sqrt(np.mean(data.tau**2, axis=0)))
    wrow = 1.0 / sigma[joint]
    Ww, yw = W * wrow[:, None], y * wrow
    beta_wls, *_ = np.linalg.lstsq(Ww, yw, rcond=None)
    rw = yw - Ww @ beta_wls
    s2 = float(rw @ rw) / max(1, len(yw) - base.rank)
    cov = s2 * np.linalg.inv(Ww.T @ Ww)
    std = np.sqrt(np.diag(cov))
    r_wls = y - W @ beta_wls
    res_rms = _rms_per_joint(r_wls, joint, n, empty=np.nan)
    # SDP on the compressed weighted problem: ||R K pi - Q^T yw||^2
    Qm, Rm = np.linalg.qr(Ww)
    s = float(np.linalg.norm(Rm, 2))  # scaled to O(1) for the solver
    A = Rm @ base.K / s
    bvec = Qm.T @ yw / s
    pi0 = standard_parameters(prior)
    x = cp.Variable(NP * n)
    cons = []
    for i in range(n):
        p = x[NP * i : NP * i + 10]
        cons.append(_pseudo_inertia(cp, p) >> 1e-8 * np.eye(4))
        cons += [x[NP * i + 10] >= 0, x[NP * i + 11] >= 0, x[NP * i + 12] >= 0]
    obj = cp.sum_squares(A @ x - bvec) + regularisation * cp.sum_squares(x - pi0)
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as e:
        raise IdentError(f"the physically consistent estimate failed: {e}") from e
    if x.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise IdentError(f"the physically consistent estimate failed: solver status {prob.status}")
    pi = np.asarray(x.value, float)
    identified = _physical_model(robot, pi)
    return Fit(
        robot=identified,
        pi=standard_parameters(identified),
        base=base,
        beta_ols=beta_ols,
        beta_wls=beta_wls,
        beta_sdp=base.of(pi),
        std_wls=std,
        condition=cond,
        residual_rms=res_rms,
        weights=1.0 / sigma,
        data=data,
        sdp_status=prob.status,
        min_speed=min_speed,
        kept=float(keep.mean()),
    )


def _physical_model(robot, pi: np.ndarray):
    """model_with_parameters, after clipping the solver's round-off (friction
    -1e-12, a principal moment 1e-12 over the triangle inequality) back inside."""
    pi = np.array(pi, float)
    n = robot.dof
    for i in range(n):
        o = NP * i
        pi[o + 10 : o + 13] = np.maximum(pi[o + 10 : o + 13], 0.0)
        pi[o] = max(pi[o], 1e-9)
    try:
        return _core.model_with_parameters(robot, pi, COULOMB_SMOOTHING)
    except ValueError:
        # push each link's inertia about its COM a hair inside the cone of rigid bodies
        for i in range(n):
            o = NP * i
            m, h = pi[o], pi[o + 1 : o + 4]
            Io = np.array(
                [
                    [pi[o + 4], pi[o + 5], pi[o + 7]],
                    [pi[o + 5], pi[o + 6], pi[o + 8]],
                    [pi[o + 7], pi[o + 8], pi[o + 9]],
                ]
            )
            c = h / m
            C = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
            Ic = Io - m * C @ C.T
            w, V = np.linalg.eigh(0.5 * (Ic + Ic.T))
            w = np.maximum(w, 1e-12)
            for k in range(3):  # triangle inequality with a margin
                w[k] = min(w[k], w[(k + 1) % 3] + w[(k + 2) % 3])
            Ic = V @ np.diag(w) @ V.T
            Io = Ic + m * C @ C.T
            pi[o + 4 : o + 10] = [Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]]
        return _core.model_with_parameters(robot, pi, COULOMB_SMOOTHING)


def fit(
    log_path,
    excitation: Excitation,
    robot=None,
    prior=None,
    cutoff_hz: float = CUTOFF_HZ,
    decimate: Optional[int] = None,
    skip_periods: int = 1,
    max_condition: float = MAX_CONDITION,
    allow_gaps: bool = False,
) -> Fit:
    """read_run -> process -> estimate."""
    robot = robot or vp6242()
    run = read_run(log_path, excitation, robot, allow_gaps=allow_gaps)
    data = process(run, cutoff_hz, decimate, skip_periods)
    return estimate(data, robot, prior=prior, max_condition=max_condition)


# ---------------------------------------------------------------- validation
def predict(robot, data: Data) -> np.ndarray:
    """A model's torque at the processed states [N m] (S, n): Y pi with the model's
    standard parameters, which is densort's inverse dynamics (tests check Y pi =
    inverse_dynamics to 1e-10) except that the Coulomb term is filtered like the
    measured torque (process())."""
    return regressor_matrix(robot, data) @ standard_parameters(robot)


def torque_metrics(pred: np.ndarray, meas: np.ndarray) -> dict:
    """Per joint: R (Pearson), RMS error [N m], peak |tau| [N m], RMS / peak."""
    R = np.array([np.corrcoef(pred[:, j], meas[:, j])[0, 1] for j in range(meas.shape[1])])
    rms = np.sqrt(np.mean((pred - meas) ** 2, axis=0))
    peak = np.abs(meas).max(0)
    return {"R": R, "rms": rms, "peak": peak, "rms_over_peak": rms / peak}


def validate(
    robot,
    log_path,
    excitation: Excitation,
    cutoff_hz: float = CUTOFF_HZ,
    decimate: Optional[int] = None,
    skip_periods: int = 1,
    allow_gaps: bool = False,
) -> dict:
    """A model's predicted torque against the measured torque on a (held-out) run."""
    run = read_run(log_path, excitation, robot, allow_gaps=allow_gaps)
    data = process(run, cutoff_hz, decimate, skip_periods)
    pred = predict(robot, data)
    out = torque_metrics(pred, data.tau)
    out.update({"data": data, "pred": pred})
    return out
