"""Neural-network inverse dynamics (dissertation §5.1, §7.3): data, training,
export for the C++ 1 kHz loop, evaluation. Needs the ``nn`` extra (torch 2.13).

Data (:func:`collect`): closed-loop runs on the simulated plant (in-process,
lock-step) with CT + PID tracking excitation trajectories — an 18 s sweep
after the dissertation's (its joint 3 mapped by +90°; the dissertation's own
sweep, in App. A's joint directions, is :func:`collect_sweep`), sequences of random quintic moves within the limits,
and a multi-sine followed by frequent quintic retargets. Recorded per cycle:
q (quantised encoder positions), qd_est (as the controller estimated it
online), qd (offline central difference of the encoder positions, as a lab
would compute from a recorded run), qdd (the plant's acceleration, standing
for an offline zero-phase double difference), tau (the torque applied).
Training uses qd: the online estimate lags (first-order difference, 100 Hz
low-pass), and with the stiff Coulomb friction that lag alone caps even the
*true* rigid-body model at R = 0.994 on joint 1 (docs/nn.md). Saved as an ``.npz`` (format below) with
train / validation / test splits by 2-second blocks, so neighbouring samples do
not leak across splits. :func:`collect_from_log` builds the same dataset from
engine logs (lcm-logger files), as on the robot.

Networks (:func:`train`):
- ``thesis``: the dissertation's two nets — joints 1–3: 9 inputs (q, qd, qdd)
  -> 3 -> 6 -> 3, tanh; joints 4–6: 9 -> 3 -> 12 -> 3 with linear, radial-basis
  and saturating-linear (satlins, clip to [-1, 1]: MATLAB's satlin would clip
  negative torques to 0) activations; trained as MATLAB's Neural Network Toolbox 7
  does: data mapped onto [-1, 1] (mapminmax), Nguyen-Widrow initialisation, the
  mean squared error of the normalised outputs, by plain full-batch gradient
  descent at the dissertation's learning rates 0.005 and 0.001 (traingd), or by
  Levenberg-Marquardt (trainlm's schedule). Their data: :func:`collect_sweep`,
  the dissertation's ~18 s sweep alone (§7.3.1). R as it reports it: pooled over
  each net's outputs on its training data (:func:`pooled_r`).
- ``default``: the plain MLP (shipped as ``mlp.json``): one net, 24 inputs
  (sin q, cos q, qd, qdd of all six joints) -> 64 -> 64 -> 6, tanh, standardised
  inputs and outputs, Adam with cosine learning-rate decay, mini-batches, early
  stopping on the validation set.
- ``rigid`` (densort's architecture, shipped as ``general.json``, the experiments'
  default network, and ``default.json``, the earlier one): the same training,
  but the net sees q only (sin and cos of q2..q6 -> 64 -> 64 -> 153; joint 1 is
  vertical, so nothing depends on q1) and its outputs are
  the coefficients of the inverse-dynamics structure, tau = M(q) qdd +
  C(q)[qd_j qd_k] + g(q) + viscous qd + Coulomb on a tanh basis (Craig eq. 6.59;
  dissertation eq. 2.13): qd and qdd enter exactly as physics says, so the net
  only has to learn functions of the configuration. M is d_i d_j S_ij(q), so it
  is symmetric in physical units as an inertia matrix is (weight-file version
  1 scaled M per row by the torque scale, which is not symmetric: it capped R
  at 0.995-0.999, docs/nn.md). ``general.json`` is the same net trained on the
  limit-keeping excitation alone: R >= 0.999 on every joint on HELD_OUT_KINDS.

Export (:func:`export`) writes the versioned JSON weight file that
``densort::NeuralInverseModel`` reads (format "densort-nn", version 2; the
C++ side still reads version-1 files without a rigid-body head).

Dataset file (``.npz``): q, qd, qd_est, qdd, tau — (N, 6) float64 [rad,
rad/s, rad/s, rad/s^2, N m]; segment (N,) int (excitation run id); split (N,) int8 (0 train,
1 validation, 2 test); meta — JSON text (format "densort-nn-data", version 1,
scenario, dt, stride, seed, runs).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

from densort import _core, ident
from densort.control.gains import CERTIFIED_GAINS, IDENT_GAINS, THESIS_GAINS
from densort.errors import ConfigError, RunError
from densort.link.logs import read_log
from densort.model.data import data_path
from densort.model.robots import vp6242
from densort.sim.scenarios import scenario_path

DEG = np.pi / 180
DATA_VERSION = 1
FILE_VERSION = 2  # weight files; 2: the rigid_body head's M is d_i d_j S_ij (1 scaled M per row, not symmetric)


# ---------------------------------------------------------------- excitation
VEL_FRACTION = 0.8  # every excitation's reference keeps |qd| <= 0.8 qd_max (and 10 deg from each position limit)
TRAIN_KINDS = ("sweep", "random", "multisine")
# Excitation classes no shipped net trains on (docs/nn.md): the generalisation test.
HELD_OUT_KINDS = ("p2p_fast", "multisine_high", "fourier")


def _limits(margin_deg=10.0):
    m = vp6242()
    return m.q_min + margin_deg * DEG, m.q_max - margin_deg * DEG


def _qd_max():
    return VEL_FRACTION * vp6242().qd_max


def _quintic_duration(h, T):
    """T, lengthened so that a quintic of amplitude h peaks (1.875 |h| / T) at most at VEL_FRACTION qd_max."""
    return max(T, float(np.max(1.875 * np.abs(h) / _qd_max())))


def _multisine(rng, lo, hi, seconds, band, retarget=0.1, lead=0.3):
    center = 0.5 * (lo + hi)
    f = rng.uniform(band[0], band[1], size=(4, 6))
    ph = rng.uniform(0, 2 * np.pi, size=(4, 6))
    w = rng.dirichlet(np.ones(4), size=6).T
    # amplitude: 0.35 of the range, but the sum's velocity sum_k w_k a 2 pi f_k within the limit, with a
    # third to spare for the retargeting quintics' overshoot
    amp = np.minimum(0.35 * (hi - lo), _qd_max() / 1.3 / (w * 2 * np.pi * f).sum(0))
    # first a move to the centre, then the sum fades in over `ramp` seconds (a raised cosine): starting it at
    # full amplitude is a velocity step the retargets would chase at up to 1.9x the sum's velocity
    T0 = _quintic_duration(center - np.radians([0, 0, 90, 0, 0, 0]), 2.0)
    t0, ramp = 0.5 + T0, 6.0

    def q(t):
        env = 0.5 - 0.5 * np.cos(np.pi * min(1.0, max(0.0, (t - t0) / ramp)))
        return np.clip(center + env * amp * (w * np.sin(2 * np.pi * f * t + ph)).sum(0), lo, hi)

    sp = [(0.5, center, T0)]
    sp += [(t, q(t + lead), lead) for t in np.arange(t0, seconds - 0.5, retarget)]
    return sp


def excitation(kind: str, rng: np.random.Generator, seconds: float):
    """(setpoints [(t, q, T)], start pose, duration) for one excitation run. Every
    reference keeps the position limits with 10 deg to spare and |qd| <= 0.8 qd_max
    (quintic durations are lengthened where needed: a quintic of amplitude h over T
    peaks at 1.875 h / T). Training kinds: sweep, random, multisine; held-out
    kinds (HELD_OUT_KINDS, never trained on): p2p_fast (quintic moves of 0.3-0.8 s,
    amplitudes cut to the velocity limit), multisine_high (1-3 Hz instead of
    0.05-0.6 Hz), fourier (periodic Fourier-series excitations with random
    coefficients, at rest at each period's ends; docs/identification.md)."""
    lo, hi = _limits()
    start = np.radians([0, 0, 90, 0, 0, 0])
    if kind == "sweep":
        # §7.3: joints 1–3 from [-150, -65, -38]° to [150, 100, -140]° (toolbox angles; native J3 = toolbox + 90°,
        # clipped to the native range), joints 4–6 from [-160, 100, -160]° to [160, 100, 160]°, in about 18 s.
        a = np.clip(np.radians([-150, -65, 52, -160, 100, -160]), lo, hi)
        b = np.clip(np.radians([150, 100, -50, 160, 100, 160]), lo, hi)
        return [(0.5, a, 3.0), (4.0, b, 18.0)], start, 24.0
    if kind in ("random", "p2p_fast"):
        sp, t, prev = [], 0.5, start
        while t < seconds - 3.5:
            if kind == "random":
                q = rng.uniform(lo, hi)
                T = _quintic_duration(q - prev, float(rng.uniform(0.8, 3.0)))
            else:
                T = float(rng.uniform(0.3, 0.8))
                h = rng.uniform(lo, hi) - prev
                h *= min(1.0, float(np.min(_qd_max() * T / (1.875 * np.abs(h) + 1e-12))))
                q = np.clip(prev + h, lo, hi)
            sp.append((t, q, T))
            prev = q
            t += T + float(rng.uniform(0.0, 0.6))
        return sp, start, seconds
    if kind == "multisine":
        return _multisine(rng, lo, hi, seconds, (0.05, 0.6)), start, seconds
    if kind == "multisine_high":
        return _multisine(rng, lo, hi, seconds, (1.0, 3.0), retarget=0.05, lead=0.15), start, seconds
    raise ConfigError(f"unknown excitation '{kind}' (sweep, random, multisine, p2p_fast, multisine_high, fourier)")


def _fourier_excitation(rng, seconds: float):
    """A random Fourier-series excitation (ident.Excitation) within the same limits:
    0.2 Hz fundamental, 5 harmonics, random coefficients scaled into the limits."""
    lo, hi = _limits()
    L, f = 5, 0.2
    for _ in range(200):
        a = rng.normal(size=(6, L)) / np.arange(1, L + 1)
        b = rng.normal(size=(6, L)) / np.arange(1, L + 1)
        a[:, 0] = -a[:, 1:].sum(1)
        b[:, 0] = -(b[:, 1:] * np.arange(2, L + 1)).sum(1)
        q0 = rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo))
        for _ in range(80):
            e = _core.ExcitationTrajectory(q0, a, b, f, max(1, int(seconds * f)))
            if e.check_limits(lo, hi, _qd_max(), 1e-3) == "":
                return ident.Excitation(q0, a, b, f, max(1, int(seconds * f)))
            a, b = 0.9 * a, 0.9 * b
    raise RunError("no Fourier excitation within the limits")  # not reached in practice


