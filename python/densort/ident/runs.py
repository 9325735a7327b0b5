"""An excitation run: played in-process, written as an engine log, read back from one (torque from a
measured current where the log has one), and a drive's stamped samples put on the excitation's 1 ms slots. (docs/identification.md)"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Optional

import numpy as np

from densort import _core
from densort.control.gains import IDENT_GAINS
from densort.control.laws import KINDS
from densort.errors import ConfigError
from densort.ident.excitation import Excitation
from densort.ident.parameters import DEG, IdentError, robot_fingerprint
from densort.link.logs import read_log
from densort.model.data import data_path
from densort.model.robots import vp6242
from densort.sim.scenarios import scenario_path


# ---------------------------------------------------------------- runs
def run_in_process(
    excitation: Excitation,
    scenario: str = "thesis",
    hold_before: float = 1.0,
    hold_after: float = 1.0,
    controller: str = "ctpid",
    gains=None,
) -> dict:
    """Play the excitation on a scenario's simulated plant, in-process and
    lock-step: the engine's own loop (ControlCycle + SimDrive), CT + PID on the
    scenario's a-priori model. Returns the Simulation log dict."""
    sc = _core.load_scenario(str(scenario_path(scenario)))
    pid, vs, _ = _core.load_gains(str(gains or data_path(IDENT_GAINS)))
    sim = _core.Simulation(sc, KINDS[controller], pid, vs)
    e = excitation.trajectory()
    sim.reset(e.start, e.start)
    log = sim.run([], hold_before + e.duration + hold_after, excitation=e, excitation_start=hold_before)
    if log["rejected"]:
        raise IdentError(f"the excitation was refused: {log['rejected']}")
    if log["faulted"]:
        raise IdentError(f"the excitation faulted the plant at step {log['fault_step']}")
    return log


def write_status_log(log: dict, path, tau_key: str = "tau_cmd", progress: bool = False) -> Path:
    """An lcm-logger file of DENSORT_STATUS from an in-process run: the fields the
    engine publishes each cycle (q measured, qd estimated, reference, torques),
    utime = cycle x 1000 us as with --clock virtual."""
    import lcm

    from densort.lcmtypes import status_t

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ev = lcm.EventLog(str(path), "w", overwrite=True)
    n = log["q"].shape[1]
    steps = range(len(log["t"]))
    if progress:
        try:
            from tqdm import tqdm

            steps = tqdm(steps, desc="writing the log", leave=False)
        except ImportError:
            pass
    for k in steps:
        m = status_t()
        m.utime, m.cycle, m.njoints, m.state, m.drive, m.drive_fresh = int(k * 1000), k, n, 2, 1, True
        m.controller = 2
        m.q, m.qd = log["q"][k].tolist(), log["qd"][k].tolist()
        m.q_ref, m.qd_ref, m.qdd_ref = log["q_ref"][k].tolist(), log["qd_ref"][k].tolist(), log["qdd_ref"][k].tolist()
        m.tau_cmd, m.current_cmd = log[tau_key][k].tolist(), log["current_cmd"][k].tolist()
        m.e = (log["q"][k] - log["q_ref"][k]).tolist()
        m.saturated = bool(log["saturated"][k])
        m.last_setpoint_seq = m.last_command_seq = m.last_gains_seq = m.last_network_seq = -1
        ev.write_event(m.utime, "DENSORT_STATUS", m.encode())
    ev.close()
    return path


# The status field of a drive's measured-current readback (A, motor side) and
# the flag that says the drive measured it (status_t: current_measured,
# current_meas; docs/engine.md).
CURRENT_FIELDS = ("current_meas",)


def _has_measured_current(st: dict) -> bool:
    if "current_meas" not in st or np.asarray(st["current_meas"]).ndim != 2:
        return False
    flag = st.get("current_measured")
    if flag is None:
        return False
    flag = np.asarray(flag, bool)
    # on the drive's fresh samples: before its first one (b-CAP: the first reply) there is none to measure
    fresh = np.asarray(st.get("drive_fresh", np.ones(len(flag), bool)), bool)
    return bool(flag[fresh].all()) if fresh.any() else bool(flag.all())


