"""Benchmark (not a test) of the RC7M drives' loopback round trip at 1 kHz:
densort-engine <-> densort-rc7m-emu, both SCHED_FIFO where permitted, run
inside a private network namespace: `tools/bench rc7m`.

For each drive (stream over UDP, stream over TCP, b-CAP slave mode over UDP)
a DURATION-s run (default 20) holding then moving, logged with lcm-logger:
  - round trip per cycle (status.drive_rtt_us, fresh cycles only):
      stream: command sent -> the state frame acknowledging it; this includes
      waiting for the RC7M side's next 1 ms tick, so about 1 ms is the floor;
      b-CAP: slvMove sent -> its reply;
  - p50 / p99 / max, and the share of cycles with a fresh state.
Each drive is measured with the engine and the emulator pinned to one CPU
(as the tests run them) and unpinned (each on its own vCPU).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import densort
from densort.link.client import EngineClient
from densort.link.logs import read_log

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from engine_procs import PIN, URL, Procs

DURATION = float(os.environ.get("DENSORT_BENCH_SECONDS", "20"))
MOVED = np.radians([45, 45, 135, 45, 45, 45])
START = np.radians([0, 0, 90, 0, 0, 0])


def run(kind: str, transport: str, pin: bool, tmp: Path):
    cfg = densort.data_path("engine/stream.yaml" if kind == "stream" else "engine/bcap.yaml")
    P = Procs()
    try:
        log_path = tmp / f"{kind}-{transport}-{pin}.lcmlog"
        if log_path.exists():
            log_path.unlink()
        logger = P.logger(log_path)
        _emu, sport, bport = P.emulator(
            cfg,
            extra=["--realtime", "--watchdog-ms", "100"],
            pin=pin,
            stream=transport if kind == "stream" else "off",
            bcap=transport if kind == "bcap" else "off",
        )
        port = sport if kind == "stream" else bport
        eng = P.engine(cfg, extra=["--drive", f"{kind}+{transport}://127.0.0.1:{port}", "--realtime"], pin=pin)
        c = EngineClient(URL, timeout=5.0)
        c.status()
        t_end = time.monotonic() + DURATION
        target = MOVED
        while time.monotonic() < t_end - 2.5:
            c.move(target, 2.0, wait=False)
            time.sleep(2.5)
            target = START if target is MOVED else MOVED
        time.sleep(max(0.0, t_end - time.monotonic()))
        final = c.status()
        c.close()
        P.stop(eng, signal.SIGTERM)
        time.sleep(0.3)
        P.stop(logger)
        st = read_log(log_path)["DENSORT_STATUS"]
    finally:
        P.close()
    fresh = st["drive_fresh"].astype(bool)
    rtt = st["drive_rtt_us"][fresh]
    rtt = rtt[rtt > 0]
    return {
        "cycles": len(fresh),
        "fresh": fresh.mean(),
        "p50": np.percentile(rtt, 50),
        "p99": np.percentile(rtt, 99),
        "max": rtt.max(),
        "lost": int(st["drive_lost"][-1]),
        "missed": int(st["drive_missed"][-1]),
        "resends": int(st["drive_resends"][-1]),
        "state": int(final.state),
        "fault": int(final.fault_code),
    }


def main():
    print(f"RC7M drives, loopback, {DURATION:.0f} s each, moves of 45 deg in 2 s back and forth")
    print(
        "| drive | pinned to one CPU | cycles | fresh share | round trip p50 / p99 / max [us] | lost | missed | end state |"
    )
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for kind, transport in (("stream", "udp"), ("stream", "tcp"), ("bcap", "udp")):
            for pin in (True, False) if PIN else (False,):
                r = run(kind, transport, pin, Path(d))
                state = {1: "HOLDING", 2: "TRACKING", 4: f"FAULT {r['fault']}"}.get(r["state"], str(r["state"]))
                print(
                    f"| {kind} {transport} | {'yes' if pin else 'no'} | {r['cycles']} | {r['fresh']:.4f} | "
                    f"{r['p50']:.0f} / {r['p99']:.0f} / {r['max']:.0f} | {r['lost']} | {r['missed']} | {state} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
