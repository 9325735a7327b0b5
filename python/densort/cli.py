"""The ``densort`` command line. Sub-commands import what they need lazily.

Exit codes (one table, printed by ``densort --help`` and in README.md):
:data:`EXIT_CODES`. The engine's own are in docs/engine.md ("Options").
"""

from __future__ import annotations

import argparse
import math
import sys

# exit code -> meaning (README.md's table is checked against this one: tests/python/test_cli.py)
EXIT_CODES = {
    0: "done",
    1: "the engine refused the request (its reason code is printed); `lmi verify`: the certificate fails; "
    "`doctor`: a check failed",
    2: "bad arguments or a bad input file (what was expected is printed)",
    3: "LCM unavailable: no multicast route on this machine (`densort doctor` says what to fix)",
    4: "no engine answered on the LCM URL in time (how to start one is printed)",
    6: "the key file is unusable: missing, too open or malformed (the fix is printed)",
    130: "interrupted (Ctrl-C)",
}


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import model_report

    print(model_report())
    return 0


def _client(args):
    from .client import Client

    return Client(args.url, key=args.key, insecure=args.insecure, timeout=args.timeout)


def _cmd_move(args) -> int:
    from .client import describe

    with _client(args) as c:
        s = c.move(args.q, args.duration, degrees=not args.rad, wait=not args.no_wait)
        print(describe(s) if not args.no_wait else f"sent setpoint seq {s}")
    return 0


def _cmd_gains(args) -> int:
    with _client(args) as c:
        r = c.set_gains(file=args.file)
        print(f"gains applied (seq {r.seq})")
    return 0


def _cmd_simple(args) -> int:
    from .client import describe

    with _client(args) as c:
        if args.command == "controller":
            s = c.select_controller(args.name)
        elif args.command == "status":
            s = c.status()
        else:
            s = c.status_after(getattr(c, args.command)())
        print(describe(s))
    return 0


def _cmd_key(args) -> int:
    from . import auth

    path = auth.default_key_path() if args.file is None else args.file
    if args.action == "new":
        auth.create_key(path)
        print(f"wrote a new key to {path} (mode 0600); restart the engine to use it")
    else:
        print(f"{path}: {auth.load_key(path).hex()}")
    return 0


def _cmd_plot(args) -> int:
    if args.html is not None:
        from .run_report import write_html

        from pathlib import Path

        out = args.html or Path(args.out) / (Path(args.log).stem + ".html")
        print(f"wrote {write_html(args.log, out, config=args.config)}")
        return 0
    from .plots import plot_log

    for p in plot_log(args.log, args.out):
        print(f"wrote {p}")
    return 0


# ---------------------------------------------------------------- typed arguments
def _angle(text: str) -> float:
    """One joint angle (degrees, or radians with --rad)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a number: expected 6 joint angles in degrees (radians with --rad), "
            f"e.g. `densort move 45 45 135 45 45 45`"
        ) from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r}: a joint angle must be finite")
    return v


class _SixAngles(argparse.Action):
    """Exactly 6 joint angles, J1 to J6 (a count error says how many came)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if len(values) != 6:
            got = " ".join(f"{v:g}" for v in values) or "none"
            raise argparse.ArgumentError(
                self, f"expected 6 joint angles in degrees (J1 to J6; radians with --rad), got {len(values)}: {got}"
            )
        setattr(namespace, self.dest, values)


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number of seconds")
    return v


def _lcm_url(text: str) -> str:
    provider = text.split("://", 1)[0] if "://" in text else ""
    if provider not in ("udpm", "mpudpm", "memq", "file", "tcpq"):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected an LCM URL, e.g. udpm://239.255.76.67:7667?ttl=0 (providers: udpm, mpudpm, "
            f"memq, file, tcpq)"
        )
    return text


def _laws_help() -> str:
    """Every control law of the registry (densort/registry.hpp), one line each."""
    from .reasons import CONTROLLER_TABLE

    return "\n".join(
        f"  {name:<12} {title} ({iface}{', needs a network: densort nn' if net else ''})"
        for _, name, title, iface, net in CONTROLLER_TABLE
    )


def _exit_codes_help() -> str:
    return "exit codes:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())


