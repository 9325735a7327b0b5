"""The dissertation's experiments (SPEC §7), in simulation, lock-step at 1 kHz.

Every joint moves +45° with a quintic move, holds, and returns, from the native
start pose [0, 0, 90, 0, 0, 0]°. Timelines follow §7.1–7.2: 2 s moves start at
4 s, hold 8 s, return, hold 9 s (25 s); 10 s moves start at 4 s, hold 20 s,
return, hold 9 s (53 s).

Before the record starts the controller holds the arm for ``WARMUP`` seconds,
as on the hardware, where the controller was already holding the robot when a
set point began; without it the record would open with the start transient of
the model's gravity error, which is not what the figures show.

The VS runs use beta "as the dissertation sized it" (§7.2): the bound of the
torque error tau - tau_hat measured in the scenario, with a margin, but never
below the printed beta (:func:`size_beta`).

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
WARMUP = 5.0            # s of holding before the record
START_DEG = np.array([0, 0, 90, 0, 0, 0], float)
STEP_DEG = 45.0
SETTLE_BAND_DEG = 0.1
BETA_MARGIN = 1.2       # beta = max(printed, BETA_MARGIN * measured bound)
BOUNDARY_LAYER = 0.1    # the "_bl" variants: delta of sgn(x) ~ x / (|x| + delta)

# Dissertation's reported hardware figures, for the side-by-side tables.
THESIS_NUMBERS = {
    "ct_open_loop": "error grows past 60° on joint 6 within the 10 s trajectory (Figs. 3.2–3.5)",
    "ctpid_2s": "peaks ≈ 7.5° (joints 1, 3), ≈ 10° (joints 4–6); joints 2, 4–6 settle > 20 s (Fig. 7.2)",
    "ctpid_10s": "peaks ≈ 7.5°; joints 2, 4, 5, 6 not settled 30 s after the move (Fig. 7.3)",
    "ctpid_vs_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_10s": "every peak < 1° (Fig. 7.6)",
    "nn_vs_2s": "joints 4, 6 peak < 3°, others < 1.5° (Fig. 7.14)",
    "nn_vs_10s": "every peak < 1° (Fig. 7.15)",
}
NETWORK = "nn/default.json"   # the shipped default network (data/nn), trained by `densort nn train`


@dataclasses.dataclass
class Experiment:
    name: str
    controller: str            # "ct", "ctpid", "ctpid_vs"
    move_s: float
    title: str
    boundary_layer: Optional[float] = None   # None: the gains file's
    open_loop_error: bool = False


EXPERIMENTS: Dict[str, Experiment] = {e.name: e for e in [
    Experiment("ct_open_loop", "ct", 10.0, "Open-loop computed torque (3.1), 1° initial error, 10 s move", open_loop_error=True),
    Experiment("ctpid_2s", "ctpid", 2.0, "Computed torque + PID (3.5), 2 s moves"),
    Experiment("ctpid_10s", "ctpid", 10.0, "Computed torque + PID (3.5), 10 s moves"),
    Experiment("ctpid_vs_2s", "ctpid_vs", 2.0, "CT + PID + variable structure (§7.2), 2 s moves"),
    Experiment("ctpid_vs_10s", "ctpid_vs", 10.0, "CT + PID + variable structure (§7.2), 10 s moves"),
    Experiment("ctpid_vs_bl_2s", "ctpid_vs", 2.0, f"CT + PID + VS, boundary layer δ = {BOUNDARY_LAYER}, 2 s moves",
               boundary_layer=BOUNDARY_LAYER),
    Experiment("ctpid_vs_bl_10s", "ctpid_vs", 10.0, f"CT + PID + VS, boundary layer δ = {BOUNDARY_LAYER}, 10 s moves",
               boundary_layer=BOUNDARY_LAYER),
    Experiment("nn_vs_2s", "nn_vs", 2.0, "Neural network + VS (§7.3), 2 s moves"),
    Experiment("nn_vs_10s", "nn_vs", 10.0, "Neural network + VS (§7.3), 10 s moves"),
]}

_KIND = {"ct": _core.ControllerKind.CT, "ctpid": _core.ControllerKind.CTPID, "ctpid_vs": _core.ControllerKind.CTPID_VS,
         "nn_vs": _core.ControllerKind.NN_VS}


def scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    q = densort.data_path(f"scenarios/{name_or_path}.yaml")
    if not q.exists():
        raise ValueError(f"unknown scenario '{name_or_path}' (no file {q}; give a path or one of "
                         f"{sorted(x.stem for x in densort.data_path('scenarios').glob('*.yaml'))})")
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


def simulate(scenario: str, controller: str, move_s: float, pid=None, vs=None, open_loop_error=False,
             warmup: float = WARMUP, network: Optional[str] = None) -> dict:
    """Run one experiment; returns the log dict (record time, warm-up dropped)."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    if pid is None or vs is None:
        p, v, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
        pid, vs = pid or p, vs or v
    net = ""
    if controller == "nn_vs":
        net = str(network or densort.data_path(NETWORK))
    sim = _core.Simulation(sc, _KIND[controller], pid, vs, network=net)
    if open_loop_error:
        # §3.2: expected [0,0,0,-90,0,-90]° (toolbox) = native [0,0,90,-90,0,-90]°, real one degree off.
        q_ref0 = np.radians([0, 0, 90, -90, 0, -90])
        q_true0 = np.radians([1, 1, 91, -91, 1, -91])
        sim.reset(q_true0, q_ref0)
        log = sim.run([(0.0, q_ref0 + STEP_DEG * DEG, move_s)], move_s)
        log["windows"] = [(0.0, move_s, move_s)]
        return log
    q0 = START_DEG * DEG
    sim.reset(q0, q0)
    sp, duration, windows = timeline(move_s)
    log = sim.run([(t + warmup, q, T) for (t, q, T) in sp], duration + warmup)
    keep = log["t"] >= warmup - 1e-9
    for k, v in list(log.items()):
        if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape:
            log[k] = v[keep]
    log["t"] = log["t"] - warmup
    log["windows"] = windows
    return log