def _legacy_excitation(kind: str, rng: np.random.Generator, seconds: float):
    """The excitation the shipped nets were trained on (before the limit-keeping excitation), kept to
    reproduce their data: quintic moves of 0.8-3 s to uniform targets and a multisine
    at full amplitude, which exceed the velocity limits (3 % of the samples, up to
    2.55x); with the dissertation's gains joint 5 lags past 120 deg in the sweep."""
    lo, hi = _limits()
    start = np.radians([0, 0, 90, 0, 0, 0])
    if kind == "sweep":
        return excitation("sweep", rng, seconds)
    if kind == "random":
        sp, t = [], 0.5
        while t < seconds - 3.5:
            T = float(rng.uniform(0.8, 3.0))
            sp.append((t, rng.uniform(lo, hi), T))
            t += T + float(rng.uniform(0.0, 0.6))
        return sp, start, seconds
    if kind == "multisine":
        center = 0.5 * (lo + hi)
        amp = 0.35 * (hi - lo)
        f = rng.uniform(0.05, 0.6, size=(4, 6))
        ph = rng.uniform(0, 2 * np.pi, size=(4, 6))
        w = rng.dirichlet(np.ones(4), size=6).T

        def q(t):
            return np.clip(center + amp * (w * np.sin(2 * np.pi * f * t + ph)).sum(0), lo, hi)

        sp = [(0.5, q(2.0), 2.0)] + [(t, q(t + 0.3), 0.3) for t in np.arange(2.5, seconds - 0.5, 0.1)]
        return sp, start, seconds
    raise ConfigError(f"legacy excitation: only {', '.join(TRAIN_KINDS)}")


def _legacy_gains():
    pid, vs, _ = _core.load_gains(str(data_path(THESIS_GAINS)))
    beta = np.array([10, 20, 20, 2, 20 / 3, 4.0])
    return pid, _core.VsGains(F=vs.F, alpha=vs.alpha, beta=beta, boundary_layer=0.1)


def _controller_gains():
    # the identification gains (Kp 900, Kv 60, Ki 900): stiff enough that the measured motion stays on the
    # limit-keeping reference (with the dissertation's Kp = Kv = 80 joint 5 lagged past its 120 deg limit)
    pid, vs, _ = _core.load_gains(str(data_path(IDENT_GAINS)))
    beta = np.array([10, 20, 20, 2, 20 / 3, 4.0])
    return pid, _core.VsGains(F=vs.F, alpha=vs.alpha, beta=beta, boundary_layer=0.1)


# The training runs reproduce data recorded without a supervisor (the legacy ones past the joint and
# velocity limits, _legacy_excitation): their Simulation's supervisor has its limits open, and
# _check_limits refuses a run (not legacy) whose motion leaves the limits, as before.
_OPEN_LIMITS = {"following_error_deg": np.inf, "position_margin_deg": 1e3, "velocity_factor": np.inf}


