"""``densort lmi``: design, verify and certify variable-structure gains (docs/lmi.md)."""

from __future__ import annotations

import time

import numpy as np

from densort.design.lmi import (
    Certificate,
    CertificateError,
    GainsError,
    _check_design_args,
    _finite,
    arm_error_system,
    beta_from_engine_log,
    beta_from_simulation,
    certificate_to_gains,
    certify,
    check_routh,
    design_arm,
    joint_rows,
    read_certificate,
    verify,
    write_gains,
)
from densort.errors import ConfigError


# ------------------------------------------------------------------ command line
def add_cli(sub) -> None:
    p = sub.add_parser("lmi", help="design / verify / certify variable-structure gains with LMIs (docs/lmi.md)")
    s2 = p.add_subparsers(dest="lmi_command", required=True)
    d = s2.add_parser("design", help="design F, alpha (and P) for given PID gains; write a gains file")
    d.add_argument("--kp", type=float, nargs="+", default=[80.0], help="per joint, or one value for all")
    d.add_argument("--kv", type=float, nargs="+", default=[80.0])
    d.add_argument("--ki", type=float, nargs="+", default=[4.0])
    d.add_argument("--joints", type=int, default=6)
    d.add_argument("--decay-rate", type=float, default=0.5, help="guaranteed decay rate lam of V [1/s]")
    d.add_argument("--alpha-max", type=float, default=None, help="refuse designs needing a larger alpha")
    d.add_argument(
        "--alpha",
        type=float,
        nargs="+",
        default=None,
        help="alpha to apply (>= the certified one, or refused; default: the certified alpha, "
        "raised by the workspace's inertia bound for model injection)",
    )
    d.add_argument("--f-ed", type=float, default=0.90, help="scale: F's ed entry (the dissertation's 0.90)")
    d.add_argument("--full", action="store_true", help="also solve and verify the coupled 18-state LMI")
    d.add_argument(
        "--injection",
        choices=("model", "torque"),
        default="model",
        help="model (default): the VS term inside M_hat, beta [rad/s^2] from the workspace bounds, "
        "certified for the loop (docs/lmi.md); torque: the dissertation's §7.2, beta [N m] from data",
    )
    d.add_argument(
        "--beta",
        type=float,
        nargs="+",
        default=None,
        help="beta (rad/s^2 for model injection, N m for torque); default: sized from --scenario",
    )
    d.add_argument("--scenario", default="thesis", help="scenario: the plant and model the bounds are taken over")
    d.add_argument("--beta-from-log", default=None, help="torque injection: size beta from an engine log instead")
    d.add_argument(
        "--boundary-layer",
        type=float,
        default=None,
        help="delta of sgn_delta; default 0.2 (model injection, docs/experiments.md) or 1e-13 (torque, App. E)",
    )
    d.add_argument("--samples", type=int, default=20000, help="model injection: workspace samples for the bounds")
    d.add_argument("-o", "--output", required=True, help="gains file to write (YAML)")
    d.set_defaults(func=_cli_design)
    v = s2.add_parser("verify", help="verify the certificate in a gains file; exit 1 if it fails, 2 if malformed")
    v.add_argument("file")
    v.add_argument(
        "--scenario",
        default=None,
        help="model injection: re-check the workspace bounds against this scenario (default: the file's)",
    )
    v.add_argument("--samples", type=int, default=20000, help="fresh workspace samples for that re-check")
    v.set_defaults(func=_cli_verify)
    c = s2.add_parser("certify", help="find a P for a given surface F (per joint) and report its margin")
    c.add_argument(
        "--F",
        type=float,
        nargs="+",
        required=True,
        help="F_eps F_e F_ed (one row for every joint) or 3 x joints numbers",
    )
    c.add_argument("--kp", type=float, nargs="+", default=[80.0])
    c.add_argument("--kv", type=float, nargs="+", default=[80.0])
    c.add_argument("--ki", type=float, nargs="+", default=[4.0])
    c.add_argument("--joints", type=int, default=6)
    c.add_argument(
        "--alpha",
        type=float,
        nargs="+",
        default=None,
        help="alpha applied [1/s]: report the largest decay rate it certifies; "
        "omitted: the least alpha for --decay-rate",
    )
    c.add_argument("--decay-rate", type=float, default=None, help="with no --alpha: the decay rate to certify [1/s]")
    c.add_argument("-o", "--output", default=None, help="write the certified gains (model injection) to this file")
    c.add_argument("--beta", type=float, nargs="+", default=None, help="beta to write with -o [rad/s^2]")
    c.add_argument("--boundary-layer", type=float, default=0.01, help="delta to write with -o")
    c.set_defaults(func=_cli_certify)