@dataclasses.dataclass
class Run:
    """One excitation run from a log, on the drive's sample clock (one sample per
    engine cycle; per RC7M tick on the stream drive; per slave cycle on b-CAP, dt = 8 ms
    on an RC8). Samples the log does not
    hold (the logger dropped them) are NaN and not good."""

    q: np.ndarray  # measured positions (K, n) [rad]
    tau: np.ndarray  # joint torque (K, n) [N m]
    phase: np.ndarray  # excitation sample index of each sample (K,), -1 outside
    good: np.ndarray  # usable sample (K,): present, fresh, no lost tick, no fault
    period_ok: np.ndarray  # (periods,) every sample of the period usable (informative)
    samples_per_period: int
    dt: float
    torque_source: str
    source: str
    missing: int = 0  # samples the log does not hold
    present: np.ndarray = None  # (K,) the log holds the sample
    stamped: int = 0  # b-CAP: samples placed by the controller's time stamps (_on_stamps)
    unsteady: int = 0  # b-CAP: samples left out beside a slip of the controller's clock


def _torque(st: dict, robot, path) -> (np.ndarray, str):
    n = robot.dof
    if _has_measured_current(st):
        kt = np.array([d.gear_ratio * d.torque_constant for d in robot.drives])
        return np.asarray(st["current_meas"], float)[:, :n] * kt, "measured current 'current_meas' x G Kt"
    if "tau_cmd" not in st:
        raise IdentError(f"{path}: DENSORT_STATUS has neither a measured current nor tau_cmd")
    return np.asarray(st["tau_cmd"], float)[:, :n], "commanded torque tau_cmd"


def read_run(
    log_path, excitation: Excitation, robot=None, torque_delay: Optional[float] = None, allow_gaps: bool = False
) -> Run:
    """The excitation run in an engine log (lcm-logger file). Refuses, naming the
    cause: no status, the wrong robot (joint count, the excitation file's robot
    fingerprint, positions outside this robot's limits), gaps in the cycle count
    (messages the logger dropped), an excitation that never started or is cut
    short. Periods with a stale drive sample (drive_fresh false), a lost RC7M tick
    (drive_lost grew), a fault or motor power off are marked unusable. `torque_delay` [periods]: how long after its
    cycle the logged torque acts on the arm (default: 0.5 for a commanded torque
    in-process, 1.5 on the stream drive, -0.5 for a measured current); the torque
    is shifted by it (linear interpolation) so that it lines up with q."""
    robot = robot or vp6242()
    path = str(log_path)
    _check_robot(excitation, robot)
    try:
        log = read_log(path)
    except ValueError as e:  # empty, or not an LCM log at all
        raise IdentError(f"{path}: no DENSORT_STATUS messages: {e}") from e
    if log.errors:
        raise IdentError(f"{path}: damaged log: {log.errors[0]}")
    if "DENSORT_STATUS" not in log:
        raise IdentError(f"{path}: no DENSORT_STATUS messages (not an engine log?)")
    return run_from_status(log["DENSORT_STATUS"], excitation, robot, path, torque_delay, allow_gaps)


def _check_robot(excitation: Excitation, robot) -> None:
    fp = excitation.info.get("robot", {}).get("fingerprint")
    if fp and fp != robot_fingerprint(robot):
        raise IdentError(
            f"wrong robot: the excitation was designed for '{excitation.info['robot'].get('name')}' "
            f"(kinematics {fp}), not for '{robot.name}' (kinematics {robot_fingerprint(robot)})"
        )


