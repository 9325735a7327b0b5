"""``densort ident``: excite, fit, validate and control (docs/identification.md)."""

from __future__ import annotations

from pathlib import Path

from densort import _core
from densort.ident import (
    CUTOFF_HZ,
    MAX_BRIDGE,
    Excitation,
    compare_control,
    design_excitation,
    engine_config,
    estimate,
    fit_report,
    parameter_errors,
    plot_control,
    plot_excitation,
    plot_validation,
    predict,
    process,
    read_run,
    regressor_matrix,
    run_in_process,
    torque_metrics,
    true_base_parameters,
    write_model,
    write_status_log,
)
from densort.ident.runs import _runs_of
from densort.model.data import data_path
from densort.model.robots import load_robot, vp6242
from densort.sim.scenarios import scenario_path


def _cli_control(args) -> int:
    res = compare_control(args.identified_scenario, args.scenario)
    lines = ["| move | joint | a-priori peak [deg] | identified peak [deg] | ratio |", "|---|---|---|---|---|"]
    for move, r in res.items():
        for j, (a, b) in enumerate(zip(r["a_priori"], r["identified"])):
            lines.append(f"| {move:g} s | {j + 1} | {a:.3f} | {b:.4f} | {a / b:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "control.md").write_text(text)
        print(f"wrote {out / 'control.md'}, {plot_control(res, out / 'control.png')}")
    return 0


# ---------------------------------------------------------------- command line
def _robot_from_args(args):
    if args.robot:
        return load_robot(args.robot, args.drive)
    return vp6242()


def _prior_from_args(args, robot):
    if getattr(args, "prior_scenario", None):
        return _core.load_scenario(str(scenario_path(args.prior_scenario))).model
    return robot


def _robot_opts(p):
    p.add_argument("--robot", default=None, help="URDF or DH YAML of the arm (default: the shipped VP6242)")
    p.add_argument("--drive", default=None, help="its drive file (with --robot)")
    p.add_argument(
        "--prior-scenario",
        default="thesis",
        help="scenario whose controller model is the a-priori estimate (torque limits, SDP prior)",
    )


def add_cli(sub) -> None:
    p = sub.add_parser(
        "ident", help="identify the arm's dynamics: excite | fit | validate | control (docs/identification.md)"
    )
    s2 = p.add_subparsers(dest="ident_command", required=True)
    _add_excite(s2)
    _add_fit(s2)
    _add_validate(s2)
    _add_control(s2)


def _add_excite(s2) -> None:
    e = s2.add_parser("excite", help="design a periodic excitation (and an engine config to run it; optionally run it)")
    e.add_argument("-o", "--output", required=True, help="excitation file (.json)")
    _robot_opts(e)
    e.add_argument("--frequency", type=float, default=0.2, help="fundamental [Hz] (a whole number of ms per period)")
    e.add_argument("--harmonics", type=int, default=6)
    e.add_argument("--periods", type=int, default=40)
    e.add_argument(
        "--margin", type=float, default=0.2, help="fraction of each limit kept free (position span, qd, qdd)"
    )
    e.add_argument("--torque-margin", type=float, default=0.3, help="fraction of tau_max kept free, by the prior model")
    e.add_argument("--qdd-factor", type=float, default=10.0, help="acceleration limit = this x qd_max per second")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--maxiter", type=int, default=60, help="SLSQP iterations")
    e.add_argument(
        "--from",
        dest="from_file",
        default=None,
        help="reuse a design: an excitation file, or a shipped one by name (identification, validation)",
    )
    e.add_argument(
        "--drive-kind",
        choices=["sim", "stream", "bcap"],
        default="sim",
        help="the engine config written beside the file: in-process plant, RC7M stream, b-CAP slave mode "
        "on an RC8 (its current readback gives the fit its torque)",
    )
    e.add_argument(
        "--run",
        metavar="LOG",
        default=None,
        help="also play it in-process on --plant-scenario and write the engine log (lcm-logger file)",
    )
    e.add_argument("--plant-scenario", default="thesis_noise")
    e.add_argument("--figure", default=None, help="figure of one period (PNG)")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=_cli_excite)