def _per_joint(v, n, name, positive=False, nonneg=False):
    v = list(v)
    if len(v) == 1:
        v = v * n
    if len(v) != n:
        raise ConfigError(f"--{name}: give 1 or {n} values, got {len(v)}")
    try:
        return _finite(v, f"--{name}", positive=positive, nonneg=nonneg)
    except CertificateError as e:
        raise ConfigError(str(e)) from None


def _cli_design(args) -> int:
    n = args.joints
    if not 1 <= n <= 6:
        raise ConfigError(f"--joints: 1..6, got {n}")
    kp, kv, ki = (_per_joint(getattr(args, k), n, k, positive=True) for k in ("kp", "kv", "ki"))
    for j in range(n):
        check_routh(kp[j], kv[j], ki[j], j + 1)
    lam, f_ed, _, amax = _check_design_args(args.decay_rate, args.f_ed, 0.05, args.alpha_max)
    if args.beta is not None:
        beta_arg = _per_joint(args.beta, n, "beta", nonneg=True)
    if args.boundary_layer is not None:
        _finite(args.boundary_layer, "--boundary-layer", positive=True)
    if args.alpha is not None:
        alpha_arg = _per_joint(args.alpha, n, "alpha", nonneg=True)
    if args.injection == "model":
        if args.samples < 100:
            raise ConfigError("--samples: at least 100")
        if args.beta_from_log:
            raise ConfigError(
                "--beta-from-log sizes a torque-injection beta [N m]; with --injection model beta "
                "comes from the workspace bounds (or --beta)"
            )
    t0 = time.perf_counter()
    cert = design_arm(kp, kv, ki, decay_rate=lam, per_joint=True, f_ed=f_ed, alpha_max=amax)
    print(f"per-joint design ({time.perf_counter() - t0:.2f} s): {cert.verdict}")
    if args.full:
        full = design_arm(kp, kv, ki, decay_rate=lam, per_joint=False, f_ed=f_ed)
        print(f"18-state design: VERIFIED (alpha {np.round(full.alpha, 3)})")
    F_rows = joint_rows(cert.F, n)
    robust = None
    if args.injection == "model":
        from densort.design import certified_vs

        design = certified_vs.design(
            args.scenario,
            cert,
            samples=args.samples,
            alpha=None if args.alpha is None else alpha_arg,
            beta=None if args.beta is None else beta_arg,
            boundary_layer=args.boundary_layer,
        )
        print(design.report())
        alpha, beta, bl, robust = design.alpha, design.beta, design.boundary_layer, design.to_dict()
    else:
        alpha = cert.alpha if args.alpha is None else alpha_arg
        if args.beta is not None:
            beta = beta_arg
        elif args.beta_from_log:
            beta = beta_from_engine_log(args.beta_from_log, args.scenario)
            print(f"beta sized from engine log {args.beta_from_log} (1.2 x max |tau - tau_hat|): {np.round(beta, 3)}")
        else:
            beta = beta_from_simulation(args.scenario, F_rows, np.maximum(alpha, cert.alpha))
            print(f"beta sized from scenario '{args.scenario}' (1.2 x max |tau - tau_hat|): {np.round(beta, 3)}")
        bl = 1e-13 if args.boundary_layer is None else args.boundary_layer
        print(
            "torque injection (the dissertation's §7.2): the certificate covers the error system (4.1), "
            "not the loop that runs (docs/lmi.md)"
        )
    gains = certificate_to_gains(cert, kp, kv, ki, beta, bl, alpha, args.injection, robust)
    header = None
    if args.injection == "model":
        header = (
            "# densort gains: the certified variable-structure law, designed by `densort lmi design`\n"
            "# (docs/lmi.md). vs.injection: model puts v = -alpha Y - beta sgn_delta(Y) inside M_hat,\n"
            "# tau = M_hat (u + v) + N_hat: alpha [1/s], beta [rad/s^2]. vs.F rows are [F_eps, F_e, F_ed];\n"
            "# certificate.P (states [eps(n); e(n); ed(n)]) satisfies (4.10) with alpha_certified, and\n"
            "# certificate.robust states what beta covers: the torque-error bound over the workspace,\n"
            "# through M_hat^-1. Check it: `densort lmi verify FILE` (fresh workspace samples).\n"
        )
    write_gains(args.output, gains, header)
    print(f"wrote {args.output}")
    return 0


