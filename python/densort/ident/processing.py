"""A run's data for the fit: zero-phase filtering of q and tau, differentiation, decimation and the
average over periods. (docs/identification.md)"""

from __future__ import annotations

import dataclasses
from typing import List, Optional

import numpy as np

from densort.ident.parameters import COULOMB_CUTOFF_HZ, COULOMB_SMOOTHING, CUTOFF_HZ, FILTER_ORDER, IdentError
from densort.ident.runs import Run, _runs_of


@dataclasses.dataclass
class Data:
    """One averaged period, decimated: q, qd, qdd, tau (S, n), each sample the mean
    over the periods that hold it usable (count); t: its time in the period [s];
    tau_std: per joint, the torque's spread over periods [N m] (one sample, one
    period); periods: those that gave at least one sample."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    coulomb: np.ndarray  # the Coulomb column s(qd) filtered like tau (S, n), see process()
    tau_std: np.ndarray
    periods: List[int]
    cutoff_hz: float
    decimate: int
    torque_source: str
    t: np.ndarray = None  # (S,) [s]
    count: np.ndarray = None  # (S,) periods averaged
    dt: float = 1e-3  # [s] the run's sample period (before decimation): 8 ms on an RC8


def _derivative(x: np.ndarray, h: float, order: int) -> np.ndarray:
    """d^order x / dt^order along axis 0, samples h apart: the derivative of the polynomial of
    degree w - 1 through each w samples (scipy.signal.savgol_filter, window w, order w - 1: the
    w-point central differences, error O(h^(w-1))); w = 5 at 1 kHz, w = 9 on samples slower than
    2 ms (an RC8's 8 ms).

    np.gradient's three-point differences, applied twice, attenuate sin(w h)/(w h) per pass:
    0.3 % at 20 Hz on 1 ms samples, but 30 % on 8 ms ones, which put the parameters 2.5 % off
    on noise-free data; the five-point ones gave 0.8 %. Those still lose about
    (omega h)^4 / 30 of qd and (omega h)^4 / 90 of qdd: at 8 ms, 3.4 % and 1.1 % at the 20 Hz
    cut-off, 0.2 % and 0.07 % at 10 Hz. The nine-point ones, on the emulated RC8's logs
    (docs/identification.md): the worst base parameter 1.08 -> 0.88 % and 1.06 -> 0.87 % on
    the two worst of four, 0.67 -> 0.62 % in-process; noise-free and without a quantum,
    0.73 / 0.63 -> 0.54 / 0.41 % over the emulator and 0.31 -> 0.26 % in-process. q and tau
    are low-passed at CUTOFF_HZ first; the Coulomb column's velocity (COULOMB_CUTOFF_HZ, 50 Hz
    at 8 ms) goes through them too, where they keep more of it (at 30 Hz 0.98 of the
    derivative against 0.87) and pass more of its noise; the measurements above include it."""
    from scipy.signal import savgol_filter

    w = 5 if h <= 2e-3 else 9
    return savgol_filter(x, w, w - 1, deriv=order, delta=h, axis=0, mode="interp")


COULOMB_SUBSAMPLES = 8  # points per sample period at which the Coulomb law is averaged (process())


def _window_times(K: int, sub: int) -> np.ndarray:
    """(K * sub,) the points, in samples, at which a window mean over [t_k - T, t_k + T] is
    taken for each of K consecutive samples: sub points 2 ((m + 1/2) / sub - 1/2) samples
    around each, clipped to the run's ends (_window_mean_tanh, _window_mean_regressor)."""
    off = 2.0 * ((np.arange(sub) + 0.5) / sub - 0.5)
    return np.clip(np.arange(K, dtype=float)[:, None] + off[None, :], 0.0, K - 1.0).ravel()


def _window_mean_tanh(qd: np.ndarray, sub: int = 2 * COULOMB_SUBSAMPLES) -> np.ndarray:
    """The mean of s(qd) = tanh(qd / COULOMB_SMOOTHING) over the two sample periods
    centred on each sample, [t_k - T, t_k + T]: the torque the fit holds at sample k
    is that mean. A torque sample is a mean over one period (a current readback
    averaged over the RC8's 8 ms slave cycle over [t_k - T, t_k]; a command held over
    [t_k, t_k + T]), and torque_delay's linear interpolation by half a sample averages
    two of them. The friction switches within that window at a reversal. qd (K, n),
    sampled every period, is interpolated (scipy's CubicSpline) at `sub` points
    2 ((m + 1/2) / sub - 1/2) periods around each sample, s taken there and averaged.
    At 8 ms, where qd changes by about qdd 8 ms = 0.026 rad/s (qdd = 3.3 rad/s^2)
    across a reversal, s(qd) at the centre was 0.04-0.07 N m off the measured torque
    on joints 1-3 (fc = 2 N m) over 0.02 < |qd| < 0.1 rad/s, and biased the inertial
    parameters (docs/identification.md). process() uses it on samples slower than
    2 ms only: at 1 kHz it is s(qd) within 1e-3."""
    from scipy.interpolate import CubicSpline

    K = len(qd)
    if K < 4 or sub <= 1:
        return np.tanh(qd / COULOMB_SMOOTHING)
    v = CubicSpline(np.arange(K, dtype=float), qd, axis=0)(_window_times(K, sub)).reshape(K, sub, -1)
    return np.tanh(v / COULOMB_SMOOTHING).mean(axis=1)


