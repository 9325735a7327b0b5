"""The dissertation's experiments as it ran them: a figure for each figure of its
chapters 3 and 7, under its conditions, and every claim it makes about them
checked against the run (docs/experiments.md, "As the dissertation ran them").

Conditions (data/experiments/thesis_exact.yaml, every setting a field):
- the timelines and hold lengths of §7.1-7.3 (records of 40 / 80 s for CT + PID,
  30 / 60 s for the VS and NN runs);
- the dissertation's gains as printed: §7.1 PID, F and alpha of (7.1)-(7.2), the
  printed beta = [2, 20, 20, 2, 6.67, 4] N m and App. E's delta = 1e-13, the VS
  term added to the torque (§7.2);
- the textbook sampled laws (3.1), (3.5): no half-step prediction;
- App. A's DH model where the dissertation used one: as the controller's model of
  every run (scenarios/thesis_dh.yaml), and as both plant and model of its own
  open-loop simulation (§3.2, scenarios/thesis_dh_exact.yaml, toolbox angles);
- NN + VS with the dissertation's own nets, trained on its sweep (docs/nn.md).

The same claims are evaluated on densort's own variant (the runs of
``densort experiment all``: half-step prediction, the certified VS law, the
rigid-body-head network, 8 / 20 s holds) beside them.

Run: ``densort experiment thesis-exact --out docs/experiments`` (about a minute;
the nets are trained separately: ``densort nn train --arch thesis``, docs/nn.md).
Writes into ``OUT/thesis_exact``: a figure per dissertation figure (fig3_1.png ...
fig7_15.png), metrics.csv, claims.md and claims.json (every row, the measured
values it was judged on, and the provenance: the configuration, the networks and
the source they came from, by SHA-256).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import subprocess
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np
import yaml

from densort import _core, nn
from densort._version import __version__
from densort.control.laws import KINDS, NETWORK
from densort.control.trajectory import thesis_timeline
from densort.errors import ConfigError
from densort.model.data import data_path
from densort.sim.lockstep import simulate
from densort.sim.tracking import settling_per_move
from densort.study import experiments as ex
from densort.study import thesis_figures as figs
from densort.study.catalog import EXPERIMENTS

CONFIG = "experiments/thesis_exact.yaml"
SOURCES = (
    "study/thesis_exact.py",
    "study/experiments.py",
    "sim/lockstep.py",
    "nn/__init__.py",
)  # python/densort files whose hash goes into provenance


# ---------------------------------------------------------------- configuration
@dataclasses.dataclass
class Run:
    name: str
    figures: List[str]
    controller: str
    scenario: str
    gains: str
    beta: object  # "printed", "sized" or a list [N m]
    boundary_layer: float
    half_step_prediction: bool
    warmup_s: float
    start_deg: List[float]
    step_deg: float
    network: str
    t_move: Optional[float] = None
    move_s: Optional[float] = None
    hold_s: Optional[float] = None
    record_s: Optional[float] = None
    open_loop: Optional[dict] = None


_RUN_KEYS = {f.name for f in dataclasses.fields(Run)} - {"name"}


def load_config(path=None) -> dict:
    """The configuration, runs merged with the defaults; refuses unknown keys by name."""
    path = Path(path) if path else data_path(CONFIG)
    try:
        cfg = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: {e}") from e
    if not isinstance(cfg, dict) or not isinstance(cfg.get("runs"), dict):
        raise ConfigError(f"{path}: expected a mapping with 'defaults', 'runs', 'networks', 'settle_band_deg'")
    unknown = set(cfg) - {"defaults", "runs", "networks", "settle_band_deg"}
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)}")
    defaults = cfg.get("defaults") or {}
    runs = {}
    for name, r in cfg["runs"].items():
        merged = {**defaults, **(r or {})}
        bad = set(merged) - _RUN_KEYS
        if bad:
            raise ConfigError(f"{path}: runs.{name}: unknown key(s) {sorted(bad)}")
        merged.setdefault("figures", [])
        try:
            run = Run(name=name, **merged)
        except TypeError as e:
            raise ConfigError(f"{path}: runs.{name}: {e}") from e
        if run.open_loop is None and None in (run.t_move, run.move_s, run.hold_s, run.record_s):
            raise ConfigError(f"{path}: runs.{name}: needs t_move, move_s, hold_s and record_s (or open_loop)")
        if run.controller not in KINDS:
            raise ConfigError(f"{path}: runs.{name}.controller: '{run.controller}' is not one of {sorted(KINDS)}")
        runs[name] = run
    band = float(cfg.get("settle_band_deg", 0.9))
    if not band > 0:
        raise ConfigError(f"{path}: settle_band_deg must be > 0")
    return {
        "path": str(path),
        "runs": runs,
        "networks": cfg.get("networks") or {},
        "settle_band_deg": band,
        "text": Path(path).read_text(),
    }


def _gains(run: Run, beta=None):
    pid, vs, _ = _core.load_gains(str(data_path(run.gains)))
    if run.beta == "printed":
        b = vs.beta
    elif run.beta == "sized":
        b = beta
    else:
        b = np.asarray(run.beta, float)
    vs = _core.VsGains(F=vs.F, alpha=vs.alpha, beta=b, boundary_layer=float(run.boundary_layer), injection=vs.injection)
    return pid, vs


def simulate_run(run: Run, beta=None) -> dict:
    """One configured run; the log dict of experiments.simulate (record time)."""
    pid, vs = _gains(run, beta)
    net = str(data_path(run.network)) if run.controller == "nn_vs" else None
    if run.open_loop is not None:
        ol = run.open_loop
        return simulate(
            run.scenario,
            run.controller,
            float(ol["move_s"]),
            pid,
            vs,
            open_loop_error=float(ol["initial_error_deg"]),
            open_loop_ref0_deg=ol["ref0_deg"],
            half_step=run.half_step_prediction,
        )
    sched = thesis_timeline(run.t_move, run.move_s, run.hold_s, run.record_s, run.start_deg, run.step_deg)
    return simulate(
        run.scenario,
        run.controller,
        run.move_s,
        pid,
        vs,
        warmup=run.warmup_s,
        network=net,
        half_step=run.half_step_prediction,
        schedule=sched,
        start_deg=run.start_deg,
    )


# ---------------------------------------------------------------- what is measured
def measure(
    log: dict, band_deg: float, scenario: str, controller: str, network: Optional[str] = None, pid=None
) -> dict:
    """Per joint (lists of 6): peak |e| [deg], settling after each move to `band_deg`
    [s] (inf: not settled before the hold's end) and each window's length, the steady
    error (largest |e| over the last second of each hold) [deg], |e| at the end
    [deg], peak |tau| [N m], the largest torque error |tau - tau_hat| [N m] and, for
    NN + VS, the network's approximation error at the points where the controller
    evaluated it [N m]."""
    e = np.degrees(log["q_true"] - log["q_ref"])
    t = log["t"]
    out = {
        "peak_deg": np.abs(e).max(0),
        "end_deg": np.abs(e[-1]),
        "peak_tau_Nm": np.abs(log["tau_cmd"]).max(0),
        "tau_error_Nm": np.abs(log["tau_error"]).max(0),
        "faulted": bool(log["faulted"]),
        "saturated": bool(np.asarray(log["saturated"]).any()),
    }
    sett = settling_per_move(log, band_deg)
    out["settling_s"] = [s for s in sett]
    out["window_s"] = [hold_end - end for (_, end, hold_end) in log["windows"]]
    steady = np.zeros(e.shape[1])
    for _, end, hold_end in log["windows"]:
        w = (t >= hold_end - 1.0) & (t < hold_end) & (t >= end)
        if w.any():
            steady = np.maximum(steady, np.abs(e[w]).max(0))
    out["steady_deg"] = steady
    # within 0.1 deg from the start for how long (the open loop's drift)
    outside = np.abs(e).max(1) > 0.1
    out["on_track_s"] = float(t[np.argmax(outside)]) if outside.any() else float(t[-1])
    if controller == "nn_vs" and network:
        out["nn_error_Nm"] = ex.network_error(log, scenario, network, pid)
    return {
        k: (
            np.asarray(v).tolist()
            if isinstance(v, np.ndarray)
            else [np.asarray(x).tolist() for x in v]
            if k == "settling_s"
            else v
        )
        for k, v in out.items()
    }


# ---------------------------------------------------------------- the claims
AGREES, DIFFERS, REFUTED, NOT_RUN = "agrees", "differs", "refuted", "not run"


@dataclasses.dataclass
class Claim:
    id: str
    source: str  # section and figure of the dissertation
    text: str  # what the dissertation says
    check: Callable  # (runs: {key: measured}) -> (holds: bool, measured: str)
    on_fail: str  # DIFFERS or REFUTED when it does not hold
    why: str  # the reason when it does not hold (docs/experiments.md discusses it)


def _j(v, p=2):
    return ", ".join(f"{x:.{p}f}" if np.isfinite(x) else "∞" for x in v)


def _approx(x, ref, tol=0.25):
    """≈ ref, read off a figure: within ±tol (25 %)."""
    return abs(x - ref) <= tol * ref


def _smallest(v, k=2):
    return sorted(int(i) + 1 for i in np.argsort(v)[:k])


def _largest(v, k=2):
    return sorted(int(i) + 1 for i in np.argsort(v)[-k:])


def _claims(band: float, reported_R) -> List[Claim]:
    B = [2, 20, 20, 2, 6.67, 4]

    def pk(r, key):
        return np.array(r[key]["peak_deg"])

    def back(r, key):  # settling after the return move (the longer window)
        return np.array(r[key]["settling_s"][-1]), r[key]["window_s"][-1]

    def c_follow(r):
        m = r["open_loop_no_error"]
        return max(m["peak_deg"]) < 0.1, f"peak |e| {_j(m['peak_deg'], 3)}°; within 0.1° for {m['on_track_s']:.2f} s"

    def c_grow60(r):
        m = r["open_loop"]
        return m["end_deg"][5] > 60.0, f"|e| at 10 s: {_j(m['end_deg'], 1)}° (joint 6: {m['end_deg'][5]:.1f}°)"

    def c_grow(r):
        m = r["open_loop"]
        return max(m["end_deg"]) > 1.0 + 1e-6 and max(
            m["peak_deg"]
        ) > 5.0, f"peak |e| {_j(m['peak_deg'], 1)}° from a 1° start"

    def c_stable(key):
        def f(r):
            m = r[key]
            ok = not m["faulted"] and all(s < m["peak_deg"][j] for j, s in enumerate(m["end_deg"]))
            return ok, f"|e| at the end {_j(m['end_deg'])}° against peaks {_j(m['peak_deg'])}°" + (
                ", faulted" if m["faulted"] else ""
            )

        return f

    def c_best13(key, ref):
        def f(r):
            p = pk(r, key)
            s = _smallest(p)
            return s == [1, 3] and all(_approx(p[j], ref) for j in (0, 2)), f"peaks {_j(p)}°; smallest on joints {s}"

        return f

    def c_wrist10(r):
        p = pk(r, "ctpid_2s")
        return all(_approx(p[j], 10.0) for j in (3, 4, 5)), f"joints 4-6: {_j(p[3:])}°"

    def c_settle_slow(key, slow, window_claim):
        def f(r):
            s, w = back(r, key)
            fast = [j for j in range(6) if j + 1 not in slow]
            ok = all(s[j - 1] > window_claim for j in slow) and max(s[j] for j in fast) < min(s[j - 1] for j in slow)
            return ok, f"settling to {band}° after the return move [s]: {_j(s, 1)} (∞: not within the {w:.0f} s left)"

        return f

    def c_slower_better(key2, key10):
        def f(r):
            a, b = pk(r, key2), pk(r, key10)
            return bool(np.all(b < a)), f"peaks 10 s {_j(b)}° against 2 s {_j(a)}°"

        return f

    def c_below(key, bound):
        def f(r):
            p = pk(r, key)
            return bool(np.all(p < bound)), f"peaks {_j(p)}°"

        return f

    def c_settle(key, bound):
        def f(r):
            s = np.maximum(*[np.array(x) for x in r[key]["settling_s"]])
            return bool(np.all(s < bound)), f"settling to {band}° (worse of the two moves) {_j(s)} s"

        return f

    def c_much_better(key, ref):
        def f(r):
            a, b = pk(r, key), pk(r, ref)
            ratio = a / b
            return bool(np.all(ratio <= 0.2)), f"peak ratios to CT + PID {_j(ratio, 3)}"

        return f

    def c_tau_err(r):
        # w = tau - tau_hat "for the same trajectory" (§3.2.1), along the CT + PID 2 s run: the VS
        # runs' own value (also given) is inflated by the chattering accelerations at delta = 1e-13
        e = np.array(r["ctpid_2s"]["tau_error_Nm"])
        v = np.array(r["vs_2s"]["tau_error_Nm"])
        return bool(np.all(e < B)), f"max |τ − τ̂| {_j(e)} N m (CT + PID, 2 s; in the VS run {_j(v)}) against β {_j(B)}"

    def c_nn_err(r):
        e = np.array(r["nn_2s"].get("nn_error_Nm", [np.nan] * 6))
        return bool(np.all(e < B)), f"max |f − f̂| {_j(e)} N m against β {_j(B)}"

    def c_R(i, method):
        def f(r):
            if "nets" not in r:
                return None, "densort's variant runs its own network (docs/nn.md)"
            R = r["nets"].get(method)
            if R is None:
                return None, "no network"
            x = R["pooled"][i]
            return x >= reported_R[i] - 0.005, (
                f"pooled R on its training sweep {x:.5f} (reported {reported_R[i]}, "
                f"difference {x - reported_R[i]:+.4f})"
            )

        return f

    def c_nn_bounds(r):
        p = pk(r, "nn_2s")
        ok = all(p[j] < (3.0 if j in (3, 5) else 1.5) for j in range(6))
        return ok, f"peaks {_j(p)}°"

    def c_nn_worst(r):
        p = pk(r, "nn_2s")
        return _largest(p) == [4, 6], f"largest peaks on joints {_largest(p)} ({_j(p)}°)"

    def c_nn_steady(r):
        m = r["nn_2s"]
        return max(m["steady_deg"]) < 0.1, f"largest |e| over the last second of each hold {_j(m['steady_deg'], 3)}°"

    sim = "the simulated plant is densort's estimate (docs/model.md), not the VP6242 the dissertation measured"
    return [
        Claim(
            "3.2-exact",
            "§3.2",
            "With an exact model and θ(0) = θd(0), the torque (3.1) makes the arm follow the trajectory",
            c_follow,
            DIFFERS,
            "sampled at 1 kHz with the torque held over each period, the open loop departs: the arm starts "
            "upright, where the error dynamics are unstable (an inverted pendulum), and the zero-order hold's "
            "residue grows; the claim is the continuous-time one",
        ),
        Claim(
            "3.2-grow",
            "§3.2, Figs. 3.4-3.5",
            "A 1° initial error is not corrected: the error grows",
            c_grow,
            REFUTED,
            "the open loop would have to correct the error",
        ),
        Claim(
            "3.2-60",
            "§3.2, Fig. 3.5",
            "The error passes 60° on joint 6 by the end of the 10 s trajectory",
            c_grow60,
            DIFFERS,
            "App. A leaves the inertias symbolic: with densort's estimates nothing but the coupling acts on "
            "joint 6 (its axis is vertical at the start and gravity has no moment about it), so its error "
            "stays near its initial 1°; joints 2-5 carry the divergence",
        ),
        Claim(
            "7.1-stable",
            "§7.1, Fig. 7.2",
            "CT + PID, 2 s moves: every joint is stable",
            c_stable("ctpid_2s"),
            REFUTED,
            "CT + PID would have to diverge or fault",
        ),
        Claim(
            "7.1-best13",
            "§7.1, Fig. 7.2",
            "Joints 1 and 3 have the smallest peaks, about 7.5°",
            c_best13("ctpid_2s", 7.5),
            DIFFERS,
            sim + "; the wrist's small inertia (mostly reflected rotor inertia) turns the model's torque error "
            "into large acceleration errors",
        ),
        Claim(
            "7.1-wrist",
            "§7.1, Fig. 7.2",
            "Joints 4, 5 and 6 peak at about 10°",
            c_wrist10,
            DIFFERS,
            sim + "; the thesis scenario's 10-20 % inertia errors, missing friction and 1 kg payload are a guess "
            "at the real model error",
        ),
        Claim(
            "7.1-settle",
            "§7.1, Fig. 7.2",
            f"Joints 1 and 3 settle fast; joints 2, 4, 5 and 6 take more than 20 s (band {band}°)",
            c_settle_slow("ctpid_2s", [2, 4, 5, 6], 20.0),
            DIFFERS,
            "the integral pole of s³ + 80 s² + 80 s + 4 (−0.053 1/s, a 19 s time constant) sets every joint's "
            "settling; which joints need it depends on each joint's share of the model error",
        ),
        Claim(
            "7.1-smoother",
            "§7.1, Fig. 7.3",
            "10 s moves give smaller errors than 2 s moves",
            c_slower_better("ctpid_2s", "ctpid_10s"),
            DIFFERS,
            "the CT + PID errors here are set by the static (gravity and friction) part of the model error, "
            "which a slower move does not reduce",
        ),
        Claim(
            "7.1-best13-10",
            "§7.1, Fig. 7.3",
            "10 s moves: joints 1 and 3 again best, about 7.5° at worst",
            c_best13("ctpid_10s", 7.5),
            DIFFERS,
            sim,
        ),
        Claim(
            "7.1-settle-10",
            "§7.1, Fig. 7.3",
            "10 s moves: joints 2, 4, 5 and 6 have not reached the target 30 s after the move",
            c_settle_slow("ctpid_10s", [2, 4, 5, 6], 28.0),
            DIFFERS,
            "as for Fig. 7.2; only 28 s of the record follow the return move",
        ),
        Claim(
            "7.2-peaks",
            "§7.2, Fig. 7.5",
            "CT + PID + VS, 2 s moves: every peak below 2.5°",
            c_below("vs_2s", 2.5),
            DIFFERS,
            sim,
        ),
        Claim(
            "7.2-settle",
            "§7.2, Fig. 7.5",
            f"Every joint settles in less than 2.5 s (band {band}°)",
            c_settle("vs_2s", 2.5),
            DIFFERS,
            sim,
        ),
        Claim(
            "7.2-better",
            "§7.2, Fig. 7.5",
            "Much better than CT + PID (here: every peak at most 1/5 of CT + PID's)",
            c_much_better("vs_2s", "ctpid_2s"),
            DIFFERS,
            "the ratio is CT + PID's error against the VS law's, and CT + PID's is set by the model error the "
            "simulation can only guess: a joint it serves well here (joint 2) leaves the VS law little to improve",
        ),
        Claim(
            "7.2-peaks-10",
            "§7.2, Fig. 7.6",
            "10 s moves: every peak below 1°",
            c_below("vs_10s", 1.0),
            DIFFERS,
            sim + "; with δ = 1e-13 the law chatters at the loop rate and its peaks depend on such details",
        ),
        Claim(
            "7.2-better-10",
            "§7.2, Fig. 7.6",
            "10 s moves do better still than 2 s moves",
            c_slower_better("vs_2s", "vs_10s"),
            DIFFERS,
            sim,
        ),
        Claim(
            "7.2-beta",
            "§7.2",
            "The torque error τ − τ̂ stayed below β = [2, 20, 20, 2, 6.67, 4] N m",
            c_tau_err,
            DIFFERS,
            "joint 1's error here is mostly the friction the controller's model lacks (the plant's Coulomb "
            "2 N m plus viscous), which the printed 2 N m does not cover",
        ),
        Claim(
            "7.3-R1-gd",
            "§7.3.1, Fig. 7.9",
            "Net 1 (joints 1-3), plain gradient descent at 0.005: R = 0.9899",
            c_R(0, "gd"),
            DIFFERS,
            "plain gradient descent at this learning rate converges slowly (docs/nn.md)",
        ),
        Claim(
            "7.3-R2-gd",
            "§7.3.1, Fig. 7.12",
            "Net 2 (joints 4-6), plain gradient descent at 0.001: R = 0.9990",
            c_R(1, "gd"),
            DIFFERS,
            "plain gradient descent at this learning rate converges slowly (docs/nn.md)",
        ),
        Claim(
            "7.3-R1-lm",
            "§7.3.1, Fig. 7.9",
            "Net 1 reaches R = 0.9899 (here by Levenberg-Marquardt)",
            c_R(0, "lm"),
            DIFFERS,
            "the Levenberg-Marquardt fit stalled (docs/nn.md)",
        ),
        Claim(
            "7.3-R2-lm",
            "§7.3.1, Fig. 7.12",
            "Net 2 reaches R = 0.9990 (here by Levenberg-Marquardt)",
            c_R(1, "lm"),
            DIFFERS,
            "the Levenberg-Marquardt fit stalled (docs/nn.md)",
        ),
        Claim(
            "7.3-beta",
            "§7.3.2",
            "The network's torque error stayed below β = [2, 20, 20, 2, 6.67, 4] N m",
            c_nn_err,
            DIFFERS,
            "nets trained on one sweep (joint 5 held at 100°, every velocity of one sign) extrapolate on the "
            "45° moves; the error they make there is what β must cover",
        ),
        Claim(
            "7.3-peaks",
            "§7.3.2, Fig. 7.14",
            "NN + VS, 2 s moves: joints 4 and 6 below 3°, the others below 1.5°",
            c_nn_bounds,
            DIFFERS,
            "as for the network's error above",
        ),
        Claim(
            "7.3-worst",
            "§7.3.2, Fig. 7.14",
            "Joints 4 and 6 are the worst",
            c_nn_worst,
            DIFFERS,
            "which joints the network serves worst depends on its training data and its fit",
        ),
        Claim(
            "7.3-better",
            "§7.3.2, Fig. 7.14",
            "Much better than CT + PID (every peak at most 1/5 of CT + PID's)",
            c_much_better("nn_2s", "ctpid_2s"),
            DIFFERS,
            "as for the network's error above",
        ),
        Claim(
            "7.3-steady",
            "§7.3.2, Fig. 7.14",
            "Steady-state error practically zero (here: below 0.1° over the last second of each hold)",
            c_nn_steady,
            DIFFERS,
            "as for the network's error above",
        ),
        Claim(
            "7.3-peaks-10",
            "§7.3.2, Fig. 7.15",
            "10 s moves: every peak below 1°",
            c_below("nn_10s", 1.0),
            DIFFERS,
            "as for the network's error above",
        ),
        Claim(
            "7.3-better-10",
            "§7.3.2, Fig. 7.15",
            "10 s moves do better than 2 s moves",
            c_slower_better("nn_2s", "nn_10s"),
            DIFFERS,
            "the peaks are set by the network's error along each trajectory, which a slower move need not "
            "lower on every joint",
        ),
    ]


def evaluate_claims(runs: Dict[str, dict], band: float, reported_R) -> List[dict]:
    """Each claim on one set of measured runs: {id, source, text, verdict, measured, reason}."""
    rows = []
    for c in _claims(band, reported_R):
        try:
            holds, measured = c.check(runs)
        except KeyError as e:
            holds, measured = None, f"run {e} not available"
        if holds is None:
            verdict, reason = NOT_RUN, measured
        elif holds:
            verdict, reason = AGREES, "holds in the simulation"
        else:
            verdict, reason = c.on_fail, c.why
        rows.append(
            {"id": c.id, "source": c.source, "text": c.text, "verdict": verdict, "measured": measured, "reason": reason}
        )
    return rows


# keys the claims use -> run names: the thesis-exact configuration and densort's variant (experiments.EXPERIMENTS)
EXACT_KEYS = {
    "open_loop": "fig3_open_loop",
    "open_loop_no_error": "fig3_open_loop_no_error",
    "ctpid_2s": "fig7_2",
    "ctpid_10s": "fig7_3",
    "vs_2s": "fig7_5",
    "vs_10s": "fig7_6",
    "nn_2s": "fig7_14",
    "nn_10s": "fig7_15",
}
VARIANT_KEYS = {
    "open_loop": "ct_open_loop",
    "open_loop_no_error": "ct_open_loop_no_error",
    "ctpid_2s": "ctpid_2s",
    "ctpid_10s": "ctpid_10s",
    "vs_2s": "ctpid_vs_2s",
    "vs_10s": "ctpid_vs_10s",
    "nn_2s": "nn_vs_2s",
    "nn_10s": "nn_vs_10s",
}


# ---------------------------------------------------------------- the networks (§7.3.1)
def network_fit(path, data: dict) -> dict:
    """Pooled R per net and R per joint of a weight file on a dataset, through the C++
    inference; and the estimate itself (for Figs. 7.9 / 7.12)."""
    r = nn.evaluate(path, data, split=None)
    X = np.concatenate([data["q"], data["qd"], data["qdd"]], axis=1)
    return {
        "pooled": [p["R_pooled"] for p in r["pooled"]],
        "R": r["R"].tolist(),
        "rms": r["rms"].tolist(),
        "estimate": _core.NeuralInverseModel(str(path)).tau_batch(X),
    }


# ---------------------------------------------------------------- provenance
def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def provenance(cfg: dict) -> dict:
    """What the run was made from: the configuration and the networks by SHA-256, the
    Python sources of this reproduction, the densort version and (if in a git checkout) the commit."""
    here = Path(__file__).resolve().parents[1]  # the package
    nets = {k: _sha(data_path(v)) for k, v in cfg["networks"].items() if k in ("gd", "lm")}
    runs_nets = sorted({r.network for r in cfg["runs"].values()})
    commit = None
    try:
        commit = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "command": "densort experiment thesis-exact",
        "config_sha256": hashlib.sha256(cfg["text"].encode()).hexdigest(),
        "networks_sha256": nets,
        "run_networks_sha256": {n: _sha(data_path(n)) for n in runs_nets},
        "sources_sha256": {f: _sha(here / f) for f in SOURCES},
        "densort_version": __version__,
        "git_commit": commit,
    }


# ---------------------------------------------------------------- the whole reproduction
def _variant_runs(band: float):
    """densort's variant of the runs (densort.study.experiments): ({claim key: measures}, {run: measures})."""
    var_keyed, var = {}, {}
    beta_nn = ex.size_beta_nn("thesis")["beta"]
    for key, name in VARIANT_KEYS.items():
        e = EXPERIMENTS[name]
        res = ex.run_experiment(name, "thesis", beta=beta_nn if e.controller == "nn_vs" else None)
        pid, _ = ex.vs_gains(e, beta_nn if e.controller == "nn_vs" else None)
        sc = "exact" if e.open_loop_error is not None else "thesis"
        var[name] = measure(
            res["log"],
            band,
            sc,
            e.controller,
            str(data_path(NETWORK)) if e.controller == "nn_vs" else None,
            pid,
        )
        var_keyed[key] = var[name]
    return var_keyed, var


def run(out_dir, config=None, figures: bool = True, variant: bool = True, sync: Optional[str] = None) -> Path:
    """Every configured run, both sets of claims, the figures; returns out_dir.
    `sync`: a document whose generated claims block to rewrite (docs/experiments.md)."""
    cfg = load_config(config)
    band = cfg["settle_band_deg"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    reported = cfg["networks"].get("reported_R", [0.9899, 0.9990])

    # the thesis-exact runs
    logs, exact = {}, {}
    for name, r in cfg["runs"].items():
        log = simulate_run(r)
        logs[name] = log
        pid, _ = _gains(r)
        exact[name] = measure(
            log,
            band,
            r.scenario,
            r.controller,
            str(data_path(r.network)) if r.controller == "nn_vs" else None,
            pid,
        )
    exact_keyed = {k: exact[v] for k, v in EXACT_KEYS.items() if v in exact}

    # the dissertation's nets on its sweep (Figs. 7.8-7.12) and their pooled R
    sweep = nn.collect_sweep("thesis")
    nets = {m: network_fit(data_path(p), sweep) for m, p in cfg["networks"].items() if m in ("gd", "lm")}
    exact_keyed["nets"] = nets
    # held out: the same sweep backwards (data of the same kind the nets did not see), R per joint
    held = nn.collect_sweep("thesis", reverse=True)
    nets_record = {}
    for m, f in nets.items():
        h = network_fit(data_path(cfg["networks"][m]), held)
        nets_record[m] = {
            **{k: v for k, v in f.items() if k != "estimate"},
            "held_out": {
                "data": "the sweep reversed (nn.collect_sweep(reverse=True))",
                "pooled": h["pooled"],
                "R": h["R"],
                "rms": h["rms"],
            },
        }

    var_keyed, var = _variant_runs(band) if variant else ({}, {})  # densort's variant
    rows_exact = evaluate_claims(exact_keyed, band, reported)
    rows_var = evaluate_claims(var_keyed, band, reported) if variant else []
    record = {
        "provenance": provenance(cfg),
        "settle_band_deg": band,
        "runs": exact,
        "variant_runs": var,
        "networks": nets_record,
        "claims": rows_exact,
        "variant_claims": rows_var,
        "figures": {},
    }
    if figures:
        record["figures"] = figs.write_all(out, cfg, logs, sweep, nets)
    _write_metrics_csv(out / "metrics.csv", exact, var)
    (out / "claims.json").write_text(json.dumps(record, indent=1, default=_json_default))
    (out / "claims.md").write_text(claims_markdown(record))
    if sync:
        sync_doc(sync, record)
    return out


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


def _write_metrics_csv(path, exact: dict, var: dict) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "conditions",
                "run",
                "joint",
                "peak_deg",
                "settling_up_s",
                "settling_back_s",
                "steady_deg",
                "end_deg",
                "peak_tau_Nm",
                "tau_error_Nm",
            ]
        )
        for cond, runs in (("thesis-exact", exact), ("densort", var)):
            for name, m in runs.items():
                for j in range(6):
                    s = m["settling_s"]
                    w.writerow(
                        [
                            cond,
                            name,
                            j + 1,
                            f"{m['peak_deg'][j]:.6f}",
                            f"{s[0][j]:.3f}" if len(s) > 1 else "",
                            f"{s[-1][j]:.3f}" if s else "",
                            f"{m['steady_deg'][j]:.6f}",
                            f"{m['end_deg'][j]:.6f}",
                            f"{m['peak_tau_Nm'][j]:.4f}",
                            f"{m['tau_error_Nm'][j]:.4f}",
                        ]
                    )