class _OneLineHelp(argparse.RawDescriptionHelpFormatter):
    """Every verb and its help on one line (argparse wraps at the terminal's width otherwise)."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=18, width=240)
        self._action_max_length = 16  # the help column after the longest verb (experiment, controller)


def build_parser() -> argparse.ArgumentParser:
    from .reasons import CONTROLLERS

    p = argparse.ArgumentParser(
        prog="densort",
        formatter_class=_OneLineHelp,
        description="densort: the Denso VP6242 control engine's front end. The verbs that talk to a running "
        "densort-engine over LCM take --url, --timeout, --key and --insecure; "
        "`densort doctor` checks this machine for them. docs/tutorial.md walks through every verb.",
        epilog=_exit_codes_help(),
    )
    from . import __version__

    p.add_argument("--version", action="version", version=f"densort {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="VERB")
    r = sub.add_parser("report", help="print a report of the robot model (worked example, VP6242 gravity/inertia)")
    r.set_defaults(func=_cmd_report)

    def lcm_opts(p):
        p.add_argument(
            "--url",
            type=_lcm_url,
            default=None,
            help="LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)",
        )
        p.add_argument("--timeout", type=_positive_seconds, default=5.0, help="seconds to wait for the engine [5]")
        p.add_argument("--key", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
        p.add_argument("--insecure", action="store_true", help="talk to an engine run with --insecure")
        return p

    # nargs="*" lets _SixAngles say what was expected for any count; the usage line shows the six
    m = lcm_opts(
        sub.add_parser(
            "move",
            help="move to 6 joint angles (degrees unless --rad) and wait until done",
            usage="%(prog)s [options] J1 J2 J3 J4 J5 J6",
            description="A quintic move of the engine's reference to 6 joint angles. The "
            "engine lengthens a move too fast for the joint limits.",
        )
    )
    m.add_argument(
        "q",
        nargs="*",
        type=_angle,
        action=_SixAngles,
        metavar="ANGLE",
        help="6 target joint angles, J1 to J6 (degrees; radians with --rad)",
    )
    m.add_argument("--duration", type=_positive_seconds, default=2.0, help="move duration [s] (default 2)")
    m.add_argument("--rad", action="store_true", help="angles in radians")
    m.add_argument("--no-wait", action="store_true", help="return once sent, print the request's seq")
    m.set_defaults(func=_cmd_move)
    g = lcm_opts(sub.add_parser("gains", help="send a gains file (e.g. from `densort lmi design`)"))
    g.add_argument("file", help="gains file (YAML: pid and vs sections, docs/lmi.md)")
    g.set_defaults(func=_cmd_gains)
    for name, text in [
        ("estop", "e-stop: motor power off, latched until reset"),
        ("reset", "leave FAULT/ESTOP"),
        ("hold", "stop smoothly; refuse setpoints until resume"),
        ("resume", "accept setpoints again"),
        ("status", "print the engine's latest status"),
    ]:
        lcm_opts(sub.add_parser(name, help=text)).set_defaults(func=_cmd_simple)
    cc = lcm_opts(
        sub.add_parser(
            "controller",
            help="select the control law: " + " | ".join(CONTROLLERS),
            formatter_class=argparse.RawDescriptionHelpFormatter,
            description="Switch the engine's control law (bumpless, docs/engine.md). "
            "The laws of this build:\n" + _laws_help(),
        )
    )
    cc.add_argument("name", choices=list(CONTROLLERS), metavar="LAW", help="one of: " + ", ".join(CONTROLLERS))
    cc.set_defaults(func=_cmd_simple)
    d = sub.add_parser(
        "doctor",
        help="check this machine for running densort across processes: LCM route, "
        "real-time priority, key file, LCM version; say what to fix",
    )
    from . import doctor

    doctor.add_arguments(d)
    d.set_defaults(func=doctor.cli)
    k = sub.add_parser("key", help="the key that authenticates clients to the engine (docs/engine.md)")
    k.add_argument("action", choices=["new", "show"], help="new: make a key file (never overwrites); show: print it")
    k.add_argument("--file", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    k.set_defaults(func=_cmd_key)
    pl = sub.add_parser("plot", help="figures from an lcm-logger file: tracking, torques, timing (PNG)")
    pl.add_argument("log")
    pl.add_argument("--out", default="out/plots")
    pl.add_argument(
        "--html",
        nargs="?",
        const="",
        default=None,
        metavar="FILE",
        help="one self-contained HTML report instead (default FILE: OUT/LOGNAME.html; docs/dashboard.md)",
    )
    pl.add_argument("--config", default=None, help="the engine config of the run, shown in the HTML report")
    pl.set_defaults(func=_cmd_plot)
    # light modules: aiohttp, mcap, foxglove, cvxpy, torch, matplotlib load only when used
    from . import dashboard, experiments, export, ident, live, lmi, nn

    dashboard.add_cli(sub)
    export.add_cli(sub)
    live.add_cli(sub)

    experiments.add_cli(sub)
    ident.add_cli(sub)
    lmi.add_cli(sub)
    nn.add_cli(sub)
    from . import sweep  # robustness sweeps (docs/sweeps.md); ray and pyarrow load only when one runs

    sweep.add_cli(sub)
    return p


def main(argv=None) -> int:
    from .auth import KeyFileError
    from .client import EngineTimeout, LcmUnavailable

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("densort: interrupted", file=sys.stderr)
        return 130
    except KeyFileError as e:
        print(f"densort: {e}", file=sys.stderr)
        return 6
    except LcmUnavailable as e:
        print(f"densort: {e}", file=sys.stderr)
        return 3
    except EngineTimeout as e:
        print(f"densort: {e}", file=sys.stderr)
        return 4
    except (ValueError, FileNotFoundError) as e:
        print(f"densort: error: {e}", file=sys.stderr)
        return 2
    except (TimeoutError, RuntimeError) as e:  # Refused, and the tools' own failures
        print(f"densort: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