def metrics(log: dict) -> List[dict]:
    """Per joint: peak |e|, RMS e [deg], settling time to 0.1° after each move's
    end (worst of the moves; inf if never), peak |tau| [N m], torque chatter
    (RMS of the cycle-to-cycle torque change in the holds, N m)."""
    e = np.degrees(log["q"] - log["q_ref"])
    t = log["t"]
    tau = log["tau_cmd"]
    n = e.shape[1]
    rows = []
    dtau = np.diff(tau, axis=0)
    hold = np.zeros(len(t) - 1, bool)
    for (_, end, hold_end) in log["windows"]:
        hold |= (t[1:] > end + 1.0) & (t[1:] < hold_end)
    for j in range(n):
        settle = []
        for (_, end, hold_end) in log["windows"]:
            w = (t >= end) & (t < hold_end)
            if not w.any():
                continue
            outside = np.abs(e[w, j]) > SETTLE_BAND_DEG
            tw = t[w]
            if not outside.any():
                settle.append(0.0)
            elif outside[-1]:
                settle.append(float("inf"))
            else:
                settle.append(float(tw[np.nonzero(outside)[0][-1] + 1] - end))
        rows.append({
            "joint": j + 1,
            "peak_deg": float(np.abs(e[:, j]).max()),
            "rms_deg": float(np.sqrt(np.mean(e[:, j] ** 2))),
            "settling_s": max(settle) if settle else float("nan"),
            "peak_tau_Nm": float(np.abs(tau[:, j]).max()),
            "chatter_Nm": float(np.sqrt(np.mean(dtau[hold, j] ** 2))) if hold.any() else float("nan"),
        })
    return rows