def _check_limits(kind: str, log: dict, robot) -> None:
    """Refuse a run whose motion (the plant's true one) left a joint's position or velocity limit."""
    q, qd = log.get("q_true", log.get("q")), log.get("qd_true", log.get("qd"))
    for name, bad in (("position", (q < robot.q_min) | (q > robot.q_max)), ("velocity", np.abs(qd) > robot.qd_max)):
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise RunError(
                f"excitation '{kind}' left joint {j + 1}'s {name} limit at t = {log['t'][k]:.3f} s "
                f"({bad.mean() * 100:.2f} % of the samples)"
            )


def _block_splits(n: int, samples_per_block: float, rng: np.random.Generator) -> np.ndarray:
    """Split labels (0 train 70 %, 1 validation 15 %, 2 test 15 %) drawn per block of
    consecutive samples (2 s), so that neighbouring samples do not leak across splits."""
    block = np.arange(n) // max(1, int(samples_per_block))
    ub = np.unique(block)
    assign = rng.choice([0, 1, 2], size=len(ub), p=[0.7, 0.15, 0.15])
    return assign[np.searchsorted(ub, block)].astype(np.int8)


def collect(
    scenario: str = "thesis",
    seconds_random: float = 150.0,
    seconds_multisine: float = 60.0,
    seed: int = 0,
    stride: int = 4,
    runs: Optional[List[str]] = None,
    legacy: bool = False,
) -> dict:
    """Run the excitation on the simulated plant; returns the dataset dict. Every
    run keeps the limits (excitation()) or is refused. legacy=True reproduces the
    data the shipped nets were trained on (_legacy_excitation: it does not keep
    the velocity limits; the dissertation's gains)."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    pid, vs = _legacy_gains() if legacy else _controller_gains()
    rng = np.random.default_rng(seed)
    runs = runs or list(TRAIN_KINDS)
    cols = {k: [] for k in ("q", "qd", "qd_est", "qdd", "tau", "segment")}
    robot = sc.plant
    for r, kind in enumerate(runs):
        seconds = {
            "random": seconds_random,
            "multisine": seconds_multisine,
            "p2p_fast": seconds_random,
            "multisine_high": seconds_multisine,
            "fourier": seconds_multisine,
        }.get(kind, 24.0)
        # CT + PID: a smooth excitation (the VS term's chattering would put content above
        # what any velocity estimate resolves into the data)
        sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, vs, **_OPEN_LIMITS)
        if kind == "fourier":
            exc = _fourier_excitation(rng, seconds)
            e = exc.trajectory()
            sim.reset(e.start, e.start)
            log = sim.run([], e.duration + 1.0, excitation=e, excitation_start=0.5)
        else:
            sp, start, dur = (_legacy_excitation if legacy else excitation)(kind, rng, seconds)
            sim.reset(start, start)
            log = sim.run(sp, dur)
        if log["faulted"]:
            raise RunError(f"excitation '{kind}' faulted the plant at step {log['fault_step']}")
        if not legacy:
            _check_limits(kind, log, robot)
        keep = slice(500, -1, stride)  # drop the first 0.5 s (initial transient) and the last sample
        # cycles that start or end on a hard stop: the stop's torque is not in tau (docs/model.md)
        stop = log["on_stop"] != 0
        free = ~(stop | np.concatenate([[False], stop[:-1]]))
        # qd offline, non-causal: central difference of the logged encoder positions (what a lab does
        # with a recorded run); qd_est: what the controller estimated online (kept for comparison).
        qm = log["q"]
        qd_c = np.empty_like(qm)
        qd_c[1:-1] = (qm[2:] - qm[:-2]) / (2 * sc.dt)
        qd_c[0], qd_c[-1] = qd_c[1], qd_c[-2]
        idx = np.arange(len(log["t"]))[keep]
        idx = idx[free[idx]]
        cols["q"].append(qm[idx])
        cols["qd"].append(qd_c[idx])
        cols["qd_est"].append(log["qd"][idx])
        cols["qdd"].append(log["qdd_true"][idx])
        cols["tau"].append(log["tau_applied"][idx])
        cols["segment"].append(np.full(len(idx), r))
    data = {k: np.concatenate(v) for k, v in cols.items()}
    # splits by 2 s blocks
    n = len(data["segment"])
    data["split"] = _block_splits(n, 2.0 / (sc.dt * stride), rng)
    data["meta"] = json.dumps(
        {
            "format": "densort-nn-data",
            "version": DATA_VERSION,
            "scenario": scenario,
            "dt": sc.dt * stride,
            "stride": stride,
            "seed": seed,
            "runs": runs,
            **({"legacy": True} if legacy else {}),
        }
    )
    return data


# ---- the dissertation's own data (§7.3.1): one ~18 s sweep
# App. A's joint variables (the toolbox's) relate to densort's native angles by
# q_toolbox = TOOLBOX_DIRECTION * q_native (the public DH table's map, docs/model.md;
# App. A's limits, e.g. J3 in [-160, -38]° = native [38, 160]°, confirm it).
TOOLBOX_DIRECTION = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
SWEEP_FROM_DEG = [-150.0, -65.0, -38.0, -160.0, 100.0, -160.0]  # §7.3.1, toolbox angles (joints 1-3, then 4-6)
SWEEP_TO_DEG = [150.0, 100.0, -140.0, 160.0, 100.0, 160.0]
SWEEP_SECONDS = 18.0


def thesis_sweep(reverse: bool = False, margin_deg: float = 2.0):
    """(start, end) of §7.3.1's sweep in native angles [rad], each end kept `margin_deg`
    inside the plant's hard stops (joints 1, 4 and 6 sweep to +-160°, exactly their limits)."""
    lo, hi = _limits(margin_deg)
    a = np.clip(np.radians(TOOLBOX_DIRECTION * SWEEP_FROM_DEG), lo, hi)
    b = np.clip(np.radians(TOOLBOX_DIRECTION * SWEEP_TO_DEG), lo, hi)
    return (b, a) if reverse else (a, b)


