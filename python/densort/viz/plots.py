"""Figures from engine logs: target and error per joint, torques, timing. Needs matplotlib."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from densort._core import Dynamics
from densort._figures import figures as _plt
from densort.errors import ConfigError
from densort.model.kinematics import load_chain
from densort.model.robots import vp6242


def _save(fig, path, dpi: int) -> Path:
    """Lay the figure out and write it to `path` (its folder made if missing)."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def plot_status(st: dict, out_dir, title: str = "densort-engine") -> list:
    """Write tracking.png, torques.png, currents.png (where the drive measured currents) and timing.png for a DENSORT_STATUS dict; returns the paths."""
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if len(st.get("utime", ())) == 0:
        raise ConfigError("no status messages to plot")
    n = int(st["njoints"][0]) if "njoints" in st else 6
    if not 1 <= n <= 6:
        raise ConfigError(f"status njoints = {n}: expected 1..6 joints")
    t = (st["utime"] - st["utime"][0]) * 1e-6
    paths = []
    fig, ax = plt.subplots(n, 2, figsize=(11, 2.0 * n), sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, np.degrees(st["q_ref"][:, j]), "k--", lw=1, label="reference")
        ax[j, 0].plot(t, np.degrees(st["q"][:, j]), "C0", lw=1, label="joint")
        ax[j, 0].set_ylabel(f"J{j + 1} [deg]")
        ax[j, 1].plot(t, np.degrees(st["e"][:, j]), "C3", lw=1)
        ax[j, 1].set_ylabel(f"e{j + 1} [deg]")
        for a in ax[j]:
            a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=7)
    ax[0, 0].set_title("reference and joint angle")
    ax[0, 1].set_title("tracking error e = q − q_ref")
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    paths.append(_save(fig, out / "tracking.png", 90))

    fig, ax = plt.subplots(figsize=(10, 4))
    for j in range(n):
        ax.plot(t, st["tau_cmd"][:, j], lw=1, label=f"J{j + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("commanded torque [N m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=6)
    ax.set_title(title + ": torques")
    paths.append(_save(fig, out / "torques.png", 90))

    if "current_meas" in st and np.asarray(st.get("current_measured", [])).any():
        paths.append(_plot_currents(plt, st, t, n, out, title))

    fig, ax = plt.subplots(figsize=(8, 4))
    period = np.diff(st["utime"]) * 1e-3
    ax.hist(period, bins=np.linspace(0, max(3.0, np.percentile(period, 99.9) if len(period) else 3.0), 120), log=True)
    ax.set_xlabel("cycle period from status utime [ms]")
    ax.set_ylabel("cycles")
    ax.set_title(f"{title}: {len(st['utime'])} status messages, cycle gaps {int((np.diff(st['cycle']) != 1).sum())}")
    paths.append(_save(fig, out / "timing.png", 90))
    return paths


def _plot_currents(plt, st, t, n, out, title):
    """currents.png: per joint, the commanded motor current against the one the
    drive measured (RC7M "Denso Read"), and the measured joint torque G Kt i
    (Table 6.1), with the per-joint status word's saturation and fault bits."""
    meas = np.asarray(st["current_measured"]).astype(bool)
    fig, ax = plt.subplots(n, 2, figsize=(11, 2.0 * n), sharex=True)
    for j in range(n):
        ax[j, 0].plot(t, st["current_cmd"][:, j], "k--", lw=1, label="commanded")
        ax[j, 0].plot(t[meas], st["current_meas"][meas, j], "C0", lw=1, label="measured")
        ax[j, 0].set_ylabel(f"i{j + 1} [A]")
        ax[j, 1].plot(t[meas], st["tau_meas"][meas, j], "C2", lw=1, label="measured G Kt i")
        ax[j, 1].plot(t, st["tau_cmd"][:, j], "k:", lw=1, label="commanded")
        if "joint_status" in st:
            word = np.asarray(st["joint_status"])[:, j]
            for bit, colour, name in ((2, "C1", "saturated"), (4, "C3", "fault")):
                hit = (word & bit) != 0
                if hit.any():
                    ax[j, 1].plot(t[hit], st["tau_meas"][hit, j], ".", ms=2, color=colour, label=name)
        ax[j, 1].set_ylabel(f"tau{j + 1} [N m]")
        for a in ax[j]:
            a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=7)
    ax[0, 1].legend(loc="upper left", fontsize=7)
    ax[0, 0].set_title("motor current: commanded and measured")
    ax[0, 1].set_title("joint torque from the measured current")
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title + ": the drive's read side", fontsize=10)
    return _save(fig, out / "currents.png", 90)


def plot_log(path, out_dir) -> list:
    from densort.link.logs import read_log

    log = read_log(path)
    for e in log.errors:  # say what was read and where the file broke; plot what is there
        print(f"densort plot: warning: {e}", file=sys.stderr)
    if "DENSORT_STATUS" not in log:
        raise ConfigError(
            f"{path}: no DENSORT_STATUS messages in the log (channels seen: {', '.join(sorted(log.skipped)) or 'none'})"
        )
    st = log["DENSORT_STATUS"]
    print(f"densort plot: {len(st['cycle'])} status messages read from {path}", file=sys.stderr)
    return plot_status(st, out_dir, title=Path(path).name)


