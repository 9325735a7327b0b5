"""The excitation (Swevers' periodic Fourier series, at rest at every period's ends), designed for the
condition number of the base regressor within the position, velocity, acceleration and torque limits. (docs/identification.md)"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Optional

import numpy as np

from densort import _core
from densort.ident.parameters import (
    COULOMB_SMOOTHING,
    BaseParameters,
    IdentError,
    base_parameters,
    robot_fingerprint,
    standard_parameters,
)
from densort.model.robots import vp6242


# ---------------------------------------------------------------- excitation
@dataclasses.dataclass
class Excitation:
    """A Fourier-series excitation: q_i(t) = q0_i + sum_l a_il/(w l) sin(w l t) - b_il/(w l) cos(w l t)."""

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    frequency_hz: float
    periods: int
    info: dict = dataclasses.field(default_factory=dict)

    def trajectory(self) -> _core.ExcitationTrajectory:
        return _core.ExcitationTrajectory(self.q0, self.a, self.b, self.frequency_hz, self.periods)

    @property
    def period(self) -> float:
        return 1.0 / self.frequency_hz

    @property
    def start(self) -> np.ndarray:
        return self.trajectory().start

    def save(self, path) -> None:
        d = {
            "format": "densort-excitation",
            "version": 1,
            "frequency_hz": self.frequency_hz,
            "periods": self.periods,
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }
        d.update(self.info)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(d, indent=1, allow_nan=False))

    @staticmethod
    def load(path) -> Excitation:
        try:
            d = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise
        except Exception as e:
            raise IdentError(f"{path}: not an excitation file ({e})") from e
        if d.get("format") != "densort-excitation" or d.get("version") != 1:
            raise IdentError(f"{path}: not a densort-excitation version 1 file")
        _core.ExcitationTrajectory.load(str(path), len(d["q0"]))  # the C++ reader's checks, naming the field
        info = {k: v for k, v in d.items() if k not in ("format", "version", "frequency_hz", "periods", "q0", "a", "b")}
        return Excitation(
            np.array(d["q0"], float),
            np.array(d["a"], float),
            np.array(d["b"], float),
            float(d["frequency_hz"]),
            int(d["periods"]),
            info,
        )


def _fourier_basis(t: np.ndarray, frequency_hz: float, L: int):
    """Basis of one joint's (q, qd, qdd) over the free variables x = [q0, a_2..a_L, b_2..b_L];
    a_1 = -sum_{l>=2} a_l and b_1 = -sum_{l>=2} l b_l put every period's ends at rest."""
    w = 2 * np.pi * frequency_hz
    l = np.arange(1, L + 1)
    wl = w * l
    S, C = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
    # q: a_l S_l / wl - b_l C_l / wl ; qd: a_l C_l + b_l S_l ; qdd: -a_l wl S_l + b_l wl C_l
    Aq, Bq = S / wl, -C / wl
    Ad, Bd = C, S
    Aa, Ba = -S * wl, C * wl

    def free(A, B):
        Af = A[:, 1:] - A[:, :1]  # a_1 = -sum a_l
        Bf = B[:, 1:] - B[:, :1] * l[1:]  # b_1 = -sum l b_l
        return Af, Bf

    out = []
    for A, B, const in ((Aq, Bq, 1.0), (Ad, Bd, 0.0), (Aa, Ba, 0.0)):
        Af, Bf = free(A, B)
        out.append(np.hstack([np.full((len(t), 1), const), Af, Bf]))
    return out  # each (T, 1 + 2 (L - 1))


def _unpack(x: np.ndarray, n: int, L: int):
    X = x.reshape(n, 1 + 2 * (L - 1))
    q0 = X[:, 0]
    a = np.zeros((n, L))
    b = np.zeros((n, L))
    a[:, 1:] = X[:, 1:L]
    b[:, 1:] = X[:, L:]
    a[:, 0] = -a[:, 1:].sum(1)
    b[:, 0] = -(b[:, 1:] * np.arange(2, L + 1)).sum(1)
    return q0, a, b


def _limits(robot, margin: float, qdd_max=None):
    lo, hi = robot.q_min, robot.q_max
    span = hi - lo
    lo_m, hi_m = lo + margin * span / 2, hi - margin * span / 2
    vmax = (1 - margin) * robot.qd_max
    amax = (1 - margin) * (np.asarray(qdd_max, float) if qdd_max is not None else 2.0 * robot.qd_max)
    tmax = (1 - margin) * robot.tau_max
    return lo_m, hi_m, vmax, amax, tmax


