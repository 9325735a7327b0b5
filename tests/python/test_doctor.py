"""`densort doctor`, each check on a machine where it holds and one where it does not, and
densort across processes without root: the ways the doctor accepts are the ways that
work (an engine and a client in two processes, as an unprivileged user).

The machines are fresh network namespaces made inside the test's own (``unshare -n``):
only lo up and no route; a route for 224.0.0.0/4 on lo (what an administrator sets up
once); a workstation's default route through a network interface (a veth pair here)."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import densort
from densort.link import doctor

EXE = [sys.executable, "-m", "densort.cli"]
BIN = Path(sys.executable).parent

NO_ROUTE = "ip link set lo up"
LO_ROUTE = "ip link set lo up; ip route add 224.0.0.0/4 dev lo"
DEFAULT_ROUTE = (
    "ip link set lo up; ip link add v0 type veth peer name v1; ip addr add 10.77.0.1/24 dev v0; "
    "ip link set v0 up; ip link set v1 up; ip route add default via 10.77.0.2"
)


def in_netns(setup: str, argv, env=None, timeout=120):
    """argv in a fresh network namespace prepared by `setup`."""
    return subprocess.run(
        ["unshare", "-n", "bash", "-c", f'{setup}; exec "$@"', "bash"] + list(argv),
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def doctor_json(setup: str, prefix=(), env=None):
    r = in_netns(setup, list(prefix) + EXE + ["doctor", "--json"], env=env)
    assert r.returncode in (0, 1), r.stderr
    checks = {c["name"]: c for c in json.loads(r.stdout)}
    return r.returncode, checks


# ---------------------------------------------------------------- route and multicast
@pytest.mark.process
def test_no_route_fails_route_and_multicast_and_says_what_to_fix():
    rc, c = doctor_json(NO_ROUTE)
    assert rc == 1
    assert c["route"]["status"] == "fail" and "no route for the LCM group 239.255.76.67" in c["route"]["detail"]
    assert "ip route add 224.0.0.0/4 dev lo" in c["route"]["fix"] and "tools/netns-run" in c["route"]["fix"]
    assert c["multicast"]["status"] == "fail"
    r = in_netns(NO_ROUTE, EXE + ["doctor"])
    assert r.returncode == 1 and "cannot run densort across processes here until fixed: route, multicast" in r.stdout


@pytest.mark.process
def test_a_route_on_lo_passes():
    rc, c = doctor_json(LO_ROUTE)
    assert c["route"]["status"] == "ok" and "through lo" in c["route"]["detail"]
    assert c["multicast"]["status"] == "ok"
    assert rc == (1 if any(v["status"] == "fail" for v in c.values()) else 0)


@pytest.mark.process
def test_a_default_route_works_with_ttl_0_and_is_a_warning():
    _rc, c = doctor_json(DEFAULT_ROUTE)
    assert c["route"]["status"] == "warn" and "through v0" in c["route"]["detail"] and "ttl=0" in c["route"]["detail"]
    assert c["multicast"]["status"] == "ok"
    # ttl > 0 on that route: the status stream would leave the host
    r = in_netns(DEFAULT_ROUTE, EXE + ["doctor", "--json", "--url", "udpm://239.255.76.67:7667?ttl=1"])
    route = next(x for x in json.loads(r.stdout) if x["name"] == "route")
    assert route["status"] == "warn" and "goes onto that network" in route["detail"]


# ---------------------------------------------------------------- across processes, without root
@pytest.fixture
def unprivileged():
    made = []

    def make():
        made.append(_unprivileged())
        return made[-1]

    yield make
    for _, _, home in made:
        shutil.rmtree(home, ignore_errors=True)


def _unprivileged():
    """A wrapper that runs a command as no root at all, and the environment for it: as
    uid 65534 (nobody) where this test is real root; where it runs in an unprivileged
    user namespace (tools/netns-run as a normal user) it is unprivileged already.
    HOME (with the key file) is a folder of that user's."""
    real_root = os.geteuid() == 0 and Path("/proc/self/uid_map").read_text().split() == ["0", "0", "4294967295"]
    home = Path(tempfile.mkdtemp(prefix="densort-nobody-", dir="/tmp"))
    env = dict(os.environ, HOME=str(home), DENSORT_KEY_FILE=str(home / "key"))
    env.pop("XDG_CONFIG_HOME", None)
    if not real_root:
        return [], env, home
    os.chown(home, 65534, 65534)
    return ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "--inh-caps=-all"], env, home