def _add_fit(s2) -> None:
    f = s2.add_parser("fit", help="estimate the parameters from an engine log -> identified URDF, drive file, report")
    f.add_argument("log", help="engine log (lcm-logger file) of the excitation run")
    f.add_argument("--excitation", required=True)
    f.add_argument("-o", "--output", required=True, help="output folder")
    _robot_opts(f)
    f.add_argument("--cutoff", type=float, default=CUTOFF_HZ, help="zero-phase low-pass of q and tau [Hz]")
    f.add_argument(
        "--decimate",
        type=int,
        default=None,
        help="keep every N-th filtered sample (default: to about 100 Hz: 10 at 1 kHz, 1 on an RC8's 8 ms samples)",
    )
    f.add_argument("--skip-periods", type=int, default=1)
    f.add_argument(
        "--min-speed",
        type=float,
        default=0.0,
        help="leave out a joint's equation where it moves slower than this [rad/s]: where the Coulomb "
        "law switches, and a real arm's Stribeck friction and stiction live (try 0.15; default 0)",
    )
    f.add_argument(
        "--allow-gaps",
        action="store_true",
        help="fit a log the logger left with gaps: holes <= 8 ms bridged, samples near longer ones dropped",
    )
    f.add_argument(
        "--truth-scenario", default=None, help="a simulated plant's scenario: compare with its true base parameters"
    )
    f.add_argument("--scenario", default="thesis_noise", help="scenario whose plant the written scenario file keeps")
    f.set_defaults(func=_cli_fit)


def _add_validate(s2) -> None:
    v = s2.add_parser("validate", help="predicted vs measured torque on a held-out run: R, RMS, figure")
    v.add_argument("log")
    v.add_argument("--excitation", required=True)
    v.add_argument("--model", required=True, help="identified URDF (from fit)")
    v.add_argument("--model-drive", default=None, help="its drive file (default: beside it, NAME_drive.yaml)")
    v.add_argument("-o", "--output", default=None, help="folder for the figure and report")
    _robot_opts(v)
    v.add_argument("--cutoff", type=float, default=CUTOFF_HZ)
    v.add_argument("--skip-periods", type=int, default=1)
    v.add_argument("--allow-gaps", action="store_true", help="as for fit")
    v.set_defaults(func=_cli_validate)


def _add_control(s2) -> None:
    c = s2.add_parser("control", help="CT + PID on the identified model vs the a-priori one: the dissertation's moves")
    c.add_argument("identified_scenario", help="the scenario fit wrote (NAME_scenario.yaml)")
    c.add_argument("--scenario", default="thesis_noise", help="the a-priori scenario (same plant)")
    c.add_argument("-o", "--output", default=None, help="folder for the figure and table")
    c.set_defaults(func=_cli_control)


def _cli_excite(args) -> int:
    robot = _robot_from_args(args)
    out = Path(args.output)
    if args.from_file:
        src = Path(args.from_file)
        if not src.exists() and data_path(f"ident/{args.from_file}.json").exists():
            src = data_path(f"ident/{args.from_file}.json")  # a shipped design, by name
        exc = Excitation.load(src)
        exc.periods = args.periods
    else:
        exc = design_excitation(
            robot,
            prior=_prior_from_args(args, robot),
            frequency_hz=args.frequency,
            harmonics=args.harmonics,
            periods=args.periods,
            margin=args.margin,
            torque_margin=args.torque_margin,
            qdd_max=args.qdd_factor * robot.qd_max,
            seed=args.seed,
            maxiter=args.maxiter,
            progress=not args.quiet,
        )
    exc.save(out)
    d = exc.info.get("design", {})
    print(
        f"wrote {out}: {exc.periods} periods of {exc.period:g} s, {exc.a.shape[1]} harmonics, "
        f"cond(Y_b) {d.get('condition', float('nan')):.1f}"
    )
    cfg = engine_config(out, exc, args.drive_kind, args.plant_scenario)
    print(
        f"wrote {cfg}: densort-engine --config {cfg} (the excitation starts at "
        f"{1.0 if args.drive_kind == 'sim' else 10.0} s, lasts {exc.periods * exc.period:g} s)"
    )
    if args.figure:
        print(f"wrote {plot_excitation(exc, robot, args.figure)}")
    if args.run:
        log = run_in_process(exc, args.plant_scenario)
        write_status_log(log, args.run, progress=not args.quiet)
        print(f"wrote {args.run}: the in-process run on scenario '{args.plant_scenario}' ({len(log['t'])} cycles)")
    return 0


