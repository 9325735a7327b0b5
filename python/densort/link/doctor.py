"""``densort doctor``: does this machine let densort-engine and its clients talk
across processes, and what to fix (docs/tutorial.md, "Running across processes").

Every check is a function returning a :class:`Check`; ``run()`` does them all.
Each one tests the thing itself where it can (a multicast datagram sent and
received, a process switched to SCHED_FIFO, the key file opened by the same
code the client uses), not a proxy for it.

| check | fails or warns when | fix it says |
|---|---|---|
| lcm | the lcm package is missing, older than 1.5.3, or without lcm-logger | pip install 'lcm>=1.5.3,<1.6' |
| engine | densort-engine is not installed beside this Python or on PATH | tools/setup |
| route | no route for the LCM multicast group (fail); a route through a network interface instead of lo (warn) | ip route add 224.0.0.0/4 dev lo |
| multicast | a datagram to the group with the URL's TTL does not come back to this host | as for route |
| buffers | net.core.rmem_max is below the URL's recv_buf_size (warn: bursts may drop) | sysctl -w net.core.rmem_max=... |
| realtime | SCHED_FIFO 80 or mlockall is not permitted (warn: the engine runs, with more jitter) | limits.d rtprio / memlock, or CAP_SYS_NICE |
| key | the key file is too open, malformed or another user's (fail); missing (warn: the engine makes it) | chmod 600 / densort key new |
| namespace | no private network namespace can be made (warn: tools/netns-run is unavailable) | a route instead, or allow user namespaces |
"""

from __future__ import annotations

import os
import shutil
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence

OK, WARN, FAIL = "ok", "warn", "fail"
LCM_MIN = (1, 5, 3)
DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"


@dataclass
class Check:
    name: str
    status: str  # ok | warn | fail
    detail: str  # what was found
    fix: str = ""  # what to do (empty when ok)


