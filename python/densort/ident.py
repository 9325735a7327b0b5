"""Identification of the arm's dynamics (issue 16): from an excitation run to an
identified model that ``densort.load_robot`` and the engine load unchanged.

The method (docs/identification.md has the references and figures):

1. **Regressor.** tau = Y(q, qd, qdd) pi, 13 standard parameters per joint
   ``[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, Ia, fv, fc]`` (densort::Regressor,
   from densort's own Newton-Euler recursion).
2. **Base parameters** (:func:`base_parameters`): Gautier's numerical method — QR
   with column pivoting of Y stacked over random states, the rank from the
   diagonal of R, and beta = K pi with K = [1, R1^-1 R2] P^T.
3. **Excitation** (:func:`design_excitation`): Swevers' periodic Fourier series,
   at rest at every period's ends, optimised (SLSQP) for the condition number of
   the base regressor, within position, velocity, acceleration and torque (by the
   current model) limits with a margin.
4. **Data** (:func:`read_run`, :func:`process`): the engine log (lcm-logger file of
   DENSORT_STATUS); torque from a measured-current field when the log has one
   (tau = G Kt i), else the commanded torque; zero-phase Butterworth filtering
   (scipy.signal.filtfilt) of q and tau alike at a documented cut-off,
   differentiation of the filtered q, decimation, averaging over periods.
5. **Estimation** (:func:`estimate`): OLS, weighted LS (each joint weighted by its
   torque noise, estimated from the spread over periods, Swevers et al. 1997), and
   the physically consistent SDP (every link's pseudo-inertia PSD, Wensing, Kim &
   Slotine 2017; friction and rotor inertia >= 0) in cvxpy + Clarabel.
6. **Output** (:func:`write_model`): an identified URDF, a drive file, a scenario
   and an engine config; :func:`validate` reports R and RMS on a held-out run.

Needs the ``lmi`` extra (scipy, cvxpy, clarabel); figures need matplotlib.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

import densort
from densort import _core

DEG = np.pi / 180.0
NP = 13  # standard parameters per joint
LINK_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
CUTOFF_HZ = 20.0  # zero-phase low-pass of q and tau (4th-order Butterworth, both directions)
FILTER_ORDER = 4
DECIMATE = 10  # 1 kHz -> 100 Hz after the filter (decimate=None: to about 100 Hz from any rate)
COULOMB_SMOOTHING = 0.02  # rad/s: the tanh scale of the identified Coulomb law (the plant's law, docs/model.md)
COULOMB_CUTOFF_HZ = 200.0  # the wide-band velocity the Coulomb column is computed from (process())
MAX_CONDITION = 1e4  # a base regressor worse than this is "too little excitation"
IDENT_GAINS = "gains/ident.yaml"  # CT + PID stiff enough for a fast excitation (the file says why)


class IdentError(ValueError):
    """Bad input to identification: the message names the cause."""


# ---------------------------------------------------------------- parameters
def standard_parameters(robot, payload=None) -> np.ndarray:
    """The 13 n standard parameters of a model (payload merged into the last link)."""
    return _core.standard_parameters(robot, payload)


def parameter_names(n: int) -> List[str]:
    return [f"{b}_{i + 1}" for i in range(n) for b in LINK_NAMES + ("Ia", "fv", "fc")]


def robot_fingerprint(robot) -> str:
    """A hash of what the regressor depends on: joint frames, flange and gravity."""
    origins, flange = _core.robot_frames(robot)
    blob = np.concatenate([np.ravel(o) for o in origins] + [np.ravel(flange), robot.gravity_vector])
    return hashlib.sha256(np.round(blob, 9).tobytes()).hexdigest()[:16]


@dataclasses.dataclass
class BaseParameters:
    """beta = K pi: the identifiable combinations of the standard parameters.

    ``independent`` are the standard parameters kept as columns (Y_b = Y[:, independent]);
    row k of K says what beta_k is made of (``names``)."""

    K: np.ndarray
    independent: np.ndarray
    rank: int
    names: List[str]
    diag_R: np.ndarray

    def of(self, pi) -> np.ndarray:
        return self.K @ np.asarray(pi, float)

    def columns(self, Y) -> np.ndarray:
        return np.asarray(Y)[..., self.independent]


def _random_states(robot, samples: int, rng: np.random.Generator):
    n = robot.dof
    q = rng.uniform(-np.pi, np.pi, (samples, n))
    qd = rng.uniform(-1, 1, (samples, n)) * np.minimum(robot.qd_max, 5.0)
    qdd = rng.uniform(-20, 20, (samples, n))
    return q, qd, qdd


def base_parameters(
    robot, samples: int = 2000, seed: int = 0, tol: float = 1e-8, coulomb_smoothing: float = COULOMB_SMOOTHING
) -> BaseParameters:
    """Gautier's numerical base parameters: W = Y stacked over random states,
    W P = Q R (QR with column pivoting), rank r = #{k: |R_kk| > tol |R_00|};
    beta = pi_1 + R1^-1 R2 pi_2, i.e. K = [1, R1^-1 R2] P^T (Gautier 1990;
    Khalil & Dombre 2002, §12.3). Entries of K below 1e-10 are rounded to 0."""
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    reg = _core.Regressor(robot, coulomb_smoothing)
    q, qd, qdd = _random_states(robot, samples, rng)
    W = reg.matrix_batch(q, qd, qdd).reshape(-1, reg.parameters)
    _, R, P = qr(W, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tol * d[0]))
    R1, R2 = R[:r, :r], R[:r, r:]
    K = np.zeros((r, reg.parameters))
    K[:, P[:r]] = np.eye(r)
    K[:, P[r:]] = np.linalg.solve(R1, R2)
    K[np.abs(K) < 1e-10] = 0.0
    order = np.argsort(P[:r])  # present the base parameters in the standard order of their leading column
    K, indep = K[order], P[:r][order]
    names = []
    std = parameter_names(robot.dof)
    for k in range(r):
        terms = [std[indep[k]]]
        for j in np.flatnonzero(K[k]):
            if j != indep[k]:
                terms.append(f"{K[k, j]:+.4g} {std[j]}")
        names.append(" ".join(terms))
    return BaseParameters(K=K, independent=indep, rank=r, names=names, diag_R=d)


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

    def trajectory(self) -> "_core.ExcitationTrajectory":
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
    def load(path) -> "Excitation":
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

    robot = robot or densort.vp6242()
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
    if start_deg is not None:
        q_start = np.radians(np.asarray(start_deg, float))
    else:
        q_start = None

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


# ---------------------------------------------------------------- runs
def run_in_process(
    excitation: Excitation,
    scenario: str = "thesis",
    hold_before: float = 1.0,
    hold_after: float = 1.0,
    controller: str = "ctpid",
    gains=None,
) -> dict:
    """Play the excitation on a scenario's simulated plant, in-process and
    lock-step: the engine's own loop (ControlCycle + SimDrive), CT + PID on the
    scenario's a-priori model. Returns the Simulation log dict."""
    from .experiments import _KIND, scenario_path

    sc = _core.load_scenario(str(scenario_path(scenario)))
    pid, vs, _ = _core.load_gains(str(gains or densort.data_path(IDENT_GAINS)))
    sim = _core.Simulation(sc, _KIND[controller], pid, vs)
    e = excitation.trajectory()
    sim.reset(e.start, e.start)
    log = sim.run([], hold_before + e.duration + hold_after, excitation=e, excitation_start=hold_before)
    if log["rejected"]:
        raise IdentError(f"the excitation was refused: {log['rejected']}")
    if log["faulted"]:
        raise IdentError(f"the excitation faulted the plant at step {log['fault_step']}")
    return log


def write_status_log(log: dict, path, tau_key: str = "tau_cmd", progress: bool = False) -> Path:
    """An lcm-logger file of DENSORT_STATUS from an in-process run: the fields the
    engine publishes each cycle (q measured, qd estimated, reference, torques),
    utime = cycle x 1000 us as with --clock virtual."""
    import lcm

    from .lcmtypes import status_t

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ev = lcm.EventLog(str(path), "w", overwrite=True)
    n = log["q"].shape[1]
    steps = range(len(log["t"]))
    if progress:
        try:
            from tqdm import tqdm

            steps = tqdm(steps, desc="writing the log", leave=False)
        except ImportError:
            pass
    for k in steps:
        m = status_t()
        m.utime, m.cycle, m.njoints, m.state, m.drive, m.drive_fresh = int(k * 1000), k, n, 2, 1, True
        m.controller = 2
        m.q, m.qd = log["q"][k].tolist(), log["qd"][k].tolist()
        m.q_ref, m.qd_ref, m.qdd_ref = log["q_ref"][k].tolist(), log["qd_ref"][k].tolist(), log["qdd_ref"][k].tolist()
        m.tau_cmd, m.current_cmd = log[tau_key][k].tolist(), log["current_cmd"][k].tolist()
        m.e = (log["q"][k] - log["q_ref"][k]).tolist()
        m.saturated = bool(log["saturated"][k])
        m.last_setpoint_seq = m.last_command_seq = m.last_gains_seq = m.last_network_seq = -1
        ev.write_event(m.utime, "DENSORT_STATUS", m.encode())
    ev.close()
    return path


# The status field of a drive's measured-current readback (A, motor side) and
# the flag that says the drive measured it (status_t: current_measured,
# current_meas; docs/engine.md).
CURRENT_FIELDS = ("current_meas",)


def _has_measured_current(st: dict) -> bool:
    if "current_meas" not in st or np.asarray(st["current_meas"]).ndim != 2:
        return False
    flag = st.get("current_measured")
    if flag is None:
        return False
    flag = np.asarray(flag, bool)
    # on the drive's fresh samples: before its first one (b-CAP: the first reply) there is none to measure
    fresh = np.asarray(st.get("drive_fresh", np.ones(len(flag), bool)), bool)
    return bool(flag[fresh].all()) if fresh.any() else bool(flag.all())


