"""The figures of the dissertation's chapters 3 and 7, redrawn from densort's runs
under the dissertation's conditions (thesis_exact.py). Layouts follow what its
text says each figure shows (the figures themselves are images we do not have):
- data figures: Figs. 3.3-3.5 (the open loop: desired q, qd, qdd; real q; error),
  7.2, 7.3, 7.5, 7.6, 7.14, 7.15 (set point beside its tracking error, per joint),
  7.8 / 7.11 (the nets' input signals), 7.9 / 7.12 (real and estimated torque);
- block diagrams: Figs. 3.1, 3.2, 3.6, 3.7, 7.1, 7.4, 7.13 (the control
  architectures, with the densort code that implements each block) and 7.7, 7.10
  (the nets' structure).
Needs matplotlib.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np

from densort._figures import figures as _plt  # Figure objects: no backend chosen or changed


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    _plt().close(fig)


# ---------------------------------------------------------------- block diagrams
def block_diagram(
    path: Path,
    title: str,
    blocks: List[Tuple[str, float, float, str]],
    arrows: List[Tuple[str, str, str]],
    note: str = "",
    size=(11, 4.2),
) -> None:
    """Boxes (key, x, y, label) on a 0..10 x 0..4 canvas, arrows (from, to, label)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=size)
    ax.set_xlim(0, 10)
    ax.set_ylim(-0.4, 4)
    ax.axis("off")
    box = {}
    for key, x, y, label in blocks:
        box[key] = ax.text(
            x,
            y,
            label,
            ha="center",
            va="center",
            fontsize=8,
            bbox=dict(boxstyle="round,pad=0.4", fc="#eef3fb", ec="#33557a"),
        )
    for a, b, label in arrows:
        # from box edge to box edge: the arrow is clipped by both boxes' patches at draw time
        ax.annotate(
            "",
            xy=(0.5, 0.5),
            xycoords=box[b],
            xytext=(0.5, 0.5),
            textcoords=box[a],
            arrowprops=dict(
                arrowstyle="->",
                color="#33557a",
                lw=1.2,
                shrinkA=2,
                shrinkB=2,
                patchA=box[a].get_bbox_patch(),
                patchB=box[b].get_bbox_patch(),
            ),
        )
        if label:
            (x0, y0), (x1, y1) = box[a].get_position(), box[b].get_position()
            ax.text(
                0.5 * (x0 + x1),
                0.5 * (y0 + y1) + 0.2,
                label,
                ha="center",
                fontsize=7,
                color="#33557a",
                bbox=dict(fc="white", ec="none", pad=0.5),
            )
    if note:
        ax.text(5, -0.25, note, ha="center", va="center", fontsize=7, style="italic", wrap=True)
    ax.set_title(title, fontsize=10)
    _save(fig, path)


TRAJ = "quintic trajectory\n(2.16, App. B)\ntrajectory.hpp"
ROBOT = "Robot\n(plant, 2.2)\nplant.hpp"