def plot_arm(poses, path, robot=None, degrees: bool = False, title: str = "the VP6242 model") -> dict:
    """arm.png: the arm drawn at each of `poses` ({label: 6 joint angles}), from the
    side (x-z) and from above (x-y), with the gravity torque the model gives at
    each pose (RNE, G(q) of the dissertation's (2.1)); returns, per pose, the
    distance [m] between the flange of the drawn chain and the C++ model's
    forward kinematics.

    The chain is drawn from the URDF by densort.model.kinematics (Python); the flange
    marks (x) and the torques come from the C++ library the engine runs
    (densort.Dynamics): the two agreeing is what a fresh install should show.
    `robot`: a RobotModel (default densort.vp6242()); `degrees`: poses in degrees."""
    robot = robot if robot is not None else vp6242()
    dyn = Dynamics(robot)
    chain = load_chain()
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(12, 4))
    agree = {}
    n = len(poses)
    width = 0.8 / max(1, n)
    for k, (label, q) in enumerate(poses.items()):
        q = np.radians(np.asarray(q, float)) if degrees else np.asarray(q, float)
        links = chain.link_poses(q)
        pts = np.array([T[:3, 3] for T in links.values()])
        flange = np.asarray(dyn.forward_kinematics(q))[:3, 3]
        agree[label] = float(np.linalg.norm(flange - pts[-1]))
        c = f"C{k}"
        for a, (i, j) in zip(ax[:2], ((0, 2), (0, 1))):
            a.plot(pts[:, i], pts[:, j], "-o", color=c, lw=3, ms=4, label=label)
            a.plot(flange[i], flange[j], "x", color="k", ms=10, mew=2)
        ax[2].bar(np.arange(1, 7) + (k - (n - 1) / 2) * width, dyn.gravity(q), width, color=c, label=label)
    for a, (xl, yl, name) in zip(ax[:2], (("x [m]", "z [m]", "side (x-z)"), ("x [m]", "y [m]", "above (x-y)"))):
        a.set_xlabel(xl)
        a.set_ylabel(yl)
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
        a.set_title(f"{name}; x: flange by the C++ model", fontsize=9)
    ax[2].axhline(0, color="k", lw=0.5)
    ax[2].set_xlabel("joint")
    ax[2].set_ylabel("gravity torque g(q) [N m]")
    ax[2].grid(alpha=0.3, axis="y")
    ax[2].set_title("gravity torque (C++ RNE)", fontsize=9)
    ax[2].legend(fontsize=8)
    worst = max(agree.values()) if agree else 0.0
    fig.suptitle(f"{title}: URDF chain and C++ forward kinematics agree within {worst * 1e6:.2f} um", fontsize=10)
    _save(fig, path, 80)
    return agree


def plot_link(st: dict, path, round_trips_s=None, title: str = "engine -> client over LCM") -> dict:
    """link.png: what a client in another process received of the engine's status
    stream, from ``Client.record()``'s arrays (``recv_utime`` beside the engine's
    ``utime``): the cycles it received against their arrival, the delay from the
    engine's time stamp to the arrival, and, when given, the round trips of requests
    (send -> the engine's reply) [s]. Returns the numbers the title states."""
    if len(st.get("cycle", ())) == 0:
        raise ConfigError("no status messages to plot")
    cyc = np.asarray(st["cycle"], np.int64)
    recv = np.asarray(st["recv_utime"], np.int64)
    delay_us = (recv - np.asarray(st["utime"], np.int64)).astype(float)
    t = (recv - recv[0]) * 1e-6
    span = int(cyc[-1] - cyc[0]) + 1
    got = {
        "received": len(cyc),
        "cycles": span,
        "missed": int(span - len(np.unique(cyc))),
        "delay_median_us": float(np.median(delay_us)),
        "delay_p99_us": float(np.percentile(delay_us, 99)),
    }
    panels = 3 if round_trips_s is not None and len(round_trips_s) else 2
    plt = _plt()
    fig, ax = plt.subplots(1, panels, figsize=(4.0 * panels, 3.6))
    ax[0].plot(t, cyc - cyc[0], "C0", lw=1)
    ax[0].set_xlabel("arrival at the client [s]")
    ax[0].set_ylabel("engine cycle - first")
    ax[0].set_title(f"{got['received']} of {span} cycles received", fontsize=9)
    ax[1].hist(np.clip(delay_us, 0, None), bins=60, log=True, color="C2")
    ax[1].set_xlabel("engine time stamp -> arrival [us]")
    ax[1].set_ylabel("messages")
    ax[1].set_title(f"delay: median {got['delay_median_us']:.0f} us, p99 {got['delay_p99_us']:.0f} us", fontsize=9)
    if panels == 3:
        rt = np.asarray(round_trips_s, float) * 1e6
        got["round_trip_median_us"] = float(np.median(rt))
        ax[2].hist(rt, bins=40, color="C1")
        ax[2].set_xlabel("request -> reply [us]")
        ax[2].set_ylabel("requests")
        ax[2].set_title(f"{len(rt)} round trips, median {got['round_trip_median_us']:.0f} us", fontsize=9)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    _save(fig, path, 80)
    return got
