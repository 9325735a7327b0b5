"""Identification measurements (docs/identification.md): the done-when numbers on the
simulated thesis plant with 0.002 A of current noise, in one run, and the cost of
each stage. Run: tools/bench ident   (about 1 minute)."""

import time

import numpy as np

import densort
from densort import _core, ident

vp = densort.vp6242()
prior = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml"))).model
t0 = time.perf_counter()
base = ident.base_parameters(vp)
t_base = time.perf_counter() - t0
reg = _core.Regressor(vp, 0.02)
q = np.random.default_rng(0).uniform(-2, 2, (20000, 6))
t0 = time.perf_counter()
reg.matrix_batch(q, q, q)
t_reg = (time.perf_counter() - t0) / 20000
print(
    f"regressor: {t_reg * 1e6:.2f} us per sample (batch of 20000); base parameters (QR of 12000 x 78): {t_base:.2f} s, rank {base.rank}"
)

for label, periods, readback in (
    ("commanded torque (torque mode)", 40, False),
    ("measured current, 1 mA quantum", 10, True),
):
    exc = ident.Excitation.load(densort.data_path("ident/identification.json"))
    exc.periods = periods
    t0 = time.perf_counter()
    log = ident.run_in_process(exc, "thesis_noise")
    t_run = time.perf_counter() - t0
    st = ident.status_from_simulation(log, vp, current_readback=readback, current_quantum=1e-3)
    t0 = time.perf_counter()
    data = ident.process(ident.run_from_status(st, exc, vp))
    t_proc = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = ident.estimate(data, vp, base=base, prior=prior)
    t_fit = time.perf_counter() - t0
    truth = ident.true_base_parameters("thesis_noise", base)
    Wj = base.columns(ident.regressor_matrix(vp, data))
    W = Wj.reshape(-1, base.rank)
    sig = ident.significant_parameters(truth, Wj, data.tau)
    print(f"\n## {label}: {periods} periods of 5 s ({len(data.periods)} averaged); cond(Y_b) {fit.condition:.1f}")
    print(f"   times: run {t_run:.1f} s, filter + average {t_proc:.1f} s, OLS + WLS + SDP {t_fit:.1f} s")
    for name, beta in (("OLS", fit.beta_ols), ("WLS", fit.beta_wls), ("SDP", fit.beta_sdp)):
        err = ident.parameter_errors(beta, truth, W, data.tau.ravel())
        rel = np.abs(beta - truth)[sig] / np.abs(truth[sig])
        print(
            f"   {name}: worst error (parameter_errors) {100 * err.max():.3f} % ({base.names[int(err.argmax())][:28]}); "
            f"plain relative, {sig.sum()} significant: {100 * rel.max():.3f} %"
        )
    held = ident.Excitation.load(densort.data_path("ident/validation.json"))
    hst = ident.status_from_simulation(
        ident.run_in_process(held, "thesis_noise"), vp, current_readback=readback, current_quantum=1e-3
    )
    hdata = ident.process(ident.run_from_status(hst, held, vp))
    m = ident.torque_metrics(ident.predict(fit.robot, hdata), hdata.tau)
    print(
        f"   held out: R {np.array2string(m['R'], precision=5)}; RMS / peak % "
        f"{np.array2string(100 * m['rms_over_peak'], precision=3)}"
    )
    if not readback:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            paths = ident.write_model(fit, d, scenario="thesis_noise")
            for move, r in ident.compare_control(paths["scenario"], "thesis_noise").items():
                print(
                    f"   CT + PID {move:g} s moves: peak a-priori {np.array2string(r['a_priori'], precision=2)} deg, "
                    f"identified {np.array2string(r['identified'], precision=4)} deg, "
                    f"ratio >= {np.min(r['a_priori'] / r['identified']):.0f}"
                )
