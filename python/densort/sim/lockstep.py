"""The lock-step simulation of the dissertation's runs (docs/experiments.md): the C++
``_core.Simulation`` (plant, controller, quintic reference at 1 kHz) on a scenario.

Before the record starts the controller holds the arm for ``WARMUP`` seconds, as on
the hardware, where the controller was already holding the robot when a set point
began; without it the record would open with the start transient of the model's
gravity error, which is not what the figures show."""

from __future__ import annotations

from typing import Optional

import numpy as np

from densort import _core
from densort.control.gains import THESIS_GAINS
from densort.control.laws import KINDS, NETWORK
from densort.control.trajectory import DEG, START_DEG, STEP_DEG, timeline
from densort.model.data import data_path
from densort.sim.scenarios import scenario_path

__all__ = ["FOLLOWING_ERROR_DEG", "WARMUP", "simulate"]

WARMUP = 5.0  # s of holding before the record
# The runs' supervisor (densort/simulation.hpp: the engine's own) keeps the engine's limits with the
# following error of data/engine/thesis.yaml: this scenario's controller model is 15-20 % wrong on purpose
# (§7), and CT + PID then lags by up to 28.7 deg, past the engine's default 10 deg.
FOLLOWING_ERROR_DEG = 45.0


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
    open_loop = open_loop_error is not None
    if following_error_deg is None:
        following_error_deg = float("inf") if open_loop else FOLLOWING_ERROR_DEG
    sim = _simulation(scenario, controller, pid, vs, network, half_step, following_error_deg, open_loop)
    if open_loop_error is not None:
        return _open_loop(sim, move_s, open_loop_error, open_loop_ref0_deg, perturb)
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


def _simulation(
    scenario: str,
    controller: str,
    pid,
    vs,
    network: Optional[str],
    half_step: bool,
    following_error_deg: float = FOLLOWING_ERROR_DEG,
    open_loop: bool = False,
):
    """The Simulation of `controller` on `scenario`; missing gains from gains/thesis.yaml."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    if pid is None or vs is None:
        p, v, _ = _core.load_gains(str(data_path(THESIS_GAINS)))
        pid, vs = pid or p, vs or v
    net = ""
    if controller == "nn_vs":
        net = str(network or data_path(NETWORK))
    sim = _core.Simulation(
        sc,
        KINDS[controller],
        pid,
        vs,
        network=net,
        following_error_deg=following_error_deg,
        velocity_factor=float("inf") if open_loop else 1.2,
    )
    sim.half_step_prediction = bool(half_step)
    return sim


def _open_loop(sim, move_s: float, open_loop_error, open_loop_ref0_deg, perturb: float) -> dict:
    """§3.2: expected [0,0,0,-90,0,-90]° (toolbox) = native [0,0,90,-90,0,-90]°, real one degree off."""
    q_ref0 = np.radians(open_loop_ref0_deg if open_loop_ref0_deg is not None else [0, 0, 90, -90, 0, -90])
    q_true0 = q_ref0 + np.radians(float(open_loop_error)) + perturb
    sim.reset(q_true0, q_ref0)
    log = sim.run([(0.0, q_ref0 + STEP_DEG * DEG, move_s)], move_s)
    log["windows"] = [(0.0, move_s, move_s)]
    log["stop_impacts"] = sim.stop_impacts
    return log