def status_from_simulation(
    log: dict, robot=None, current_readback: bool = False, current_quantum: float = 0.0, sample_cycles: int = 1
) -> dict:
    """The DENSORT_STATUS fields of an in-process run (Simulation log), as read_log
    returns them: what the engine would have logged, cycle by cycle. With
    `current_readback` it adds 'current_meas' (and 'current_measured' true): the motor current the drive
    reports at each cycle, i.e. the current that flowed over the previous period
    (the SimDrive's, noise included), rounded to `current_quantum` [A] if > 0.

    `sample_cycles` P > 1 logs the run as a b-CAP drive whose controller samples every P
    cycles (an RC8: 8): a fresh row every P-th cycle (q and the current held between them),
    its current the mean over the last P periods, as the emulator's RC8 reports it
    (docs/rc7m.md)."""
    robot = robot or vp6242()
    N, n = log["q"].shape
    P = int(sample_cycles)
    if P < 1:
        raise ConfigError("sample_cycles must be >= 1")
    fresh = (np.arange(N) % P == 0) if P > 1 else np.ones(N, bool)
    held = np.maximum.accumulate(np.where(fresh, np.arange(N), 0))  # each row's last fresh row
    st = {
        "cycle": np.arange(N),
        "utime": np.arange(N) * 1000,
        "njoints": np.full(N, n),
        "state": np.full(N, 2),
        "drive": np.full(N, 3 if P > 1 else 1),
        "drive_fresh": fresh,
        "q": log["q"][held],
        "qd": log["qd"],
        "q_ref": log["q_ref"],
        "qd_ref": log["qd_ref"],
        "qdd_ref": log["qdd_ref"],
        "tau_cmd": log["tau_cmd"],
        "current_cmd": log["current_cmd"],
        "saturated": log["saturated"],
    }
    if current_readback:
        kt = np.array([d.gear_ratio * d.torque_constant for d in robot.drives])
        i = np.vstack([np.zeros((1, n)), log["tau_applied"][:-1] / kt])  # row k: the current over period k - 1
        if P > 1:  # the mean over the last P periods
            c = np.vstack([np.zeros((1, n)), np.cumsum(i, axis=0)])
            k = np.arange(N)
            i = (c[k + 1] - c[np.maximum(k + 1 - P, 0)]) / np.minimum(k + 1, P)[:, None]
        if current_quantum > 0:
            i = np.round(i / current_quantum) * current_quantum
        st["current_meas"] = i[held]
        st["current_measured"] = np.ones(N, bool)
    return st


MAX_BRIDGE = 8  # samples: the longest run of samples missing from the log that is bridged [ms at 1 kHz]


def _bridge(q, tau, good, present):
    """Bridge, in place, the short holes of the log: a run of at most MAX_BRIDGE
    samples the logger dropped is filled by a cubic spline (scipy's CubicSpline)
    through the usable samples within 24 samples of it, if there are at least 8
    on each side. q and tau are band-limited far below 1 kHz, so its error is of
    order h^4 |q^(4)|, about 1e-9 rad for an 8 ms hole in a 5 Hz excitation.
    Anything else that is not usable (a stale or lost drive sample, a fault) is
    not bridged: the filter restarts on each side of it."""
    from scipy.interpolate import CubicSpline

    real = good.copy()  # knots: measured samples only, never a filled one
    K = len(good)
    for a, b in _runs_of(~present):
        if b - a > MAX_BRIDGE:
            continue
        left = np.flatnonzero(real[max(0, a - 24) : a]) + max(0, a - 24)
        right = np.flatnonzero(real[b : min(K, b + 24)]) + b
        if len(left) < 8 or len(right) < 8:
            continue
        side = np.r_[left, right]
        t = np.arange(a, b)
        q[a:b] = CubicSpline(side, q[side], axis=0)(t)
        tau[a:b] = CubicSpline(side, tau[side], axis=0)(t)
        good[a:b] = True


MAX_STAMP_OFFSET = 0.75  # slave cycles: a sample taken farther than this from its slot is left out
STAMP_GUARD = 10  # slave cycles (80 ms on an RC8) left out on each side of a controller cycle that was not T long
CATCH_UP_SPEED = 0.9  # of each joint's speed limit: the emulated RC8's catch-up ceiling (BcapServer::catch_up)
MAX_CATCH_UP_CYCLES = 60  # slave cycles left out per cycle lost, at most (an excitation near CATCH_UP_SPEED)
STAMP_OUTLIER_US = 4 * 8000  # [us] a stamp this far off its neighbours' line (the running median) is a glitch
MAX_SLIP_SHARE = 0.25  # more slips than this share of the steps: the stamps are not a clock, the slots alone


def catch_up_cycles(peak_speed_fraction: float) -> float:
    """Slave cycles left out after a slip, per slave cycle of time the controller lost there.
    The arm is then behind the targets the engine sent meanwhile; the emulated RC8 takes
    that lag up beside the client's own step within CATCH_UP_SPEED of each joint's speed
    limit (BcapServer::catch_up): a lag of m steps at v of the limit takes m v / (0.9 - v)
    cycles, 6.5 a cycle lost at the identification excitation's 78 %. 1.3 times that, at
    most MAX_CATCH_UP_CYCLES. A controller that loses no time (a real RC8) never needs it."""
    v = float(np.clip(peak_speed_fraction, 0.0, CATCH_UP_SPEED))
    room = CATCH_UP_SPEED - v
    return float(MAX_CATCH_UP_CYCLES) if room <= 0 else min(MAX_CATCH_UP_CYCLES, 1.3 * v / room)