def design_excitation(
    robot=None,
    prior=None,
    frequency_hz: float = 0.1,
    harmonics: int = 5,
    periods: int = 5,
    margin: float = 0.2,
    torque_margin: float = 0.3,
    qdd_max=None,
    samples: int = 100,
    seed: int = 0,
    maxiter: int = 150,
    base: Optional[BaseParameters] = None,
    progress: bool = False,
    start_deg=None,
) -> Excitation:
    """An excitation optimised for cond(Y_b) over one period (Swevers et al. 1997;
    Gautier & Khalil 1992), by SLSQP on the Fourier coefficients.

    robot: the kinematics and limits (default the VP6242); prior: the model whose
    torque is kept within (1 - torque_margin) tau_max (default: robot itself).
    Position within the range shrunk by `margin` of its span, |qd| <= (1 - margin)
    qd_max, |qdd| <= (1 - margin) qdd_max (default 2 qd_max per s). Linear limits
    are exact on a 1 ms grid after the optimisation (the amplitudes are scaled
    down until they hold); torque is checked on the same grid.
    `start_deg`: the pose every period starts and ends at (optional)."""
    from scipy.optimize import minimize

    robot = robot or vp6242()
    prior = prior or robot
    n, L = robot.dof, harmonics
    if L < 2:
        raise IdentError("harmonics: at least 2 (one is used to put the period's ends at rest)")
    if round(1000.0 / frequency_hz) != 1000.0 / frequency_hz:
        raise IdentError(f"frequency_hz {frequency_hz}: the period must be a whole number of milliseconds")
    base = base or base_parameters(robot)
    reg = _core.Regressor(robot, COULOMB_SMOOTHING)
    pi_prior = standard_parameters(prior)
    lo, hi, vmax, amax, tmax = _limits(robot, margin, qdd_max)
    tmax = (1 - torque_margin) / (1 - margin) * tmax
    T = 1.0 / frequency_hz
    t = np.arange(samples) * T / samples
    Bq, Bd, Ba = _fourier_basis(t, frequency_hz, L)
    m = Bq.shape[1]
    rng = np.random.default_rng(seed)

    def states(x):
        X = x.reshape(n, m)
        return Bq @ X.T, Bd @ X.T, Ba @ X.T

    def objective(x):
        q, qd, qdd = states(x)
        Wb = base.columns(reg.matrix_batch(q, qd, qdd)).reshape(-1, base.rank)
        s = np.linalg.svd(Wb, compute_uv=False)
        return float(np.log(s[0] / max(s[-1], 1e-300)))

    # linear constraints G x <= h on the grid: position, velocity, acceleration
    rows, rhs = [], []
    for j in range(n):
        for B, up, down in ((Bq, hi[j], -lo[j]), (Bd, vmax[j], vmax[j]), (Ba, amax[j], amax[j])):
            G = np.zeros((len(t), n * m))
            G[:, j * m : (j + 1) * m] = B
            rows += [G, -G]
            rhs += [np.full(len(t), up), np.full(len(t), down)]
    G, h = np.vstack(rows), np.concatenate(rhs)
    q_start = np.radians(np.asarray(start_deg, float)) if start_deg is not None else None

    def torque_slack(x):
        q, qd, qdd = states(x)
        tau = reg.matrix_batch(q, qd, qdd) @ pi_prior
        return (tmax - np.abs(tau)).ravel()

    # start: the middle of the range, random coefficients scaled well inside the limits
    X0 = np.zeros((n, m))
    X0[:, 0] = 0.5 * (lo + hi) if q_start is None else q_start
    X0[:, 1:] = rng.normal(size=(n, m - 1))
    for j in range(n):
        for _ in range(60):
            x = X0[j]
            q, qd, qdd = Bq @ x, Bd @ x, Ba @ x
            ok = (
                q.max() <= hi[j]
                and q.min() >= lo[j]
                and np.abs(qd).max() <= 0.5 * vmax[j]
                and np.abs(qdd).max() <= 0.5 * amax[j]
            )
            if ok:
                break
            X0[j, 1:] *= 0.7
            if q_start is None:
                X0[j, 0] = 0.5 * (lo[j] + hi[j])
    x0 = X0.ravel()
    cons = [{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}, {"type": "ineq", "fun": torque_slack}]
    if q_start is not None:
        # q(0) = q_start: the pose every period starts and ends at
        E = np.zeros((n, n * m))
        for j in range(n):
            E[j, j * m : (j + 1) * m] = Bq[0]
        cons.append({"type": "eq", "fun": lambda x: E @ x - q_start, "jac": lambda x: E})
    it = [0]
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=maxiter, desc="excitation design (log cond)", leave=False)
        except ImportError:
            bar = None

    def callback(x):
        it[0] += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(cond=f"{math.exp(objective(x)):.1f}")

    c0 = math.exp(objective(x0))
    res = minimize(
        objective, x0, method="SLSQP", constraints=cons, callback=callback, options={"maxiter": maxiter, "ftol": 1e-6}
    )
    if bar is not None:
        bar.close()
    x = res.x
    q0, a, b = _unpack(x, n, L)
    # exact check on the 1 ms grid; shrink the amplitudes about the start pose until it holds
    dt = 1e-3
    tt = np.arange(int(round(T / dt)) + 1) * dt
    for _ in range(50):
        e = _core.ExcitationTrajectory(q0, a, b, frequency_hz, periods)
        q, qd, qdd = e.evaluate(tt)
        tau = reg.matrix_batch(q, qd, qdd) @ pi_prior
        ok = (
            (q >= lo - 1e-12).all()
            and (q <= hi + 1e-12).all()
            and (np.abs(qd) <= vmax).all()
            and (np.abs(qdd) <= amax).all()
            and (np.abs(tau) <= tmax).all()
        )
        if ok:
            break
        s0 = e.start
        a, b = 0.98 * a, 0.98 * b
        q0 = q0 + (s0 - _core.ExcitationTrajectory(q0, a, b, frequency_hz, periods).start)  # keep the start pose
    else:
        raise IdentError("excitation design: could not meet the limits; lower the margins or the number of harmonics")
    cond = float(
        np.linalg.cond(base.columns(reg.matrix_batch(q[:-1:10], qd[:-1:10], qdd[:-1:10])).reshape(-1, base.rank))
    )
    info = {
        "robot": {"name": robot.name, "fingerprint": robot_fingerprint(robot), "dof": n},
        "design": {
            "harmonics": L,
            "margin": margin,
            "torque_margin": torque_margin,
            "seed": seed,
            "samples": samples,
            "iterations": int(res.nit),
            "condition_start": c0,
            "condition": cond,
            "optimizer": str(res.message),
            "peak_qd_fraction": (np.abs(qd).max(0) / robot.qd_max).tolist(),
            "peak_tau_fraction": (np.abs(tau).max(0) / robot.tau_max).tolist(),
        },
    }
    return Excitation(q0, a, b, frequency_hz, periods, info)
