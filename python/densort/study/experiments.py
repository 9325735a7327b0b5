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

import csv
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from densort import _core
from densort._figures import figures
from densort.control.gains import BOUNDARY_LAYER, CERTIFIED_GAINS, THESIS_GAINS
from densort.control.laws import NETWORK
from densort.errors import ConfigError
from densort.model.data import data_path
from densort.sim.lockstep import simulate
from densort.sim.scenarios import scenario_path
from densort.sim.tracking import metrics
from densort.study import loop_check
from densort.study.catalog import EXPERIMENTS, THESIS_NUMBERS, Experiment

BETA_MARGIN = 1.2  # beta = max(printed, BETA_MARGIN * measured bound)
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


def size_beta(scenario: str = "thesis", margin: float = BETA_MARGIN) -> dict:
    """beta of the dissertation's law as the dissertation sized it (§7.2): the
    per-joint bound of the torque error tau - tau_hat measured while moving (2 s
    moves, its own law with the printed beta and the boundary layer, so
    chattering does not inflate the measured accelerations), times `margin`,
    never below the printed beta [N m]."""
    pid, vs_printed, _ = _core.load_gains(str(data_path(THESIS_GAINS)))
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
    net = str(network or data_path(NETWORK))
    pid, vs_printed, _ = _core.load_gains(str(data_path(THESIS_GAINS)))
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


def vs_gains(ex: Experiment, beta=None, gains: Optional[str] = None):
    """(pid, vs) of an experiment. Certified runs: `gains` (default gains/certified.yaml)
    as written. The dissertation's runs (law 'thesis', and NN + VS): gains/thesis.yaml with
    `beta` [N m] (default: the printed one) and the experiment's boundary layer."""
    if ex.law == "certified" or (ex.law == "" and gains is not None):
        pid, vs, _ = _core.load_gains(str(gains or data_path(CERTIFIED_GAINS)))
        if ex.boundary_layer is not None:
            vs = _core.VsGains(
                F=vs.F, alpha=vs.alpha, beta=vs.beta, boundary_layer=ex.boundary_layer, injection=vs.injection
            )
        return pid, vs
    pid, vs, _ = _core.load_gains(str(data_path(THESIS_GAINS)))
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
            if (np.isnan(x) and np.isnan(y)) or (np.isinf(x) and np.isinf(y) and x == y):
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
    plt = figures()  # Figure objects: no backend chosen or changed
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
        raise ConfigError(f"beta: '{beta}' is not 'sized' or 'printed'")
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
        md += loop_check.report(logs, betas, scenario, out_dir / "lyapunov.png" if figures else None)
    (out_dir / "metrics.md").write_text("\n".join(md))
    return out_dir