def _version_tuple(text: str):
    parts = []
    for p in text.split(".")[:3]:
        digits = "".join(c for c in p if c.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple(parts + [0] * (3 - len(parts)))


def check_lcm(version: Optional[str] = None, logger: Optional[str] = None) -> Check:
    """The lcm package (liblcm, lcm-gen, lcm-logger come from its wheel): >= 1.5.3.
    `version` and `logger` are found when not given (given: for tests of the verdict)."""
    fix = "pip install 'lcm>=1.5.3,<1.6' into densort's environment (tools/setup does)"
    if version is None:
        try:
            from importlib.metadata import version as _v

            version = _v("lcm")
        except Exception:
            return Check("lcm", FAIL, "the Python package lcm is not installed", fix)
    if _version_tuple(version) < LCM_MIN:
        return Check(
            "lcm",
            FAIL,
            f"lcm {version} is older than 1.5.3 (Debian's 1.3.1 has a fragment-reassembly "
            f"heap write and a logger that drops above ~1 kHz: docs/engine.md)",
            fix,
        )
    if logger is None:
        try:
            from densort.link.lcm_tools import lcm_binary

            logger = lcm_binary("lcm-logger")
        except FileNotFoundError as e:
            return Check("lcm", FAIL, str(e), fix)
    return Check("lcm", OK, f"lcm {version}, lcm-logger at {logger}")


def check_engine(bindirs: Optional[Sequence[str]] = None) -> Check:
    """densort-engine beside this Python (the venv's bin) or on PATH."""
    dirs = list(bindirs) if bindirs is not None else [str(Path(sys.executable).parent)]
    for d in dirs:
        p = Path(d) / "densort-engine"
        if p.is_file() and os.access(p, os.X_OK):
            return Check("engine", OK, f"densort-engine at {p}")
    w = shutil.which("densort-engine") if bindirs is None else None
    if w:
        return Check("engine", OK, f"densort-engine at {w}")
    return Check(
        "engine",
        FAIL,
        f"densort-engine not found in {', '.join(dirs)} nor on PATH",
        "run tools/setup (it builds and installs densort-engine into .venv/bin)",
    )


def _group(url: str):
    from densort.link.udpm import parse_url

    p = parse_url(url)
    if p is None:
        return None
    from urllib.parse import parse_qs, urlparse

    ttl = int(parse_qs(urlparse(url).query).get("ttl", ["0"])[0])
    return p[0], p[1], p[2], ttl


def _route_device(group: str) -> Optional[str]:
    """The interface the kernel routes `group` through (``ip route get``), or None."""
    ip = shutil.which("ip")
    if not ip:
        return None
    r = subprocess.run([ip, "-o", "route", "get", group], capture_output=True, text=True)
    words = r.stdout.split()
    return words[words.index("dev") + 1] if r.returncode == 0 and "dev" in words else None


ROUTE_FIX = (
    "once, as root: `ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo` (keep it across "
    "reboots in your network configuration; docs/tutorial.md), or run everything inside tools/netns-run"
)


def check_route(url: str = DEFAULT_URL) -> Check:
    """The kernel has a route for the URL's multicast group; best through lo."""
    g = _group(url)
    if g is None:
        return Check("route", OK, f"{url}: not a udpm URL, no multicast route needed")
    group, port, _, ttl = g
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.connect((group, port))  # a route lookup, nothing sent
    except OSError as e:
        return Check(
            "route",
            FAIL,
            f"no route for the LCM group {group} ({e.strerror}): no LCM message can leave a process",
            ROUTE_FIX,
        )
    finally:
        s.close()
    dev = _route_device(group)
    if dev == "lo":
        return Check("route", OK, f"{group} routes through lo: LCM stays on this host")
    where = f"through {dev}" if dev else "through a network interface"
    if ttl == 0:
        return Check(
            "route",
            WARN,
            f"{group} routes {where} (the default route): works with ttl=0 (the "
            f"datagrams loop back and never leave the host) while that interface is up; "
            f"off-line or on another network it stops",
            ROUTE_FIX,
        )
    return Check(
        "route",
        WARN,
        f"{group} routes {where} and the URL has ttl={ttl}: every status message (1 kHz) goes onto that network",
        "use ttl=0 for one host; " + ROUTE_FIX,
    )


def check_multicast(url: str = DEFAULT_URL, timeout: float = 0.5) -> Check:
    """A datagram sent to the URL's group (its TTL, loop-back on) comes back to a
    socket of this process, as it would to another process: what LCM needs."""
    g = _group(url)
    if g is None:
        return Check("multicast", OK, f"{url}: not a udpm URL")
    group, _, _, ttl = g
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        rx.bind(("", 0))  # a port of our own: an engine on the URL's port sees nothing of this
        port = rx.getsockname()[1]
        try:
            rx.setsockopt(
                socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + socket.inet_aton("0.0.0.0")
            )
        except OSError as e:
            return Check("multicast", FAIL, f"cannot join {group} ({e.strerror})", ROUTE_FIX)
        tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("b", ttl))
        tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        token = os.urandom(16)
        try:
            tx.sendto(token, (group, port))
        except OSError as e:
            return Check("multicast", FAIL, f"cannot send to {group} ({e.strerror})", ROUTE_FIX)
        rx.settimeout(timeout)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if rx.recv(64) == token:
                    return Check("multicast", OK, f"a datagram to {group} (ttl={ttl}) came back")
            except socket.timeout:
                break
        return Check(
            "multicast",
            FAIL,
            f"a datagram to {group} (ttl={ttl}) did not come back within "
            f"{timeout} s (a firewall, or an interface without multicast)",
            ROUTE_FIX,
        )
    finally:
        rx.close()
        tx.close()


def check_buffers(
    url: str = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304", rmem_max: Optional[int] = None
) -> Check:
    """The kernel grants the URL's receive buffer (the tests' and the demo's URL asks
    4 MiB, so a 1 kHz status stream survives a stalled subscriber)."""
    g = _group(url)
    want = g[2] if g else 0
    if rmem_max is None:
        try:
            rmem_max = int(Path("/proc/sys/net/core/rmem_max").read_text())
        except OSError:
            return Check("buffers", WARN, "cannot read net.core.rmem_max", "")
    if rmem_max >= want:
        return Check("buffers", OK, f"net.core.rmem_max {rmem_max} >= recv_buf_size {want}")
    return Check(
        "buffers",
        WARN,
        f"net.core.rmem_max {rmem_max} < recv_buf_size {want}: a subscriber that stalls may drop status messages",
        f"as root: `sysctl -w net.core.rmem_max={max(want, 33554432)}` (and in /etc/sysctl.d/)",
    )