def _diagrams(out: Path) -> Dict[str, Tuple[str, str]]:
    d = {}
    block_diagram(
        out / "fig3_1.png",
        "Fig. 3.1 - Computed-torque architecture (3.1)",
        [
            ("t", 1.5, 2, TRAJ),
            ("rne", 5, 2, "RNE: inverse dynamics\nat the desired state (3.1)\ndynamics.hpp"),
            ("r", 8.5, 2, ROBOT),
        ],
        [("t", "rne", "θd, θ̇d, θ̈d"), ("rne", "r", "τ")],
        "Open loop: nothing measured feeds back (controller.hpp, law 1).",
    )
    d["3.1"] = ("fig3_1.png", "block diagram: open-loop computed torque")
    block_diagram(
        out / "fig3_2.png",
        "Fig. 3.2 - Computed torque applied (simulation, 1° initial error)",
        [
            ("t", 1.5, 2, TRAJ),
            ("rne", 4.5, 2, "RNE (App. A)\nlaw 1"),
            ("r", 7.5, 2, "Robot (App. A)\nθ(0) = θd(0) + 1°"),
            ("s", 7.5, 0.6, "scope: θ, e = θ − θd"),
        ],
        [("t", "rne", "θd, θ̇d, θ̈d"), ("rne", "r", "τ"), ("r", "s", "θ")],
        "scenarios/thesis_dh_exact.yaml: App. A as plant and model (Figs. 3.3-3.5).",
    )
    d["3.2"] = ("fig3_2.png", "block diagram: the open-loop simulation of Figs. 3.3-3.5")
    block_diagram(
        out / "fig3_6.png",
        "Fig. 3.6 - Computed torque with PID compensator (3.5)",
        [
            ("t", 1.2, 3, TRAJ),
            ("pid", 3.8, 3, "θ̈d − Kv ė − Kp e − Ki ε\n(3.5)"),
            ("m", 6.0, 3, "M̂(θ)"),
            ("sum", 7.6, 3, "+ N̂(θ, θ̇)"),
            ("r", 9.1, 3, ROBOT),
            ("est", 6.0, 1.2, "encoders, velocity\nestimate\nvelocity_estimator.hpp"),
        ],
        [
            ("t", "pid", "θd, θ̇d, θ̈d"),
            ("pid", "m", "u"),
            ("m", "sum", ""),
            ("sum", "r", "τ"),
            ("r", "est", "θ"),
            ("est", "pid", "θ, θ̇"),
        ],
        "Error dynamics with an exact model: e''' + Kv ë + Kp ė + Ki e = 0 (3.14); controller.hpp, law 2.",
    )
    d["3.6"] = ("fig3_6.png", "block diagram: CT + PID topology")
    block_diagram(
        out / "fig3_7.png",
        "Fig. 3.7 - Drive diagram of CT + PID (inputs 1-6)",
        [
            ("in", 1.3, 2, "1 θd  2 θ\n3 θ̇d  4 θ̇\n5 θ̈d  6 θ̈"),
            ("err", 3.6, 2, "e = θ − θd\nė, ε = ∫e"),
            ("k", 5.8, 2, "Kp, Kv, Ki\n(§7.1: 80, 80, 4)"),
            ("rne", 8.3, 2, "RNE block\n→ τ"),
        ],
        [("in", "err", ""), ("err", "k", ""), ("k", "rne", "θ̈d − Kv ė − Kp e − Ki ε")],
        "Fig. 3.7 evaluates RNE at the desired state (model_point: desired); densort's default is the measured state.",
    )
    d["3.7"] = ("fig3_7.png", "block diagram: the CT + PID Simulink drive diagram")
    block_diagram(
        out / "fig7_1.png",
        "Fig. 7.1 - CT + PID implemented (toolbox RNE block)",
        [
            ("t", 1.2, 2, TRAJ),
            ("c", 3.9, 2, "CT + PID (3.5)\nRNE of App. A\n(scenario thesis_dh)"),
            ("io", 6.6, 2, "RC7M link\n(QUARC Stream,\ndensort-engine)"),
            ("r", 9.0, 2, "VP6242\n(simulated plant)"),
        ],
        [("t", "c", "θd, θ̇d, θ̈d"), ("c", "io", "τ"), ("io", "r", "current"), ("r", "io", ""), ("io", "c", "θ")],
        "densort-engine takes the place of the controller's Simulink window (docs/engine.md).",
    )
    d["7.1"] = ("fig7_1.png", "block diagram: CT + PID on the arm")
    block_diagram(
        out / "fig7_4.png",
        "Fig. 7.4 - CT + PID + variable structure (§7.2)",
        [
            ("t", 1.0, 3, TRAJ),
            ("c", 3.5, 3, "CT + PID\nf̂(x, u) (3.5)"),
            ("sum", 6.0, 3, "τ = f̂ − αY − β sgnδ(Y)"),
            ("r", 8.8, 3, ROBOT),
            ("y", 3.5, 1.0, "Y = F [ε; e; ė]\n(7.1)"),
            ("sgn", 6.0, 1.0, "S-function (App. E)\nβ Y / (|Y| + δ)"),
        ],
        [
            ("t", "c", ""),
            ("c", "sum", "τ̂"),
            ("sum", "r", "τ"),
            ("r", "y", "θ, θ̇"),
            ("y", "sgn", "Y"),
            ("sgn", "sum", ""),
        ],
        "β = [2, 20, 20, 2, 6.67, 4] N m, δ = 1e-13, α = diag(64, 64, 64, 16, 16, 8); the term is added to "
        "the torque (vs.injection: torque).",
    )
    d["7.4"] = ("fig7_4.png", "block diagram: CT + PID + VS")
    block_diagram(
        out / "fig7_13.png",
        "Fig. 7.13 - Neural networks + variable structure (§7.3.2)",
        [
            ("t", 1.0, 3, TRAJ),
            ("nn", 3.6, 3, "INNER_LOOP_NN\nnet 1: joints 1-3\nnet 2: joints 4-6"),
            ("sum", 6.2, 3, "τ = f̂(x) − αY − β sgnδ(Y)"),
            ("r", 8.9, 3, ROBOT),
            ("y", 4.8, 1.0, "Y = F [ε; e; ė], β sgnδ(Y)"),
        ],
        [("t", "nn", "θ, θ̇, u"), ("nn", "sum", "f̂"), ("sum", "r", "τ"), ("r", "y", "θ, θ̇"), ("y", "sum", "")],
        "The nets replace M̂ and N̂ (neural_model.hpp); controller.hpp, law 4.",
    )
    d["7.13"] = ("fig7_13.png", "block diagram: NN + VS")
    for fig, net, joints, layers in (
        ("7.7", 1, "1-3", "3 → 6 → 3, tanh, tanh, tanh"),
        ("7.10", 2, "4-6", "3 → 12 → 3, linear, radial basis, saturating linear"),
    ):
        name = f"fig{fig.replace('.', '_')}.png"
        block_diagram(
            out / name,
            f"Fig. {fig} - Training of neural network {net} (joints {joints})",
            [
                ("in", 1.5, 2, f"θ, θ̇, θ̈\nof joints {joints}\n(9 inputs, mapminmax)"),
                ("net", 5, 2, f"layers {layers}"),
                ("out", 8.5, 2, f"τ of joints {joints}\n(3 outputs)"),
            ],
            [("in", "net", ""), ("net", "out", "")],
            "Trained on the ~18 s sweep (nn.collect_sweep) by gradient descent or Levenberg-Marquardt (docs/nn.md).",
        )
        d[fig] = (name, f"structure of net {net}")
    return d