MOVE = (
    "import sys, numpy as np, densort\n"
    "with densort.Client(timeout=20) as c:\n"
    "    s = c.move([10, 0, 90, 0, 0, 0], 0.5, degrees=True)\n"
    "    print('moved', s.state, round(float(np.degrees(s.q_ref[0])), 1), float(np.degrees(s.q[0])) > 3)\n"
)


def _engine_and_client(setup, unprivileged):
    """densort-engine and a Python client, two processes of an unprivileged user, in a
    fresh namespace prepared by `setup`; returns the shell's result."""
    wrap, env, _ = unprivileged()
    w = " ".join(wrap)
    script = (
        f"{w} id -u; {w} {BIN / 'densort-engine'} --config {densort.data_path('engine/thesis.yaml')} --quiet "
        f'--duration 60 & E=$!; {w} {sys.executable} -c "$MOVE"; rc=$?; kill -INT $E; wait $E; erc=$?; '
        f"echo client=$rc engine=$erc"
    )
    env["MOVE"] = MOVE
    return wrap, in_netns(setup, ["bash", "-c", script], env=env)


@pytest.mark.process
@pytest.mark.parametrize("setup", [LO_ROUTE, DEFAULT_ROUTE], ids=["route-on-lo", "default-route-ttl0"])
def test_engine_and_client_talk_across_processes_as_an_unprivileged_user(setup, unprivileged):
    wrap, r = _engine_and_client(setup, unprivileged)
    assert not wrap or r.stdout.split("\n")[0] == "65534", r.stdout  # not as real root
    # HOLDING at the target's reference (J1 10 deg), the arm moved, both processes ended cleanly
    assert "moved 1 10.0 True" in r.stdout and "client=0 engine=0" in r.stdout, (r.stdout, r.stderr)


@pytest.mark.process
def test_without_a_route_engine_and_client_say_so(unprivileged):
    _, r = _engine_and_client(NO_ROUTE, unprivileged)
    assert "client=1 engine=3" in r.stdout, (r.stdout, r.stderr)
    assert "densort-engine: LCM unavailable" in r.stderr and "densort doctor" in r.stderr, r.stderr
    assert "LcmUnavailable" in r.stderr and "ip route add 224.0.0.0/4 dev lo" in r.stderr, r.stderr


@pytest.mark.process
def test_netns_run_works_for_an_unprivileged_user(unprivileged):
    """tools/netns-run without root: an unprivileged user namespace (unshare -r -n), where
    the kernel allows them (the namespace check says whether it does). In it, the engine
    and lcm-logger, two processes of that user, talk: the logger records the engine's
    status stream. (C++ processes: this machine's Python lives in /root, which an
    unprivileged user namespace cannot enter.)"""
    from densort.link.lcm_tools import lcm_binary
    from densort.link.logs import read_log

    wrap, env, home = unprivileged()
    env.pop("DENSORT_IN_NETNS", None)
    netns_run = Path(__file__).resolve().parents[2] / "tools" / "netns-run"
    log = home / "run.lcmlog"
    script = (
        f"id -u; {lcm_binary('lcm-logger')} -q {log} & L=$!; {BIN / 'densort-engine'} --config "
        f"{densort.data_path('engine/thesis.yaml')} --quiet --duration 1.5; e=$?; kill -INT $L; wait $L; "
        f"echo engine=$e logger=$?"
    )
    check = doctor.check_namespace()
    r = subprocess.run(
        wrap + [str(netns_run), "bash", "-c", script], capture_output=True, text=True, timeout=120, env=env
    )
    if check.status != "ok":  # the doctor said this kernel refuses: so must netns-run
        assert r.returncode != 0 and "unshare" in r.stderr, (check, r.stderr)
        return
    assert "engine=0 logger=0" in r.stdout, (r.stdout, r.stderr)
    st = read_log(log)["DENSORT_STATUS"]
    assert len(st["cycle"]) > 500 and st["cycle"].max() > 1000  # 1.5 s at 1 kHz, across processes
    assert os.stat(log).st_uid != 0 or not wrap  # written by the unprivileged user


# ---------------------------------------------------------------- real-time priority
def _chrt_ok(prefix) -> bool:
    return subprocess.run(list(prefix) + ["chrt", "-f", "80", "true"], capture_output=True).returncode == 0