def size_beta(scenario: str = "thesis", margin: float = BETA_MARGIN) -> dict:
    """beta as the dissertation sized it (§7.2): the per-joint bound of the
    torque error tau - tau_hat measured while moving (2 s moves, CT + PID + VS
    with the boundary layer so chattering does not inflate the measured
    accelerations), times `margin`, never below the printed beta."""
    pid, vs_printed, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
    vs_bl = _core.VsGains(F=vs_printed.F, alpha=vs_printed.alpha, beta=vs_printed.beta, boundary_layer=BOUNDARY_LAYER)
    log = simulate(scenario, "ctpid_vs", 2.0, pid, vs_bl)
    bound = np.abs(log["tau_error"]).max(axis=0)
    beta = np.maximum(vs_printed.beta, margin * bound)
    return {"measured_bound": bound, "printed": vs_printed.beta, "margin": margin, "beta": beta,
            "raised": (margin * bound > vs_printed.beta)}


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
    pid, vs_printed, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
    log = simulate(scenario, "nn_vs", 2.0, pid, vs_printed, network=net)
    sc = _core.load_scenario(str(scenario_path(scenario)))
    true = _core.Dynamics(sc.plant)
    p = sc.payload
    true.set_payload(p.mass, p.com, p.inertia)
    ed = log["qd_est"] - log["qd_ref"]
    u = log["qdd_ref"] - pid.kv * ed - pid.kp * log["e"] - pid.ki * log["eps"]
    f_hat = _core.NeuralInverseModel(net).tau_batch(np.concatenate([log["q_meas"], log["qd_est"], u], axis=1))
    f = np.array([true.inverse_dynamics(a, b, c) for a, b, c in zip(log["q_meas"], log["qd_est"], u)])
    bound = np.abs(f - f_hat).max(axis=0)
    beta = np.maximum(vs_printed.beta, margin * bound)
    return {"measured_bound": bound, "printed": vs_printed.beta, "margin": margin, "beta": beta,
            "raised": (margin * bound > vs_printed.beta)}


def run_experiment(name: str, scenario: str = "thesis", beta=None, gains: Optional[str] = None) -> dict:
    """One experiment. `gains`: a gains file (e.g. from `densort lmi design`);
    its beta is used as written. Default: the dissertation's gains with `beta`."""
    ex = EXPERIMENTS[name]
    if gains is not None:
        pid, vs, force = _core.load_gains(str(gains))
        if ex.boundary_layer is not None:
            vs = _core.VsGains(F=vs.F, alpha=vs.alpha, beta=vs.beta, boundary_layer=ex.boundary_layer)
        log = simulate(scenario, ex.controller, ex.move_s, pid, vs, open_loop_error=ex.open_loop_error)
        return {"experiment": ex, "log": log, "metrics": metrics(log)}
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
    if ex.controller in ("ctpid_vs", "nn_vs"):
        b = vs.beta if beta is None else beta
        vs = _core.VsGains(F=vs.F, alpha=vs.alpha, beta=b,
                           boundary_layer=vs.boundary_layer if ex.boundary_layer is None else ex.boundary_layer)
    log = simulate(scenario, ex.controller, ex.move_s, pid, vs, open_loop_error=ex.open_loop_error)
    return {"experiment": ex, "log": log, "metrics": metrics(log)}


def _fmt(x: float, p=3) -> str:
    return "∞ (not settled)" if x == float("inf") else f"{x:.{p}f}"


def metrics_markdown(name: str, rows: List[dict]) -> str:
    ex = EXPERIMENTS[name]
    out = [f"### {name}: {ex.title}", ""]
    if name in THESIS_NUMBERS:
        out += [f"Dissertation (hardware): {THESIS_NUMBERS[name]}", ""]
    out += ["| joint | peak abs(e) [deg] | RMS e [deg] | settling to 0.1° [s] | peak abs(tau) [N m] | chatter [N m] |",
            "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['joint']} | {r['peak_deg']:.3f} | {r['rms_deg']:.3f} | {_fmt(r['settling_s'], 2)} | "
                   f"{r['peak_tau_Nm']:.2f} | {_fmt(r['chatter_Nm'], 3)} |")
    return "\n".join(out) + "\n"


