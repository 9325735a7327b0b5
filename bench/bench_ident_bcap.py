"""Benchmark (not a test) of identification over b-CAP position mode on an emulated RC8
(docs/identification.md, "Position mode (b-CAP) on an RC8"): the shipped identification
excitation, all of its periods (40, 200 s), streamed by densort-engine to densort-rc7m-emu
(8 ms slave cycle, 1 mA current readback, scenario thesis_noise), logged by lcm-logger, and
fitted; then a held-out run of the validation excitation (3 periods).

Printed: the worst base parameter (ident.parameter_errors, SDP) fitted on the first 8, 16,
... periods of the one log, the median of the base parameters that matter, the held-out R and
RMS / peak, the emulator's stall steps and the samples left out beside clock slips; and the
same fit in-process (status_from_simulation at 8 ms, the same quantum: what the quantum and
the sampling explain). Run: tools/bench ident-bcap (about 5 min). Environment:
  DENSORT_BENCH_PERIODS   periods of the identification run (default 40)
  DENSORT_BENCH_STALL     "EVERY_S,MS": hold the emulator's host MS ms every EVERY_S s
                          (--host-stall-every / --host-stall-ms), as a loaded machine does
  DENSORT_BENCH_KEEP      a folder to copy the two logs to
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

import densort
from densort import _core, ident

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from engine_procs import Procs, bcap_rc8_identification_run

QUANTUM = 1e-3
PERIODS = int(os.environ.get("DENSORT_BENCH_PERIODS", "40"))
STALL = os.environ.get("DENSORT_BENCH_STALL", "")
KEEP = os.environ.get("DENSORT_BENCH_KEEP", "")


def fit_errors(data, vp, base, prior, truth):
    fit = ident.estimate(data, vp, base=base, prior=prior)
    Wj = base.columns(ident.regressor_matrix(vp, data))  # the window-mean regressor: once
    err = ident.parameter_errors(fit.beta_sdp, truth, Wj.reshape(-1, base.rank), data.tau.ravel())
    sig = ident.significant_parameters(truth, Wj, data.tau)
    rel = np.abs(fit.beta_sdp - truth)[sig] / np.abs(truth[sig])
    return fit, err, float(np.median(rel))


def main() -> int:
    vp = densort.vp6242()
    base = ident.base_parameters(vp)
    prior = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml"))).model
    truth = ident.true_base_parameters("thesis_noise", base)
    exc = ident.Excitation.load(densort.data_path("ident/identification.json"))
    exc.periods = PERIODS
    held = ident.Excitation.load(densort.data_path("ident/validation.json"))
    held.periods = 3
    extra = ()
    if STALL:
        every, ms = STALL.split(",")
        extra = ("--host-stall-every", every, "--host-stall-ms", ms)
    print(
        f"identification over b-CAP on an emulated RC8: {PERIODS} periods of {exc.period:g} s, "
        f"1 mA readback, emulator host held: {STALL or 'no'}"
    )
    procs = Procs()
    try:
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            log, stats = bcap_rc8_identification_run(
                procs, tmp, exc, "ident", QUANTUM, extra, timeout=60 + PERIODS * exc.period
            )
            hlog, hstats = bcap_rc8_identification_run(procs, tmp, held, "held", QUANTUM, extra)
            if KEEP:  # the logs, for a refit
                import shutil

                for f in (log, hlog):
                    shutil.copy(f, Path(KEEP) / f.name)
            print(
                f"  emulator: {stats['stall_steps']} stall steps (held-out run {hstats['stall_steps']}), "
                f"speed errors {stats['speed_errors']}, error 0x{stats['error']:08x}"
            )
            hrun = ident.read_run(hlog, held, vp, allow_gaps=True)
            hdata = ident.process(hrun)
            print("| periods in the fit | worst base parameter | median of those that matter | left out beside slips |")
            print("|---|---|---|---|")
            ks = sorted({k for k in (8, 16, 24, 32, 40, PERIODS) if k <= PERIODS})
            fit = None
            for k in ks:
                e = ident.Excitation.load(densort.data_path("ident/identification.json"))
                e.periods = k
                try:
                    run = ident.read_run(log, e, vp, allow_gaps=True)
                except ident.IdentError as ex:  # the run stopped early (the emulator's speed check, a fault)
                    print(f"| {k} | {ex} | | |")
                    break
                fit, err, med = fit_errors(ident.process(run), vp, base, prior, truth)
                print(
                    f"| {k} | {100 * err.max():.3f} % ({base.names[int(err.argmax())][:28]}) | {100 * med:.3f} % "
                    f"| {run.unsteady} |"
                )
            if fit is not None:
                m = ident.torque_metrics(ident.predict(fit.robot, hdata), hdata.tau)
                print(
                    f"  held out (the last fit above): R {m['R'].round(6)}, "
                    f"RMS / peak {(100 * m['rms_over_peak']).round(3)} %"
                )
    finally:
        procs.close()
    st = ident.status_from_simulation(
        ident.run_in_process(exc, "thesis_noise"), vp, current_readback=True, current_quantum=QUANTUM, sample_cycles=8
    )
    _, err_q, med_q = fit_errors(ident.process(ident.run_from_status(st, exc, vp)), vp, base, prior, truth)
    print(
        f"  in-process at 8 ms, the same quantum, {PERIODS} periods: worst {100 * err_q.max():.3f} % "
        f"({base.names[int(err_q.argmax())][:28]}), median {100 * med_q:.3f} %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
