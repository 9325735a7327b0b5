"""What identification writes: the identified URDF, drive file, scenario and engine config, the base
parameters against a simulated plant's, the control comparison, the figures and the fit's report. (docs/identification.md)"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from densort import _core
from densort.control.gains import IDENT_GAINS, THESIS_GAINS
from densort.ident.estimation import Fit
from densort.ident.excitation import Excitation
from densort.ident.parameters import COULOMB_SMOOTHING, BaseParameters, IdentError, base_parameters, standard_parameters
from densort.model.data import data_path
from densort.sim.lockstep import simulate
from densort.sim.scenarios import scenario_path
from densort.sim.tracking import metrics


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
        "gains": str(Path(gains).resolve()) if gains else str(data_path(THESIS_GAINS)),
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
    densort.sim.lockstep) with the a-priori model and with the identified one."""
    out = {}
    for move in moves:
        a = simulate(scenario, "ctpid", move)
        b = simulate(str(identified_scenario), "ctpid", move)
        out[move] = {
            "a_priori": np.array([r["peak_deg"] for r in metrics(a)]),
            "identified": np.array([r["peak_deg"] for r in metrics(b)]),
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
    q, qd, _qdd = exc.trajectory().evaluate(t)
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


def engine_config(exc_path: Path, exc: Excitation, kind: str, scenario: str) -> Path:
    import yaml

    start = np.degrees(exc.start).tolist()
    cfg = {
        "scenario": str(scenario_path(scenario).resolve()),
        "gains": str(data_path(IDENT_GAINS)),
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


def fit_report(fit: Fit, truth: Optional[np.ndarray]) -> str:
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
