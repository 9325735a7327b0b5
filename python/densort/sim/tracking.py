"""Tracking metrics of a run's log (docs/experiments.md): peak and RMS error, settling
time after each move, peak torque and torque chatter, per joint.

A log is a dict of arrays with ``t`` [s], ``q`` and ``q_ref`` [rad], ``tau_cmd`` [N m]
(samples x joints) and ``windows``, the moves [(start, end, hold_end)] [s]."""

from __future__ import annotations

from typing import List

import numpy as np

__all__ = ["SETTLE_BAND_DEG", "joint_angles", "metrics", "settling_per_move"]

SETTLE_BAND_DEG = 0.1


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
