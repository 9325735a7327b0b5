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
import threading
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
    from densort.link.lcm_tools import lcm_binary

    return lcm_binary("lcm-logger")


# The engine and the emulator share one CPU in the drive tests: on this shared
# VM one vCPU can stall for tens of ms while the other runs, which would look
# like a dead RC7M; on one CPU a stall pauses both (time dilation, not a fault).
PIN = ["taskset", "-c", "1"] if (os.cpu_count() or 1) > 1 and shutil.which("taskset") else []


class Events:
    """The emulator's stdout, read on a thread: its 'event NAME ...' lines
    (--events) are what the tests wait on instead of sleeping."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        for line in stream:
            with self._cv:
                self.lines.append(line.rstrip("\n"))
                self._cv.notify_all()
        with self._cv:
            self.lines.append("<eof>")
            self._cv.notify_all()

    def wait(self, name: str, timeout: float = 5.0, after: int = 0) -> str:
        """The first 'event NAME' line (from line index `after`); AssertionError
        naming what did come if none within timeout."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                for line in self.lines[after:]:
                    if line.split()[:2] == ["event", name]:
                        return line
                left = deadline - time.monotonic()
                if left <= 0 or (self.lines and self.lines[-1] == "<eof>"):
                    raise AssertionError(f"emulator: no event {name!r} within {timeout} s; lines: {self.lines[-10:]}")
                self._cv.wait(left)

    def mark(self) -> int:
        """An index for wait(after=...): only events from now on."""
        with self._cv:
            return len(self.lines)


class Procs:
    def __init__(self):
        self.procs = []
        self.events: dict[int, Events] = {}  # emulator pid -> its events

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
        cmd = PIN * pin + [
            emulator_binary(),
            "--config",
            cfg,
            "--quiet",
            "--events",
            "--stream",
            stream,
            "--bcap",
            bcap,
            "--stream-port",
            "0",
            "--bcap-port",
            "0",
        ]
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
        self.events[p.pid] = Events(p.stdout)
        return p, int(ports["stream"]), int(ports["bcap"])

    def wait_event(self, emu, name: str, timeout: float = 5.0, after: int = 0) -> str:
        """Wait for the emulator's event NAME (see densort-rc7m-emu --events)."""
        return self.events[emu.pid].wait(name, timeout, after)

    def mark(self, emu) -> int:
        return self.events[emu.pid].mark()

    def logger(self, path, realtime: bool = False):
        """lcm-logger writing `path`; returns once it has logged a marker
        published after its start (densort.lcm_tools.start_logger). realtime: at
        SCHED_FIFO 70, below the engine's 80, where chrt is permitted (a run that
        needs every 1 kHz status: a logger at normal priority drops some when the
        shared machine is loaded)."""
        from densort.link.lcm_tools import start_logger

        p = start_logger(URL, path, realtime=realtime)
        p.densort_log = Path(path)
        self.procs.append(p)
        return p

    def stop_logger(self, p, timeout: float = 10.0):
        """Stop lcm-logger once it has logged a marker published now: every
        message sent before this call (by processes already stopped) reached
        it first, through the same socket."""
        from densort.link.lcm_tools import stop_logger

        return stop_logger(URL, p, p.densort_log, timeout)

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


def bcap_rc8_identification_run(
    procs: Procs, tmp: Path, exc, name: str, current_quantum: float, emu_extra=(), timeout: float = 120.0
):
    """One excitation over b-CAP slave mode on an emulated RC8 (8 ms slave cycle, motor
    currents read back at current_quantum [A]): `densort ident excite --drive-kind bcap`'s
    engine config, its start shortened (the emulator starts at the excitation's pose),
    logged by lcm-logger at real-time priority. Returns (the log file, the emulator's b-CAP
    stats); emu_extra: more emulator options (--host-stall-every / --host-stall-ms)."""
    import json

    import yaml

    from densort import ident

    exc_path = tmp / f"{name}.json"
    exc.save(exc_path)
    cfg_path = ident.engine_config(exc_path, exc, "bcap", "thesis_noise")
    cfg = yaml.safe_load(cfg_path.read_text())
    assert cfg["drive"]["controller"] == "rc8" and cfg["drive"]["current_readback"], cfg["drive"]
    cfg["schedule"] = [{"t": 0.2, "q_deg": cfg["start_q_deg"], "duration": 0.5}]
    cfg["excitation"]["start_s"] = 1.0
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    # the client watchdog (100 ms by default) is not under test here: the loaded machine has held
    # the engine that long
    emu, _, bport = procs.emulator(
        cfg_path,
        extra=[
            "--realtime",
            "--controller",
            "rc8",
            "--current-quantum",
            str(current_quantum),
            "--bcap-watchdog-ms",
            "1000",
            *emu_extra,
        ],
        stats=tmp / f"{name}_emu.json",
        stream="off",
    )
    log_path = tmp / f"{name}.lcmlog"
    logger = procs.logger(log_path, realtime=True)
    eng = procs.engine(
        cfg_path,
        duration=1.0 + exc.periods * exc.period + 0.3,
        extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"],
        pin=True,
    )
    rc = eng.wait(timeout)
    procs.stop_logger(logger)
    procs.stop(emu)
    if rc != 0:
        raise RuntimeError(f"the engine exited {rc}: {eng.stderr.read()[-2000:]}")
    stats = json.loads((tmp / f"{name}_emu.json").read_text())["bcap"]
    return log_path, stats


def pace_on_cycles(client, cycles: int = 1, timeout: float = 1.0):
    """Wait until the engine has run `cycles` more cycles (its signed status, as the
    client receives it): the engine's own 1 kHz clock paces a flood or a fuzzer, so
    a test's rate is set by the event it is about, not by a sleep. Returns the
    status, or None if no such status came within `timeout` s (an engine that is
    stopping)."""
    from densort.link.client import EngineTimeout

    try:
        c0 = client.status().cycle
        return client.wait_for(lambda st: st.cycle >= c0 + cycles, timeout, "the engine's next cycles")
    except EngineTimeout:
        return None