def _cli_fit(args) -> int:
    robot = _robot_from_args(args)
    exc = Excitation.load(args.excitation)
    print(f"reading {args.log} ...")
    run = read_run(args.log, exc, robot, allow_gaps=args.allow_gaps)
    if run.missing:
        holes = [b - a for a, b in _runs_of(~run.present)]
        short = sum(h <= MAX_BRIDGE for h in holes)
        print(
            f"the log misses {run.missing} of {len(run.present)} samples in {len(holes)} hole(s) (dropped by "
            f"the logger, or unusable): {short} of <= {MAX_BRIDGE} samples, bridged where 8 measured samples "
            f"flank them, the samples near the {len(holes) - short} longer one(s) left out"
        )
    data = process(run, args.cutoff, args.decimate, args.skip_periods)
    print(f"{len(data.periods)} periods averaged (torque: {data.torque_source}); estimating (OLS, WLS, SDP) ...")
    fit = estimate(data, robot, prior=_prior_from_args(args, robot), min_speed=args.min_speed)
    paths = write_model(fit, args.output, scenario=args.scenario)
    truth = None
    if args.truth_scenario:
        truth = true_base_parameters(args.truth_scenario, fit.base)
        W = fit.base.columns(regressor_matrix(robot, data)).reshape(-1, fit.base.rank)
        err = parameter_errors(fit.beta_sdp, truth, W, data.tau.ravel())
        print(
            f"against scenario '{args.truth_scenario}': worst base-parameter error {100 * err.max():.3f} % "
            f"({fit.base.names[int(err.argmax())]})"
        )
    report = fit_report(fit, truth)
    (Path(args.output) / "report.md").write_text(report)
    pred = regressor_matrix(robot, data) @ fit.pi
    res = torque_metrics(pred, data.tau)
    res.update({"data": data, "pred": pred})
    fig = plot_validation(res, Path(args.output) / "fit.png", "identification run: measured vs identified model")
    print(report)
    for _k, p in paths.items():
        print(f"wrote {p}")
    print(f"wrote {Path(args.output) / 'report.md'}, {fig}")
    return 0


def _cli_validate(args) -> int:
    robot = _robot_from_args(args)
    model_path = Path(args.model)
    drive = args.model_drive or model_path.with_name(model_path.stem + "_drive.yaml")
    model = load_robot(model_path, drive)
    exc = Excitation.load(args.excitation)
    run = read_run(args.log, exc, robot, allow_gaps=args.allow_gaps)
    data = process(run, args.cutoff, None, args.skip_periods)
    res = torque_metrics(predict(model, data), data.tau)
    res.update({"data": data, "pred": predict(model, data)})
    prior = _prior_from_args(args, robot)
    pri = torque_metrics(predict(prior, data), data.tau)
    lines = [
        f"# Validation on {args.log} (held-out excitation {args.excitation})",
        "",
        f"torque from the {data.torque_source}; {len(data.periods)} periods averaged",
        "",
        "| joint | R | RMS [N m] | RMS / peak | peak [N m] | a-priori R | a-priori RMS / peak |",
        "|---|---|---|---|---|---|---|",
    ]
    for j in range(robot.dof):
        lines.append(
            f"| {j + 1} | {res['R'][j]:.5f} | {res['rms'][j]:.4f} | {100 * res['rms_over_peak'][j]:.2f} % | "
            f"{res['peak'][j]:.3f} | {pri['R'][j]:.4f} | {100 * pri['rms_over_peak'][j]:.1f} % |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "validation.md").write_text(text)
        print(
            f"wrote {out / 'validation.md'}, {plot_validation(res, out / 'validation.png', 'held-out run: measured vs identified model')}"
        )
    return 0
