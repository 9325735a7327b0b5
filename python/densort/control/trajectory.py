"""The dissertation's set-point schedules (§7.1-7.2): every joint moves +45° with a
quintic move from the native start pose [0, 0, 90, 0, 0, 0]°, holds, and returns.

A schedule is (setpoints, record duration, move windows): setpoints [(t, q, T)] start a
quintic move to q [rad] over T [s] at t [s]; each window (start, end, hold_end) [s] is a
move and the hold after it. The quintic itself is the C++ library's (trajectory.hpp)."""

from __future__ import annotations

import numpy as np

from densort.errors import ConfigError

__all__ = ["DEG", "START_DEG", "STEP_DEG", "thesis_timeline", "timeline"]

DEG = np.pi / 180.0
START_DEG = np.array([0, 0, 90, 0, 0, 0], float)
STEP_DEG = 45.0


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
        raise ConfigError(f"the return move ends at {t_down + move_s} s, after the record's end {record_s} s")
    sp = [(t_move, q1, move_s), (t_down, q0, move_s)]
    windows = [(t_move, t_move + move_s, t_down), (t_down, t_down + move_s, record_s)]
    return sp, record_s, windows