def process(
    run: Run,
    cutoff_hz: float = CUTOFF_HZ,
    decimate: Optional[int] = None,
    skip_periods: int = 1,
    order: int = FILTER_ORDER,
) -> Data:
    """Zero-phase filtering (Butterworth, `order`, cut-off `cutoff_hz`, forward
    and backward: scipy.signal.filtfilt) of q and tau alike (parallel filtering:
    the same filter on both sides of tau = Y pi), qd and qdd by central
    differences of the filtered q, decimation by `decimate`, and the mean over
    the usable periods after the first `skip_periods` (the start transient).

    The Coulomb column is the one regressor column that is not smooth: s(qd) =
    tanh(qd / 0.02 rad/s) switches within milliseconds at a velocity reversal,
    and filter(s(qd)) is far from s(filter(qd)). It is therefore computed from a
    wide-band velocity (central difference of q low-passed at COULOMB_CUTOFF_HZ)
    and then filtered like tau (Gautier 1997's parallel filtering, for that
    column); without it the identified parameters were 3-4 % off on noise-free data."""
    from scipy.signal import butter, filtfilt

    M = run.samples_per_period
    if decimate is None:  # to about 100 Hz: x10 at 1 kHz, x1 on an RC8's 8 ms samples (125 Hz)
        decimate = max(1, int(round(0.01 / run.dt)))
        while M % decimate:
            decimate -= 1
    if M % decimate:
        raise IdentError(f"decimate {decimate} must divide the period's {M} samples")
    fs = 1.0 / run.dt
    if cutoff_hz >= 0.5 * fs:
        raise IdentError(f"cut-off {cutoff_hz:g} Hz at or above the Nyquist frequency of {fs:g} Hz samples")
    bb, aa = butter(order, cutoff_hz, fs=fs)
    # the wide-band velocity of the Coulomb column: 200 Hz at 1 kHz, 0.8 x Nyquist (50 Hz) at 125 Hz
    bw, aw = butter(order, min(COULOMB_CUTOFF_HZ, 0.4 * fs), fs=fs)
    edge = int(3 * (1.0 / cutoff_hz) / run.dt) + 3 * order  # the filter's start-up, kept away from
    n = run.q.shape[1]
    fq = np.full_like(run.q, np.nan)
    fd = np.full_like(run.q, np.nan)
    fdd = np.full_like(run.q, np.nan)
    ft = np.full_like(run.tau, np.nan)
    fc = np.full_like(run.tau, np.nan)
    for a, b in _runs_of(run.good):
        if b - a < 2 * edge + 10:
            continue
        qf = filtfilt(bb, aa, run.q[a:b], axis=0)
        tf = filtfilt(bb, aa, run.tau[a:b], axis=0)
        qd = _derivative(qf, run.dt, 1)
        qdd = _derivative(qf, run.dt, 2)
        qd_wide = _derivative(filtfilt(bw, aw, run.q[a:b], axis=0), run.dt, 1)
        s_qd = _window_mean_tanh(qd_wide) if run.dt > 2e-3 else np.tanh(qd_wide / COULOMB_SMOOTHING)
        cf = filtfilt(bb, aa, s_qd, axis=0)
        s = slice(a + edge, b - edge)
        fq[s], fd[s], fdd[s], ft[s] = qf[edge:-edge], qd[edge:-edge], qdd[edge:-edge], tf[edge:-edge]
        fc[s] = cf[edge:-edge]
    P = len(run.period_ok)
    S = M // decimate
    cols = []  # per period p >= skip_periods: (S,) sample rows, one per decimated phase
    use = []
    ok = np.isfinite(fq).all(1) & np.isfinite(fd).all(1) & np.isfinite(fdd).all(1) & np.isfinite(ft).all(1)
    for p in range(skip_periods, P):
        i0 = np.flatnonzero(run.phase == p * M)  # the phase counts up by one per sample
        if len(i0) == 0 or i0[0] + M > len(ok):
            continue
        r = i0[0] + np.arange(0, M, decimate)
        if ok[r].any():
            use.append(p)
            cols.append(np.where(ok[r], r, -1))
    count = np.sum([c >= 0 for c in cols], axis=0) if cols else np.zeros(S, int)
    keep = count >= 1
    if not keep.any():
        bad = [p for p in range(P) if not run.period_ok[p]]
        raise IdentError(
            f"{run.source}: no usable period: {P} periods, {skip_periods} skipped as the start "
            f"transient, {len(bad)} with a stale drive sample, a fault or motors off "
            f"(periods {bad[:10]}), {run.missing} samples missing from the log, "
            f"{run.unsteady} left out beside clock slips of a b-CAP controller, and no sample of "
            "the period usable in any of them; record more periods"
        )

    def mean(X):  # (S_kept, n): the mean over the periods that hold each sample
        V = np.stack([np.where((c >= 0)[:, None], X[np.maximum(c, 0)], np.nan) for c in cols])[:, keep]
        return np.nanmean(V, axis=0), V

    (Qm, _), (QDm, _), (QDDm, _), (COm, _) = mean(fq), mean(fd), mean(fdd), mean(fc)
    TAUm, TAU = mean(ft)
    two = count[keep] >= 2
    tau_std = np.nanstd(TAU[:, two], axis=0, ddof=1).mean(0) if two.sum() >= 10 else np.full(n, np.nan)
    t = np.arange(S)[keep] * decimate * run.dt
    return Data(
        q=Qm,
        qd=QDm,
        qdd=QDDm,
        tau=TAUm,
        coulomb=COm,
        tau_std=tau_std,
        periods=use,
        cutoff_hz=cutoff_hz,
        decimate=decimate,
        torque_source=run.torque_source,
        t=t,
        count=count[keep],
        dt=run.dt,
    )
