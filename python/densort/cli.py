"""The ``densort`` command line. Sub-commands import what they need lazily."""
from __future__ import annotations

import argparse
import sys


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import model_report

    print(model_report())
    return 0


def _client(args):
    from .client import Client

    return Client(args.url, key=args.key, insecure=args.insecure, timeout=args.timeout)


def _cmd_move(args) -> int:
    from .client import describe

    q = [float(x) for x in args.q]
    with _client(args) as c:
        s = c.move(q, args.duration, degrees=not args.rad, wait=not args.no_wait)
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
    from .plots import plot_log

    for p in plot_log(args.log, args.out):
        print(f"wrote {p}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="densort", description="densort: Denso VP6242 control engine front end")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("report", help="print a report of the robot model (worked example, VP6242 gravity/inertia)")
    r.set_defaults(func=_cmd_report)

    def lcm_opts(p):
        p.add_argument("--url", default=None, help="LCM URL (default: $LCM_DEFAULT_URL or udpm)")
        p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the engine")
        p.add_argument("--key", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
        p.add_argument("--insecure", action="store_true", help="talk to an engine run with --insecure")
        return p

    m = lcm_opts(sub.add_parser("move", help="move to a target (degrees unless --rad) and wait"))
    m.add_argument("q", nargs=6, help="target joint angles")
    m.add_argument("--duration", type=float, default=2.0, help="move duration [s]")
    m.add_argument("--rad", action="store_true", help="angles in radians")
    m.add_argument("--no-wait", action="store_true")
    m.set_defaults(func=_cmd_move)
    g = lcm_opts(sub.add_parser("gains", help="send a gains file (e.g. from `densort lmi design`)"))
    g.add_argument("file")
    g.set_defaults(func=_cmd_gains)
    for name, text in [("estop", "e-stop: motor power off, latched until reset"), ("reset", "leave FAULT/ESTOP"),
                       ("hold", "stop smoothly; refuse setpoints until resume"), ("resume", "accept setpoints again"),
                       ("status", "print the engine's latest status")]:
        lcm_opts(sub.add_parser(name, help=text)).set_defaults(func=_cmd_simple)
    cc = lcm_opts(sub.add_parser("controller", help="select the controller: ct | ctpid | ctpid_vs"))
    cc.add_argument("name")
    cc.set_defaults(func=_cmd_simple)
    k = sub.add_parser("key", help="the key that authenticates clients to the engine (docs/engine.md)")
    k.add_argument("action", choices=["new", "show"], help="new: make a key file (never overwrites); show: print it")
    k.add_argument("--file", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    k.set_defaults(func=_cmd_key)
    pl = sub.add_parser("plot", help="figures from an lcm-logger file: tracking, torques, timing (PNG)")
    pl.add_argument("log")
    pl.add_argument("--out", default="out/plots")
    pl.set_defaults(func=_cmd_plot)
    from . import experiments, ident, lmi, nn  # light modules: cvxpy, torch, matplotlib load only when used

    experiments.add_cli(sub)
    ident.add_cli(sub)
    lmi.add_cli(sub)
    nn.add_cli(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"densort: error: {e}", file=sys.stderr)
        return 2
    except (TimeoutError, RuntimeError) as e:  # EngineTimeout, Refused
        print(f"densort: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
