"""The verbs that talk to a running densort-engine over LCM (move, gains, the stops,
status, controller), and report, key and plot (docs/engine.md, docs/tutorial.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from densort.control.laws import CONTROLLER_TABLE, CONTROLLERS


def _cmd_report(args: argparse.Namespace) -> int:
    from densort.viz.model_report import model_report

    print(model_report())
    return 0


def _client(args):
    from densort.link.client import Client

    return Client(args.url, key=args.key, insecure=args.insecure, timeout=args.timeout)


def _cmd_move(args) -> int:
    from densort.link.client import describe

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
    from densort.link.client import describe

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
    from densort.link import auth

    path = auth.default_key_path() if args.file is None else args.file
    if args.action == "new":
        auth.create_key(path)
        print(f"wrote a new key to {path} (mode 0600); restart the engine to use it")
    else:
        print(f"{path}: {auth.load_key(path).hex()}")
    return 0


def _cmd_plot(args) -> int:
    if args.html is not None:
        from densort.viz.run_report import write_html

        out = args.html or Path(args.out) / (Path(args.log).stem + ".html")
        print(f"wrote {write_html(args.log, out, config=args.config)}")
        return 0
    from densort.viz.plots import plot_log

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

    return "\n".join(
        f"  {name:<12} {title} ({iface}{', needs a network: densort nn' if net else ''})"
        for _, name, title, iface, net in CONTROLLER_TABLE
    )


def lcm_options(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """--url, --timeout, --key, --insecure: every verb that talks to the engine."""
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


def add_report(sub) -> None:
    r = sub.add_parser("report", help="print a report of the robot model (worked example, VP6242 gravity/inertia)")
    r.set_defaults(func=_cmd_report)


def add_move(sub) -> None:
    # nargs="*" lets _SixAngles say what was expected for any count; the usage line shows the six
    m = lcm_options(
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


def add_gains(sub) -> None:
    g = lcm_options(sub.add_parser("gains", help="send a gains file (e.g. from `densort lmi design`)"))
    g.add_argument("file", help="gains file (YAML: pid and vs sections, docs/lmi.md)")
    g.set_defaults(func=_cmd_gains)


# the requests with no argument: verb -> its help
SIMPLE = {
    "estop": "e-stop: motor power off, latched until reset",
    "reset": "leave FAULT/ESTOP",
    "hold": "stop smoothly; refuse setpoints until resume",
    "resume": "accept setpoints again",
    "status": "print the engine's latest status",
}


def add_simple(name: str):
    """The adder of the verb `name` of SIMPLE."""

    def add(sub) -> None:
        lcm_options(sub.add_parser(name, help=SIMPLE[name])).set_defaults(func=_cmd_simple)

    return add


def add_controller(sub) -> None:
    cc = lcm_options(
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


def add_key(sub) -> None:
    k = sub.add_parser("key", help="the key that authenticates clients to the engine (docs/engine.md)")
    k.add_argument("action", choices=["new", "show"], help="new: make a key file (never overwrites); show: print it")
    k.add_argument("--file", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    k.set_defaults(func=_cmd_key)


def add_plot(sub) -> None:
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