def _not_steady(steady: np.ndarray, slots: np.ndarray, lo: float, hi: float) -> None:
    """Mark, in place, the samples whose slot lies in [lo, hi] not steady (_on_stamps)."""
    steady[(slots >= lo) & (slots <= hi)] = False


def _on_stamps(stamp_us: np.ndarray, slot: np.ndarray, P: int, q: np.ndarray, tau: np.ndarray, catch_up: float = 0.0):
    """Place b-CAP samples by the controller's time stamps (slvRecvFormat 0x0010).

    The fit's clock is the engine's: sample k belongs to slave cycle `slot[k]` (P engine
    cycles of 1 ms a slave cycle, T = P ms). The controller says when it was taken:
    stamp_us[k] on its own clock.

    Glitches. A stamp more than STAMP_OUTLIER_US off the line of its neighbours (s - n T
    against its running median over 11 samples, mirrored at the ends) is left out, and so
    is a sample whose stamp does not increase on its predecessor: a broken or hostile
    stamp neither drops the rest of the run nor moves it. Two or more in a row are a
    disturbance: STAMP_GUARD slots around them are not steady.

    Segments. Between two samples whose stamps step as their slots do (within T/16),
    nobody slipped: the samples are T apart on the arm's own time. Where the step is off,
    one side lost time: the controller's host held it (its stamps step short; the
    emulated RC8 on a loaded machine), or the engine's (they step long), or a request
    came a tick early or late in the cycle (a 1 ms stamp step is a slip).

    The rate a of the two clocks is fitted within the segments (least squares, one
    offset per segment), never across a slip. It was fitted across the whole run
    before, with one offset: on a host that held the emulator 10 ms every 0.5 s that
    gave a = 0.982, every q̇ 1.8 % and q̈ 3.6 % off, the inertial parameters with them.
    On one host a is 1; on a real link it is the clocks' drift.

    Each segment's offset is its slots' (the median of s/a - n T over it): after a slip
    of either side the arm follows the targets, which the engine sends every slave
    cycle on its own clock, so a sample's phase in the excitation is its slot, not its
    stamp. (The emulated RC8 takes up the time its host held it within its speed limits,
    BcapServer::catch_up; an engine that loses cycles sends its targets late, and the
    arm follows them there.) With one offset for the run, every sample after a slip sat
    that slip's lost time off its phase in the periods' average, and those more than
    MAX_STAMP_OFFSET slots off were dropped. Within a segment, a sample's residual from
    the segment's line (jitter below T/16 on a real link) is where in its slot it was
    taken: q and tau are interpolated from there to the slot by a cubic through that
    segment's samples (scipy's CubicSpline), error of order h^4 |q^(4)| at h = 8 ms.

    Guards. Where two segments meet, the servo's reference jumped (a target overwritten
    or two in one cycle): the arm's motion there has content at the servo's bandwidth
    (measured: +-1.7 N m on joint 2 for 50 ms after a 1 ms slip on the emulated RC8)
    that 8 ms samples cannot resolve, so the STAMP_GUARD slots on each side are not
    steady: left out of the filter and of the average over periods, which takes them
    from the other periods. Where the controller lost m slave cycles of time there
    (against the last segment of at least 4 samples, so a glitch's pair of slips loses
    nothing), `catch_up` m more slots are left out after it (catch_up_cycles()).
    Measured on the emulated RC8 with its host held 6 ms every 1.7 s and 12 ms every
    2.3 s, the worst base parameter: 3.2 -> 0.65 % and 6.5 -> 1.00 % against the one
    rate and offset for the run (docs/identification.md).

    Returns (q, tau, kept, steady): the values at the slots, the samples kept, the
    samples away from a slip; None when fewer than 8 samples carry a usable stamp (the
    slots alone). When more than MAX_SLIP_SHARE of the steps are slips (adjacent ones
    counted once), the stamps are not a clock: (q, tau, None, steady), the samples left
    on their slots and only the steps T/2 or more off guarded (none, if those too are
    more than MAX_SLIP_SHARE of the steps: no time in the stamps at all)."""
    from scipy.interpolate import CubicSpline
    from scipy.ndimage import median_filter

    period_us = P * 1e3
    keep = (stamp_us >= 0) & np.isfinite(q).all(1) & np.isfinite(tau).all(1)
    k = np.flatnonzero(keep)
    if len(k) < 8:
        return None  # no usable stamps: the engine's clock alone
    nn = slot.astype(float)
    d = stamp_us[k].astype(float) - period_us * slot[k]
    glitch = np.abs(d - median_filter(d, size=11, mode="mirror")) > STAMP_OUTLIER_US  # mirror: the ends too
    calm = np.ones(len(q), bool)  # not around two or more glitches in a row (a disturbance)
    for g0, g1 in _runs_of(glitch):
        if g1 - g0 >= 2:
            _not_steady(calm, nn, slot[k[g0]] - STAMP_GUARD, slot[k[g1 - 1]] + STAMP_GUARD)
    k = k[~glitch]
    if len(k) < 8:
        return None
    k = k[np.r_[True, np.diff(stamp_us[k]) > 0]]  # a stamp that does not increase on its predecessor
    if len(k) < 8:
        return None
    s, n = stamp_us[k].astype(float), slot[k].astype(float)
    err = np.diff(s) - period_us * np.diff(n)  # each step's error [us] against its slots'
    cuts = np.flatnonzero(np.abs(err) > period_us / 16)  # the steps that slipped
    segs = list(zip(np.r_[0, cuts + 1], np.r_[cuts + 1, len(s)]))  # between slips: T apart on the arm's time
    events, i = 0, 0
    while i < len(cuts):  # one sample a tick early or late slips twice, by errors that cancel: once
        pair = (
            i + 1 < len(cuts) and cuts[i + 1] == cuts[i] + 1 and abs(err[cuts[i]] + err[cuts[i + 1]]) <= period_us / 16
        )
        events, i = events + 1, i + (2 if pair else 1)
    if events > MAX_SLIP_SHARE * (len(k) - 1):
        # the stamps do not step with the slots: not a clock. The slots place the samples; the
        # gross slips (a step T/2 or more off) are still guarded.
        steady = np.ones(len(q), bool)
        gross = np.flatnonzero(np.abs(err) >= period_us / 2)
        if len(gross) <= MAX_SLIP_SHARE * (len(k) - 1):  # else no time at all in them: ignored
            steady = calm
            for i in gross:
                _not_steady(steady, nn, n[i] - STAMP_GUARD, n[i + 1] + STAMP_GUARD)
        return q, tau, None, steady
    num = den = 0.0
    for a0, b0 in segs:  # the rate: one slope, an offset per segment
        dn, ds = n[a0:b0] - n[a0:b0].mean(), s[a0:b0] - s[a0:b0].mean()
        num, den = num + dn @ ds, den + dn @ dn
    a = num / (den * period_us) if den > 0 else 1.0
    x = np.empty(len(k))
    offset = []  # each segment's offset [us] on the controller's clock
    for a0, b0 in segs:
        D = float(np.median(s[a0:b0] / a - period_us * n[a0:b0]))
        x[a0:b0] = (s[a0:b0] / a - D) / period_us
        offset.append(D)
    ok = np.abs(x - n) <= MAX_STAMP_OFFSET
    q, tau = q.copy(), tau.copy()
    kept = np.zeros(len(q), bool)
    for a0, b0 in segs:
        i = np.flatnonzero(ok[a0:b0]) + a0
        moved = np.abs(x[i] - n[i]) > 1e-6
        if len(i) >= 4 and moved.any():
            q[k[i]] = CubicSpline(x[i], q[k[i]], axis=0)(n[i])
            tau[k[i]] = CubicSpline(x[i], tau[k[i]], axis=0)(n[i])
        elif moved.any():
            i = i[~moved]  # too few to interpolate: those on their slot only
        kept[k[i]] = True
    steady = calm
    # the offset of the last segment of at least 4 samples (the first such, to start: not a glitch)
    ref = next((offset[j] for j, (a0, b0) in enumerate(segs) if b0 - a0 >= 4), offset[0])
    for j, (a0, _) in enumerate(segs[1:], start=1):  # a slip between samples a0 - 1 and a0
        lost_us = (
            ref - offset[j]
        )  # the controller's clock fell behind the slots by this much (its stamps stepped short)
        after = STAMP_GUARD + (int(np.ceil(catch_up * lost_us / period_us)) if lost_us > 0 else 0)
        _not_steady(steady, nn, n[a0 - 1] - STAMP_GUARD, n[a0] + after)
        if segs[j][1] - segs[j][0] >= 4:
            ref = offset[j]
    return q, tau, kept, steady


