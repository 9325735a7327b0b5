"""The test tiers (docs/index.md, "Tests"), and a guard that every test is in the right one.

Three markers, registered in pyproject.toml under --strict-markers:

- ``process``: starts real processes (densort-engine, densort-rc7m-emu, lcm-logger, the CLI
  as a subprocess, a shell running a page's blocks, Ray's workers, lcm-gen, ctags, ...);
- ``browser``: drives Debian's chromium through selenium (which starts chromedriver);
- ``slow``: runs long in the pytest process alone (a long simulation, an LMI search, a training).

``tools/test --fast`` runs the rest: ``-m "not process and not browser and not slow"``.

The guard: an audit hook (PEP 578) sees every process this interpreter starts
(``subprocess.Popen``, ``os.posix_spawn``, ``os.fork``, ``os.exec*``, ``os.system``, ...).
A test not marked ``process`` or ``browser`` that starts one fails, at the spawn and in
its report, naming the command. So the fast tier cannot hide a process, and a new test that
starts one without its marker fails in every tier. With ``--tiers-report FILE`` the session
also writes, per test, what it started, which ``tests/python/test_tiers.py`` uses."""

from __future__ import annotations

import json
import sys

import pytest

# the audit events by which an interpreter starts (or becomes) another process
SPAWN_EVENTS = frozenset(
    {"subprocess.Popen", "os.posix_spawn", "os.spawn", "os.fork", "os.forkpty", "os.exec", "os.system"}
)
ALLOWED = ("process", "browser")  # the markers under which a test may start processes


class _State:
    item = None  # the test now running (set, call or teardown), None between tests


_SPAWNED: dict[str, list[str]] = {}  # nodeid -> what it started
_OUTSIDE: list[str] = []  # spawns with no test running (collection, session end)
_REPORTED: dict[str, int] = {}  # nodeid -> how many of its spawns a report has judged


def _describe(event: str, args) -> str:
    if event == "subprocess.Popen" and len(args) > 1:
        cmd = args[1]
        cmd = " ".join(map(str, cmd)) if isinstance(cmd, (list, tuple)) else str(cmd)
        return f"{event}: {cmd[:160]}"
    if event in ("os.exec", "os.posix_spawn", "os.spawn") and args:
        return f"{event}: {args[0]!s:.160}"
    if event == "os.system" and args:
        return f"{event}: {args[0]!s:.160}"
    return event


def _allowed(item) -> bool:
    return any(item.get_closest_marker(m) is not None for m in ALLOWED)


def _hook(event: str, args) -> None:
    if event not in SPAWN_EVENTS:
        return
    item = _State.item
    what = _describe(event, args)
    if item is None:
        _OUTSIDE.append(what)
        return
    _SPAWNED.setdefault(item.nodeid, []).append(what)
    if not _allowed(item):
        raise RuntimeError(
            f"{item.nodeid} started a process ({what}) but is not marked process or browser; "
            "mark it (tests/python/tiers.py) or keep it in-process"
        )


def pytest_addoption(parser):
    parser.addoption("--tiers-report", default=None, help="write what each test started, as JSON, to this file")


def pytest_configure(config):
    sys.addaudithook(_hook)  # cannot be removed; it only acts while a test runs


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _State.item = item
    try:
        yield
    finally:
        _State.item = None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    started = _SPAWNED.get(item.nodeid, [])
    seen = _REPORTED.get(item.nodeid, 0)
    _REPORTED[item.nodeid] = len(started)
    if len(started) > seen and not _allowed(item) and report.passed:
        # the hook's exception may have been caught by the code under test: the report fails all the same
        report.outcome = "failed"
        report.longrepr = f"started processes but is not marked process or browser: {started[seen:]}"


def pytest_sessionfinish(session, exitstatus):
    path = session.config.getoption("--tiers-report")
    if not path:
        return
    tests = {}
    for item in session.items:
        tests[item.nodeid] = {
            "markers": sorted(m for m in ("process", "browser", "slow") if item.get_closest_marker(m)),
            "started": _SPAWNED.get(item.nodeid, []),
        }
    with open(path, "w") as f:
        json.dump({"tests": tests, "outside_tests": _OUTSIDE}, f, indent=1, sort_keys=True)