@dataclasses.dataclass
class Run:
    """One excitation run from a log, on the drive's sample clock (one sample per
    engine cycle; per RC7M tick on the stream drive; per slave cycle on b-CAP, dt = 8 ms
    on an RC8). Samples the log does not
    hold (the logger dropped them) are NaN and not good."""

    q: np.ndarray  # measured positions (K, n) [rad]
    tau: np.ndarray  # joint torque (K, n) [N m]
    phase: np.ndarray  # excitation sample index of each sample (K,), -1 outside
    good: np.ndarray  # usable sample (K,): present, fresh, no lost tick, no fault
    period_ok: np.ndarray  # (periods,) every sample of the period usable (informative)
    samples_per_period: int
    dt: float
    torque_source: str
    source: str
    missing: int = 0  # samples the log does not hold
    present: np.ndarray = None  # (K,) the log holds the sample
    stamped: int = 0  # b-CAP: samples placed by the controller's time stamps (_on_stamps)
    unsteady: int = 0  # b-CAP: samples left out beside a slip of the controller's clock


def _torque(st: dict, robot, path) -> (np.ndarray, str):
    n = robot.dof
    if _has_measured_current(st):
        kt = np.array([d.gear_ratio * d.torque_constant for d in robot.drives])
        return np.asarray(st["current_meas"], float)[:, :n] * kt, "measured current 'current_meas' x G Kt"
    if "tau_cmd" not in st:
        raise IdentError(f"{path}: DENSORT_STATUS has neither a measured current nor tau_cmd")
    return np.asarray(st["tau_cmd"], float)[:, :n], "commanded torque tau_cmd"


def read_run(
    log_path, excitation: Excitation, robot=None, torque_delay: Optional[float] = None, allow_gaps: bool = False
) -> Run:
    """The excitation run in an engine log (lcm-logger file). Refuses, naming the
    cause: no status, the wrong robot (joint count, the excitation file's robot
    fingerprint, positions outside this robot's limits), gaps in the cycle count
    (messages the logger dropped), an excitation that never started or is cut
    short. Periods with a stale drive sample (drive_fresh false), a lost RC7M tick
    (drive_lost grew), a fault or motor power off are marked unusable. `torque_delay` [periods]: how long after its
    cycle the logged torque acts on the arm (default: 0.5 for a commanded torque
    in-process, 1.5 on the stream drive, -0.5 for a measured current); the torque
    is shifted by it (linear interpolation) so that it lines up with q."""
    from .logs import read_log

    robot = robot or densort.vp6242()
    path = str(log_path)
    _check_robot(excitation, robot)
    try:
        log = read_log(path)
    except ValueError as e:  # empty, or not an LCM log at all
        raise IdentError(f"{path}: no DENSORT_STATUS messages: {e}") from e
    if log.errors:
        raise IdentError(f"{path}: damaged log: {log.errors[0]}")
    if "DENSORT_STATUS" not in log:
        raise IdentError(f"{path}: no DENSORT_STATUS messages (not an engine log?)")
    return run_from_status(log["DENSORT_STATUS"], excitation, robot, path, torque_delay, allow_gaps)


def _check_robot(excitation: Excitation, robot) -> None:
    fp = excitation.info.get("robot", {}).get("fingerprint")
    if fp and fp != robot_fingerprint(robot):
        raise IdentError(
            f"wrong robot: the excitation was designed for '{excitation.info['robot'].get('name')}' "
            f"(kinematics {fp}), not for '{robot.name}' (kinematics {robot_fingerprint(robot)})"
        )


def status_from_simulation(
    log: dict, robot=None, current_readback: bool = False, current_quantum: float = 0.0, sample_cycles: int = 1
) -> dict:
    """The DENSORT_STATUS fields of an in-process run (Simulation log), as read_log
    returns them: what the engine would have logged, cycle by cycle. With
    `current_readback` it adds 'current_meas' (and 'current_measured' true): the motor current the drive
    reports at each cycle, i.e. the current that flowed over the previous period
    (the SimDrive's, noise included), rounded to `current_quantum` [A] if > 0.

    `sample_cycles` P > 1 logs the run as a b-CAP drive whose controller samples every P
    cycles (an RC8: 8): a fresh row every P-th cycle (q and the current held between them),
    its current the mean over the last P periods, as the emulator's RC8 reports it
    (docs/rc7m.md)."""
    robot = robot or densort.vp6242()
    N, n = log["q"].shape
    P = int(sample_cycles)
    if P < 1:
        raise ValueError("sample_cycles must be >= 1")
    fresh = (np.arange(N) % P == 0) if P > 1 else np.ones(N, bool)
    held = np.maximum.accumulate(np.where(fresh, np.arange(N), 0))  # each row's last fresh row
    st = {
        "cycle": np.arange(N),
        "utime": np.arange(N) * 1000,
        "njoints": np.full(N, n),
        "state": np.full(N, 2),
        "drive": np.full(N, 3 if P > 1 else 1),
        "drive_fresh": fresh,
        "q": log["q"][held],
        "qd": log["qd"],
        "q_ref": log["q_ref"],
        "qd_ref": log["qd_ref"],
        "qdd_ref": log["qdd_ref"],
        "tau_cmd": log["tau_cmd"],
        "current_cmd": log["current_cmd"],
        "saturated": log["saturated"],
    }
    if current_readback:
        kt = np.array([d.gear_ratio * d.torque_constant for d in robot.drives])
        i = np.vstack([np.zeros((1, n)), log["tau_applied"][:-1] / kt])  # row k: the current over period k - 1
        if P > 1:  # the mean over the last P periods
            c = np.vstack([np.zeros((1, n)), np.cumsum(i, axis=0)])
            k = np.arange(N)
            i = (c[k + 1] - c[np.maximum(k + 1 - P, 0)]) / np.minimum(k + 1, P)[:, None]
        if current_quantum > 0:
            i = np.round(i / current_quantum) * current_quantum
        st["current_meas"] = i[held]
        st["current_measured"] = np.ones(N, bool)
    return st


MAX_BRIDGE = 8  # samples: the longest run of samples missing from the log that is bridged [ms at 1 kHz]


def _bridge(q, tau, good, present):
    """Bridge, in place, the short holes of the log: a run of at most MAX_BRIDGE
    samples the logger dropped is filled by a cubic spline (scipy's CubicSpline)
    through the usable samples within 24 samples of it, if there are at least 8
    on each side. q and tau are band-limited far below 1 kHz, so its error is of
    order h^4 |q^(4)|, about 1e-9 rad for an 8 ms hole in a 5 Hz excitation.
    Anything else that is not usable (a stale or lost drive sample, a fault) is
    not bridged: the filter restarts on each side of it."""
    from scipy.interpolate import CubicSpline

    real = good.copy()  # knots: measured samples only, never a filled one
    K = len(good)
    for a, b in _runs_of(~present):
        if b - a > MAX_BRIDGE:
            continue
        left = np.flatnonzero(real[max(0, a - 24) : a]) + max(0, a - 24)
        right = np.flatnonzero(real[b : min(K, b + 24)]) + b
        if len(left) < 8 or len(right) < 8:
            continue
        side = np.r_[left, right]
        t = np.arange(a, b)
        q[a:b] = CubicSpline(side, q[side], axis=0)(t)
        tau[a:b] = CubicSpline(side, tau[side], axis=0)(t)
        good[a:b] = True


MAX_STAMP_OFFSET = 0.75  # slave cycles: a sample taken farther than this from its slot is left out
STAMP_GUARD = 10  # slave cycles (80 ms on an RC8) left out on each side of a controller cycle that was not T long
CATCH_UP_SPEED = 0.9  # of each joint's speed limit: the emulated RC8's catch-up ceiling (BcapServer::catch_up)
MAX_CATCH_UP_CYCLES = 60  # slave cycles left out per cycle lost, at most (an excitation near CATCH_UP_SPEED)
STAMP_OUTLIER_US = 4 * 8000  # [us] a stamp this far off its neighbours' line (the running median) is a glitch
MAX_SLIP_SHARE = 0.25  # more slips than this share of the steps: the stamps are not a clock, the slots alone


def catch_up_cycles(peak_speed_fraction: float) -> float:
    """Slave cycles left out after a slip, per slave cycle of time the controller lost there.
    The arm is then behind the targets the engine sent meanwhile; the emulated RC8 takes
    that lag up beside the client's own step within CATCH_UP_SPEED of each joint's speed
    limit (BcapServer::catch_up): a lag of m steps at v of the limit takes m v / (0.9 - v)
    cycles, 6.5 a cycle lost at the identification excitation's 78 %. 1.3 times that, at
    most MAX_CATCH_UP_CYCLES. A controller that loses no time (a real RC8) never needs it."""
    v = float(np.clip(peak_speed_fraction, 0.0, CATCH_UP_SPEED))
    room = CATCH_UP_SPEED - v
    return float(MAX_CATCH_UP_CYCLES) if room <= 0 else min(MAX_CATCH_UP_CYCLES, 1.3 * v / room)


def _not_steady(steady: np.ndarray, slots: np.ndarray, lo: float, hi: float) -> None:
    """Mark, in place, the samples whose slot lies in [lo, hi] not steady (_on_stamps)."""
    steady[(slots >= lo) & (slots <= hi)] = False


