"""The command line as a new user meets it: typed arguments with errors that say what was
expected, --help with every verb and every control law, the exit-code table, and what a
verb says when no engine answers."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import densort
from densort import cli
from densort.reasons import CONTROLLER_TABLE
from engine_procs import URL, need_netns

ROOT = Path(__file__).resolve().parents[2]
EXE = [sys.executable, "-m", "densort.cli"]


def run(*args, timeout=60, env=None):
    r = subprocess.run(EXE + list(args), capture_output=True, text=True, timeout=timeout, env=env)
    return r.returncode, r.stdout, r.stderr


@pytest.mark.process
@pytest.mark.parametrize(
    "args, expected",
    [
        (["move", "1", "2", "3"], "expected 6 joint angles in degrees (J1 to J6; radians with --rad), got 3: 1 2 3"),
        (["move"], "expected 6 joint angles in degrees (J1 to J6; radians with --rad), got 0: none"),
        (
            ["move", "1", "2", "3", "4", "5", "6", "7"],
            "expected 6 joint angles in degrees (J1 to J6; radians with --rad), got 7",
        ),
        (["move", "a", "b", "c", "d", "e", "f"], "'a' is not a number: expected 6 joint angles in degrees"),
        (["move", "0", "0", "90", "0", "0", "nan"], "'nan': a joint angle must be finite"),
        (["move", "0", "0", "90", "0", "0", "0", "--duration", "-1"], "'-1': expected a positive number of seconds"),
        (["move", "0", "0", "90", "0", "0", "0", "--duration", "soon"], "'soon' is not a number of seconds"),
        (["status", "--timeout", "0"], "'0': expected a positive number of seconds"),
        (["status", "--url", "239.255.76.67:7667"], "expected an LCM URL, e.g. udpm://"),
        (["controller", "pid_deluxe"], "invalid choice: 'pid_deluxe' (choose from"),
    ],
)
def test_argument_errors_say_what_was_expected(args, expected):
    rc, _out, err = run(*args)
    assert rc == 2 and expected in err, (rc, err)
    assert "usage: densort " + args[0] in err  # the verb's own usage line, not the top level's


@pytest.mark.process
def test_move_usage_shows_six_angles_required():
    rc, out, _ = run("move", "--help")
    assert rc == 0 and "usage: densort move [options] J1 J2 J3 J4 J5 J6" in out, out
    assert "[ANGLE" not in out  # argparse's own line for nargs="*" showed them as optional


def test_negative_angles_parse_as_angles():
    ns = cli.build_parser().parse_args(["move", "-45", "0", "90", "-10.5", "0", "1e1"])
    assert ns.q == [-45.0, 0.0, 90.0, -10.5, 0.0, 10.0] and ns.duration == 2.0


@pytest.mark.process
def test_help_lists_every_verb_in_one_line_and_the_exit_codes():
    rc, out, _ = run("--help")
    assert rc == 0
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    verbs = list(sub.choices)
    assert {
        "move",
        "status",
        "controller",
        "gains",
        "doctor",
        "estop",
        "reset",
        "hold",
        "resume",
        "key",
        "plot",
        "report",
        "lmi",
        "nn",
        "ident",
        "experiment",
    } <= set(verbs)
    for v in verbs:
        line = next((ln for ln in out.splitlines() if ln.split()[:1] == [v]), None)
        assert line is not None and len(line.split()) > 2, f"{v} has no one-line help in --help:\n{out}"
    for code, text in cli.EXIT_CODES.items():
        assert re.search(rf"^\s+{code}\s+{re.escape(text[:30])}", out, re.M), (code, out)
    # every section cited in the help is the dissertation's or a docs/ page's (what users have)
    for ln in out.splitlines():
        if "§" in ln:
            assert "dissertation" in ln or "docs/" in ln, ln
    # and no file outside the installed project is cited: no path climbs out of it
    assert not re.search(r"\.\./", out), out


@pytest.mark.process
def test_controller_help_lists_every_law_of_the_registry():
    _, top, _ = run("--help")
    rc, out, _ = run("controller", "--help")
    assert rc == 0
    assert len(CONTROLLER_TABLE) >= 6
    for _, name, title, _iface, _ in CONTROLLER_TABLE:
        assert name in top  # the one-line help names it
        assert re.search(rf"^\s+{name}\s+{re.escape(title[:25])}", out, re.M), (name, out)
    ns = cli.build_parser().parse_args(["controller", CONTROLLER_TABLE[-1][1]])
    assert ns.name == CONTROLLER_TABLE[-1][1]


def test_readme_exit_code_table_is_the_cli_table():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("| exit code | meaning |") :]
    rows = dict(re.findall(r"^\| (\d+) \| (.+?) \|$", table.split("\n\n")[0], re.M))
    assert {int(k): v for k, v in rows.items()} == cli.EXIT_CODES


# ---------------------------------------------------------------- no engine
VERBS = [
    ["status"],
    ["move", "0", "0", "90", "0", "0", "0"],
    ["controller", "ctpid"],
    ["hold"],
    ["resume"],
    ["estop"],
    ["reset"],
    ["gains", str(densort.data_path("gains/certified.yaml"))],
]


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("verb", VERBS, ids=lambda v: v[0])
def test_every_engine_verb_says_no_engine_answered_and_how_to_start_one(verb):
    # a group/port no engine uses, inside the test namespace
    url = "udpm://239.255.76.68:7669?ttl=0"
    rc, out, err = run(*verb, "--url", url, "--timeout", "0.3")
    assert rc == 4, (rc, out, err)
    assert f"no engine answered on {url}" in err and "densort-engine --config" in err, err
    assert "tools/netns-run" in err and "densort doctor" in err, err


@pytest.mark.process
def test_a_missing_key_file_exits_6_with_the_fix(tmp_path):
    rc, _, err = run("status", "--key", str(tmp_path / "nokey"), "--timeout", "0.2")
    assert rc == 6 and "not found" in err and "densort key new" in err, err


@pytest.mark.process
def test_no_multicast_route_exits_3_and_points_at_doctor():
    # a fresh network namespace with only lo up and no route for 224.0.0.0/4
    r = subprocess.run(
        ["unshare", "-n", "bash", "-c", 'ip link set lo up; exec "$@"', "bash"] + EXE + ["status", "--timeout", "0.3"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 3, (r.returncode, r.stderr)
    assert (
        "cannot open it" in r.stderr and "densort doctor" in r.stderr and "ip route add 224.0.0.0/4 dev lo" in r.stderr
    )


# ---------------------------------------------------------------- the client's public face
def test_client_is_exported_under_one_name_with_documented_methods():
    import densort.client as dc

    assert densort.Client is dc.Client and densort.EngineClient is dc.Client  # the first name kept
    assert densort.Refused is dc.Refused and densort.EngineTimeout is dc.EngineTimeout
    assert "Client" in densort.__all__
    missing = []
    for name, member in inspect.getmembers(dc.Client):
        if name.startswith("_"):
            continue
        doc = inspect.getdoc(member)
        if not doc or len(doc) < 20:
            missing.append(name)
    assert not missing, f"public Client members without a docstring: {missing}"
    # units and errors are stated where they apply
    for name, words in {
        "move": ["radians", "degrees", "Raises"],
        "set_gains": ["Raises"],
        "select_controller": ["Raises"],
        "status": ["EngineTimeout"],
    }.items():
        doc = inspect.getdoc(getattr(dc.Client, name))
        assert all(w in doc for w in words), (name, doc)


@pytest.mark.process
@need_netns
def test_cli_move_count_error_never_reaches_the_engine(procs):
    """A count error is an argument error (2), raised before any LCM traffic: an engine
    running on the URL sees no request from it."""
    procs.engine()
    from densort.link.client import Client

    with Client(URL) as c:
        before = c.status().accepted + c.status().refusals
        rc, _, err = run("move", "1", "2", "3", "--url", URL)
        assert rc == 2
        rc, out, err = run("status", "--url", URL)
        assert rc == 0 and "HOLDING" in out, err
        assert c.status().accepted + c.status().refusals == before


# ---------------------------------------------------------------- the reference page
def test_the_cli_reference_page_is_the_verb_tables():
    """docs/reference/cli.md is generated from densort.cli.VERBS (python -m densort.cli.reference)."""
    from densort.cli import VERBS, reference

    page = (ROOT / "docs" / "reference" / "cli.md").read_text()
    assert page == reference.markdown(), (
        "docs/reference/cli.md is stale: python -m densort.cli.reference docs/reference/cli.md"
    )
    for name, _ in VERBS:
        assert f"## `densort {name}`" in page
    assert "## `densort lmi design`" in page and "`--decay-rate`" in page  # sub-verbs and their options too


def test_the_verb_table_is_the_parser():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert list(sub.choices) == [name for name, _ in cli.VERBS]