# ---------------------------------------------------------------- data figures
def tracking_figure(log: dict, path: Path, title: str) -> None:
    """Set point beside its tracking error, per joint (Figs. 7.2, 7.3, 7.5, 7.6, 7.14, 7.15)."""
    plt = _plt()
    t = log["t"]
    n = log["q"].shape[1]
    fig, ax = plt.subplots(n, 2, figsize=(11, 1.8 * n), sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, np.degrees(log["q_ref"][:, j]), "k--", lw=1, label="set point")
        ax[j, 0].plot(t, np.degrees(log["q_true"][:, j]), "C0", lw=1, label="joint")
        ax[j, 0].set_ylabel(f"J{j + 1} [deg]")
        ax[j, 1].plot(t, np.degrees(log["q_true"][:, j] - log["q_ref"][:, j]), "C3", lw=0.8)
        ax[j, 1].set_ylabel(f"e{j + 1} [deg]")
        for a in ax[j]:
            a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=7)
    ax[0, 0].set_title("set point and joint angle")
    ax[0, 1].set_title("tracking error e = θ − θd")
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def _open_loop_figures(log: dict, out: Path) -> Dict[str, Tuple[str, str]]:
    plt = _plt()
    t = log["t"]
    d = {}
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for k, (key, unit) in enumerate((("q_ref", "θd [deg]"), ("qd_ref", "θ̇d [deg/s]"), ("qdd_ref", "θ̈d [deg/s²]"))):
        for j in range(6):
            ax[k].plot(t, np.degrees(log[key][:, j]), lw=1, label=f"J{j + 1}")
        ax[k].set_ylabel(unit)
        ax[k].grid(alpha=0.3)
    ax[0].legend(fontsize=7, ncol=6)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(
        "Fig. 3.3 - Desired trajectory for computed torque (10 s quintic, +45° per joint, toolbox angles)", fontsize=10
    )
    _save(fig, out / "fig3_3.png")
    d["3.3"] = ("fig3_3.png", "desired position, velocity and acceleration of the open-loop run")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for j in range(6):
        ax.plot(t, np.degrees(log["q_true"][:, j]), lw=1.2, color=f"C{j}", label=f"J{j + 1}")
        ax.plot(t, np.degrees(log["q_ref"][:, j]), lw=0.8, ls="--", color=f"C{j}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("θ [deg] (dashed: θd)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=6)
    ax.set_title("Fig. 3.4 - Real position under open-loop computed torque (1° initial error)", fontsize=10)
    _save(fig, out / "fig3_4.png")
    d["3.4"] = ("fig3_4.png", "real joint positions of the open-loop run")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for j in range(6):
        ax.plot(t, np.degrees(log["q_true"][:, j] - log["q_ref"][:, j]), lw=1.2, label=f"J{j + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("e = θ − θd [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=6)
    ax.set_title("Fig. 3.5 - Trajectory error of open-loop computed torque", fontsize=10)
    _save(fig, out / "fig3_5.png")
    d["3.5"] = ("fig3_5.png", "tracking error of the open-loop run")
    return d


def _network_figures(sweep: dict, nets: dict, which: str, out: Path) -> Dict[str, Tuple[str, str]]:
    plt = _plt()
    t = np.arange(len(sweep["q"])) * 1e-3
    d = {}
    est = nets[which]["estimate"]
    for fig_in, fig_out, joints, net in (("7.8", "7.9", [0, 1, 2], 1), ("7.11", "7.12", [3, 4, 5], 2)):
        fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for k, (key, unit) in enumerate((("q", "θ [deg]"), ("qd", "θ̇ [deg/s]"), ("qdd", "θ̈ [deg/s²]"))):
            for j in joints:
                ax[k].plot(t, np.degrees(sweep[key][:, j]), lw=1, label=f"J{j + 1}")
            ax[k].set_ylabel(unit)
            ax[k].grid(alpha=0.3)
        ax[0].legend(fontsize=7)
        ax[-1].set_xlabel("t [s]")
        fig.suptitle(f"Fig. {fig_in} - Input signals of net {net}: the sweep (native angles)", fontsize=10)
        name = f"fig{fig_in.replace('.', '_')}.png"
        _save(fig, out / name)
        d[fig_in] = (name, f"the inputs of net {net}: θ, θ̇, θ̈ of joints {joints[0] + 1}-{joints[-1] + 1} on the sweep")
        fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for k, j in enumerate(joints):
            ax[k].plot(t, sweep["tau"][:, j], "k", lw=1.2, label="real (applied)")
            ax[k].plot(t, est[:, j], "C1", lw=0.9, ls="--", label="estimated (net)")
            ax[k].set_ylabel(f"τ{j + 1} [N m]")
            ax[k].grid(alpha=0.3)
        ax[0].legend(fontsize=7)
        ax[-1].set_xlabel("t [s]")
        R = nets[which]["pooled"][net - 1]
        fig.suptitle(
            f"Fig. {fig_out} - Real and estimated output of net {net} ({which}; pooled R = {R:.5f})", fontsize=10
        )
        name = f"fig{fig_out.replace('.', '_')}.png"
        _save(fig, out / name)
        d[fig_out] = (name, f"real and estimated torque of net {net} on its training sweep")
    return d


def write_all(out: Path, cfg: dict, logs: dict, sweep: dict, nets: dict) -> Dict[str, Tuple[str, str]]:
    """Every figure of chapters 3 and 7; returns {figure number: (file, what it shows)}."""
    out = Path(out)
    figs = _diagrams(out)
    for name, run in cfg["runs"].items():
        if not run.figures:
            continue
        if run.open_loop is not None:
            figs.update(_open_loop_figures(logs[name], out))
            continue
        for fig in run.figures:
            fname = f"fig{fig.replace('.', '_')}.png"
            law = {"ctpid": "CT + PID (3.5)", "ctpid_vs": "CT + PID + VS (§7.2)", "nn_vs": "NN + VS (§7.3)"}[
                run.controller
            ]
            tracking_figure(
                logs[name],
                out / fname,
                f"Fig. {fig} - {law}, {run.move_s:g} s moves; textbook law, printed β, δ = "
                f"{run.boundary_layer:g}, scenario {run.scenario}",
            )
            figs[fig] = (
                fname,
                f"{law}, {run.move_s:g} s moves: set point and tracking error per joint ({run.record_s:g} s record)",
            )
    figs.update(_network_figures(sweep, nets, cfg["networks"].get("figures_from", "lm"), out))
    return figs


# the dissertation's figures in chapters 3 and 7 (its list of figures)
THESIS_FIGURES = [
    "3.1",
    "3.2",
    "3.3",
    "3.4",
    "3.5",
    "3.6",
    "3.7",
    "7.1",
    "7.2",
    "7.3",
    "7.4",
    "7.5",
    "7.6",
    "7.7",
    "7.8",
    "7.9",
    "7.10",
    "7.11",
    "7.12",
    "7.13",
    "7.14",
    "7.15",
]