def _on_stamps(stamp_us: np.ndarray, slot: np.ndarray, P: int, q: np.ndarray, tau: np.ndarray, catch_up: float = 0.0):
    """Place b-CAP samples by the controller's time stamps (slvRecvFormat 0x0010).

    The fit's clock is the engine's: sample k belongs to slave cycle `slot[k]` (P engine
    cycles of 1 ms a slave cycle, T = P ms). The controller says when it was taken:
    stamp_us[k] on its own clock.

    Glitches. A stamp more than STAMP_OUTLIER_US off the line of its neighbours (s - n T
    against its running median over 11 samples, mirrored at the ends) is left out, and so
    is a sample whose stamp does not increase on its predecessor: a broken or hostile
    stamp neither drops the rest of the run nor moves it. Two or more in a row are a
    disturbance: STAMP_GUARD slots around them are not steady.

    Segments. Between two samples whose stamps step as their slots do (within T/16),
    nobody slipped: the samples are T apart on the arm's own time. Where the step is off,
    one side lost time: the controller's host held it (its stamps step short; the
    emulated RC8 on a loaded machine), or the engine's (they step long), or a request
    came a tick early or late in the cycle (a 1 ms stamp step is a slip).

    The rate a of the two clocks is fitted within the segments (least squares, one
    offset per segment), never across a slip. It was fitted across the whole run
    before, with one offset: on a host that held the emulator 10 ms every 0.5 s that
    gave a = 0.982, every q̇ 1.8 % and q̈ 3.6 % off, the inertial parameters with them.
    On one host a is 1; on a real link it is the clocks' drift.

    Each segment's offset is its slots' (the median of s/a - n T over it): after a slip
    of either side the arm follows the targets, which the engine sends every slave
    cycle on its own clock, so a sample's phase in the excitation is its slot, not its
    stamp. (The emulated RC8 takes up the time its host held it within its speed limits,
    BcapServer::catch_up; an engine that loses cycles sends its targets late, and the
    arm follows them there.) With one offset for the run, every sample after a slip sat
    that slip's lost time off its phase in the periods' average, and those more than
    MAX_STAMP_OFFSET slots off were dropped. Within a segment, a sample's residual from
    the segment's line (jitter below T/16 on a real link) is where in its slot it was
    taken: q and tau are interpolated from there to the slot by a cubic through that
    segment's samples (scipy's CubicSpline), error of order h^4 |q^(4)| at h = 8 ms.

    Guards. Where two segments meet, the servo's reference jumped (a target overwritten
    or two in one cycle): the arm's motion there has content at the servo's bandwidth
    (measured: +-1.7 N m on joint 2 for 50 ms after a 1 ms slip on the emulated RC8)
    that 8 ms samples cannot resolve, so the STAMP_GUARD slots on each side are not
    steady: left out of the filter and of the average over periods, which takes them
    from the other periods. Where the controller lost m slave cycles of time there
    (against the last segment of at least 4 samples, so a glitch's pair of slips loses
    nothing), `catch_up` m more slots are left out after it (catch_up_cycles()).
    Measured on the emulated RC8 with its host held 6 ms every 1.7 s and 12 ms every
    2.3 s, the worst base parameter: 3.2 -> 0.65 % and 6.5 -> 1.00 % against the one
    rate and offset for the run (docs/identification.md).

    Returns (q, tau, kept, steady): the values at the slots, the samples kept, the
    samples away from a slip; None when fewer than 8 samples carry a usable stamp (the
    slots alone). When more than MAX_SLIP_SHARE of the steps are slips (adjacent ones
    counted once), the stamps are not a clock: (q, tau, None, steady), the samples left
    on their slots and only the steps T/2 or more off guarded (none, if those too are
    more than MAX_SLIP_SHARE of the steps: no time in the stamps at all)."""
    from scipy.interpolate import CubicSpline
    from scipy.ndimage import median_filter

    period_us = P * 1e3
    keep = (stamp_us >= 0) & np.isfinite(q).all(1) & np.isfinite(tau).all(1)
    k = np.flatnonzero(keep)
    if len(k) < 8:
        return None  # no usable stamps: the engine's clock alone
    nn = slot.astype(float)
    d = stamp_us[k].astype(float) - period_us * slot[k]
    glitch = np.abs(d - median_filter(d, size=11, mode="mirror")) > STAMP_OUTLIER_US  # mirror: the ends too
    calm = np.ones(len(q), bool)  # not around two or more glitches in a row (a disturbance)
    for g0, g1 in _runs_of(glitch):
        if g1 - g0 >= 2:
            _not_steady(calm, nn, slot[k[g0]] - STAMP_GUARD, slot[k[g1 - 1]] + STAMP_GUARD)
    k = k[~glitch]
    if len(k) < 8:
        return None
    k = k[np.r_[True, np.diff(stamp_us[k]) > 0]]  # a stamp that does not increase on its predecessor
    if len(k) < 8:
        return None
    s, n = stamp_us[k].astype(float), slot[k].astype(float)
    err = np.diff(s) - period_us * np.diff(n)  # each step's error [us] against its slots'
    cuts = np.flatnonzero(np.abs(err) > period_us / 16)  # the steps that slipped
    segs = list(zip(np.r_[0, cuts + 1], np.r_[cuts + 1, len(s)]))  # between slips: T apart on the arm's time
    events, i = 0, 0
    while i < len(cuts):  # one sample a tick early or late slips twice, by errors that cancel: once
        pair = (
            i + 1 < len(cuts) and cuts[i + 1] == cuts[i] + 1 and abs(err[cuts[i]] + err[cuts[i + 1]]) <= period_us / 16
        )
        events, i = events + 1, i + (2 if pair else 1)
    if events > MAX_SLIP_SHARE * (len(k) - 1):
        # the stamps do not step with the slots: not a clock. The slots place the samples; the
        # gross slips (a step T/2 or more off) are still guarded.
        steady = np.ones(len(q), bool)
        gross = np.flatnonzero(np.abs(err) >= period_us / 2)
        if len(gross) <= MAX_SLIP_SHARE * (len(k) - 1):  # else no time at all in them: ignored
            steady = calm
            for i in gross:
                _not_steady(steady, nn, n[i] - STAMP_GUARD, n[i + 1] + STAMP_GUARD)
        return q, tau, None, steady
    num = den = 0.0
    for a0, b0 in segs:  # the rate: one slope, an offset per segment
        dn, ds = n[a0:b0] - n[a0:b0].mean(), s[a0:b0] - s[a0:b0].mean()
        num, den = num + dn @ ds, den + dn @ dn
    a = num / (den * period_us) if den > 0 else 1.0
    x = np.empty(len(k))
    offset = []  # each segment's offset [us] on the controller's clock
    for a0, b0 in segs:
        D = float(np.median(s[a0:b0] / a - period_us * n[a0:b0]))
        x[a0:b0] = (s[a0:b0] / a - D) / period_us
        offset.append(D)
    ok = np.abs(x - n) <= MAX_STAMP_OFFSET
    q, tau = q.copy(), tau.copy()
    kept = np.zeros(len(q), bool)
    for a0, b0 in segs:
        i = np.flatnonzero(ok[a0:b0]) + a0
        moved = np.abs(x[i] - n[i]) > 1e-6
        if len(i) >= 4 and moved.any():
            q[k[i]] = CubicSpline(x[i], q[k[i]], axis=0)(n[i])
            tau[k[i]] = CubicSpline(x[i], tau[k[i]], axis=0)(n[i])
        elif moved.any():
            i = i[~moved]  # too few to interpolate: those on their slot only
        kept[k[i]] = True
    steady = calm
    # the offset of the last segment of at least 4 samples (the first such, to start: not a glitch)
    ref = next((offset[j] for j, (a0, b0) in enumerate(segs) if b0 - a0 >= 4), offset[0])
    for j, (a0, _) in enumerate(segs[1:], start=1):  # a slip between samples a0 - 1 and a0
        lost_us = (
            ref - offset[j]
        )  # the controller's clock fell behind the slots by this much (its stamps stepped short)
        after = STAMP_GUARD + (int(np.ceil(catch_up * lost_us / period_us)) if lost_us > 0 else 0)
        _not_steady(steady, nn, n[a0 - 1] - STAMP_GUARD, n[a0] + after)
        if segs[j][1] - segs[j][0] >= 4:
            ref = offset[j]
    return q, tau, kept, steady


def _excitation_start(q_ref: np.ndarray, ref: np.ndarray, tol: float, L: int) -> Optional[int]:
    """The sample c0 whose next references q_ref[c0 + 1 ..] are the excitation's e(dt), e(2 dt), ...
    (found by any of the first L references, so a sample the logger dropped there does not lose
    the start); None if there is none."""
    K = len(q_ref)
    tried = set()
    for j in range(L):
        for r in np.flatnonzero(np.abs(q_ref - ref[j]).max(1) < tol):
            c = int(r) - 1 - j
            if c < 0 or c + L >= K or c in tried:
                continue
            tried.add(c)
            w = q_ref[c + 1 : c + L + 1]
            have = np.isfinite(w).all(1)
            if have.sum() >= L // 2 and np.abs(w[have] - ref[have]).max() < 1e-9:
                return c
        if len(tried) > 1000:
            break
    return None


