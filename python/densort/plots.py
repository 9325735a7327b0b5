"""Figures from engine logs: target and error per joint, torques, timing. Needs matplotlib."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_status(st: dict, out_dir, title: str = "densort-engine") -> list:
    """Write tracking.png, torques.png, currents.png (where the drive measured currents) and timing.png for a DENSORT_STATUS dict; returns the paths."""
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if len(st.get("utime", ())) == 0:
        raise ValueError("no status messages to plot")
    n = int(st["njoints"][0]) if "njoints" in st else 6
    if not 1 <= n <= 6:
        raise ValueError(f"status njoints = {n}: expected 1..6 joints")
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
    ax[-1, 0].set_xlabel("t [s]"); ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    paths.append(out / "tracking.png"); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    for j in range(n):
        ax.plot(t, st["tau_cmd"][:, j], lw=1, label=f"J{j + 1}")
    ax.set_xlabel("t [s]"); ax.set_ylabel("commanded torque [N m]"); ax.grid(alpha=0.3); ax.legend(fontsize=7, ncol=6)
    ax.set_title(title + ": torques")
    fig.tight_layout()
    paths.append(out / "torques.png"); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    if "current_meas" in st and np.asarray(st.get("current_measured", [])).any():
        paths.append(_plot_currents(plt, st, t, n, out, title))

    fig, ax = plt.subplots(figsize=(8, 4))
    period = np.diff(st["utime"]) * 1e-3
    ax.hist(period, bins=np.linspace(0, max(3.0, np.percentile(period, 99.9) if len(period) else 3.0), 120), log=True)
    ax.set_xlabel("cycle period from status utime [ms]"); ax.set_ylabel("cycles")
    ax.set_title(f"{title}: {len(st['utime'])} status messages, cycle gaps {int((np.diff(st['cycle']) != 1).sum())}")
    fig.tight_layout()
    paths.append(out / "timing.png"); fig.savefig(paths[-1], dpi=90); plt.close(fig)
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
    ax[-1, 0].set_xlabel("t [s]"); ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title + ": the drive's read side", fontsize=10)
    fig.tight_layout()
    path = out / "currents.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_log(path, out_dir) -> list:
    from .logs import read_log

    log = read_log(path)
    for e in log.errors:  # say what was read and where the file broke; plot what is there
        print(f"densort plot: warning: {e}", file=sys.stderr)
    if "DENSORT_STATUS" not in log:
        raise ValueError(f"{path}: no DENSORT_STATUS messages in the log "
                         f"(channels seen: {', '.join(sorted(log.skipped)) or 'none'})")
    st = log["DENSORT_STATUS"]
    print(f"densort plot: {len(st['cycle'])} status messages read from {path}", file=sys.stderr)
    return plot_status(st, out_dir, title=Path(path).name)