RESTRICTED = [
    "setpriv",
    "--bounding-set=-sys_nice,-ipc_lock",
    "--inh-caps=-sys_nice,-ipc_lock",
    "prlimit",
    "--rtprio=0",
    "--memlock=65536",
]


@pytest.mark.process
@pytest.mark.parametrize("prefix", [[], RESTRICTED], ids=["as-is", "no-rt-rights"])
def test_realtime_check_agrees_with_chrt(prefix):
    r = subprocess.run(list(prefix) + EXE + ["doctor", "--json"], capture_output=True, text=True, timeout=120)
    c = {x["name"]: x for x in json.loads(r.stdout)}["realtime"]
    assert c["status"] == ("ok" if _chrt_ok(prefix) else "warn"), c
    if prefix:
        assert c["status"] == "warn" and "SCHED_FIFO 80 and mlockall not permitted" in c["detail"]
        assert "rtprio" in c["fix"] and "memlock" in c["fix"]


# ---------------------------------------------------------------- key file
@pytest.mark.process
def test_key_check_on_each_kind_of_key_file(tmp_path):
    from densort.link import auth

    missing = doctor.check_key(tmp_path / "none")
    assert missing.status == "warn" and "creates it on first start" in missing.detail
    good = tmp_path / "good"
    auth.create_key(good)
    assert doctor.check_key(good).status == "ok"
    open_ = tmp_path / "open"
    open_.write_text(good.read_text())
    open_.chmod(0o644)
    c = doctor.check_key(open_)
    assert c.status == "fail" and f"chmod 600 {open_}" in c.detail
    bad = tmp_path / "bad"
    bad.write_text("not hex\n")
    bad.chmod(0o600)
    assert doctor.check_key(bad).status == "fail" and "64 hex digits" in doctor.check_key(bad).detail
    # the CLI reads DENSORT_KEY_FILE as the client does
    r = subprocess.run(
        EXE + ["doctor", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, DENSORT_KEY_FILE=str(open_)),
    )
    assert {x["name"]: x for x in json.loads(r.stdout)}["key"]["status"] == "fail" and r.returncode == 1


# ---------------------------------------------------------------- LCM, engine, buffers, namespace
def test_lcm_check():
    from importlib.metadata import version

    live = doctor.check_lcm()
    assert live.status == "ok" and version("lcm") in live.detail and "lcm-logger" in live.detail
    old = doctor.check_lcm(version="1.3.1")
    assert old.status == "fail" and "older than 1.5.3" in old.detail and "pip install" in old.fix
    assert doctor.check_lcm(version="1.5.3", logger="/x/lcm-logger").status == "ok"
    assert doctor.check_lcm(version="1.6.0rc1", logger="/x").status == "ok"


def test_engine_check(tmp_path):
    assert doctor.check_engine().status == "ok"
    c = doctor.check_engine(bindirs=[str(tmp_path)])
    assert c.status == "fail" and "tools/setup" in c.fix
    exe = tmp_path / "densort-engine"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(stat.S_IRWXU)
    assert doctor.check_engine(bindirs=[str(tmp_path)]).status == "ok"


def test_buffer_check():
    url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
    assert doctor.check_buffers(url, rmem_max=1 << 20).status == "warn"
    assert "sysctl -w net.core.rmem_max=33554432" in doctor.check_buffers(url, rmem_max=1 << 20).fix
    assert doctor.check_buffers(url, rmem_max=1 << 25).status == "ok"
    live = int(Path("/proc/sys/net/core/rmem_max").read_text())
    assert doctor.check_buffers(url).status == ("ok" if live >= 4194304 else "warn")


@pytest.mark.process
def test_namespace_check(tmp_path):
    u = shutil.which("unshare")
    cmd = [u, "-n", "true"] if os.geteuid() == 0 else [u, "-r", "-n", "true"]
    works = subprocess.run(cmd, capture_output=True).returncode == 0
    assert doctor.check_namespace().status == ("ok" if works else "warn")
    # where the kernel refuses (a fake unshare that fails as a restricted kernel's does)
    fake = tmp_path / "unshare"
    fake.write_text("#!/bin/sh\necho 'unshare: unshare failed: Operation not permitted' >&2\nexit 1\n")
    fake.chmod(stat.S_IRWXU)
    old = os.environ["PATH"]
    os.environ["PATH"] = f"{tmp_path}:{old}"
    try:
        c = doctor.check_namespace()
    finally:
        os.environ["PATH"] = old
    assert c.status == "warn" and "Operation not permitted" in c.detail and "route" in c.fix
