"""Benchmark (not a test): a hostile flood (docs/engine.md). For
DURATION s (default 60) at RATE messages/s (default 10 000) a sender WITHOUT
the key publishes a mix on every inbound channel: random bytes, well-formed
setpoints and commands with no or a forged MAC from random client ids, replays
of a captured valid setpoint, densort 0.1's messages, raw LCM datagrams with
mutated headers. Counted: messages refused (status.refusals), messages accepted
that should not be (status.accepted must not move), status cycle gaps seen by a
subscriber, status published by the engine. `tools/bench hostile`
(DENSORT_BENCH_SECONDS, DENSORT_BENCH_RATE override)."""

from __future__ import annotations

import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import densort
from densort import auth
from densort.client import Client
from densort.lcmtypes import command_t, setpoint_t

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
DURATION = float(os.environ.get("DENSORT_BENCH_SECONDS", "60"))
RATE = float(os.environ.get("DENSORT_BENCH_RATE", "10000"))


def main() -> int:
    if os.environ.get("DENSORT_IN_NETNS") != "1":
        print("run inside tools/netns-run (tools/bench hostile does)")
        return 2
    auth.ensure_key()
    exe = Path(sys.executable).parent / "densort-engine"
    eng = subprocess.Popen(
        [str(exe), "--config", str(densort.data_path("engine/thesis.yaml")), "--lcm-url", URL, "--realtime"],
        stderr=subprocess.PIPE,
        text=True,
    )
    rng = np.random.default_rng(0)
    with Client(URL, timeout=10.0) as c:
        s0 = c.status()
        cycles = []
        sub_stop = threading.Event()

        def watch():  # every cycle counter, from our own strict receiver
            from densort.udpm import Receiver

            rx = Receiver(URL, {"DENSORT_STATUS"})
            from densort.lcmtypes import status_t

            while not sub_stop.is_set():
                for _, d in rx.receive(0.05):
                    try:
                        cycles.append(status_t.decode(d).cycle)
                    except Exception:
                        pass

        th = threading.Thread(target=watch, daemon=True)
        th.start()
        # the captured valid message to replay, and the hostile mix
        c.acquire()
        sp = setpoint_t()
        sp.q, sp.duration = list(np.radians([0, 0, 90, 0, 0, 0])), 1.0
        captured = c.sign("DENSORT_SETPOINT", sp)
        c.publish_raw("DENSORT_SETPOINT", captured)
        time.sleep(0.2)
        accepted0 = c.status().accepted
        refusals0 = c.status().refusals
        mix = []
        for k in range(2000):
            kind = k % 6
            if kind == 0:
                mix.append(("DENSORT_SETPOINT", rng.bytes(int(rng.integers(0, 400)))))
            elif kind == 1:  # well-formed, no valid MAC, random client
                m = setpoint_t()
                m.q, m.duration = list(rng.uniform(-1, 1, 6)), 0.5
                m.client_id, m.seq, m.instance, m.engine_time_ms = (
                    int(rng.integers(1, 1 << 62)),
                    k,
                    s0.instance,
                    s0.engine_time_ms,
                )
                m.mac = rng.bytes(32)
                mix.append(("DENSORT_SETPOINT", m.encode()))
            elif kind == 2:
                m = command_t()
                m.command, m.controller = int(rng.integers(1, 9)), 3
                m.client_id, m.seq, m.instance, m.engine_time_ms = (
                    int(rng.integers(1, 1 << 62)),
                    k,
                    s0.instance,
                    s0.engine_time_ms,
                )
                m.mac = bytes(32)
                mix.append((["DENSORT_COMMAND", "DENSORT_STOP"][k % 2], m.encode()))
            elif kind == 3:
                mix.append(("DENSORT_SETPOINT", captured))  # a replay
            elif kind == 4:
                mix.append(
                    ("DENSORT_NETWORK", struct.pack(">Q", 0x5C2DC84A79C89A65) + bytes(16) + struct.pack(">i", -1))
                )
            else:
                mix.append(("DENSORT_GAINS", rng.bytes(int(rng.integers(200, 500)))))
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        u.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        first = c.status().cycle
        sent = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < DURATION:
            for _ in range(100):
                ch, data = mix[sent % len(mix)]
                if sent % 50 == 49:  # a raw datagram with a mutated LCM header
                    u.sendto(
                        struct.pack(">II", 0x4C433033 if sent % 100 == 99 else 0x4C433032, sent) + rng.bytes(60),
                        ("239.255.76.67", 7667),
                    )
                else:
                    c.publish_raw(ch, data)
                sent += 1
            target = t0 + sent / RATE
            while time.monotonic() < target:
                time.sleep(0.0002)
        rate = sent / (time.monotonic() - t0)
        time.sleep(0.5)
        s = c.status()
        sub_stop.set()
        th.join(2)
    eng.send_signal(signal.SIGINT)
    eng.wait(10)
    err = eng.stderr.read()
    m = re.search(r"stopped after (\d+) cycles \((\d+) status published, (\d+) dropped", err)
    cyc = np.array([x for x in cycles if x >= first])
    gaps = int((np.diff(cyc) != 1).sum()) if len(cyc) > 1 else -1
    print(f"hostile flood: {sent} messages at {rate:.0f}/s for {DURATION:.0f} s, none with the key")
    print(
        f"  refused by the engine: {s.refusals - refusals0}; accepted that should not be: {s.accepted - accepted0} "
        f"(target 0: {'met' if s.accepted == accepted0 else 'NOT met'})"
    )
    print(
        f"  status: subscriber saw {len(cyc)} messages over {cyc[-1] - cyc[0] + 1 if len(cyc) else 0} cycles, "
        f"{gaps} cycle gaps (target 0: {'met' if gaps == 0 else 'NOT met'}); engine: {m.group(0) if m else err[-300:]}"
    )
    print(
        f"  state after: {s.state} (1 HOLDING), target unchanged: "
        f"{np.abs(np.array(s.target) - np.radians([0, 0, 90, 0, 0, 0])).max() < 1e-9}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