def read_metrics_csv(path) -> Dict[str, Dict[str, List[dict]]]:
    """metrics.csv: {conditions: {run: [row per joint]}} with floats."""
    out: Dict[str, Dict[str, List[dict]]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row = {k: (float(v) if v not in ("",) else None) for k, v in r.items() if k not in ("conditions", "run")}
            out.setdefault(r["conditions"], {}).setdefault(r["run"], []).append(row)
    return out


DOC_BEGIN = "<!-- thesis-exact claims: generated by `densort experiment thesis-exact --sync-doc`; do not edit -->"
DOC_END = "<!-- end of the generated claims -->"


def claims_table(record: dict) -> str:
    """The claims as a markdown table: both conditions side by side."""
    var = {r["id"]: r for r in record.get("variant_claims", [])}
    md = [
        "| claim | dissertation | thesis-exact | measured (thesis-exact) | reason | densort's variant | "
        "measured (variant) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in record["claims"]:
        v = var.get(r["id"], {})
        md.append(
            f"| {r['id']} ({r['source']}) | {r['text']} | **{r['verdict']}** | {r['measured']} | "
            f"{r['reason']} | {v.get('verdict', '')} | {v.get('measured', '')} |"
        )
    return "\n".join(md) + "\n"


def claims_markdown(record: dict) -> str:
    band = record["settle_band_deg"]
    prov = record["provenance"]
    md = [
        "# The dissertation's claims against the simulation",
        "",
        "Generated by `densort experiment thesis-exact` (docs/experiments.md). Each claim of chapters 3 and 7 is "
        "judged on the run under the dissertation's conditions (thesis-exact) and on densort's own variant: "
        "**agrees** (it holds in the simulation), **differs** (it does not, for a reason that lies in what the "
        "simulation cannot know: the hardware, its parameters), **refuted** (it does not, although the "
        "simulation has what the claim rests on). "
        f"Settling band: {band}° (2 % of the 45° step). Provenance: configuration sha256 "
        f"`{prov['config_sha256'][:12]}`, densort {prov['densort_version']}"
        + (f", commit `{prov['git_commit'][:10]}`" if prov.get("git_commit") else "")
        + ".",
        "",
        claims_table(record),
        "## Figures",
        "",
        "| dissertation | file | what it shows |",
        "|---|---|---|",
    ]
    for fig, (fname, what) in sorted(
        record.get("figures", {}).items(), key=lambda kv: [int(x) for x in kv[0].split(".")]
    ):
        md.append(f"| Fig. {fig} | [{fname}]({fname}) | {what} |")
    return "\n".join(md) + "\n"


def doc_block(doc_text: str) -> str:
    """The generated block of a document (between DOC_BEGIN and DOC_END)."""
    if DOC_BEGIN not in doc_text or DOC_END not in doc_text:
        raise ConfigError("the document has no generated thesis-exact block (markers DOC_BEGIN / DOC_END)")
    return doc_text.split(DOC_BEGIN, 1)[1].split(DOC_END, 1)[0].strip("\n") + "\n"


def sync_doc(doc_path, record: dict) -> None:
    """Rewrite the generated block of `doc_path` with this record's claims table."""
    text = Path(doc_path).read_text()
    doc_block(text)
    head, rest = text.split(DOC_BEGIN, 1)
    tail = rest.split(DOC_END, 1)[1]
    Path(doc_path).write_text(head + DOC_BEGIN + "\n" + claims_table(record) + DOC_END + tail)
