"""docs/reference/cli.md, generated from the verb table (densort.cli.VERBS) and each verb's
parser: every verb and sub-verb, its help, and every argument with its default.

    python -m densort.cli.reference docs/reference/cli.md      # rewrite the page
    python -m densort.cli.reference                            # print it

tests/python/test_cli.py checks that the committed page is this output."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List

from densort.cli import EXIT_CODES, VERBS, build_parser

HEADER = """# The `densort` command line

Generated from the verb table (`densort.cli.VERBS`) by `python -m densort.cli.reference
docs/reference/cli.md`; do not edit (tests/python/test_cli.py checks it is current).
`densort VERB --help` prints the same, and docs/tutorial.md walks through the verbs.
"""


def _subparsers(p: argparse.ArgumentParser):
    return next((a for a in p._actions if isinstance(a, argparse._SubParsersAction)), None)


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _arguments(p: argparse.ArgumentParser) -> List[str]:
    rows = []
    for a in p._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        name = ", ".join(f"`{o}`" for o in a.option_strings) or f"`{a.metavar or a.dest}`"
        if a.choices is not None and not a.option_strings and a.metavar is None:
            name = f"`{a.dest}`"
        choices = " \\| ".join(map(str, a.choices)) if a.choices is not None else ""
        default = "" if a.default in (None, False, argparse.SUPPRESS) or not a.option_strings else f"`{a.default}`"
        required = "yes" if a.required or not a.option_strings else ""
        rows.append(f"| {name} | {required} | {_cell(choices)} | {_cell(default)} | {_cell(a.help or '')} |")
    if not rows:
        return ["No arguments.", ""]
    return ["| argument | required | choices | default | help |", "|---|---|---|---|---|", *rows, ""]


def _verb(lines: List[str], path: str, help_text: str, p: argparse.ArgumentParser) -> None:
    lines += [f"## `densort {path}`", "", _cell(help_text), ""]
    if p.description:
        lines += [p.description.strip(), ""]
    lines += _arguments(p)
    sub = _subparsers(p)
    if sub is not None:
        helps = {a.dest: a.help for a in sub._choices_actions}
        for name, child in sub.choices.items():
            _verb(lines, f"{path} {name}", helps.get(name, ""), child)


def markdown() -> str:
    parser = build_parser()
    sub = _subparsers(parser)
    helps = {a.dest: a.help for a in sub._choices_actions}
    lines = [HEADER, "| verb | what it does |", "|---|---|"]
    lines += [f"| [`{name}`](#densort-{name}) | {_cell(helps[name])} |" for name, _ in VERBS]
    lines += ["", "Exit codes:", "", "| code | meaning |", "|---|---|"]
    lines += [f"| {code} | {_cell(text)} |" for code, text in EXIT_CODES.items()]
    lines.append("")
    for name, _ in VERBS:
        _verb(lines, name, helps[name], sub.choices[name])
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = markdown()
    if args:
        Path(args[0]).parent.mkdir(parents=True, exist_ok=True)
        Path(args[0]).write_text(text)
        print(f"wrote {args[0]}")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