def collect_sweep(
    scenario: str = "thesis", reverse: bool = False, seconds: float = SWEEP_SECONDS, hold: float = 5.0
) -> dict:
    """The dissertation's training data (§7.3.1), on the simulated plant: every joint
    sweeps from SWEEP_FROM_DEG to SWEEP_TO_DEG (toolbox angles; joint 5 stays at 100°)
    in `seconds`, one quintic move, recorded at the 1 kHz loop rate while it moves.
    The arm is held `hold` seconds at the start first (as a lab starts a recording with
    the controller already running). Tracked by the certified CT + PID + VS law
    (gains/certified.yaml: CT + PID alone lags up to 58° on the wrist here, onto its stops).
    Same fields as collect(); every sample is split 0 (training): the dissertation
    reports R on the data it trained on. `reverse`: the same sweep backwards (held-out data
    of the same kind)."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    pid, vs, _ = _core.load_gains(str(data_path(CERTIFIED_GAINS)))
    a, b = thesis_sweep(reverse)
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID_VS, pid, vs)
    sim.reset(a, a)
    log = sim.run([(hold, b, seconds)], hold + seconds)
    if log["faulted"] or len(log["rejected"]):
        raise RunError(f"the sweep faulted the plant (step {log['fault_step']}) or was refused {log['rejected']}")
    qm = log["q"]
    qd_c = np.empty_like(qm)
    qd_c[1:-1] = (qm[2:] - qm[:-2]) / (2 * sc.dt)
    qd_c[0], qd_c[-1] = qd_c[1], qd_c[-2]
    stop = log["on_stop"] != 0
    free = ~(stop | np.concatenate([[False], stop[:-1]]))
    idx = np.flatnonzero((log["t"] >= hold - 1e-9) & free)[:-1]
    n = len(idx)
    data = {
        "q": qm[idx],
        "qd": qd_c[idx],
        "qd_est": log["qd"][idx],
        "qdd": log["qdd_true"][idx],
        "tau": log["tau_applied"][idx],
        "segment": np.zeros(n, int),
        "split": np.zeros(n, np.int8),
    }
    data["meta"] = json.dumps(
        {
            "format": "densort-nn-data",
            "version": DATA_VERSION,
            "scenario": scenario,
            "dt": sc.dt,
            "stride": 1,
            "runs": ["thesis_sweep"],
            "reverse": bool(reverse),
            "sweep_seconds": seconds,
            "from_deg": np.degrees(a).round(6).tolist(),
            "to_deg": np.degrees(b).round(6).tolist(),
            "controller": "ctpid_vs, gains/certified.yaml",
        }
    )
    return data


def collect_from_log(log_paths, stride: int = 4, seed: int = 0, window: int = 31) -> dict:
    """A dataset from engine logs (lcm-logger files of DENSORT_STATUS), as a lab
    collects it on the robot: q the measured (quantised) positions; qd and qdd
    offline from q by a Savitzky-Golay filter (cubic, `window` samples, non-causal;
    a second difference of quantised positions is noise); tau the commanded
    torque after the engine's limits (what the drive was told to apply); qd_est
    the engine's online estimate. Only cycles with motors on (HOLDING/TRACKING),
    not saturated, with a fresh drive sample, and `window` samples away from
    state changes and log gaps. Same fields and 2 s block splits as collect()."""
    from scipy.signal import savgol_filter

    paths = [log_paths] if isinstance(log_paths, (str, Path)) else list(log_paths)
    cols = {k: [] for k in ("q", "qd", "qd_est", "qdd", "tau", "segment")}
    for r, path in enumerate(paths):
        log = read_log(path)
        if "DENSORT_STATUS" not in log:
            raise ConfigError(f"{path}: no DENSORT_STATUS messages")
        st = log["DENSORT_STATUS"]
        cyc = st["cycle"]
        dt = 1e-3  # the engine period: one cycle is one drive period (the wall-clock utime jitters)
        ok = (st["state"] <= 2) & ~st["saturated"].astype(bool)
        if "drive_fresh" in st:
            ok &= st["drive_fresh"].astype(bool)
        # contiguous runs of consecutive cycles, each long enough for the filter
        breaks = np.flatnonzero((np.diff(cyc) != 1) | (ok[1:] != ok[:-1])) + 1
        for a, b in zip(np.r_[0, breaks], np.r_[breaks, len(cyc)]):
            if not ok[a] or b - a < 3 * window:
                continue
            q = st["q"][a:b]
            qd = savgol_filter(q, window, 3, deriv=1, delta=dt, axis=0)
            qdd = savgol_filter(q, window, 3, deriv=2, delta=dt, axis=0)
            keep = slice(window, b - a - window, stride)
            cols["q"].append(q[keep])
            cols["qd"].append(qd[keep])
            cols["qdd"].append(qdd[keep])
            cols["qd_est"].append(st["qd"][a:b][keep])
            cols["tau"].append(st["tau_cmd"][a:b][keep])
            cols["segment"].append(np.full(len(q[keep]), r))
    if not cols["q"]:
        raise ConfigError(f"{paths}: no usable stretch of at least {3 * window} cycles with the motors on")
    data = {k: np.concatenate(v) for k, v in cols.items()}
    rng = np.random.default_rng(seed)
    n = len(data["segment"])
    data["split"] = _block_splits(n, 2.0 / (1e-3 * stride), rng)
    data["meta"] = json.dumps(
        {
            "format": "densort-nn-data",
            "version": DATA_VERSION,
            "source": "engine logs",
            "logs": [str(p) for p in paths],
            "dt": 1e-3 * stride,
            "stride": stride,
            "seed": seed,
            "savgol_window": window,
        }
    )
    return data


def save_dataset(path, data: dict) -> None:
    np.savez_compressed(path, **data)


def load_dataset(path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except Exception as e:
        raise ConfigError(f"{path}: not a densort dataset ({e})") from e
    for k in ("q", "qd", "qdd", "tau", "split", "meta"):
        if k not in d:
            raise ConfigError(f"{path}: missing field '{k}'")
    meta = json.loads(str(d["meta"]))
    if meta.get("format") != "densort-nn-data" or meta.get("version") != DATA_VERSION:
        raise ConfigError(f"{path}: unsupported dataset format {meta.get('format')} v{meta.get('version')}")
    for k in ("q", "qd", "qdd", "tau"):
        if d[k].ndim != 2 or d[k].shape[1] != 6 or not np.isfinite(d[k]).all():
            raise ConfigError(f"{path}: field '{k}' must be a finite (N, 6) array")
    d["meta"] = meta
    return d


def concat_datasets(datasets: List[dict]) -> dict:
    """One dataset from several (loaded or collected), each keeping its own
    train/validation/test split; segment ids are made distinct; meta lists the parts."""
    if not datasets:
        raise ConfigError("no dataset to concatenate")
    keys = ("q", "qd", "qdd", "tau", "split") + (("qd_est",) if all("qd_est" in d for d in datasets) else ())
    out = {k: np.concatenate([d[k] for d in datasets]) for k in keys}
    seg, off = [], 0
    for d in datasets:
        s = np.asarray(d.get("segment", np.zeros(len(d["split"]), int)))
        seg.append(s + off)
        off += int(s.max()) + 1 if len(s) else 0
    out["segment"] = np.concatenate(seg)
    parts = [d["meta"] if isinstance(d["meta"], dict) else json.loads(str(d["meta"])) for d in datasets]
    out["meta"] = json.dumps({"format": "densort-nn-data", "version": DATA_VERSION, "parts": parts})
    return out


# ---------------------------------------------------------------- networks
def _torch():
    from .._extras import require

    torch = require("torch", "nn")
    torch.set_default_dtype(torch.float64)
    return torch


def _features_default(q, qd, qdd):
    return np.concatenate([np.sin(q), np.cos(q), qd, qdd], axis=1)


def _default_inputs():
    return (
        [["sin_q", j] for j in range(6)]
        + [["cos_q", j] for j in range(6)]
        + [["qd", j] for j in range(6)]
        + [["qdd", j] for j in range(6)]
    )


def _thesis_inputs(joints):
    return [["q", j] for j in joints] + [["qd", j] for j in joints] + [["qdd", j] for j in joints]


class _Act:
    @staticmethod
    def apply(torch, name, x):
        if name == "tanh":
            return torch.tanh(x)
        if name == "radbas":
            return torch.exp(-x * x)
        if name == "satlins":
            return torch.clamp(x, -1.0, 1.0)
        if name == "relu":
            return torch.relu(x)
        return x


def _make_mlp(torch, sizes, acts, seed):
    torch.manual_seed(seed)
    layers = torch.nn.ModuleList([torch.nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:])])

    class MLP(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.layers = layers
            self.acts = acts

        def forward(self, x):
            for L, a in zip(self.layers, self.acts):
                x = _Act.apply(torch, a, L(x))
            return x

    return MLP()


def _spec(inputs, in_off, in_scale, model, acts, outputs, out_scale, out_off):
    return {
        "inputs": inputs,
        "input_offset": list(map(float, in_off)),
        "input_scale": list(map(float, in_scale)),
        "layers": [
            {"weight": L.weight.detach().numpy().tolist(), "bias": L.bias.detach().numpy().tolist(), "activation": a}
            for L, a in zip(model.layers, acts)
        ],
        "outputs": outputs,
        "output_scale": list(map(float, out_scale)),
        "output_offset": list(map(float, out_off)),
    }


# ---- the rigid-body head (cpp/include/densort/neural_model.hpp): the network sees q
# only; its outputs are S(q) (packed lower-triangular; M = D S D), C(q) over the pairs
# qd_j qd_k (j <= k) and g(q); friction is viscous + Coulomb on a fixed basis of tanh velocities.
COULOMB_VELOCITIES = [0.005, 0.02, 0.1]  # rad/s: a generic basis, not the plant's value


def _rigid_indices(n=6):
    sym = np.array([[max(i, j) * (max(i, j) + 1) // 2 + min(i, j) for j in range(n)] for i in range(n)])
    pairs = [(j, k) for j in range(n) for k in range(j, n)]
    return sym, np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _rigid_tau(torch, y, qd, qdd, qd_scale, mass_scale, out_scale, out_offset, viscous, coulomb, vel):
    """tau from the head's coefficients y (B, P + nP + n); the same sum as the C++ code:
    tau_i = sum_j d_i d_j S_ij qdd_j + s_i (sum_{j<=k} C_ijk v_j qd_j v_k qd_k + g_i) + o_i + friction_i,
    M_ij = d_i d_j S_ij symmetric in physical units (d: mass_scale, sqrt(kg m^2))."""
    n = qd.shape[1]
    P = n * (n + 1) // 2
    sym, jj, kk = _rigid_indices(n)
    M = y[:, torch.as_tensor(sym.reshape(-1))].reshape(-1, n, n) * (mass_scale[:, None] * mass_scale[None, :])
    v = qd * qd_scale
    cg = torch.einsum("bip,bp->bi", y[:, P : P + n * P].reshape(-1, n, P), v[:, jj] * v[:, kk]) + y[:, P + n * P :]
    fr = viscous * qd + sum(coulomb[:, c] * torch.tanh(qd / w) for c, w in enumerate(vel))
    return torch.einsum("bij,bj->bi", M, qdd) + cg * out_scale + out_offset + fr


def _progress(iterable, desc, total=None, quiet=False):
    if quiet:
        return iterable
    try:
        from tqdm import tqdm

        return tqdm(iterable, desc=desc, total=total, leave=False)
    except ImportError:
        return iterable


def _adam_fit(
    torch,
    params,
    batch_loss,
    val_loss,
    snapshot,
    n: int,
    epochs: int,
    lr: float,
    batch: int,
    seed: int,
    desc: str,
    quiet: bool,
    keep_start: bool = False,
):
    """Mini-batch Adam with cosine learning-rate decay over `epochs`; after each
    epoch the validation loss, and the snapshot of the best epoch is returned
    (early stopping by selection). keep_start (a warm start): the starting weights
    are a candidate too, so fine-tuning never returns a net worse on the validation
    set than the one it started from. Deterministic for a seed."""
    opt = torch.optim.Adam(params, lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    g = torch.Generator().manual_seed(seed)
    best, best_state = np.inf, None
    if keep_start:
        with torch.no_grad():
            best, best_state = float(val_loss()), snapshot()
    bar = _progress(range(epochs), desc, quiet=quiet)
    for _ in bar:
        perm = torch.randperm(n, generator=g)
        for i in range(0, n, batch):
            idx = perm[i : i + batch]
            opt.zero_grad()
            loss = batch_loss(idx)
            loss.backward()
            opt.step()
        sched.step()
        with torch.no_grad():
            v = float(val_loss())
        if v < best:
            best, best_state = v, snapshot()
        if hasattr(bar, "set_postfix"):
            bar.set_postfix(val=f"{v:.2e}")
    return best_state


# ---- the dissertation's nets (§7.3.1), trained as MATLAB's Neural Network Toolbox 7 does
# (joints, layer sizes, activations, learning rate of traingd)
THESIS_NETS = (
    ([0, 1, 2], [9, 3, 6, 3], ["tanh", "tanh", "tanh"], 0.005),
    ([3, 4, 5], [9, 3, 12, 3], ["linear", "radbas", "satlins"], 0.001),
)
THESIS_EPOCHS = {"gd": 40000, "lm": 200}  # what the shipped nets ran (docs/nn.md)


def _mapminmax(X: np.ndarray):
    """The toolbox's default normalisation (mapminmax): each row of the data onto [-1, 1],
    x_n = (x - offset) * scale. A constant row keeps scale 1 (removeconstantrows' effect)."""
    lo, hi = X.min(0), X.max(0)
    span = hi - lo
    const = span <= 1e-12 * np.maximum(1.0, np.abs(hi))
    return 0.5 * (hi + lo), np.where(const, 1.0, 2.0 / np.where(const, 1.0, span))


def _nguyen_widrow(rng: np.random.Generator, n_in: int, n_out: int, act: str):
    """The toolbox's default initialisation (initnw, Nguyen and Widrow 1990) for inputs in
    [-1, 1]: weight rows of norm 0.7 n_out^(1/n_in), biases spread over the active range.
    A linear layer has no active range: uniform in [-1, 1] (rands), as initnw falls back to."""
    if act == "linear":
        return rng.uniform(-1, 1, (n_out, n_in)), rng.uniform(-1, 1, n_out)
    beta = 0.7 * n_out ** (1.0 / n_in)
    W = rng.uniform(-1, 1, (n_out, n_in))
    W *= beta / np.linalg.norm(W, axis=1, keepdims=True)
    b = beta * (np.linspace(-1, 1, n_out) if n_out > 1 else np.zeros(1)) * np.sign(W[:, 0])
    return W, b


def pooled_r(pred: np.ndarray, target: np.ndarray) -> float:
    """R as the toolbox's plotregression reports it for a net with several outputs: one
    Pearson R over every output of every sample, in physical units [N m]."""
    return float(np.corrcoef(np.ravel(pred), np.ravel(target))[0, 1])


def _train_thesis_net(torch, X, Y, sizes, acts, lr, method, epochs, seed, quiet, desc):
    """One of the dissertation's nets on (X, Y) (physical units), normalised by mapminmax,
    initialised by Nguyen-Widrow, trained on the mean squared error of the normalised
    outputs (the toolbox's mse) by
    - "gd": plain full-batch gradient descent, W -= lr dmse/dW (traingd) at `lr`;
    - "lm": Levenberg-Marquardt as trainlm runs it: per epoch the Jacobian J of the
      residuals (torch.func), the step (J^T J + mu I)^-1 J^T e, mu from 1e-3, x 0.1 after
      a step that lowers the error, x 10 until one does, stop at mu > 1e10.
    Returns the model (its Linear layers hold the weights) and a record: normalisation,
    method, epochs run, pooled R on the training data every so many epochs, time."""
    from torch.func import jacrev, vmap

    xo, xs = _mapminmax(X)
    yo, ys = _mapminmax(Y)
    Xn, Yn = torch.tensor((X - xo) * xs), torch.tensor((Y - yo) * ys)
    rng = np.random.default_rng(seed)
    model = _make_mlp(torch, sizes, acts, seed)
    with torch.no_grad():
        for L, a in zip(model.layers, acts):
            W, b = _nguyen_widrow(rng, L.in_features, L.out_features, a)
            L.weight.copy_(torch.tensor(W))
            L.bias.copy_(torch.tensor(b))
    n_ep = int(epochs or THESIS_EPOCHS[method])

    def r_now():
        with torch.no_grad():
            return pooled_r(model(Xn).numpy() / ys + yo, Y)

    history, t0 = [], time.perf_counter()
    every = max(1, n_ep // 100)
    if method == "gd":
        opt = torch.optim.SGD(model.parameters(), lr=lr)
        for ep in _progress(range(n_ep), desc + " (gd)", quiet=quiet):
            if ep % every == 0:
                history.append([ep, r_now()])
            opt.zero_grad()
            torch.mean((model(Xn) - Yn) ** 2).backward()
            opt.step()
        ran = n_ep
    elif method == "lm":
        shapes = [t.shape for L in model.layers for t in (L.weight, L.bias)]

        def unflat(v):
            out, i = [], 0
            for sh in shapes:
                k = int(np.prod(sh))
                out.append(v[i : i + k].reshape(sh))
                i += k
            return out

        def f(v, x):
            ps = unflat(v)
            for k, a in enumerate(acts):
                x = _Act.apply(torch, a, x @ ps[2 * k].T + ps[2 * k + 1])
            return x

        jac = vmap(jacrev(f), in_dims=(None, 0))
        v = torch.cat([t.detach().reshape(-1) for L in model.layers for t in (L.weight, L.bias)])
        eye = torch.eye(v.numel())
        mse = lambda w: float(torch.mean((f(w, Xn) - Yn) ** 2))
        perf, mu, ran = mse(v), 1e-3, 0
        for ep in _progress(range(n_ep), desc + " (lm)", quiet=quiet):
            if ep % every == 0:
                with torch.no_grad():
                    history.append([ep, pooled_r(f(v, Xn).numpy() / ys + yo, Y)])
            with torch.no_grad():
                e = (f(v, Xn) - Yn).reshape(-1)
            J = jac(v, Xn).reshape(-1, v.numel())
            JJ, g = J.T @ J, J.T @ e
            while mu <= 1e10:
                step = torch.linalg.solve(JJ + mu * eye, g)
                trial = mse(v - step)
                if trial < perf:
                    v, perf, mu = v - step, trial, mu * 0.1
                    break
                mu *= 10.0
            ran = ep + 1
            if mu > 1e10:
                break
        with torch.no_grad():
            for L, (W, b) in zip(model.layers, zip(*[iter(unflat(v))] * 2)):
                L.weight.copy_(W)
                L.bias.copy_(b)
    else:
        raise ConfigError(f"unknown training method '{method}' (gd, lm)")
    r = r_now()
    history.append([ran, r])
    with torch.no_grad():
        pred = model(Xn).numpy() / ys + yo
    return model, {
        "method": method,
        "learning_rate": lr if method == "gd" else None,
        "epochs": ran,
        "normalisation": "mapminmax",
        "initialisation": "nguyen_widrow",
        "samples": len(X),
        "pooled_R_train": r,
        "R_train": [float(np.corrcoef(pred[:, j], Y[:, j])[0, 1]) for j in range(Y.shape[1])],
        "R_history": history,
        "seconds": time.perf_counter() - t0,
        "input_offset": xo,
        "input_scale": xs,
        "output_scale": 1.0 / ys,
        "output_offset": yo,
    }


def _load_layers(torch, model, spec: dict) -> None:
    """Copy a weight file's layers (spec["layers"]) into `model` (an _make_mlp of the same sizes)."""
    if len(spec["layers"]) != len(model.layers):
        raise ConfigError(f"the warm-start network has {len(spec['layers'])} layers, expected {len(model.layers)}")
    with torch.no_grad():
        for L, lay in zip(model.layers, spec["layers"]):
            W, b = torch.tensor(lay["weight"]), torch.tensor(lay["bias"])
            if W.shape != L.weight.shape or b.shape != L.bias.shape:
                raise ConfigError(
                    f"the warm-start network's layer is {tuple(W.shape)}, expected {tuple(L.weight.shape)}"
                )
            L.weight.copy_(W)
            L.bias.copy_(b)


def _warm_start(init, arch: str) -> dict:
    """The weight file to start from (its dict, or a path to it), checked: one network of `arch`."""
    w = json.loads(Path(init).read_text()) if isinstance(init, (str, Path)) else init
    if w.get("format") != "densort-nn" or w.get("version") != FILE_VERSION:
        raise ConfigError(f"warm start: not a densort-nn version {FILE_VERSION} weight file")
    if w.get("architecture") != arch or len(w.get("networks", ())) != 1:
        raise ConfigError(
            f"warm start: the file's architecture is '{w.get('architecture')}', not '{arch}' "
            f"(a warm start keeps the architecture)"
        )
    return w


def train(
    data: dict,
    arch: str = "default",
    seed: int = 0,
    epochs: Optional[int] = None,
    quiet: bool = False,
    width: int = 64,
    q_joints: Optional[List[int]] = None,
    method: str = "gd",
    init=None,
    lr: Optional[float] = None,
    threads: Optional[int] = None,
) -> dict:
    """Train; returns the weight-file dict (see export). Deterministic for a seed.
    init (default and rigid): a weight file (its dict or path) to start from, a warm
    start: its architecture, width, inputs and its normalisation of inputs and outputs
    are kept (the weights mean what they meant), its weights are the first epoch's
    start, and they stay a candidate of the early stopping (the result is never worse
    on this data's validation split than `init`). lr: Adam's initial learning rate
    (default 3e-3 default, 2e-3 rigid; a tenth of that for a warm start).
    method (thesis only): "gd", the dissertation's plain gradient descent at its
    learning rates, or "lm", Levenberg-Marquardt (:func:`_train_thesis_net`).
    q_joints (rigid only): the joints whose angle the net sees; default 2..6 (0-based
    1..5): joint 1 turns about the gravity axis, so M, C and g do not depend on q1
    (rotating the whole arm about a vertical axis changes no kinetic or potential
    energy); pass all six for a robot mounted otherwise. threads: torch's CPU threads
    (default 1 for the dissertation's nets, 2 otherwise; the results differ between
    thread counts only by the order of floating-point sums)."""
    torch = _torch()
    # the dissertation's nets are tiny (75 and 123 weights): a second thread only adds
    # synchronisation, and on a loaded machine a lot of it (20x slower measured at load 13)
    torch.set_num_threads(int(threads) if threads else (1 if arch == "thesis" else 2))
    torch.use_deterministic_algorithms(True)
    tr = data["split"] == 0
    va = data["split"] == 1
    q, qd, qdd, tau = (data[k] for k in ("q", "qd", "qdd", "tau"))
    networks = []
    t0 = time.perf_counter()
    if init is not None and arch == "thesis":
        raise ConfigError("warm start: the thesis nets are trained as the dissertation did, from their initialisation")
    start = _warm_start(init, arch) if init is not None else None
    warm = start["networks"][0] if start is not None else None
    scale_lr = 0.1 if warm is not None else 1.0
    if arch == "thesis":
        for joints, sizes, acts, lr in THESIS_NETS:
            X = np.concatenate([q[:, joints], qd[:, joints], qdd[:, joints]], axis=1)
            model, info = _train_thesis_net(
                torch,
                X[tr],
                tau[tr][:, joints],
                sizes,
                acts,
                lr,
                method,
                epochs,
                seed + joints[0],
                quiet,
                f"thesis net joints {joints[0] + 1}-{joints[-1] + 1}",
            )
            spec = _spec(
                _thesis_inputs(joints),
                info.pop("input_offset"),
                info.pop("input_scale"),
                model,
                acts,
                joints,
                info.pop("output_scale"),
                info.pop("output_offset"),
            )
            spec["training"] = info
            networks.append(spec)
    elif arch == "default":
        X = _features_default(q, qd, qdd)
        if warm is not None:  # the file's normalisation: out = (y - ... ) as it was trained
            xm, xsd = np.asarray(warm["input_offset"]), 1.0 / np.asarray(warm["input_scale"])
            ym, ysd = np.asarray(warm["output_offset"]), np.asarray(warm["output_scale"])
        else:
            xm, xsd = X[tr].mean(0), X[tr].std(0) + 1e-9
            ym, ysd = tau[tr].mean(0), tau[tr].std(0) + 1e-9
        Xt = torch.tensor((X[tr] - xm) / xsd)
        Yt = torch.tensor((tau[tr] - ym) / ysd)
        Xv = torch.tensor((X[va] - xm) / xsd)
        Yv = torch.tensor((tau[va] - ym) / ysd)
        acts = ["tanh", "tanh", "linear"]
        model = _make_mlp(torch, [24, 64, 64, 6], acts, seed)
        if warm is not None:
            _load_layers(torch, model, warm)
        best_state = _adam_fit(
            torch,
            list(model.parameters()),
            lambda idx: torch.mean((model(Xt[idx]) - Yt[idx]) ** 2),
            lambda: torch.mean((model(Xv) - Yv) ** 2),
            lambda: {k: t.clone() for k, t in model.state_dict().items()},
            len(Xt),
            epochs or 200,
            lr or 3e-3 * scale_lr,
            512,
            seed,
            "default net",
            quiet,
            keep_start=warm is not None,
        )
        model.load_state_dict(best_state)
        networks.append(_spec(_default_inputs(), xm, 1.0 / xsd, model, acts, list(range(6)), ysd, ym))
    elif arch == "rigid":
        # q -> [M, C, g] coefficients, qd and qdd entering by the inverse-dynamics structure
        if warm is not None:  # the file's joints, width and normalisation: the weights mean what they meant
            qj = [int(j) for name, j in warm["inputs"] if name == "sin_q"]
            width = len(warm["layers"][0]["bias"])
        else:
            qj = list(range(1, 6)) if q_joints is None else sorted(set(int(j) for j in q_joints))
        if not qj or qj[0] < 0 or qj[-1] > 5:
            raise ConfigError(f"q_joints must name joints 0..5, got {q_joints}")
        Xq = np.concatenate([np.sin(q[:, qj]), np.cos(q[:, qj])], axis=1)
        if warm is not None:
            head = warm["head"]
            xm, xsd = np.asarray(warm["input_offset"]), 1.0 / np.asarray(warm["input_scale"])
            ym, ysd = np.asarray(warm["output_offset"]), np.asarray(warm["output_scale"])
            vsc, dsc = np.asarray(head["qd_scale"]), np.asarray(head["mass_scale"])
            if list(head["coulomb_velocity"]) != list(COULOMB_VELOCITIES):
                raise ConfigError("warm start: the file's Coulomb basis differs from this version's")
        else:
            xm, xsd = Xq[tr].mean(0), Xq[tr].std(0) + 1e-9
            ym, ysd = tau[tr].mean(0), tau[tr].std(0) + 1e-9
            vsc = 1.0 / (qd[tr].std(0) + 1e-9)
            # M_ij = d_i d_j S_ij: symmetric in physical units, and d_i^2 qdd_i is O(std tau_i)
            dsc = np.sqrt(ysd / (qdd[tr].std(0) + 1e-9))
        T = lambda a: torch.tensor(a)
        Xt, Xv = T((Xq[tr] - xm) / xsd), T((Xq[va] - xm) / xsd)
        Dt, Dv, At, Av = T(qd[tr]), T(qd[va]), T(qdd[tr]), T(qdd[va])
        Yt, Yv = T(tau[tr]), T(tau[va])
        P = 21  # n(n+1)/2: packed S entries, and qd_j qd_k pairs per joint (width 64 keeps the 1 kHz evaluation near 4 us)
        acts = ["tanh", "tanh", "linear"]
        body = _make_mlp(torch, [2 * len(qj), width, width, P + 6 * P + 6], acts, seed)
        viscous = torch.nn.Parameter(torch.zeros(6))
        coulomb = torch.nn.Parameter(torch.zeros(6, len(COULOMB_VELOCITIES)))
        if warm is not None:
            _load_layers(torch, body, warm)
            with torch.no_grad():
                viscous.copy_(torch.tensor(warm["head"]["viscous"]))
                coulomb.copy_(torch.tensor(warm["head"]["coulomb"]))
        sc = [T(vsc), T(dsc), T(ysd), T(ym)]
        ysd_t = T(ysd)  # loss: per joint, squared error in units of that joint's torque std

        def predict(X, D, A):
            return _rigid_tau(torch, body(X), D, A, *sc, viscous, coulomb, COULOMB_VELOCITIES)

        best_state = _adam_fit(
            torch,
            list(body.parameters()) + [viscous, coulomb],
            lambda idx: torch.mean(((predict(Xt[idx], Dt[idx], At[idx]) - Yt[idx]) / ysd_t) ** 2),
            lambda: torch.mean(((predict(Xv, Dv, Av) - Yv) / ysd_t) ** 2),
            lambda: (
                {k: t.clone() for k, t in body.state_dict().items()},
                viscous.detach().clone(),
                coulomb.detach().clone(),
            ),
            len(Xt),
            epochs or 60,
            lr or 2e-3 * scale_lr,
            256,
            seed,
            "rigid-body-head net",
            quiet,
            keep_start=warm is not None,
        )
        body.load_state_dict(best_state[0])
        spec = _spec(
            [["sin_q", j] for j in qj] + [["cos_q", j] for j in qj], xm, 1.0 / xsd, body, acts, list(range(6)), ysd, ym
        )
        spec["head"] = {
            "type": "rigid_body",
            "qd_scale": vsc.tolist(),
            "mass_scale": dsc.tolist(),
            "viscous": best_state[1].numpy().tolist(),
            "coulomb": best_state[2].numpy().tolist(),
            "coulomb_velocity": COULOMB_VELOCITIES,
        }
        networks.append(spec)
    else:
        raise ConfigError(f"unknown architecture '{arch}' (default, thesis, rigid)")
    return {
        "format": "densort-nn",
        "version": FILE_VERSION,
        "dof": 6,
        "architecture": arch,
        "seed": seed,
        "training_seconds": time.perf_counter() - t0,
        **({"method": method} if arch == "thesis" else {}),
        **(
            {
                "warm_start": {
                    "from": str(init) if isinstance(init, (str, Path)) else "a weight-file dict",
                    "seed": start.get("seed"),
                    "dataset": start.get("dataset"),
                }
            }
            if start
            else {}
        ),
        "dataset": data["meta"] if isinstance(data["meta"], dict) else json.loads(str(data["meta"])),
        "networks": networks,
    }


def export(weights: dict, path) -> None:
    """Write the weight file (JSON, "densort-nn" version 2)."""
    Path(path).write_text(json.dumps(weights, allow_nan=False))  # strict JSON: the C++ reader refuses NaN


def torch_reference(weights: dict, q, qd, qdd) -> np.ndarray:
    """Evaluate a weight file in torch (float64), independently of the C++ code."""
    torch = _torch()
    q, qd, qdd = (np.atleast_2d(np.asarray(v, float)) for v in (q, qd, qdd))
    feats = {"q": q, "qd": qd, "qdd": qdd, "sin_q": np.sin(q), "cos_q": np.cos(q)}
    out = np.zeros((q.shape[0], weights["dof"]))
    for net in weights["networks"]:
        X = np.stack([feats[f][:, j] for f, j in net["inputs"]], axis=1)
        x = torch.tensor((X - np.array(net["input_offset"])) * np.array(net["input_scale"]))
        for L in net["layers"]:
            x = _Act.apply(torch, L["activation"], x @ torch.tensor(L["weight"]).T + torch.tensor(L["bias"]))
        if "head" in net:
            H = net["head"]
            T = lambda a: torch.tensor(np.asarray(a, float))
            y = _rigid_tau(
                torch,
                x,
                T(qd),
                T(qdd),
                T(H["qd_scale"]),
                T(H["mass_scale"]),
                T(net["output_scale"]),
                T(net["output_offset"]),
                T(H["viscous"]),
                T(H["coulomb"]),
                H["coulomb_velocity"],
            ).numpy()
        else:
            y = x.numpy() * np.array(net["output_scale"]) + np.array(net["output_offset"])
        out[:, net["outputs"]] = y
    return out


def evaluate(weights_path, data: dict, split: Optional[int] = 2, qd_key: str = "qd") -> dict:
    """R (Pearson) and RMS error [N m] per joint on a split (None: all samples),
    through the C++ inference. qd_key="qd_est" feeds the online estimate instead."""
    nn = _core.NeuralInverseModel(str(weights_path))
    m = np.ones(len(data["split"]), bool) if split is None else data["split"] == split
    X = np.concatenate([data["q"][m], data[qd_key][m], data["qdd"][m]], axis=1)
    pred = nn.tau_batch(X)
    y = data["tau"][m]
    R = np.array([np.corrcoef(pred[:, j], y[:, j])[0, 1] for j in range(6)])
    rms = np.sqrt(np.mean((pred - y) ** 2, axis=0))
    # R pooled over each network's outputs, as the dissertation reports it (§7.3.1)
    nets = json.loads(Path(weights_path).read_text())["networks"]
    pooled = [
        {"joints": [j + 1 for j in net["outputs"]], "R_pooled": pooled_r(pred[:, net["outputs"]], y[:, net["outputs"]])}
        for net in nets
    ]
    return {"R": R, "rms": rms, "samples": int(m.sum()), "pooled": pooled}