_RT_PROBE = r"""
import ctypes, os, sys
out = []
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80)); out.append("fifo")
except OSError as e:
    out.append("nofifo:" + e.strerror)
libc = ctypes.CDLL(None, use_errno=True)
if libc.mlockall(3) == 0:   # MCL_CURRENT | MCL_FUTURE, as densort-engine --realtime
    out.append("mlock")
else:
    out.append("nomlock:" + os.strerror(ctypes.get_errno()))
print(" ".join(out))
"""


def check_realtime(prefix: Sequence[str] = ()) -> Check:
    """What densort-engine --realtime asks: SCHED_FIFO 80 and mlockall, tried in a child
    process (`prefix`: a wrapper the child runs under, for tests)."""
    r = subprocess.run(list(prefix) + [sys.executable, "-c", _RT_PROBE], capture_output=True, text=True, timeout=30)
    words = r.stdout.split()
    fifo = "fifo" in words
    mlock = "mlock" in words
    if fifo and mlock:
        return Check("realtime", OK, "SCHED_FIFO 80 and mlockall permitted (densort-engine --realtime)")
    why = [w.split(":", 1)[1] for w in words if ":" in w] or [r.stderr.strip()[-200:]]
    missing = [n for n, ok in (("SCHED_FIFO 80", fifo), ("mlockall", mlock)) if not ok]
    return Check(
        "realtime",
        WARN,
        f"{' and '.join(missing)} not permitted ({'; '.join(why)}): densort-engine "
        f"--realtime warns and runs at normal priority (more jitter)",
        "add `@realtime - rtprio 95` and `@realtime - memlock unlimited` to /etc/security/limits.d/ and "
        "put the user in group realtime (log in again), or give densort-engine CAP_SYS_NICE and "
        "CAP_IPC_LOCK (setcap)",
    )


def check_key(path=None) -> Check:
    """The key file opens as the client and engine open it (densort.auth.load_key)."""
    from densort.link import auth

    p = Path(path) if path is not None else auth.default_key_path()
    if not p.exists() and not p.is_symlink():
        return Check(
            "key",
            WARN,
            f"no key file at {p}: densort-engine creates it on first start",
            "start densort-engine once, or `densort key new`; a client on another host needs a copy "
            "(`densort key show`), mode 0600",
        )
    try:
        auth.load_key(p)
    except auth.KeyFileError as e:
        return Check("key", FAIL, str(e), "see the message: chmod 600, or `densort key new` after removing it")
    return Check("key", OK, f"key file {p} (mode 0600, this user's)")


def check_namespace() -> Check:
    """Whether tools/netns-run can make a private network namespace here (root: unshare -n;
    otherwise an unprivileged user namespace: unshare -r -n)."""
    u = shutil.which("unshare")
    if not u:
        return Check("namespace", WARN, "unshare not found (util-linux)", "apt-get install util-linux")
    cmd = [u, "-n", "true"] if os.geteuid() == 0 else [u, "-r", "-n", "true"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    if r.returncode == 0:
        return Check(
            "namespace", OK, f"`{' '.join(cmd[:-1])}` works: tools/netns-run can run everything in a private namespace"
        )
    return Check(
        "namespace",
        WARN,
        f"`{' '.join(cmd[:-1])}` fails ({r.stderr.strip()[-200:]}): tools/netns-run is not available to this user",
        "use a multicast route instead (the route check), or allow unprivileged user namespaces "
        "(Ubuntu: sysctl kernel.apparmor_restrict_unprivileged_userns=0)",
    )


def run(url: Optional[str] = None, key=None) -> List[Check]:
    url = url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL)
    checks = [
        check_lcm(),
        check_engine(),
        check_route(url),
        check_multicast(url),
        check_buffers(url if "recv_buf_size" in url else "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"),
        check_realtime(),
        check_key(key),
        check_namespace(),
    ]
    return checks


def report(checks: Sequence[Check]) -> str:
    lines = []
    for c in checks:
        lines.append(f"{c.status:<5} {c.name:<10} {c.detail}")
        if c.fix:
            lines.append(f"{'':<16} fix: {c.fix}")
    bad = [c.name for c in checks if c.status == FAIL]
    lines.append(
        "doctor: "
        + (
            "cannot run densort across processes here until fixed: " + ", ".join(bad)
            if bad
            else "densort can run across processes here"
            + (" (see the warnings)" if any(c.status == WARN for c in checks) else "")
        )
    )
    return "\n".join(lines)
