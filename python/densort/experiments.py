"""The dissertation's experiments, in simulation, lock-step at 1 kHz (docs/experiments.md).

Every joint moves +45° with a quintic move, holds, and returns, from the native
start pose [0, 0, 90, 0, 0, 0]°. Timelines follow §7.1–7.2: 2 s moves start at
4 s, hold 8 s, return, hold 9 s (25 s); 10 s moves start at 4 s, hold 20 s,
return, hold 9 s (53 s).

Before the record starts the controller holds the arm for ``WARMUP`` seconds,
as on the hardware, where the controller was already holding the robot when a
set point began; without it the record would open with the start transient of
the model's gravity error, which is not what the figures show.

Two variable-structure laws run (docs/lmi.md): the certified one (the VS term
inside M_hat, gains/certified.yaml, the default) and the dissertation's (§7.2,
the term added to the torque, gains/thesis.yaml with beta "as the dissertation
sized it": the bound of the torque error tau - tau_hat measured in the
scenario, with a margin, never below the printed beta; :func:`size_beta`).
Both use the boundary layer ``BOUNDARY_LAYER``, chosen in docs/experiments.md
(chattering against tracking); the ``app_e`` runs keep App. E's delta = 1e-13.

The open-loop runs (§3.2) use the ``exact`` scenario (the controller's model is
the plant), as the dissertation's simulation did: with no initial error and
with its 1° initial error.

Run from the command line: ``densort experiment all --scenario thesis``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

import densort
from densort import _core

DEG = np.pi / 180.0
WARMUP = 5.0  # s of holding before the record
START_DEG = np.array([0, 0, 90, 0, 0, 0], float)
STEP_DEG = 45.0
SETTLE_BAND_DEG = 0.1
BETA_MARGIN = 1.2  # beta = max(printed, BETA_MARGIN * measured bound)
# The runs' supervisor (densort/simulation.hpp: the engine's own) keeps the engine's limits with the
# following error of data/engine/thesis.yaml: this scenario's controller model is 15-20 % wrong on purpose
# (§7), and CT + PID then lags by up to 28.7 deg, past the engine's default 10 deg.
FOLLOWING_ERROR_DEG = 45.0
BOUNDARY_LAYER = 0.2  # delta of sgn(x) ~ x / (|x| + delta) for every VS run but app_e (docs/experiments.md)
APP_E_LAYER = 1e-13  # App. E's delta
CERTIFIED_GAINS = "gains/certified.yaml"
THESIS_GAINS = "gains/thesis.yaml"
# Metrics reproduce to these tolerances on any build, |a - b| <= abs + rel |b| as (rel, abs)
# (docs/experiments.md: 2 to 4 times the largest change that a 1e-12 .. 1e-9 rad change of
# the start made, which stands in for another build's floating point). The app_e runs
# (delta = 1e-13) chatter at round-off level: looser, and their settling time is not compared.
TOLERANCE = {
    "peak_deg": (0.01, 0.005),
    "rms_deg": (0.01, 0.002),
    "settling_s": (0.0, 0.03),
    "peak_tau_Nm": (0.01, 0.3),
    "chatter_Nm": (0.05, 5e-4),
}
TOLERANCE_CHATTERING = {
    "peak_deg": (0.25, 0.02),
    "rms_deg": (0.1, 0.005),
    "peak_tau_Nm": (0.01, 0.1),
    "chatter_Nm": (0.01, 0.01),
}

# Dissertation's reported hardware figures, for the side-by-side tables.
THESIS_NUMBERS = {
    "ct_open_loop": "error grows past 60° on joint 6 within the 10 s trajectory (Figs. 3.2–3.5)",
    "ct_open_loop_no_error": "exact model, no initial error: the arm follows the trajectory (§3.2)",
    "ctpid_2s": "peaks ≈ 7.5° (joints 1, 3), ≈ 10° (joints 4–6); joints 2, 4–6 settle > 20 s (Fig. 7.2)",
    "ctpid_10s": "peaks ≈ 7.5°; joints 2, 4, 5, 6 not settled 30 s after the move (Fig. 7.3)",
    "ctpid_vs_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_10s": "every peak < 1° (Fig. 7.6)",
    "ctpid_vs_thesis_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_thesis_10s": "every peak < 1° (Fig. 7.6)",
    "ctpid_vs_app_e_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_app_e_10s": "every peak < 1° (Fig. 7.6)",
    "nn_vs_2s": "joints 4, 6 peak < 3°, others < 1.5° (Fig. 7.14)",
    "nn_vs_10s": "every peak < 1° (Fig. 7.15)",
}
NETWORK = "nn/general.json"  # the shipped default network (data/nn, docs/nn.md), trained by `densort nn train`


@dataclasses.dataclass
class Experiment:
    name: str
    controller: str  # "ct", "ctpid", "ctpid_vs", "nn_vs"
    move_s: float
    title: str
    law: str = ""  # VS runs: "certified" (gains/certified.yaml) or "thesis" (gains/thesis.yaml, sized beta)
    boundary_layer: Optional[float] = None  # None: the gains file's (certified) or BOUNDARY_LAYER (thesis)
    open_loop_error: Optional[float] = None  # open loop: initial error [deg] (the exact scenario)
    chattering: bool = False  # delta = 1e-13: metrics reproduce only to TOLERANCE_CHATTERING
    half_step: bool = True  # laws 1-4 evaluate the model half a period ahead (False: the textbook law)


EXPERIMENTS: Dict[str, Experiment] = {
    e.name: e
    for e in [
        Experiment(
            "ct_open_loop",
            "ct",
            10.0,
            "Open-loop computed torque (3.1), exact model, 1° initial error, 10 s move",
            open_loop_error=1.0,
        ),
        Experiment(
            "ct_open_loop_no_error",
            "ct",
            10.0,
            "Open-loop computed torque (3.1), exact model, no initial error, 10 s move",
            open_loop_error=0.0,
        ),
        Experiment("ctpid_2s", "ctpid", 2.0, "Computed torque + PID (3.5), 2 s moves"),
        Experiment("ctpid_10s", "ctpid", 10.0, "Computed torque + PID (3.5), 10 s moves"),
        Experiment(
            "ctpid_vs_2s",
            "ctpid_vs",
            2.0,
            "CT + PID + VS, certified law (VS term inside M_hat), 2 s moves",
            law="certified",
        ),
        Experiment(
            "ctpid_vs_10s",
            "ctpid_vs",
            10.0,
            "CT + PID + VS, certified law (VS term inside M_hat), 10 s moves",
            law="certified",
        ),
        Experiment(
            "ctpid_vs_thesis_2s",
            "ctpid_vs",
            2.0,
            f"CT + PID + VS, the dissertation's law (§7.2, torque), δ = {BOUNDARY_LAYER}, 2 s moves",
            law="thesis",
        ),
        Experiment(
            "ctpid_vs_thesis_10s",
            "ctpid_vs",
            10.0,
            f"CT + PID + VS, the dissertation's law (§7.2, torque), δ = {BOUNDARY_LAYER}, 10 s moves",
            law="thesis",
        ),
        Experiment(
            "ctpid_vs_app_e_2s",
            "ctpid_vs",
            2.0,
            "CT + PID + VS, the dissertation's law, δ = 1e-13 (App. E), 2 s moves",
            law="thesis",
            boundary_layer=APP_E_LAYER,
            chattering=True,
        ),
        Experiment(
            "ctpid_vs_app_e_10s",
            "ctpid_vs",
            10.0,
            "CT + PID + VS, the dissertation's law, δ = 1e-13 (App. E), 10 s moves",
            law="thesis",
            boundary_layer=APP_E_LAYER,
            chattering=True,
        ),
        Experiment("nn_vs_2s", "nn_vs", 2.0, "Neural network + VS (§7.3), 2 s moves", law="thesis"),
        Experiment("nn_vs_10s", "nn_vs", 10.0, "Neural network + VS (§7.3), 10 s moves", law="thesis"),
    ]
}

_KIND = {
    "ct": _core.ControllerKind.CT,
    "ctpid": _core.ControllerKind.CTPID,
    "ctpid_vs": _core.ControllerKind.CTPID_VS,
    "nn_vs": _core.ControllerKind.NN_VS,
}


def scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    q = densort.data_path(f"scenarios/{name_or_path}.yaml")
    if not q.exists():
        raise ValueError(
            f"unknown scenario '{name_or_path}' (no file {q}; give a path or one of "
            f"{sorted(x.stem for x in densort.data_path('scenarios').glob('*.yaml'))})"
        )
    return q


def timeline(move_s: float):
    """(setpoints in record time, record duration, move windows [(start, end, hold_end)])."""
    q0 = START_DEG * DEG
    q1 = q0 + STEP_DEG * DEG
    hold = 8.0 if move_s <= 2.0 else 20.0
    t_up = 4.0
    t_down = t_up + move_s + hold
    duration = t_down + move_s + 9.0
    sp = [(t_up, q1, move_s), (t_down, q0, move_s)]
    windows = [(t_up, t_up + move_s, t_down), (t_down, t_down + move_s, duration)]
    return sp, duration, windows


def thesis_timeline(
    t_move: float, move_s: float, hold_s: float, record_s: float, start_deg=START_DEG, step_deg: float = STEP_DEG
):
    """timeline() for a record laid out as a dissertation figure: the move starts at
    `t_move`, holds `hold_s` after it, returns, and the record ends at `record_s` [s]."""
    q0 = np.radians(np.asarray(start_deg, float))
    q1 = q0 + np.radians(step_deg)
    t_down = t_move + move_s + hold_s
    if not t_down + move_s < record_s:
        raise ValueError(f"the return move ends at {t_down + move_s} s, after the record's end {record_s} s")
    sp = [(t_move, q1, move_s), (t_down, q0, move_s)]
    windows = [(t_move, t_move + move_s, t_down), (t_down, t_down + move_s, record_s)]
    return sp, record_s, windows


def simulate(
    scenario: str,
    controller: str,
    move_s: float,
    pid=None,
    vs=None,
    open_loop_error=None,
    warmup: float = WARMUP,
    network: Optional[str] = None,
    initial_error=None,
    perturb: float = 0.0,
    half_step: bool = True,
    schedule=None,
    open_loop_ref0_deg=None,
    start_deg=START_DEG,
    following_error_deg: Optional[float] = None,
) -> dict:
    """Run one experiment; returns the log dict (record time, warm-up dropped).

    open_loop_error [deg]: §3.2's open-loop run, from the expected pose
    `open_loop_ref0_deg` (default [0, 0, 90, -90, 0, -90]°, native) with every joint
    that much off, no warm-up.
    initial_error [deg, per joint or one]: the arm starts that far from the
    reference's hold (no warm-up), e.g. to watch the sliding surface being reached.
    perturb [rad]: added to the true start (a round-off-sized change stands in for
    another build's floating point; docs/experiments.md).
    half_step: the controller's half-step prediction (Controller::set_half_step_prediction);
    False runs the textbook sampled laws (3.1), (3.5).
    schedule: (setpoints, duration, windows) instead of timeline(move_s), e.g. from
    thesis_timeline(); start_deg: the start pose [deg].
    following_error_deg: the supervisor's following-error limit (default FOLLOWING_ERROR_DEG). The
    open-loop run diverges on purpose (§3.2: the arm falls away from its path), so it runs with the
    following-error and velocity limits open; the joint limits (plus their margin) are still supervised."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    if pid is None or vs is None:
        p, v, _ = _core.load_gains(str(densort.data_path(THESIS_GAINS)))
        pid, vs = pid or p, vs or v
    net = ""
    if controller == "nn_vs":
        net = str(network or densort.data_path(NETWORK))
    open_loop = open_loop_error is not None
    if following_error_deg is None:
        following_error_deg = float("inf") if open_loop else FOLLOWING_ERROR_DEG
    sim = _core.Simulation(
        sc,
        _KIND[controller],
        pid,
        vs,
        network=net,
        following_error_deg=following_error_deg,
        velocity_factor=float("inf") if open_loop else 1.2,
    )
    sim.half_step_prediction = bool(half_step)
    if open_loop_error is not None:
        # §3.2: expected [0,0,0,-90,0,-90]° (toolbox) = native [0,0,90,-90,0,-90]°, real one degree off.
        q_ref0 = np.radians(open_loop_ref0_deg if open_loop_ref0_deg is not None else [0, 0, 90, -90, 0, -90])
        q_true0 = q_ref0 + np.radians(float(open_loop_error)) + perturb
        sim.reset(q_true0, q_ref0)
        log = sim.run([(0.0, q_ref0 + STEP_DEG * DEG, move_s)], move_s)
        log["windows"] = [(0.0, move_s, move_s)]
        log["stop_impacts"] = sim.stop_impacts
        return log
    q0 = np.radians(np.asarray(start_deg, float))
    sp, duration, windows = schedule if schedule is not None else timeline(move_s)
    if initial_error is not None:
        sim.reset(q0 + np.radians(np.broadcast_to(np.asarray(initial_error, float), q0.shape)), q0)
        warmup = 0.0
    else:
        sim.reset(q0 + perturb, q0)
    log = sim.run([(t + warmup, q, T) for (t, q, T) in sp], duration + warmup)
    keep = log["t"] >= warmup - 1e-9
    for k, v in list(log.items()):
        if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape:
            log[k] = v[keep]
    log["t"] = log["t"] - warmup
    log["windows"] = windows
    log["stop_impacts"] = sim.stop_impacts
    return log


def joint_angles(log: dict) -> np.ndarray:
    """The joint angles a run's error is taken on: the plant's true ones where the log has
    them (a Simulation's q_true), else the measured ones (q of an engine's status log)."""
    return log["q_true"] if "q_true" in log else log["q"]


def settling_per_move(log: dict, band_deg: float = SETTLE_BAND_DEG) -> List[np.ndarray]:
    """Per move window (start, end, hold_end): per joint, the time after the move's end
    [s] from which |e| stays within `band_deg` until the hold ends (0 if it never
    leaves it; inf if it is outside at the hold's end: not settled within hold_end - end)."""
    e = np.degrees(joint_angles(log) - log["q_ref"])
    t = log["t"]
    out = []
    for _, end, hold_end in log["windows"]:
        w = (t >= end) & (t < hold_end)
        if not w.any():
            continue
        tw = t[w]
        s = np.empty(e.shape[1])
        for j in range(e.shape[1]):
            outside = np.abs(e[w, j]) > band_deg
            if not outside.any():
                s[j] = 0.0
            elif outside[-1]:
                s[j] = float("inf")
            else:
                s[j] = round(float(tw[np.nonzero(outside)[0][-1] + 1] - end), 6)
        out.append(s)
    return out


def metrics(log: dict, band_deg: float = SETTLE_BAND_DEG) -> List[dict]:
    """Per joint: peak |e|, RMS e [deg], settling time to `band_deg` (0.1°) after each
    move's end (worst of the moves; inf if never), peak |tau| [N m], torque chatter
    (RMS of the cycle-to-cycle torque change in the holds, N m)."""
    e = np.degrees(joint_angles(log) - log["q_ref"])
    t = log["t"]
    tau = log["tau_cmd"]
    n = e.shape[1]
    rows = []
    dtau = np.diff(tau, axis=0)
    hold = np.zeros(len(t) - 1, bool)
    for _, end, hold_end in log["windows"]:
        hold |= (t[1:] > end + 1.0) & (t[1:] < hold_end)
    per_move = settling_per_move(log, band_deg)
    for j in range(n):
        settle = [float(s[j]) for s in per_move]
        rows.append(
            {
                "joint": j + 1,
                "peak_deg": float(np.abs(e[:, j]).max()),
                "rms_deg": float(np.sqrt(np.mean(e[:, j] ** 2))),
                "settling_s": max(settle) if settle else float("nan"),
                "peak_tau_Nm": float(np.abs(tau[:, j]).max()),
                "chatter_Nm": float(np.sqrt(np.mean(dtau[hold, j] ** 2))) if hold.any() else float("nan"),
            }
        )
    return rows


def size_beta(scenario: str = "thesis", margin: float = BETA_MARGIN) -> dict:
    """beta of the dissertation's law as the dissertation sized it (§7.2): the
    per-joint bound of the torque error tau - tau_hat measured while moving (2 s
    moves, its own law with the printed beta and the boundary layer, so
    chattering does not inflate the measured accelerations), times `margin`,
    never below the printed beta [N m]."""
    pid, vs_printed, _ = _core.load_gains(str(densort.data_path(THESIS_GAINS)))
    vs_bl = _core.VsGains(F=vs_printed.F, alpha=vs_printed.alpha, beta=vs_printed.beta, boundary_layer=BOUNDARY_LAYER)
    log = simulate(scenario, "ctpid_vs", 2.0, pid, vs_bl)
    bound = np.abs(log["tau_error"]).max(axis=0)
    beta = np.maximum(vs_printed.beta, margin * bound)
    return {
        "measured_bound": bound,
        "printed": vs_printed.beta,
        "margin": margin,
        "beta": beta,
        "raised": (margin * bound > vs_printed.beta),
    }


def size_beta_nn(scenario: str = "thesis", network: Optional[str] = None, margin: float = BETA_MARGIN) -> dict:
    """beta for NN + VS (§7.3): beta must exceed the network's approximation
    error. Measured over the 2 s moves (NN + VS, printed beta) as the bound of
    |f(q, qd, u) - f_hat(q, qd, u)| at the points where the controller
    evaluates the network — the measured q, the estimated qd and the commanded
    acceleration u = qdd_d - Kv ed - Kp e - Ki eps — with f the plant's true
    inverse dynamics; times `margin`, never below the printed beta. (Evaluating
    f_hat at the plant's chattering true acceleration instead would measure
    extrapolation far outside the training data, not the error the VS term
    has to dominate.)"""
    net = str(network or densort.data_path(NETWORK))
    pid, vs_printed, _ = _core.load_gains(str(densort.data_path(THESIS_GAINS)))
    vs_bl = _core.VsGains(F=vs_printed.F, alpha=vs_printed.alpha, beta=vs_printed.beta, boundary_layer=BOUNDARY_LAYER)
    log = simulate(scenario, "nn_vs", 2.0, pid, vs_bl, network=net)
    bound = network_error(log, scenario, net, pid)
    beta = np.maximum(vs_printed.beta, margin * bound)
    return {
        "measured_bound": bound,
        "printed": vs_printed.beta,
        "margin": margin,
        "beta": beta,
        "raised": (margin * bound > vs_printed.beta),
    }


def network_error(log: dict, scenario: str, network: str, pid) -> np.ndarray:
    """Per joint, max |f(q, qd, u) - f_hat(q, qd, u)| [N m] over a run's log: the network's
    approximation error at the points where the controller evaluated it (the measured q,
    the estimated qd, the commanded acceleration u = qdd_d - Kv ed - Kp e - Ki eps),
    f the plant's true inverse dynamics (payload included)."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    true = _core.Dynamics(sc.plant)
    p = sc.payload
    true.set_payload(p.mass, p.com, p.inertia)
    ed = log["qd"] - log["qd_ref"]
    u = log["qdd_ref"] - pid.kv * ed - pid.kp * log["e"] - pid.ki * log["eps"]
    f_hat = _core.NeuralInverseModel(str(network)).tau_batch(np.concatenate([log["q"], log["qd"], u], axis=1))
    f = np.array([true.inverse_dynamics(a, b, c) for a, b, c in zip(log["q"], log["qd"], u)])
    return np.abs(f - f_hat).max(axis=0)


def vs_gains(ex: "Experiment", beta=None, gains: Optional[str] = None):
    """(pid, vs) of an experiment. Certified runs: `gains` (default gains/certified.yaml)
    as written. The dissertation's runs (law 'thesis', and NN + VS): gains/thesis.yaml with
    `beta` [N m] (default: the printed one) and the experiment's boundary layer."""
    if ex.law == "certified" or (ex.law == "" and gains is not None):
        pid, vs, _ = _core.load_gains(str(gains or densort.data_path(CERTIFIED_GAINS)))
        if ex.boundary_layer is not None:
            vs = _core.VsGains(
                F=vs.F, alpha=vs.alpha, beta=vs.beta, boundary_layer=ex.boundary_layer, injection=vs.injection
            )
        return pid, vs
    pid, vs, _ = _core.load_gains(str(densort.data_path(THESIS_GAINS)))
    if ex.controller in ("ctpid_vs", "nn_vs"):
        b = vs.beta if beta is None else beta
        vs = _core.VsGains(
            F=vs.F,
            alpha=vs.alpha,
            beta=b,
            injection=vs.injection,
            boundary_layer=BOUNDARY_LAYER if ex.boundary_layer is None else ex.boundary_layer,
        )
    return pid, vs


def run_experiment(
    name: str,
    scenario: str = "thesis",
    beta=None,
    gains: Optional[str] = None,
    perturb: float = 0.0,
    network: Optional[str] = None,
    half_step: Optional[bool] = None,
) -> dict:
    """One experiment. `gains`: the certified runs' gains file (e.g. from `densort lmi
    design`; default gains/certified.yaml), used as written (PID runs take its PID).
    `beta`: the dissertation's runs' beta [N m] (default: the printed one).
    `network`: NN + VS's weight file (default: NETWORK). `half_step`: overrides the
    experiment's half-step prediction (False: the textbook law)."""
    ex = EXPERIMENTS[name]
    pid, vs = vs_gains(ex, beta, gains)
    hs = ex.half_step if half_step is None else bool(half_step)
    if ex.open_loop_error is not None:
        log = simulate(
            "exact",
            ex.controller,
            ex.move_s,
            pid,
            vs,
            open_loop_error=ex.open_loop_error,
            perturb=perturb,
            half_step=hs,
        )
    else:
        log = simulate(scenario, ex.controller, ex.move_s, pid, vs, perturb=perturb, network=network, half_step=hs)
    return {"experiment": ex, "log": log, "metrics": metrics(log), "vs_beta": np.asarray(vs.beta, float)}


def boundary_layer_sweep(deltas=(1e-13, 1e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2), scenario: str = "thesis") -> List[str]:
    """The table of docs/experiments.md that chose BOUNDARY_LAYER: both laws, 2 s and
    10 s moves, each delta: the largest peak |e| and the torque chatter over the arm
    (RMS over joints of the per-joint chatter). Run:
    ``.venv/bin/python -c "from densort import experiments as e; print(*e.boundary_layer_sweep(), sep='\\n')"``"""
    beta = size_beta(scenario)["beta"]
    out = [
        "| delta | certified: max peak 2 s / 10 s [deg] | chatter 2 s [N m] | dissertation's: max peak 2 s / 10 s "
        "[deg] | chatter 2 s [N m] |",
        "|---|---|---|---|---|",
    ]
    for d in deltas:
        cells = []
        for law in ("certified", "thesis"):
            pk, ch = [], None
            for move in (2.0, 10.0):
                ex = Experiment("sweep", "ctpid_vs", move, "", law=law, boundary_layer=d)
                pid, vs = vs_gains(ex, beta if law == "thesis" else None)
                m = metrics(simulate(scenario, "ctpid_vs", move, pid, vs))
                pk.append(max(r["peak_deg"] for r in m))
                if ch is None:
                    ch = float(np.sqrt(np.mean([r["chatter_Nm"] ** 2 for r in m])))
            cells += [f"{pk[0]:.2f} / {pk[1]:.2f}", f"{ch:.3g}"]
        out.append(f"| {d:g} | " + " | ".join(cells) + " |")
    return out


def compare_metrics(fresh: List[dict], shipped: List[dict], chattering: bool = False) -> List[str]:
    """Differences beyond TOLERANCE (or TOLERANCE_CHATTERING), as readable lines (empty: they agree)."""
    tol = TOLERANCE_CHATTERING if chattering else TOLERANCE
    out = []
    for a, b in zip(fresh, shipped):
        for k, (rel, ab) in tol.items():
            x, y = float(a[k]), float(b[k])
            if np.isnan(x) and np.isnan(y) or (np.isinf(x) and np.isinf(y) and x == y):
                continue
            if not abs(x - y) <= ab + rel * abs(y):
                out.append(f"joint {a['joint']} {k}: {x:.6g} vs {y:.6g} (tolerance {ab} + {rel} x)")
    return out


def read_metrics_csv(path) -> Dict[str, List[dict]]:
    """metrics.csv as written by run_all: {experiment: [row per joint]}."""
    out: Dict[str, List[dict]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row = {"joint": int(r["joint"])}
            for k in ("peak_deg", "rms_deg", "settling_s", "peak_tau_Nm", "chatter_Nm"):
                row[k] = float(r[k])
            out.setdefault(r["experiment"], []).append(row)
    return out


def _fmt(x: float, p=3) -> str:
    return "∞ (not settled)" if x == float("inf") else f"{x:.{p}f}"


def metrics_markdown(name: str, rows: List[dict]) -> str:
    ex = EXPERIMENTS[name]
    out = [f"### {name}: {ex.title}", ""]
    if name in THESIS_NUMBERS:
        out += [f"Dissertation (hardware): {THESIS_NUMBERS[name]}", ""]
    out += [
        "| joint | peak abs(e) [deg] | RMS e [deg] | settling to 0.1° [s] | peak abs(tau) [N m] | chatter [N m] |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['joint']} | {r['peak_deg']:.3f} | {r['rms_deg']:.3f} | {_fmt(r['settling_s'], 2)} | "
            f"{r['peak_tau_Nm']:.2f} | {_fmt(r['chatter_Nm'], 3)} |"
        )
    return "\n".join(out) + "\n"


def plot_experiment(result: dict, path: Path) -> None:
    """Target and error per joint, in the style of Figs. 7.2 / 7.5."""
    from .plots import _plt  # Figure objects: no backend chosen or changed

    plt = _plt()
    log, ex = result["log"], result["experiment"]
    t = log["t"]
    n = log["q"].shape[1]
    fig, ax = plt.subplots(n, 2, figsize=(11, 2.0 * n), sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, np.degrees(log["q_ref"][:, j]), "k--", lw=1, label="set point")
        ax[j, 0].plot(t, np.degrees(log["q_true"][:, j]), "C0", lw=1, label="joint")
        ax[j, 0].set_ylabel(f"J{j + 1} [deg]")
        ax[j, 1].plot(t, np.degrees(log["q_true"][:, j] - log["q_ref"][:, j]), "C3", lw=1)
        ax[j, 1].set_ylabel(f"e{j + 1} [deg]")
        ax[j, 1].grid(alpha=0.3)
        ax[j, 0].grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=7)
    ax[0, 0].set_title("set point and joint angle")
    ax[0, 1].set_title("tracking error e = q − q_d")
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(ex.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _sizing_table(sizing: dict, title: str) -> List[str]:
    md = [
        f"{title} × {sizing['margin']}, never below the printed beta:",
        "",
        "| joint | measured bound [N m] | printed beta | beta used |",
        "|---|---|---|---|",
    ]
    for j in range(len(sizing["beta"])):
        flag = " (raised: printed is below the measured bound)" if sizing["raised"][j] else ""
        md.append(
            f"| {j + 1} | {sizing['measured_bound'][j]:.2f} | {sizing['printed'][j]:.2f} | "
            f"{sizing['beta'][j]:.2f}{flag} |"
        )
    return md + [""]


def run_all(
    names: List[str],
    scenario: str,
    out_dir: Path,
    figures: bool = True,
    gains: Optional[str] = None,
    network: Optional[str] = None,
    half_step: Optional[bool] = None,
    beta: str = "sized",
) -> Path:
    """Run `names`, write metrics.csv, metrics.md and a figure per run into `out_dir`.
    `network`: NN + VS's weight file; `half_step`: override every run's half-step
    prediction (False: the textbook laws); `beta`: the dissertation's law's beta,
    "sized" (the measured torque-error bound x BETA_MARGIN, never below the printed
    one; for NN + VS, the network's error) or "printed" ([2, 20, 20, 2, 6.67, 4] N m, §7.2)."""
    if beta not in ("sized", "printed"):
        raise ValueError(f"beta: '{beta}' is not 'sized' or 'printed'")
    out_dir.mkdir(parents=True, exist_ok=True)
    sizing = sizing_nn = None
    sized = beta == "sized"
    if sized and any(EXPERIMENTS[n].controller == "ctpid_vs" and EXPERIMENTS[n].law == "thesis" for n in names):
        sizing = size_beta(scenario)
    if sized and any(EXPERIMENTS[n].controller == "nn_vs" for n in names):
        sizing_nn = size_beta_nn(scenario, network=network)
    md = [
        f"# densort experiments, scenario '{scenario}'"
        + (f", gains {gains}" if gains else "")
        + (f", network {network}" if network else "")
        + ("" if half_step is None else f", half-step prediction {'on' if half_step else 'off'}")
        + ("" if sized else ", the printed beta"),
        "",
    ]
    if sizing is not None:
        md += _sizing_table(
            sizing, "beta of the dissertation's law (§7.2): measured bound of tau − tau_hat (2 s moves)"
        )
    if sizing_nn is not None:
        md += _sizing_table(
            sizing_nn,
            "beta for NN + VS (§7.3): measured bound of tau − f_hat, the network's approximation error (2 s moves)",
        )
    logs, betas = {}, {}
    with open(out_dir / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["experiment", "joint", "peak_deg", "rms_deg", "settling_s", "peak_tau_Nm", "chatter_Nm"])
        for name in names:
            sz = sizing_nn if EXPERIMENTS[name].controller == "nn_vs" else sizing
            use = sz if EXPERIMENTS[name].law == "thesis" else None
            res = run_experiment(
                name,
                scenario,
                beta=None if use is None else use["beta"],
                gains=gains,
                network=network,
                half_step=half_step,
            )
            logs[name] = res["log"]
            betas[name] = res["vs_beta"]
            for r in res["metrics"]:
                w.writerow(
                    [
                        name,
                        r["joint"],
                        f"{r['peak_deg']:.6f}",
                        f"{r['rms_deg']:.6f}",
                        f"{r['settling_s']:.3f}",
                        f"{r['peak_tau_Nm']:.4f}",
                        f"{r['chatter_Nm']:.6g}",
                    ]
                )
            md.append(metrics_markdown(name, res["metrics"]))
            if figures:
                plot_experiment(res, out_dir / f"{name}.png")
                md.append(f"![{name}]({name}.png)\n")
    if gains is None and half_step is None and sized and "ctpid_vs_2s" in logs:
        from .lyapunov import report

        md += report(logs, betas, scenario, out_dir / "lyapunov.png" if figures else None)
    (out_dir / "metrics.md").write_text("\n".join(md))
    return out_dir


def add_cli(sub) -> None:
    p = sub.add_parser("experiment", help="run the dissertation's experiments in simulation (docs/experiments.md)")
    p.add_argument(
        "name",
        help="experiment name, 'nn_vs' (both NN + VS runs), 'all' (densort's variant), or "
        "'thesis-exact' (every figure of chapters 3 and 7 under the dissertation's conditions): "
        + ", ".join(EXPERIMENTS),
    )
    p.add_argument("--scenario", default="thesis", help="scenario name (data/scenarios) or YAML path")
    p.add_argument("--out", default="out/experiments", help="output folder (a sub-folder per scenario)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument(
        "--gains",
        default=None,
        help="gains file for the certified runs (e.g. from `densort lmi design`); default gains/certified.yaml",
    )
    p.add_argument(
        "--network",
        default=None,
        metavar="FILE",
        help=f"weight file for NN + VS (default data/{NETWORK}); beta is sized for it",
    )
    p.add_argument(
        "--half-step",
        choices=["on", "off"],
        default=None,
        help="the controller's half-step prediction (off: the textbook laws (3.1), (3.5)); default: each "
        "experiment's own (on)",
    )
    p.add_argument(
        "--beta",
        choices=["sized", "printed"],
        default="sized",
        help="the dissertation's VS law's beta: sized above the measured torque error (default) or as "
        "printed in §7.2, [2, 20, 20, 2, 6.67, 4] N m",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="YAML",
        help="thesis-exact: its configuration (default data/experiments/thesis_exact.yaml)",
    )
    p.add_argument(
        "--sync-doc",
        default=None,
        metavar="MD",
        help="thesis-exact: rewrite the generated claims block of this document (docs/experiments.md)",
    )
    p.set_defaults(func=_cli)


def _cli(args: argparse.Namespace) -> int:
    if args.name == "thesis-exact":
        from . import thesis_exact

        if args.gains or args.network or args.half_step or args.scenario != "thesis" or args.beta != "sized":
            raise ValueError(
                "thesis-exact takes its settings from its configuration (--config), "
                "not --gains/--network/--half-step/--scenario/--beta"
            )
        if args.sync_doc:
            thesis_exact.doc_block(Path(args.sync_doc).read_text())  # refuse a document without the block first
        out = thesis_exact.run(
            Path(args.out) / "thesis_exact", config=args.config, figures=not args.no_figures, sync=args.sync_doc
        )
        print((out / "claims.md").read_text())
        print(
            f"wrote {out / 'claims.md'}, {out / 'claims.json'}, {out / 'metrics.csv'}"
            + ("" if args.no_figures else " and the figures")
        )
        return 0
    if args.config or args.sync_doc:
        raise ValueError("--config and --sync-doc go with thesis-exact")
    if args.network is not None and not Path(args.network).is_file():
        raise ValueError(f"--network {args.network}: no such file")
    names = (
        list(EXPERIMENTS) if args.name == "all" else ["nn_vs_2s", "nn_vs_10s"] if args.name == "nn_vs" else [args.name]
    )
    for n in names:
        if n not in EXPERIMENTS:
            raise ValueError(f"unknown experiment '{n}'; choose from {', '.join(EXPERIMENTS)} or 'all'")
    scenario_path(args.scenario)
    out = run_all(
        names,
        args.scenario,
        Path(args.out) / Path(args.scenario).stem,
        figures=not args.no_figures,
        gains=args.gains,
        network=args.network,
        half_step=None if args.half_step is None else args.half_step == "on",
        beta=args.beta,
    )
    print((out / "metrics.md").read_text())
    print(f"wrote {out / 'metrics.md'}, {out / 'metrics.csv'}" + ("" if args.no_figures else " and figures"))
    return 0
