"""The ``densort`` command line. Sub-commands import what they need lazily.

Exit codes (one table, printed by ``densort --help`` and in README.md):
:data:`EXIT_CODES`. The engine's own are in docs/engine.md ("Options").
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Tuple

# light modules: aiohttp, mcap, foxglove, cvxpy, torch, matplotlib load only when a verb runs
from densort._version import __version__
from densort.cli import engine, experiment, ident, lmi, nn, sweep, tools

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


def _exit_codes_help() -> str:
    return "exit codes:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())


class _OneLineHelp(argparse.RawDescriptionHelpFormatter):
    """Every verb and its help on one line (argparse wraps at the terminal's width otherwise)."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=18, width=240)
        self._action_max_length = 16  # the help column after the longest verb (experiment, controller)


# The verbs, in the order of `densort --help`: (verb, the function that adds its parser to the
# sub-commands). Each verb's parser names its handler (set_defaults(func=...)); the handlers
# call the domain layers' plain functions. A new verb is a row here and its module in densort.cli.
VERBS: Tuple[Tuple[str, Callable], ...] = (
    ("report", engine.add_report),
    ("move", engine.add_move),
    ("gains", engine.add_gains),
    *((name, engine.add_simple(name)) for name in engine.SIMPLE),
    ("controller", engine.add_controller),
    ("doctor", tools.add_doctor),
    ("key", engine.add_key),
    ("plot", engine.add_plot),
    ("dashboard", tools.add_dashboard),
    ("convert", tools.add_convert),
    ("live", tools.add_live),
    ("experiment", experiment.add_cli),
    ("ident", ident.add_cli),
    ("lmi", lmi.add_cli),
    ("nn", nn.add_cli),
    ("sweep", sweep.add_cli),  # robustness sweeps (docs/sweeps.md); ray and pyarrow load only when one runs
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="densort",
        formatter_class=_OneLineHelp,
        description="densort: the Denso VP6242 control engine's front end. The verbs that talk to a running "
        "densort-engine over LCM take --url, --timeout, --key and --insecure; "
        "`densort doctor` checks this machine for them. docs/tutorial.md walks through every verb.",
        epilog=_exit_codes_help(),
    )
    p.add_argument("--version", action="version", version=f"densort {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="VERB")
    for _, add in VERBS:
        add(sub)
    return p


def main(argv=None) -> int:
    from densort.link.auth import KeyFileError
    from densort.link.client import EngineTimeout, LcmUnavailable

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
