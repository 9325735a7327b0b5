"""Start densort-engine and lcm-logger as real processes, for the tests.

They must run inside the private network namespace that tools/test (via
tools/netns-run) puts pytest in; outside it the tests are skipped, and
tools/test fails on any skipped test."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import densort

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
IN_NETNS = os.environ.get("DENSORT_IN_NETNS") == "1"
need_netns = pytest.mark.skipif(not IN_NETNS, reason="LCM tests run inside tools/netns-run (tools/test does this)")


def engine_binary() -> str:
    p = Path(sys.executable).parent / "densort-engine"
    if p.exists():
        return str(p)
    found = shutil.which("densort-engine")
    if not found:
        raise RuntimeError("densort-engine is not installed (run tools/setup)")
    return found


def emulator_binary() -> str:
    p = Path(sys.executable).parent / "densort-rc7m-emu"
    if p.exists():
        return str(p)
    found = shutil.which("densort-rc7m-emu")
    if not found:
        raise RuntimeError("densort-rc7m-emu is not installed (run tools/setup)")
    return found


def logger_binary() -> str:
    from densort.lcm_tools import lcm_binary
    return lcm_binary("lcm-logger")


# The engine and the emulator share one CPU in the drive tests: on this shared
# VM one vCPU can stall for tens of ms while the other runs, which would look
# like a dead RC7M; on one CPU a stall pauses both (time dilation, not a fault).
PIN = ["taskset", "-c", "1"] if (os.cpu_count() or 1) > 1 and shutil.which("taskset") else []


class Procs:
    def __init__(self):
        self.procs = []

    def engine(self, config=None, clock="wall", duration=None, extra=(), quiet=True, pin=False):
        cfg = str(config or densort.data_path("engine/thesis.yaml"))
        # --probe 0.1: the check for another engine on the URL (100 status periods)
        cmd = PIN * pin + [engine_binary(), "--config", cfg, "--lcm-url", URL, "--clock", clock, "--probe", "0.1"]
        if duration is not None:
            cmd += ["--duration", str(duration)]
        if quiet:
            cmd.append("--quiet")
        cmd += list(extra)
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        return p

    def emulator(self, config=None, extra=(), stats=None, stream="udp", bcap="udp", pin=True):
        """Start densort-rc7m-emu on free ports; returns (process, stream_port, bcap_port)."""
        cfg = str(config or densort.data_path("engine/stream.yaml"))
        cmd = PIN * pin + [emulator_binary(), "--config", cfg, "--quiet", "--stream", stream, "--bcap", bcap,
               "--stream-port", "0", "--bcap-port", "0"]
        if stats:
            cmd += ["--stats", str(stats)]
        cmd += list(extra)
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        line = p.stdout.readline().split()
        if not line or line[0] != "ready":
            p.kill()
            raise RuntimeError(f"emulator did not start: {line} {p.stderr.read()}")
        ports = dict(kv.split("=") for kv in line[1:])
        return p, int(ports["stream"]), int(ports["bcap"])

    def logger(self, path):
        p = subprocess.Popen([logger_binary(), "-q", "--lcm-url", URL, str(path)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        time.sleep(0.3)  # subscribed before the engine starts publishing
        return p

    def stop(self, p, sig=signal.SIGINT, timeout=10.0):
        if p.poll() is None:
            p.send_signal(sig)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def close(self):
        for p in reversed(self.procs):
            self.stop(p)
