"""The ``densort`` command line. Sub-commands import what they need lazily."""
from __future__ import annotations

import argparse
import sys


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import model_report

    print(model_report())
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="densort", description="densort: Denso VP6242 control engine front end")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("report", help="print a report of the robot model (worked example, VP6242 gravity/inertia)")
    r.set_defaults(func=_cmd_report)
    from . import experiments, lmi  # light modules: cvxpy and matplotlib load only when used

    experiments.add_cli(sub)
    lmi.add_cli(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"densort: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