def run_from_status(
    st: dict,
    excitation: Excitation,
    robot=None,
    path: str = "(status)",
    torque_delay: Optional[float] = None,
    allow_gaps: bool = False,
) -> Run:
    """read_run on a DENSORT_STATUS dict (read_log's, or status_from_simulation's).

    A log with gaps (status messages the logger dropped) is refused, naming the
    first gap, unless `allow_gaps`: then the missing samples are placed on the
    drive's clock, holes of at most MAX_BRIDGE samples are bridged and the samples
    near longer ones dropped (docs/identification.md, "The samples' clock, and holes")."""
    robot = robot or densort.vp6242()
    _check_robot(excitation, robot)
    n = robot.dof
    nj = int(st["njoints"][0]) if "njoints" in st else 6
    if nj != n:
        raise IdentError(f"{path}: wrong robot: the log has {nj} joints, the model '{robot.name}' {n}")
    if not _has_measured_current(st) and "controller" in st and (np.asarray(st["controller"]) == 5).any():
        # first: no gap-free log would help
        raise IdentError(
            f"{path}: a position-mode run (controller 5, b-CAP slave mode) without a measured current: "
            "the engine commands no torque there, so the fit needs the drive's current readback "
            "(status current_measured true, with current_meas)"
        )
    cyc = np.asarray(st["cycle"], np.int64)
    if len(cyc) < 2:
        raise IdentError(f"{path}: {len(cyc)} status message(s): not a run")
    if np.any(np.diff(cyc) <= 0):
        k = int(np.flatnonzero(np.diff(cyc) <= 0)[0])
        raise IdentError(
            f"{path}: the status cycles do not increase (cycle {cyc[min(k + 1, len(cyc) - 1)]} after "
            f"{cyc[k]}): two engines on one channel, or not one run"
        )
    q_rows = np.asarray(st["q"], float)[:, :n]
    lo, hi = robot.q_min - 2 * DEG, robot.q_max + 2 * DEG
    out = np.flatnonzero(((q_rows < lo) | (q_rows > hi)).any(1))
    if len(out):
        k = out[0]
        j = int(np.flatnonzero((q_rows[k] < lo) | (q_rows[k] > hi))[0])
        raise IdentError(
            f"{path}: wrong robot: joint {j + 1} is at {np.degrees(q_rows[k, j]):.1f} deg at cycle "
            f"{cyc[k]}, outside the limits of '{robot.name}' [{np.degrees(robot.q_min[j]):.0f}, "
            f"{np.degrees(robot.q_max[j]):.0f}] deg"
        )
    gaps = np.flatnonzero(np.diff(cyc) != 1)
    if len(gaps) and not allow_gaps:
        missing = int(np.sum(np.diff(cyc)[gaps] - 1))
        g = gaps[0]
        raise IdentError(
            f"{path}: the log has gaps: {missing} status messages missing in {len(gaps)} gap(s), the "
            f"first after cycle {cyc[g]} (t = {cyc[g] * 1e-3:.3f} s), {cyc[g + 1] - cyc[g] - 1} cycles "
            "long; the logger dropped them (record inside tools/netns-run, at real-time priority, or "
            "fit with allow_gaps=True / --allow-gaps: short holes bridged, samples near long ones dropped)"
        )
    tau_rows, source = _torque(st, robot, path)
    rows = len(cyc)
    drive = np.asarray(st.get("drive", np.ones(rows)), int)
    fresh = np.asarray(st.get("drive_fresh", np.ones(rows, bool)), bool)
    state = np.asarray(st["state"], int)
    stream = int(drive[0]) == 2
    bcap = int(drive[0]) == 3
    P = 1  # engine cycles per drive sample
    # The samples and their clock. Cycle k's row is sample k, except on the stream drive, where
    # the RC7M is the clock (docs/rc7m.md): a cycle without a fresh state is not a period of the
    # robot's time (the engine held its command and its reference), so the samples are the fresh
    # rows, counted by the drive's own counter of states received (drive_received), which counts
    # on while the logger drops messages. Rows the logger dropped are missing samples (NaN), not
    # a refusal: process() bridges short ones and drops the periods' samples near long ones.
    if stream:
        sel = fresh
        if "drive_received" in st:
            clock = np.asarray(st["drive_received"], np.int64)
        elif np.all(np.diff(cyc) == 1):
            clock = np.cumsum(fresh)
        else:
            raise IdentError(
                f"{path}: a stream-drive log with gaps and no drive_received counter: its samples "
                "cannot be placed on the RC7M's clock"
            )
    elif bcap:
        # b-CAP slave mode: the engine's timer is the clock and the controller samples once per
        # slave cycle (1 ms RC7M, 8 ms RC8): the fresh rows, each placed in the slave cycle of its
        # request by the engine's cycle (which counts on while the logger drops messages). A reply
        # comes back at least one cycle after its request and less than a slave cycle later (else
        # it is a miss), so slot = floor((cycle - r) / P), r the residue of the replies on time.
        fr = np.flatnonzero(fresh)
        if len(fr) < 3:
            raise IdentError(f"{path}: no fresh drive sample in the log")
        d = np.diff(cyc[fr])
        P = int(np.bincount(d[d > 0]).argmax())
        r = int(np.bincount(cyc[fr] % P, minlength=P).argmax())
        slot = (cyc[fr] - r) // P
        _, first = np.unique(slot, return_index=True)  # a second reply in one slave cycle: the first kept
        sel = np.zeros(rows, bool)
        sel[fr[first]] = True
        clock = np.zeros(rows, np.int64)
        clock[fr[first]] = slot[first]
    else:
        sel = np.ones(rows, bool)
        clock = cyc
    idx = np.flatnonzero(sel)
    if len(idx) < 2:
        raise IdentError(f"{path}: no fresh drive sample in the log")
    ck = clock[idx]
    if np.any(np.diff(ck) <= 0):
        raise IdentError(f"{path}: the drive's sample counter does not increase (not one run)")
    q_sel, tau_sel = q_rows[idx], tau_rows[idx]
    stamps = np.asarray(st["drive_stamp_us"], np.int64)[idx] if bcap and "drive_stamp_us" in st else None
    placed_by = None
    if stamps is not None:
        # the catch-up after a slip the controller lost time in, at the excitation's peak speed
        _, qd_e, _ = excitation.trajectory().evaluate(np.arange(0.0, excitation.period, 1e-3 * P))
        peak = float((np.abs(qd_e) / np.asarray(robot.qd_max)).max())
        placed_by = _on_stamps(stamps, ck, P, q_sel, tau_sel, catch_up_cycles(peak))
    if placed_by is not None and placed_by[2] is None:  # stamps that are not a clock: gross slips guarded
        steady, stamped = placed_by[3], 0
    elif placed_by is not None:
        # the controller's own time stamp of each reply: its samples placed where they were taken
        q_sel, tau_sel, placed, steady = placed_by
        idx, ck = idx[placed], ck[placed]
        q_sel, tau_sel, steady = q_sel[placed], tau_sel[placed], steady[placed]
        stamped = len(idx)
    else:
        steady = np.ones(len(idx), bool)
        stamped = 0
    K = int(ck[-1] - ck[0] + 1)
    at = ck - ck[0]
    present = np.zeros(K, bool)
    present[at] = True
    nanq = np.full((K, n), np.nan)
    q, q_ref, tau = nanq.copy(), nanq.copy(), nanq.copy()
    q[at], tau[at] = q_sel, tau_sel
    q_ref[at] = np.asarray(st["q_ref"], float)[idx, :n]
    good = np.zeros(K, bool)
    ok_row = fresh & (state <= 2) & np.isfinite(q_rows).all(1) & np.isfinite(tau_rows).all(1)
    if "drive_lost" in st:  # RC7M ticks the engine never saw: the command acted longer than its period
        lost = np.asarray(st["drive_lost"], np.int64)[idx]
        ok_row_sel = ok_row[idx] & np.r_[True, np.diff(lost) == 0]
    else:
        ok_row_sel = ok_row[idx]
    good[at] = ok_row_sel & steady
    _bridge(q, tau, good, present)  # short holes the logger left (in place)
    if torque_delay is None:
        # the torque acting at the sample instant t_k: a command computed in cycle k is held over
        # [t_k, t_k+1] in-process (sim, b-CAP: a delay of half a period) and over [t_k+1, t_k+2] on the
        # stream drive (applied at the RC7M's next tick, docs/rc7m.md): 1.5 periods. A measured current
        # reported with sample k flowed over the previous sample period (in-process and the stream: the
        # last 1 ms; b-CAP on an RC8: the mean over the last 8 ms slave cycle, docs/rc7m.md): -0.5.
        torque_delay = -0.5 if source.startswith("measured") else (1.5 if stream else 0.5)
    if torque_delay:
        k = np.arange(K, dtype=float)
        tau = np.stack([np.interp(k - torque_delay, k, tau[:, j]) for j in range(n)], axis=1)
        good &= np.isfinite(tau).all(1)  # a missing sample spoils the shifted torque beside it
    # the excitation's start: the sample c0 whose next references are e(dt), e(2 dt), ... (found by any
    # of the first 50 references, so a sample the logger dropped there does not lose the start)
    e = excitation.trajectory()
    M = int(round(excitation.period * 1000))
    dt = 1e-3
    L = 50
    ref, _, _ = e.evaluate(np.arange(1, L + 1) * dt)
    scale = max(1e-9, float(np.abs(ref - e.start).max()))
    tol = 1e-9 * max(1.0, scale) + 1e-12
    if bcap:  # the start is found on the engine's cycles (every row), the samples are every P-th cycle
        if M % P:
            raise IdentError(
                f"{path}: the excitation's period ({M} ms) is not a whole number of the "
                f"controller's {P} ms slave cycles: its samples would not line up over the periods"
            )
        K_c = int(cyc[-1] - cyc[0] + 1)
        q_ref_c = np.full((K_c, n), np.nan)
        q_ref_c[cyc - cyc[0]] = np.asarray(st["q_ref"], float)[:, :n]
        c0 = _excitation_start(q_ref_c, ref, tol, L)
        if c0 is None:
            raise IdentError(
                f"{path}: this excitation never started in the log (its reference is not in q_ref): "
                "the wrong excitation file, or the engine refused it (status.last_refusal 9: the "
                "reference was not at rest at its start)"
            )
        # sample s (slot ck[0] + s) is the slave cycle starting at engine cycle (ck[0] + s) P + r; its
        # phase in slave cycles counts from the first slot at or after the excitation's start
        start_c = int(cyc[0]) + c0
        first_slot = -(-(start_c - r) // P)
        phase = np.arange(K) + int(ck[0]) - first_slot
        run = _run_on_phase(q, tau, good, present, phase, e.periods, M // P, dt * P, source, path)
        run.stamped, run.unsteady = stamped, int((~steady).sum())
        return run
    c0 = _excitation_start(q_ref, ref, tol, L)
    if c0 is None:
        raise IdentError(
            f"{path}: this excitation never started in the log (its reference is not in q_ref): "
            "the wrong excitation file, or the engine refused it (status.last_refusal 9: the "
            "reference was not at rest at its start)"
        )
    return _run_on_phase(q, tau, good, present, np.arange(K) - c0, e.periods, M, dt, source, path)


def _run_on_phase(q, tau, good, present, phase, periods: int, M: int, dt: float, source: str, path: str) -> Run:
    """The Run of samples whose phase (sample index counted from the excitation's
    start; M samples of dt a period) is known: samples outside the excitation get
    phase -1, and a period is usable only if all its samples are."""
    total = periods * M
    if phase[-1] < total - 1:
        raise IdentError(
            f"{path}: the excitation is cut short: the log ends {(phase[-1] + 1) * dt:.2f} s into it, "
            f"of {total * dt:.2f} s ({periods} periods)"
        )
    inside = (phase >= 0) & (phase < total)
    phase = np.where(inside, phase, -1)
    period_ok = np.array([bool(good[inside & (phase // M == p)].all()) for p in range(periods)])
    return Run(
        q=q,
        tau=tau,
        phase=phase,
        good=good,
        period_ok=period_ok,
        samples_per_period=M,
        dt=dt,
        torque_source=source,
        source=path,
        missing=int(len(present) - present.sum()),
        present=present,
    )


@dataclasses.dataclass
class Data:
    """One averaged period, decimated: q, qd, qdd, tau (S, n), each sample the mean
    over the periods that hold it usable (count); t: its time in the period [s];
    tau_std: per joint, the torque's spread over periods [N m] (one sample, one
    period); periods: those that gave at least one sample."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    coulomb: np.ndarray  # the Coulomb column s(qd) filtered like tau (S, n), see process()
    tau_std: np.ndarray
    periods: List[int]
    cutoff_hz: float
    decimate: int
    torque_source: str
    t: np.ndarray = None  # (S,) [s]
    count: np.ndarray = None  # (S,) periods averaged
    dt: float = 1e-3  # [s] the run's sample period (before decimation): 8 ms on an RC8


def _runs_of(mask: np.ndarray):
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(idx[::2], idx[1::2]))


def _derivative(x: np.ndarray, h: float, order: int) -> np.ndarray:
    """d^order x / dt^order along axis 0, samples h apart: the derivative of the polynomial of
    degree w - 1 through each w samples (scipy.signal.savgol_filter, window w, order w - 1: the
    w-point central differences, error O(h^(w-1))); w = 5 at 1 kHz, w = 9 on samples slower than
    2 ms (an RC8's 8 ms).

    np.gradient's three-point differences, applied twice, attenuate sin(w h)/(w h) per pass:
    0.3 % at 20 Hz on 1 ms samples, but 30 % on 8 ms ones, which put the parameters 2.5 % off
    on noise-free data; the five-point ones gave 0.8 %. Those still lose about
    (omega h)^4 / 30 of qd and (omega h)^4 / 90 of qdd: at 8 ms, 3.4 % and 1.1 % at the 20 Hz
    cut-off, 0.2 % and 0.07 % at 10 Hz. The nine-point ones, on the emulated RC8's logs
    (docs/identification.md): the worst base parameter 1.08 -> 0.88 % and 1.06 -> 0.87 % on
    the two worst of four, 0.67 -> 0.62 % in-process; noise-free and without a quantum,
    0.73 / 0.63 -> 0.54 / 0.41 % over the emulator and 0.31 -> 0.26 % in-process. q and tau
    are low-passed at CUTOFF_HZ first; the Coulomb column's velocity (COULOMB_CUTOFF_HZ, 50 Hz
    at 8 ms) goes through them too, where they keep more of it (at 30 Hz 0.98 of the
    derivative against 0.87) and pass more of its noise; the measurements above include it."""
    from scipy.signal import savgol_filter

    w = 5 if h <= 2e-3 else 9
    return savgol_filter(x, w, w - 1, deriv=order, delta=h, axis=0, mode="interp")


COULOMB_SUBSAMPLES = 8  # points per sample period at which the Coulomb law is averaged (process())


def _window_times(K: int, sub: int) -> np.ndarray:
    """(K * sub,) the points, in samples, at which a window mean over [t_k - T, t_k + T] is
    taken for each of K consecutive samples: sub points 2 ((m + 1/2) / sub - 1/2) samples
    around each, clipped to the run's ends (_window_mean_tanh, _window_mean_regressor)."""
    off = 2.0 * ((np.arange(sub) + 0.5) / sub - 0.5)
    return np.clip(np.arange(K, dtype=float)[:, None] + off[None, :], 0.0, K - 1.0).ravel()


def _window_mean_tanh(qd: np.ndarray, sub: int = 2 * COULOMB_SUBSAMPLES) -> np.ndarray:
    """The mean of s(qd) = tanh(qd / COULOMB_SMOOTHING) over the two sample periods
    centred on each sample, [t_k - T, t_k + T]: the torque the fit holds at sample k
    is that mean. A torque sample is a mean over one period (a current readback
    averaged over the RC8's 8 ms slave cycle over [t_k - T, t_k]; a command held over
    [t_k, t_k + T]), and torque_delay's linear interpolation by half a sample averages
    two of them. The friction switches within that window at a reversal. qd (K, n),
    sampled every period, is interpolated (scipy's CubicSpline) at `sub` points
    2 ((m + 1/2) / sub - 1/2) periods around each sample, s taken there and averaged.
    At 8 ms, where qd changes by about qdd 8 ms = 0.026 rad/s (qdd = 3.3 rad/s^2)
    across a reversal, s(qd) at the centre was 0.04-0.07 N m off the measured torque
    on joints 1-3 (fc = 2 N m) over 0.02 < |qd| < 0.1 rad/s, and biased the inertial
    parameters (docs/identification.md). process() uses it on samples slower than
    2 ms only: at 1 kHz it is s(qd) within 1e-3."""
    from scipy.interpolate import CubicSpline

    K = len(qd)
    if K < 4 or sub <= 1:
        return np.tanh(qd / COULOMB_SMOOTHING)
    v = CubicSpline(np.arange(K, dtype=float), qd, axis=0)(_window_times(K, sub)).reshape(K, sub, -1)
    return np.tanh(v / COULOMB_SMOOTHING).mean(axis=1)


def process(
    run: Run,
    cutoff_hz: float = CUTOFF_HZ,
    decimate: Optional[int] = None,
    skip_periods: int = 1,
    order: int = FILTER_ORDER,
) -> Data:
    """Zero-phase filtering (Butterworth, `order`, cut-off `cutoff_hz`, forward
    and backward: scipy.signal.filtfilt) of q and tau alike (parallel filtering:
    the same filter on both sides of tau = Y pi), qd and qdd by central
    differences of the filtered q, decimation by `decimate`, and the mean over
    the usable periods after the first `skip_periods` (the start transient).

    The Coulomb column is the one regressor column that is not smooth: s(qd) =
    tanh(qd / 0.02 rad/s) switches within milliseconds at a velocity reversal,
    and filter(s(qd)) is far from s(filter(qd)). It is therefore computed from a
    wide-band velocity (central difference of q low-passed at COULOMB_CUTOFF_HZ)
    and then filtered like tau (Gautier 1997's parallel filtering, for that
    column); without it the identified parameters were 3-4 % off on noise-free data."""
    from scipy.signal import butter, filtfilt

    M = run.samples_per_period
    if decimate is None:  # to about 100 Hz: x10 at 1 kHz, x1 on an RC8's 8 ms samples (125 Hz)
        decimate = max(1, int(round(0.01 / run.dt)))
        while M % decimate:
            decimate -= 1
    if M % decimate:
        raise IdentError(f"decimate {decimate} must divide the period's {M} samples")
    fs = 1.0 / run.dt
    if cutoff_hz >= 0.5 * fs:
        raise IdentError(f"cut-off {cutoff_hz:g} Hz at or above the Nyquist frequency of {fs:g} Hz samples")
    bb, aa = butter(order, cutoff_hz, fs=fs)
    # the wide-band velocity of the Coulomb column: 200 Hz at 1 kHz, 0.8 x Nyquist (50 Hz) at 125 Hz
    bw, aw = butter(order, min(COULOMB_CUTOFF_HZ, 0.4 * fs), fs=fs)
    edge = int(3 * (1.0 / cutoff_hz) / run.dt) + 3 * order  # the filter's start-up, kept away from
    n = run.q.shape[1]
    fq = np.full_like(run.q, np.nan)
    fd = np.full_like(run.q, np.nan)
    fdd = np.full_like(run.q, np.nan)
    ft = np.full_like(run.tau, np.nan)
    fc = np.full_like(run.tau, np.nan)
    for a, b in _runs_of(run.good):
        if b - a < 2 * edge + 10:
            continue
        qf = filtfilt(bb, aa, run.q[a:b], axis=0)
        tf = filtfilt(bb, aa, run.tau[a:b], axis=0)
        qd = _derivative(qf, run.dt, 1)
        qdd = _derivative(qf, run.dt, 2)
        qd_wide = _derivative(filtfilt(bw, aw, run.q[a:b], axis=0), run.dt, 1)
        s_qd = _window_mean_tanh(qd_wide) if run.dt > 2e-3 else np.tanh(qd_wide / COULOMB_SMOOTHING)
        cf = filtfilt(bb, aa, s_qd, axis=0)
        s = slice(a + edge, b - edge)
        fq[s], fd[s], fdd[s], ft[s] = qf[edge:-edge], qd[edge:-edge], qdd[edge:-edge], tf[edge:-edge]
        fc[s] = cf[edge:-edge]
    P = len(run.period_ok)
    S = M // decimate
    cols = []  # per period p >= skip_periods: (S,) sample rows, one per decimated phase
    use = []
    ok = np.isfinite(fq).all(1) & np.isfinite(fd).all(1) & np.isfinite(fdd).all(1) & np.isfinite(ft).all(1)
    for p in range(skip_periods, P):
        i0 = np.flatnonzero(run.phase == p * M)  # the phase counts up by one per sample
        if len(i0) == 0 or i0[0] + M > len(ok):
            continue
        r = i0[0] + np.arange(0, M, decimate)
        if ok[r].any():
            use.append(p)
            cols.append(np.where(ok[r], r, -1))
    count = np.sum([c >= 0 for c in cols], axis=0) if cols else np.zeros(S, int)
    keep = count >= 1
    if not keep.any():
        bad = [p for p in range(P) if not run.period_ok[p]]
        raise IdentError(
            f"{run.source}: no usable period: {P} periods, {skip_periods} skipped as the start "
            f"transient, {len(bad)} with a stale drive sample, a fault or motors off "
            f"(periods {bad[:10]}), {run.missing} samples missing from the log, "
            f"{run.unsteady} left out beside clock slips of a b-CAP controller, and no sample of "
            "the period usable in any of them; record more periods"
        )

    def mean(X):  # (S_kept, n): the mean over the periods that hold each sample
        V = np.stack([np.where((c >= 0)[:, None], X[np.maximum(c, 0)], np.nan) for c in cols])[:, keep]
        return np.nanmean(V, axis=0), V

    (Qm, _), (QDm, _), (QDDm, _), (COm, _) = mean(fq), mean(fd), mean(fdd), mean(fc)
    TAUm, TAU = mean(ft)
    two = count[keep] >= 2
    tau_std = np.nanstd(TAU[:, two], axis=0, ddof=1).mean(0) if two.sum() >= 10 else np.full(n, np.nan)
    t = np.arange(S)[keep] * decimate * run.dt
    return Data(
        q=Qm,
        qd=QDm,
        qdd=QDDm,
        tau=TAUm,
        coulomb=COm,
        tau_std=tau_std,
        periods=use,
        cutoff_hz=cutoff_hz,
        decimate=decimate,
        torque_source=run.torque_source,
        t=t,
        count=count[keep],
        dt=run.dt,
    )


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
    _, s, Vt = np.linalg.svd(W / norm, full_matrices=False)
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

    robot = robot or densort.vp6242()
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
    robot = robot or densort.vp6242()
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


# ---------------------------------------------------------------- output
def _rpy(R: np.ndarray):
    """URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: yaw = 0
        roll = math.atan2(-R[1, 2], R[1, 1])
        yaw = 0.0
    return roll, pitch, yaw


def _f(x) -> str:
    return repr(float(x))


def urdf_text(robot, name: Optional[str] = None, comment: str = "") -> str:
    """A URDF of `robot` in densort's own frames: joint i turns about the z axis
    of link i's frame, its origin ^{i-1}T_i; each link's inertial at its COM
    with axes parallel to the link frame; base_link -> link1..n -> flange."""
    origins, flange = _core.robot_frames(robot)
    g = robot.gravity_vector
    if np.linalg.norm(g[:2]) > 1e-12 or g[2] >= 0:
        raise IdentError("urdf: URDF has no gravity field; densort assumes gravity along -z of the base")
    names = robot.joint_names
    lines = ['<?xml version="1.0"?>']
    if comment:
        lines.append("<!--\n" + comment.replace("--", "- -") + "\n-->")
    lines.append(f'<robot name="{name or robot.name}">')
    lines.append('  <link name="base_link"/>')
    parent = "base_link"
    for i, (T, L, d) in enumerate(zip(origins, robot.links, robot.drives)):
        r, p, y = _rpy(T[:3, :3])
        child = f"link{i + 1}"
        lines.append(f'  <joint name="{names[i]}" type="revolute">')
        lines.append(f'    <parent link="{parent}"/><child link="{child}"/>')
        lines.append(
            f'    <origin xyz="{_f(T[0, 3])} {_f(T[1, 3])} {_f(T[2, 3])}" rpy="{_f(r)} {_f(p)} {_f(y)}"/>'
            '<axis xyz="0 0 1"/>'
        )
        lines.append(
            f'    <limit lower="{_f(d.q_min)}" upper="{_f(d.q_max)}" effort="{_f(d.torque_max)}" '
            f'velocity="{_f(d.qd_max)}"/>'
        )
        lines.append("  </joint>")
        I, c = L.inertia, L.com
        lines.append(f'  <link name="{child}">')
        lines.append(
            f'    <inertial><origin xyz="{_f(c[0])} {_f(c[1])} {_f(c[2])}" rpy="0 0 0"/><mass value="{_f(L.mass)}"/>'
        )
        lines.append(
            f'      <inertia ixx="{_f(I[0, 0])}" iyy="{_f(I[1, 1])}" izz="{_f(I[2, 2])}" '
            f'ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" iyz="{_f(I[1, 2])}"/></inertial>'
        )
        lines.append("  </link>")
        parent = child
    r, p, y = _rpy(flange[:3, :3])
    lines.append('  <joint name="flange_joint" type="fixed">')
    lines.append(
        f'    <parent link="{parent}"/><child link="flange"/>'
        f'<origin xyz="{_f(flange[0, 3])} {_f(flange[1, 3])} {_f(flange[2, 3])}" rpy="{_f(r)} {_f(p)} {_f(y)}"/>'
    )
    lines.append("  </joint>")
    lines.append('  <link name="flange"/>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def drive_text(robot, comment: str = "") -> str:
    """A drive file (the format of data/vp6242_drive.yaml) for the model's drives."""
    out = ["# " + line for line in comment.splitlines()] + ["joints:"]
    for d in robot.drives:
        out.append(
            f"  - {{name: {d.name}, gear_ratio: {_f(d.gear_ratio)}, torque_constant: {_f(d.torque_constant)}, "
            f"encoder_counts_per_deg: {_f(d.encoder_counts_per_deg)},"
        )
        out.append(
            f"     rotor_inertia: {_f(d.rotor_inertia)}, viscous_friction: {_f(d.viscous_friction)}, "
            f"coulomb_friction: {_f(d.coulomb_friction)}, coulomb_smoothing: {_f(d.coulomb_smoothing)},"
        )
        out.append(
            f"     position_limits_deg: [{_f(np.degrees(d.q_min))}, {_f(np.degrees(d.q_max))}], "
            f"velocity_limit_deg_s: {_f(np.degrees(d.qd_max))}, current_limit: {_f(d.current_max)}}}"
        )
    return "\n".join(out) + "\n"


def write_model(
    fit_or_robot, out_dir, scenario: str = "thesis", gains=None, name: str = "identified"
) -> Dict[str, Path]:
    """Write NAME.urdf, NAME_drive.yaml, a scenario (the source scenario's plant, the
    identified model as the controller's model, friction on) and an engine config,
    plus params.json (the fit's base parameters) when given a Fit."""
    import yaml

    from .experiments import scenario_path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = fit_or_robot.robot if isinstance(fit_or_robot, Fit) else fit_or_robot
    note = (
        "densort identified model (docs/identification.md): written by densort.ident.write_model.\n"
        "Frames are densort's: joint i turns about z of link i's frame."
    )
    paths = {
        "urdf": out / f"{name}.urdf",
        "drive": out / f"{name}_drive.yaml",
        "scenario": out / f"{name}_scenario.yaml",
        "engine": out / f"{name}_engine.yaml",
    }
    paths["urdf"].write_text(urdf_text(robot, comment=note))
    paths["drive"].write_text(drive_text(robot, comment=note + f"\nCoulomb: fc tanh(qd / {COULOMB_SMOOTHING})"))
    src = scenario_path(scenario)
    doc = yaml.safe_load(src.read_text())

    def resolve(rel):
        for base in (src.parent, src.parent.parent):
            if (base / rel).exists():
                return str((base / rel).resolve())
        return rel

    plant = dict(doc["plant"])
    for k in ("robot", "drive"):
        if k in plant:
            plant[k] = resolve(plant[k])
    sc = {
        "name": f"{doc.get('name', 'scenario')}-{name}",
        "description": f"Plant of scenario '{doc.get('name')}'; controller model identified ({name}.urdf).",
        "plant": plant,
        "model": {
            "robot": paths["urdf"].name,
            "drive": paths["drive"].name,
            "friction": True,
            "coulomb_smoothing": COULOMB_SMOOTHING,
        },
    }
    for k in ("estimator", "dt"):
        if k in doc:
            sc[k] = doc[k]
    paths["scenario"].write_text(yaml.safe_dump(sc, sort_keys=False))
    eng = {
        "scenario": paths["scenario"].name,
        "gains": str(Path(gains).resolve()) if gains else str(densort.data_path("gains/thesis.yaml")),
        "controller": "ctpid",
        "start_q_deg": [0, 0, 90, 0, 0, 0],
    }
    paths["engine"].write_text(yaml.safe_dump(eng, sort_keys=False))
    if isinstance(fit_or_robot, Fit):
        paths["params"] = out / "params.json"
        paths["params"].write_text(json.dumps(fit_or_robot.summary(), indent=1))
    return paths


def true_base_parameters(
    scenario: str = "thesis", base: Optional[BaseParameters] = None, coulomb_smoothing: float = COULOMB_SMOOTHING
) -> np.ndarray:
    """The plant's standard parameters (payload merged) through the same base map."""
    from .experiments import scenario_path

    sc = _core.load_scenario(str(scenario_path(scenario)))
    base = base or base_parameters(sc.plant, coulomb_smoothing=coulomb_smoothing)
    return base.of(standard_parameters(sc.plant, sc.payload))


def parameter_errors(beta_hat: np.ndarray, beta_true: np.ndarray, W: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each base parameter's error relative to max(|beta_k|, floor_k); floor_k is the
    value whose torque would be 1 % of the measured torque (0.01 ||y|| / ||W_k||), so
    a parameter too small to matter is held to 1 % of that, not of ~0."""
    floor = 0.01 * np.linalg.norm(y) / np.linalg.norm(W, axis=0)
    return np.abs(beta_hat - beta_true) / np.maximum(np.abs(beta_true), floor)


def compare_control(identified_scenario, scenario: str = "thesis_noise", moves=(2.0, 10.0)) -> dict:
    """Peak tracking error per joint of CT + PID (the dissertation's gains and moves,
    experiments.simulate) with the a-priori model and with the identified one."""
    from . import experiments

    out = {}
    for move in moves:
        a = experiments.simulate(scenario, "ctpid", move)
        b = experiments.simulate(str(identified_scenario), "ctpid", move)
        out[move] = {
            "a_priori": np.array([r["peak_deg"] for r in experiments.metrics(a)]),
            "identified": np.array([r["peak_deg"] for r in experiments.metrics(b)]),
            "logs": (a, b),
        }
    return out


def plot_control(result: dict, path) -> Path:
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    fig = Figure(figsize=(5 * len(result), 3.2))
    ax = fig.subplots(1, len(result))
    ax = np.atleast_1d(ax)
    for a, (move, r) in zip(ax, result.items()):
        j = np.arange(1, len(r["a_priori"]) + 1)
        a.bar(j - 0.2, r["a_priori"], 0.4, label="a-priori model")
        a.bar(j + 0.2, r["identified"], 0.4, label="identified model")
        a.set_yscale("log")
        a.set_xlabel("joint")
        a.set_ylabel("peak |e| [deg]")
        a.set_title(f"CT + PID, {move:g} s moves (ratio >= {np.min(r['a_priori'] / r['identified']):.0f})", fontsize=9)
        a.grid(alpha=0.3, which="both")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return Path(path)


def _cli_control(args) -> int:
    res = compare_control(args.identified_scenario, args.scenario)
    lines = ["| move | joint | a-priori peak [deg] | identified peak [deg] | ratio |", "|---|---|---|---|---|"]
    for move, r in res.items():
        for j, (a, b) in enumerate(zip(r["a_priori"], r["identified"])):
            lines.append(f"| {move:g} s | {j + 1} | {a:.3f} | {b:.4f} | {a / b:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "control.md").write_text(text)
        print(f"wrote {out / 'control.md'}, {plot_control(res, out / 'control.png')}")
    return 0


def significant_parameters(beta_true: np.ndarray, Wj: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The base parameters that carry >= 1 % of some joint's torque: |beta_k| ||W_jk|| >=
    0.01 ||tau_j|| for some joint j (Wj: the base regressor (S, n, r), tau (S, n))."""
    share = np.abs(beta_true)[None, :] * np.linalg.norm(Wj, axis=0) / np.linalg.norm(tau, axis=0)[:, None]
    return (share >= 0.01).any(axis=0)


# ---------------------------------------------------------------- figures
def plot_validation(result: dict, path, title: str = "held-out torque") -> Path:
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    data, pred = result["data"], result["pred"]
    n = pred.shape[1]
    t = data.t
    fig = Figure(figsize=(10, 1.7 * n))
    ax = fig.subplots(n, 1, sharex=True)
    for j in range(n):
        ax[j].plot(t, data.tau[:, j], "k", lw=1.2, label="measured")
        ax[j].plot(t, pred[:, j], "C1--", lw=1, label="identified model")
        ax[j].plot(t, data.tau[:, j] - pred[:, j], "C3", lw=0.8, label="error")
        ax[j].set_ylabel(f"τ{j + 1} [N m]")
        ax[j].text(
            0.99,
            0.9,
            f"R {result['R'][j]:.5f}, RMS {result['rms'][j]:.3f} N m "
            f"({100 * result['rms_over_peak'][j]:.2f} % of peak)",
            transform=ax[j].transAxes,
            ha="right",
            va="top",
            fontsize=7,
        )
        ax[j].grid(alpha=0.3)
    ax[0].legend(loc="upper left", fontsize=7, ncol=3)
    ax[-1].set_xlabel("t in the averaged period [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return Path(path)


def plot_excitation(exc: Excitation, robot, path) -> Path:
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    t = np.arange(0, exc.period, 1e-3)
    q, qd, qdd = exc.trajectory().evaluate(t)
    n = q.shape[1]
    fig = Figure(figsize=(10, 1.6 * n))
    ax = fig.subplots(n, 2, sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, np.degrees(q[:, j]), "C0")
        for lim in (robot.q_min[j], robot.q_max[j]):
            ax[j, 0].axhline(np.degrees(lim), color="k", lw=0.6, ls=":")
        ax[j, 0].set_ylabel(f"q{j + 1} [deg]")
        ax[j, 1].plot(t, qd[:, j] / robot.qd_max[j], "C2")
        ax[j, 1].set_ylim(-1.05, 1.05)
        ax[j, 1].set_ylabel(f"qd{j + 1}/max")
        for a in ax[j]:
            a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(
        f"excitation: {exc.frequency_hz} Hz fundamental, {exc.a.shape[1]} harmonics, "
        f"cond {exc.info.get('design', {}).get('condition', float('nan')):.1f}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return Path(path)


# ---------------------------------------------------------------- command line
def _robot_from_args(args):
    if args.robot:
        return densort.load_robot(args.robot, args.drive)
    return densort.vp6242()


def _prior_from_args(args, robot):
    if getattr(args, "prior_scenario", None):
        from .experiments import scenario_path

        return _core.load_scenario(str(scenario_path(args.prior_scenario))).model
    return robot


def _robot_opts(p):
    p.add_argument("--robot", default=None, help="URDF or DH YAML of the arm (default: the shipped VP6242)")
    p.add_argument("--drive", default=None, help="its drive file (with --robot)")
    p.add_argument(
        "--prior-scenario",
        default="thesis",
        help="scenario whose controller model is the a-priori estimate (torque limits, SDP prior)",
    )


def add_cli(sub) -> None:
    p = sub.add_parser(
        "ident", help="identify the arm's dynamics: excite | fit | validate | control (docs/identification.md)"
    )
    s2 = p.add_subparsers(dest="ident_command", required=True)
    e = s2.add_parser("excite", help="design a periodic excitation (and an engine config to run it; optionally run it)")
    e.add_argument("-o", "--output", required=True, help="excitation file (.json)")
    _robot_opts(e)
    e.add_argument("--frequency", type=float, default=0.2, help="fundamental [Hz] (a whole number of ms per period)")
    e.add_argument("--harmonics", type=int, default=6)
    e.add_argument("--periods", type=int, default=40)
    e.add_argument(
        "--margin", type=float, default=0.2, help="fraction of each limit kept free (position span, qd, qdd)"
    )
    e.add_argument("--torque-margin", type=float, default=0.3, help="fraction of tau_max kept free, by the prior model")
    e.add_argument("--qdd-factor", type=float, default=10.0, help="acceleration limit = this x qd_max per second")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--maxiter", type=int, default=60, help="SLSQP iterations")
    e.add_argument(
        "--from",
        dest="from_file",
        default=None,
        help="reuse a design: an excitation file, or a shipped one by name (identification, validation)",
    )
    e.add_argument(
        "--drive-kind",
        choices=["sim", "stream", "bcap"],
        default="sim",
        help="the engine config written beside the file: in-process plant, RC7M stream, b-CAP slave mode "
        "on an RC8 (its current readback gives the fit its torque)",
    )
    e.add_argument(
        "--run",
        metavar="LOG",
        default=None,
        help="also play it in-process on --plant-scenario and write the engine log (lcm-logger file)",
    )
    e.add_argument("--plant-scenario", default="thesis_noise")
    e.add_argument("--figure", default=None, help="figure of one period (PNG)")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=_cli_excite)
    f = s2.add_parser("fit", help="estimate the parameters from an engine log -> identified URDF, drive file, report")
    f.add_argument("log", help="engine log (lcm-logger file) of the excitation run")
    f.add_argument("--excitation", required=True)
    f.add_argument("-o", "--output", required=True, help="output folder")
    _robot_opts(f)
    f.add_argument("--cutoff", type=float, default=CUTOFF_HZ, help="zero-phase low-pass of q and tau [Hz]")
    f.add_argument(
        "--decimate",
        type=int,
        default=None,
        help="keep every N-th filtered sample (default: to about 100 Hz: 10 at 1 kHz, 1 on an RC8's 8 ms samples)",
    )
    f.add_argument("--skip-periods", type=int, default=1)
    f.add_argument(
        "--min-speed",
        type=float,
        default=0.0,
        help="leave out a joint's equation where it moves slower than this [rad/s]: where the Coulomb "
        "law switches, and a real arm's Stribeck friction and stiction live (try 0.15; default 0)",
    )
    f.add_argument(
        "--allow-gaps",
        action="store_true",
        help="fit a log the logger left with gaps: holes <= 8 ms bridged, samples near longer ones dropped",
    )
    f.add_argument(
        "--truth-scenario", default=None, help="a simulated plant's scenario: compare with its true base parameters"
    )
    f.add_argument("--scenario", default="thesis_noise", help="scenario whose plant the written scenario file keeps")
    f.set_defaults(func=_cli_fit)
    v = s2.add_parser("validate", help="predicted vs measured torque on a held-out run: R, RMS, figure")
    v.add_argument("log")
    v.add_argument("--excitation", required=True)
    v.add_argument("--model", required=True, help="identified URDF (from fit)")
    v.add_argument("--model-drive", default=None, help="its drive file (default: beside it, NAME_drive.yaml)")
    v.add_argument("-o", "--output", default=None, help="folder for the figure and report")
    _robot_opts(v)
    v.add_argument("--cutoff", type=float, default=CUTOFF_HZ)
    v.add_argument("--skip-periods", type=int, default=1)
    v.add_argument("--allow-gaps", action="store_true", help="as for fit")
    v.set_defaults(func=_cli_validate)
    c = s2.add_parser("control", help="CT + PID on the identified model vs the a-priori one: the dissertation's moves")
    c.add_argument("identified_scenario", help="the scenario fit wrote (NAME_scenario.yaml)")
    c.add_argument("--scenario", default="thesis_noise", help="the a-priori scenario (same plant)")
    c.add_argument("-o", "--output", default=None, help="folder for the figure and table")
    c.set_defaults(func=_cli_control)


def _engine_config(exc_path: Path, exc: Excitation, kind: str, scenario: str) -> Path:
    import yaml

    from .experiments import scenario_path

    start = np.degrees(exc.start).tolist()
    cfg = {
        "scenario": str(scenario_path(scenario).resolve()),
        "gains": str(densort.data_path(IDENT_GAINS)),
        "start_q_deg": start,
    }
    if kind == "sim":
        cfg.update({"controller": "ctpid", "excitation": {"file": exc_path.name, "start_s": 1.0}})
    else:
        # a real arm is where it is: a slow quintic to the start pose, then the excitation
        cfg["controller"] = "position" if kind == "bcap" else "ctpid"
        cfg["schedule"] = [{"t": 0.5, "q_deg": start, "duration": 8.0}]
        cfg["excitation"] = {"file": exc_path.name, "start_s": 10.0}
        cfg["drive"] = {"type": kind, "transport": "udp", "host": "127.0.0.1", "port": 5007 if kind == "bcap" else 5010}
        if kind == "bcap":
            # position mode identifies from the motor currents the controller reads back: an RC8
            # (slvRecvFormat [0x0052, 1]: its time stamp too; 8 ms slave cycle); an RC7M's slave mode reports none
            cfg["drive"].update({"controller": "rc8", "period_ms": 8, "current_readback": True})
            if round(exc.period * 1000) % 8:
                raise IdentError(
                    f"the excitation's period ({exc.period * 1000:g} ms) is not a whole number of the "
                    "RC8's 8 ms slave cycles"
                )
    path = exc_path.with_name(exc_path.stem + f"_engine_{kind}.yaml")
    path.write_text(
        "# densort-engine config for the excitation (densort ident excite; docs/identification.md)\n"
        + yaml.safe_dump(cfg, sort_keys=False)
    )
    _core.check_engine_config(str(path))
    return path


def _cli_excite(args) -> int:
    robot = _robot_from_args(args)
    out = Path(args.output)
    if args.from_file:
        src = Path(args.from_file)
        if not src.exists() and densort.data_path(f"ident/{args.from_file}.json").exists():
            src = densort.data_path(f"ident/{args.from_file}.json")  # a shipped design, by name
        exc = Excitation.load(src)
        exc.periods = args.periods
    else:
        exc = design_excitation(
            robot,
            prior=_prior_from_args(args, robot),
            frequency_hz=args.frequency,
            harmonics=args.harmonics,
            periods=args.periods,
            margin=args.margin,
            torque_margin=args.torque_margin,
            qdd_max=args.qdd_factor * robot.qd_max,
            seed=args.seed,
            maxiter=args.maxiter,
            progress=not args.quiet,
        )
    exc.save(out)
    d = exc.info.get("design", {})
    print(
        f"wrote {out}: {exc.periods} periods of {exc.period:g} s, {exc.a.shape[1]} harmonics, "
        f"cond(Y_b) {d.get('condition', float('nan')):.1f}"
    )
    cfg = _engine_config(out, exc, args.drive_kind, args.plant_scenario)
    print(
        f"wrote {cfg}: densort-engine --config {cfg} (the excitation starts at "
        f"{1.0 if args.drive_kind == 'sim' else 10.0} s, lasts {exc.periods * exc.period:g} s)"
    )
    if args.figure:
        print(f"wrote {plot_excitation(exc, robot, args.figure)}")
    if args.run:
        log = run_in_process(exc, args.plant_scenario)
        write_status_log(log, args.run, progress=not args.quiet)
        print(f"wrote {args.run}: the in-process run on scenario '{args.plant_scenario}' ({len(log['t'])} cycles)")
    return 0


def _report_fit(fit: Fit, truth: Optional[np.ndarray]) -> str:
    lines = [
        f"# Identification: {fit.robot.name}",
        "",
        f"- base parameters: {fit.base.rank} (of {len(fit.pi)} standard), condition number of Y_b {fit.condition:.1f}",
        f"- periods averaged: {len(fit.data.periods)}; torque from the {fit.data.torque_source}; "
        f"cut-off {fit.data.cutoff_hz:g} Hz; decimated x{fit.data.decimate}",
        f"- equations used: {100 * fit.kept:.0f} %"
        + (f" (a joint's left out where |qd| < {fit.min_speed:g} rad/s)" if fit.min_speed > 0 else ""),
        f"- WLS residual RMS per joint [N m]: {', '.join(f'{x:.4f}' for x in fit.residual_rms)}",
        f"- SDP (physically consistent): {fit.sdp_status}",
        "",
        "| # | base parameter | OLS | WLS | std (WLS) | SDP |" + (" true | SDP error |" if truth is not None else ""),
        "|---|---|---|---|---|---|" + ("---|---|" if truth is not None else ""),
    ]
    for k, nm in enumerate(fit.base.names):
        row = (
            f"| {k + 1} | {nm} | {fit.beta_ols[k]:.6g} | {fit.beta_wls[k]:.6g} | {fit.std_wls[k]:.2g} | "
            f"{fit.beta_sdp[k]:.6g} |"
        )
        if truth is not None:
            row += f" {truth[k]:.6g} | {fit.beta_sdp[k] - truth[k]:+.2g} |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def _cli_fit(args) -> int:
    robot = _robot_from_args(args)
    exc = Excitation.load(args.excitation)
    print(f"reading {args.log} ...")
    run = read_run(args.log, exc, robot, allow_gaps=args.allow_gaps)
    if run.missing:
        holes = [b - a for a, b in _runs_of(~run.present)]
        short = sum(h <= MAX_BRIDGE for h in holes)
        print(
            f"the log misses {run.missing} of {len(run.present)} samples in {len(holes)} hole(s) (dropped by "
            f"the logger, or unusable): {short} of <= {MAX_BRIDGE} samples, bridged where 8 measured samples "
            f"flank them, the samples near the {len(holes) - short} longer one(s) left out"
        )
    data = process(run, args.cutoff, args.decimate, args.skip_periods)
    print(f"{len(data.periods)} periods averaged (torque: {data.torque_source}); estimating (OLS, WLS, SDP) ...")
    fit = estimate(data, robot, prior=_prior_from_args(args, robot), min_speed=args.min_speed)
    paths = write_model(fit, args.output, scenario=args.scenario)
    truth = None
    if args.truth_scenario:
        truth = true_base_parameters(args.truth_scenario, fit.base)
        W = fit.base.columns(regressor_matrix(robot, data)).reshape(-1, fit.base.rank)
        err = parameter_errors(fit.beta_sdp, truth, W, data.tau.ravel())
        print(
            f"against scenario '{args.truth_scenario}': worst base-parameter error {100 * err.max():.3f} % "
            f"({fit.base.names[int(err.argmax())]})"
        )
    report = _report_fit(fit, truth)
    (Path(args.output) / "report.md").write_text(report)
    pred = regressor_matrix(robot, data) @ fit.pi
    res = torque_metrics(pred, data.tau)
    res.update({"data": data, "pred": pred})
    fig = plot_validation(res, Path(args.output) / "fit.png", "identification run: measured vs identified model")
    print(report)
    for k, p in paths.items():
        print(f"wrote {p}")
    print(f"wrote {Path(args.output) / 'report.md'}, {fig}")
    return 0


def _cli_validate(args) -> int:
    robot = _robot_from_args(args)
    model_path = Path(args.model)
    drive = args.model_drive or model_path.with_name(model_path.stem + "_drive.yaml")
    model = densort.load_robot(model_path, drive)
    exc = Excitation.load(args.excitation)
    run = read_run(args.log, exc, robot, allow_gaps=args.allow_gaps)
    data = process(run, args.cutoff, None, args.skip_periods)
    res = torque_metrics(predict(model, data), data.tau)
    res.update({"data": data, "pred": predict(model, data)})
    prior = _prior_from_args(args, robot)
    pri = torque_metrics(predict(prior, data), data.tau)
    lines = [
        f"# Validation on {args.log} (held-out excitation {args.excitation})",
        "",
        f"torque from the {data.torque_source}; {len(data.periods)} periods averaged",
        "",
        "| joint | R | RMS [N m] | RMS / peak | peak [N m] | a-priori R | a-priori RMS / peak |",
        "|---|---|---|---|---|---|---|",
    ]
    for j in range(robot.dof):
        lines.append(
            f"| {j + 1} | {res['R'][j]:.5f} | {res['rms'][j]:.4f} | {100 * res['rms_over_peak'][j]:.2f} % | "
            f"{res['peak'][j]:.3f} | {pri['R'][j]:.4f} | {100 * pri['rms_over_peak'][j]:.1f} % |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "validation.md").write_text(text)
        print(
            f"wrote {out / 'validation.md'}, {plot_validation(res, out / 'validation.png', 'held-out run: measured vs identified model')}"
        )
    return 0