def _cli_verify(args) -> int:
    try:
        c = read_certificate(args.file)
        v = verify(c.P, c.F, c.alpha, c.A, c.B, c.decay_rate)
    except CertificateError as e:
        raise ConfigError(str(e)) from None
    print(f"{args.file}: {v}")
    ok = v.ok
    if c.injection == "torque":
        print(
            "  injection: torque (the dissertation's §7.2): the switching term reaches the error system through "
            "M(q)^-1, which this certificate does not cover (docs/lmi.md)"
        )
    elif c.robust is not None or args.scenario is not None:
        from densort.design import certified_vs

        r = certified_vs.check_file(c, scenario=args.scenario, samples=args.samples)
        print(r)
        ok = ok and r.ok
    else:
        print("  injection: model, but the file states no workspace bounds (certificate.robust): beta is not checked")
        ok = False
    return 0 if ok else 1


def _cli_certify(args) -> int:
    n = args.joints
    if not 1 <= n <= 6:
        raise ConfigError(f"--joints: 1..6, got {n}")
    kp, kv, ki = (_per_joint(getattr(args, k), n, k, positive=True) for k in ("kp", "kv", "ki"))
    F = list(args.F)
    if len(F) == 3:
        F = F * n
    if len(F) != 3 * n:
        raise ConfigError(f"--F: give 3 numbers (every joint) or {3 * n}, got {len(F)}")
    F = np.asarray(_per_joint(F, 3 * n, "F"), float).reshape(n, 3)
    alpha = None if args.alpha is None else _per_joint(args.alpha, n, "alpha", positive=True)
    if args.decay_rate is not None:
        _finite(args.decay_rate, "--decay-rate", nonneg=True)
        if alpha is not None:
            raise ConfigError(
                "--decay-rate goes with no --alpha (the least alpha for it); with --alpha the "
                "largest decay rate is reported"
            )
    certs = []
    for j in range(n):
        c = certify(F[j], kp[j], kv[j], ki[j], None if alpha is None else alpha[j], args.decay_rate, joint=j + 1)
        certs.append(c)
        v = c.verdict
        if alpha is None:
            print(
                f"joint {j + 1}: F = {F[j].tolist()}: least alpha {c.alpha[0]:.6g} 1/s certifies decay rate "
                f"{c.decay_rate:.6g} 1/s (achieved with it: {v.decay_achieved:.6g}); VERIFIED"
            )
        else:
            print(
                f"joint {j + 1}: F = {F[j].tolist()}, alpha = {alpha[j]:.6g}: largest decay rate certified "
                f"{c.decay_rate:.6g} 1/s (margin: this P achieves {v.decay_achieved:.6g} 1/s; "
                f"any alpha: up to {v.decay_possible:.6g}); VERIFIED"
            )
        print("  P = " + np.array2string(c.P, precision=6, separator=", ").replace("\n", "\n      "))
    if args.output:
        A, B, _ = arm_error_system(kp, kv, ki)
        P = np.zeros((3 * n, 3 * n))
        for j, c in enumerate(certs):
            idx = [j, n + j, 2 * n + j]
            P[np.ix_(idx, idx)] = c.P
        lam = min(c.decay_rate for c in certs)
        al = np.array([c.alpha[0] for c in certs])
        v = verify(P, B.T @ P, al, A, B, lam)
        if not v.ok:
            raise GainsError("the assembled certificate does not verify: " + "; ".join(v.reasons))
        arm = Certificate(P, B.T @ P, al, lam, A, B, v, "certify")
        beta = np.zeros(n) if args.beta is None else _per_joint(args.beta, n, "beta", nonneg=True)
        write_gains(args.output, certificate_to_gains(arm, kp, kv, ki, beta, args.boundary_layer, al, "model"))
        print(f"wrote {args.output} (beta not checked against a workspace: run `densort lmi design` for that)")
    return 0