def _excitation_start(q_ref: np.ndarray, ref: np.ndarray, tol: float, L: int) -> Optional[int]:
    """The sample c0 whose next references q_ref[c0 + 1 ..] are the excitation's e(dt), e(2 dt), ...
    (found by any of the first L references, so a sample the logger dropped there does not lose
    the start); None if there is none."""
    K = len(q_ref)
    tried = set()
    for j in range(L):
        for r in np.flatnonzero(np.abs(q_ref - ref[j]).max(1) < tol):
            c = int(r) - 1 - j
            if c < 0 or c + L >= K or c in tried:
                continue
            tried.add(c)
            w = q_ref[c + 1 : c + L + 1]
            have = np.isfinite(w).all(1)
            if have.sum() >= L // 2 and np.abs(w[have] - ref[have]).max() < 1e-9:
                return c
        if len(tried) > 1000:
            break
    return None


def run_from_status(
    st: dict,
    excitation: Excitation,
    robot=None,
    path: str = "(status)",
    torque_delay: Optional[float] = None,
    allow_gaps: bool = False,
) -> Run:
    """read_run on a DENSORT_STATUS dict (read_log's, or status_from_simulation's).

    A log with gaps (status messages the logger dropped) is refused, naming the
    first gap, unless `allow_gaps`: then the missing samples are placed on the
    drive's clock, holes of at most MAX_BRIDGE samples are bridged and the samples
    near longer ones dropped (docs/identification.md, "The samples' clock, and holes")."""
    robot = robot or vp6242()
    _check_robot(excitation, robot)
    n = robot.dof
    nj = int(st["njoints"][0]) if "njoints" in st else 6
    if nj != n:
        raise IdentError(f"{path}: wrong robot: the log has {nj} joints, the model '{robot.name}' {n}")
    if not _has_measured_current(st) and "controller" in st and (np.asarray(st["controller"]) == 5).any():
        # first: no gap-free log would help
        raise IdentError(
            f"{path}: a position-mode run (controller 5, b-CAP slave mode) without a measured current: "
            "the engine commands no torque there, so the fit needs the drive's current readback "
            "(status current_measured true, with current_meas)"
        )
    cyc = np.asarray(st["cycle"], np.int64)
    if len(cyc) < 2:
        raise IdentError(f"{path}: {len(cyc)} status message(s): not a run")
    if np.any(np.diff(cyc) <= 0):
        k = int(np.flatnonzero(np.diff(cyc) <= 0)[0])
        raise IdentError(
            f"{path}: the status cycles do not increase (cycle {cyc[min(k + 1, len(cyc) - 1)]} after "
            f"{cyc[k]}): two engines on one channel, or not one run"
        )
    q_rows = np.asarray(st["q"], float)[:, :n]
    lo, hi = robot.q_min - 2 * DEG, robot.q_max + 2 * DEG
    out = np.flatnonzero(((q_rows < lo) | (q_rows > hi)).any(1))
    if len(out):
        k = out[0]
        j = int(np.flatnonzero((q_rows[k] < lo) | (q_rows[k] > hi))[0])
        raise IdentError(
            f"{path}: wrong robot: joint {j + 1} is at {np.degrees(q_rows[k, j]):.1f} deg at cycle "
            f"{cyc[k]}, outside the limits of '{robot.name}' [{np.degrees(robot.q_min[j]):.0f}, "
            f"{np.degrees(robot.q_max[j]):.0f}] deg"
        )
    gaps = np.flatnonzero(np.diff(cyc) != 1)
    if len(gaps) and not allow_gaps:
        missing = int(np.sum(np.diff(cyc)[gaps] - 1))
        g = gaps[0]
        raise IdentError(
            f"{path}: the log has gaps: {missing} status messages missing in {len(gaps)} gap(s), the "
            f"first after cycle {cyc[g]} (t = {cyc[g] * 1e-3:.3f} s), {cyc[g + 1] - cyc[g] - 1} cycles "
            "long; the logger dropped them (record inside tools/netns-run, at real-time priority, or "
            "fit with allow_gaps=True / --allow-gaps: short holes bridged, samples near long ones dropped)"
        )
    tau_rows, source = _torque(st, robot, path)
    rows = len(cyc)
    drive = np.asarray(st.get("drive", np.ones(rows)), int)
    fresh = np.asarray(st.get("drive_fresh", np.ones(rows, bool)), bool)
    state = np.asarray(st["state"], int)
    stream = int(drive[0]) == 2
    bcap = int(drive[0]) == 3
    P = 1  # engine cycles per drive sample
    # The samples and their clock. Cycle k's row is sample k, except on the stream drive, where
    # the RC7M is the clock (docs/rc7m.md): a cycle without a fresh state is not a period of the
    # robot's time (the engine held its command and its reference), so the samples are the fresh
    # rows, counted by the drive's own counter of states received (drive_received), which counts
    # on while the logger drops messages. Rows the logger dropped are missing samples (NaN), not
    # a refusal: process() bridges short ones and drops the periods' samples near long ones.
    if stream:
        sel = fresh
        if "drive_received" in st:
            clock = np.asarray(st["drive_received"], np.int64)
        elif np.all(np.diff(cyc) == 1):
            clock = np.cumsum(fresh)
        else:
            raise IdentError(
                f"{path}: a stream-drive log with gaps and no drive_received counter: its samples "
                "cannot be placed on the RC7M's clock"
            )
    elif bcap:
        # b-CAP slave mode: the engine's timer is the clock and the controller samples once per
        # slave cycle (1 ms RC7M, 8 ms RC8): the fresh rows, each placed in the slave cycle of its
        # request by the engine's cycle (which counts on while the logger drops messages). A reply
        # comes back at least one cycle after its request and less than a slave cycle later (else
        # it is a miss), so slot = floor((cycle - r) / P), r the residue of the replies on time.
        fr = np.flatnonzero(fresh)
        if len(fr) < 3:
            raise IdentError(f"{path}: no fresh drive sample in the log")
        d = np.diff(cyc[fr])
        P = int(np.bincount(d[d > 0]).argmax())
        r = int(np.bincount(cyc[fr] % P, minlength=P).argmax())
        slot = (cyc[fr] - r) // P
        _, first = np.unique(slot, return_index=True)  # a second reply in one slave cycle: the first kept
        sel = np.zeros(rows, bool)
        sel[fr[first]] = True
        clock = np.zeros(rows, np.int64)
        clock[fr[first]] = slot[first]
    else:
        sel = np.ones(rows, bool)
        clock = cyc
    idx = np.flatnonzero(sel)
    if len(idx) < 2:
        raise IdentError(f"{path}: no fresh drive sample in the log")
    ck = clock[idx]
    if np.any(np.diff(ck) <= 0):
        raise IdentError(f"{path}: the drive's sample counter does not increase (not one run)")
    q_sel, tau_sel = q_rows[idx], tau_rows[idx]
    stamps = np.asarray(st["drive_stamp_us"], np.int64)[idx] if bcap and "drive_stamp_us" in st else None
    placed_by = None
    if stamps is not None:
        # the catch-up after a slip the controller lost time in, at the excitation's peak speed
        _, qd_e, _ = excitation.trajectory().evaluate(np.arange(0.0, excitation.period, 1e-3 * P))
        peak = float((np.abs(qd_e) / np.asarray(robot.qd_max)).max())
        placed_by = _on_stamps(stamps, ck, P, q_sel, tau_sel, catch_up_cycles(peak))
    if placed_by is not None and placed_by[2] is None:  # stamps that are not a clock: gross slips guarded
        steady, stamped = placed_by[3], 0
    elif placed_by is not None:
        # the controller's own time stamp of each reply: its samples placed where they were taken
        q_sel, tau_sel, placed, steady = placed_by
        idx, ck = idx[placed], ck[placed]
        q_sel, tau_sel, steady = q_sel[placed], tau_sel[placed], steady[placed]
        stamped = len(idx)
    else:
        steady = np.ones(len(idx), bool)
        stamped = 0
    K = int(ck[-1] - ck[0] + 1)
    at = ck - ck[0]
    present = np.zeros(K, bool)
    present[at] = True
    nanq = np.full((K, n), np.nan)
    q, q_ref, tau = nanq.copy(), nanq.copy(), nanq.copy()
    q[at], tau[at] = q_sel, tau_sel
    q_ref[at] = np.asarray(st["q_ref"], float)[idx, :n]
    good = np.zeros(K, bool)
    ok_row = fresh & (state <= 2) & np.isfinite(q_rows).all(1) & np.isfinite(tau_rows).all(1)
    if "drive_lost" in st:  # RC7M ticks the engine never saw: the command acted longer than its period
        lost = np.asarray(st["drive_lost"], np.int64)[idx]
        ok_row_sel = ok_row[idx] & np.r_[True, np.diff(lost) == 0]
    else:
        ok_row_sel = ok_row[idx]
    good[at] = ok_row_sel & steady
    _bridge(q, tau, good, present)  # short holes the logger left (in place)
    if torque_delay is None:
        # the torque acting at the sample instant t_k: a command computed in cycle k is held over
        # [t_k, t_k+1] in-process (sim, b-CAP: a delay of half a period) and over [t_k+1, t_k+2] on the
        # stream drive (applied at the RC7M's next tick, docs/rc7m.md): 1.5 periods. A measured current
        # reported with sample k flowed over the previous sample period (in-process and the stream: the
        # last 1 ms; b-CAP on an RC8: the mean over the last 8 ms slave cycle, docs/rc7m.md): -0.5.
        torque_delay = -0.5 if source.startswith("measured") else (1.5 if stream else 0.5)
    if torque_delay:
        k = np.arange(K, dtype=float)
        tau = np.stack([np.interp(k - torque_delay, k, tau[:, j]) for j in range(n)], axis=1)
        good &= np.isfinite(tau).all(1)  # a missing sample spoils the shifted torque beside it
    # the excitation's start: the sample c0 whose next references are e(dt), e(2 dt), ... (found by any
    # of the first 50 references, so a sample the logger dropped there does not lose the start)
    e = excitation.trajectory()
    M = int(round(excitation.period * 1000))
    dt = 1e-3
    L = 50
    ref, _, _ = e.evaluate(np.arange(1, L + 1) * dt)
    scale = max(1e-9, float(np.abs(ref - e.start).max()))
    tol = 1e-9 * max(1.0, scale) + 1e-12
    if bcap:  # the start is found on the engine's cycles (every row), the samples are every P-th cycle
        if M % P:
            raise IdentError(
                f"{path}: the excitation's period ({M} ms) is not a whole number of the "
                f"controller's {P} ms slave cycles: its samples would not line up over the periods"
            )
        K_c = int(cyc[-1] - cyc[0] + 1)
        q_ref_c = np.full((K_c, n), np.nan)
        q_ref_c[cyc - cyc[0]] = np.asarray(st["q_ref"], float)[:, :n]
        c0 = _excitation_start(q_ref_c, ref, tol, L)
        if c0 is None:
            raise IdentError(
                f"{path}: this excitation never started in the log (its reference is not in q_ref): "
                "the wrong excitation file, or the engine refused it (status.last_refusal 9: the "
                "reference was not at rest at its start)"
            )
        # sample s (slot ck[0] + s) is the slave cycle starting at engine cycle (ck[0] + s) P + r; its
        # phase in slave cycles counts from the first slot at or after the excitation's start
        start_c = int(cyc[0]) + c0
        first_slot = -(-(start_c - r) // P)
        phase = np.arange(K) + int(ck[0]) - first_slot
        run = _run_on_phase(q, tau, good, present, phase, e.periods, M // P, dt * P, source, path)
        run.stamped, run.unsteady = stamped, int((~steady).sum())
        return run
    c0 = _excitation_start(q_ref, ref, tol, L)
    if c0 is None:
        raise IdentError(
            f"{path}: this excitation never started in the log (its reference is not in q_ref): "
            "the wrong excitation file, or the engine refused it (status.last_refusal 9: the "
            "reference was not at rest at its start)"
        )
    return _run_on_phase(q, tau, good, present, np.arange(K) - c0, e.periods, M, dt, source, path)


def _run_on_phase(q, tau, good, present, phase, periods: int, M: int, dt: float, source: str, path: str) -> Run:
    """The Run of samples whose phase (sample index counted from the excitation's
    start; M samples of dt a period) is known: samples outside the excitation get
    phase -1, and a period is usable only if all its samples are."""
    total = periods * M
    if phase[-1] < total - 1:
        raise IdentError(
            f"{path}: the excitation is cut short: the log ends {(phase[-1] + 1) * dt:.2f} s into it, "
            f"of {total * dt:.2f} s ({periods} periods)"
        )
    inside = (phase >= 0) & (phase < total)
    phase = np.where(inside, phase, -1)
    period_ok = np.array([bool(good[inside & (phase // M == p)].all()) for p in range(periods)])
    return Run(
        q=q,
        tau=tau,
        phase=phase,
        good=good,
        period_ok=period_ok,
        samples_per_period=M,
        dt=dt,
        torque_source=source,
        source=path,
        missing=int(len(present) - present.sum()),
        present=present,
    )


def _runs_of(mask: np.ndarray):
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(idx[::2], idx[1::2]))