def plot_experiment(result: dict, path: Path) -> None:
    """Target and error per joint, in the style of Figs. 7.2 / 7.5."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log, ex = result["log"], result["experiment"]
    t = log["t"]
    n = log["q"].shape[1]
    fig, ax = plt.subplots(n, 2, figsize=(11, 2.0 * n), sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, np.degrees(log["q_ref"][:, j]), "k--", lw=1, label="set point")
        ax[j, 0].plot(t, np.degrees(log["q"][:, j]), "C0", lw=1, label="joint")
        ax[j, 0].set_ylabel(f"J{j + 1} [deg]")
        ax[j, 1].plot(t, np.degrees(log["q"][:, j] - log["q_ref"][:, j]), "C3", lw=1)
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
    md = [f"{title} × {sizing['margin']}, never below the printed beta:", "",
          "| joint | measured bound [N m] | printed beta | beta used |", "|---|---|---|---|"]
    for j in range(len(sizing["beta"])):
        flag = " (raised: printed is below the measured bound)" if sizing["raised"][j] else ""
        md.append(f"| {j + 1} | {sizing['measured_bound'][j]:.2f} | {sizing['printed'][j]:.2f} | "
                  f"{sizing['beta'][j]:.2f}{flag} |")
    return md + [""]


def run_all(names: List[str], scenario: str, out_dir: Path, figures: bool = True, gains: Optional[str] = None) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    sizing = sizing_nn = None
    if gains is None and any(EXPERIMENTS[n].controller == "ctpid_vs" for n in names):
        sizing = size_beta(scenario)
    if gains is None and any(EXPERIMENTS[n].controller == "nn_vs" for n in names):
        sizing_nn = size_beta_nn(scenario)
    md = [f"# densort experiments, scenario '{scenario}'" + (f", gains {gains}" if gains else ""), ""]
    if sizing is not None:
        md += _sizing_table(sizing, "beta sizing (§7.2): measured bound of tau − tau_hat (2 s moves)")
    if sizing_nn is not None:
        md += _sizing_table(sizing_nn, "beta for NN + VS (§7.3): measured bound of tau − f_hat, the network's "
                                       "approximation error (2 s moves)")
    with open(out_dir / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["experiment", "joint", "peak_deg", "rms_deg", "settling_s", "peak_tau_Nm", "chatter_Nm"])
        for name in names:
            sz = sizing_nn if EXPERIMENTS[name].controller == "nn_vs" else sizing
            res = run_experiment(name, scenario, beta=None if sz is None else sz["beta"], gains=gains)
            for r in res["metrics"]:
                w.writerow([name, r["joint"], f"{r['peak_deg']:.6f}", f"{r['rms_deg']:.6f}", r["settling_s"],
                            f"{r['peak_tau_Nm']:.4f}", r["chatter_Nm"]])
            md.append(metrics_markdown(name, res["metrics"]))
            if figures:
                plot_experiment(res, out_dir / f"{name}.png")
                md.append(f"![{name}]({name}.png)\n")
    (out_dir / "metrics.md").write_text("\n".join(md))
    return out_dir


def add_cli(sub) -> None:
    p = sub.add_parser("experiment", help="run the dissertation's experiments in simulation (SPEC §7)")
    p.add_argument("name", help="experiment name or 'all': " + ", ".join(EXPERIMENTS))
    p.add_argument("--scenario", default="thesis", help="scenario name (data/scenarios) or YAML path")
    p.add_argument("--out", default="out/experiments", help="output folder (a sub-folder per scenario)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--gains", default=None, help="gains file (e.g. from `densort lmi design`); default: the dissertation's")
    p.set_defaults(func=_cli)


def _cli(args: argparse.Namespace) -> int:
    names = list(EXPERIMENTS) if args.name == "all" else [args.name]
    for n in names:
        if n not in EXPERIMENTS:
            raise ValueError(f"unknown experiment '{n}'; choose from {', '.join(EXPERIMENTS)} or 'all'")
    scenario_path(args.scenario)
    out = run_all(names, args.scenario, Path(args.out) / Path(args.scenario).stem, figures=not args.no_figures,
                  gains=args.gains)
    print((out / "metrics.md").read_text())
    print(f"wrote {out / 'metrics.md'}, {out / 'metrics.csv'}" + ("" if args.no_figures else " and figures"))
    return 0
