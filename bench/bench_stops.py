"""Benchmark (not a test): stops that are never lost (docs/engine.md
"Stops"). TRIALS (default 1000) trials, each a burst of BURST (default 10 000)
authenticated HOLD/RESUME commands from the lease holder, then ONE ESTOP
datagram on DENSORT_STOP, not resent. A stop is lost when the engine's status
does not show ESTOP within 3 s: counted once for the single datagram, and again
if Client.estop() (which re-sends every 50 ms until confirmed) does not get it
there either. Run inside a private network namespace:
`tools/bench stops` (DENSORT_BENCH_TRIALS, DENSORT_BENCH_BURST override)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import densort
from densort import auth
from densort.client import Client
from densort.lcmtypes import command_t

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
TRIALS = int(os.environ.get("DENSORT_BENCH_TRIALS", "1000"))
BURST = int(os.environ.get("DENSORT_BENCH_BURST", "10000"))


def main() -> int:
    if os.environ.get("DENSORT_IN_NETNS") != "1":
        print("run inside tools/netns-run (tools/bench stops does)")
        return 2
    auth.ensure_key()
    exe = Path(sys.executable).parent / "densort-engine"
    eng = subprocess.Popen(
        [str(exe), "--config", str(densort.data_path("engine/thesis.yaml")), "--lcm-url", URL, "--quiet"],
        stderr=subprocess.PIPE,
        text=True,
    )
    lost, single_lost, unanswered, latency, lease_lost = 0, 0, 0, [], 0
    t_start = time.monotonic()
    with Client(URL, timeout=10.0) as c:
        c.acquire()
        hold, resume = command_t(), command_t()
        hold.command, resume.command = 2, 3
        for trial in range(TRIALS):
            for k in range(BURST // 2):
                c._send("command", hold)
                c._send("command", resume)
            t0 = time.monotonic()
            seq = c._command_raw("estop", 4, 0, False, None, channel="DENSORT_STOP")
            try:
                c.wait_for(lambda st: st.state == 5, 3.0)
                latency.append(time.monotonic() - t0)
            except Exception:
                single_lost += 1  # the one datagram did not make it: the client's own protocol re-sends
                try:
                    c.estop(timeout=3.0)
                    c.wait_for(lambda st: st.state == 5, 3.0)
                except Exception:
                    lost += 1
            try:
                c.wait_reply(seq, "estop", 1.0)
            except Exception:
                unanswered += 1
            try:
                c.reset()
            except Exception as e:  # diagnose, then carry on with a fresh lease
                st = c.status()
                print(
                    f"  trial {trial}: {e}; status lease_holder {st.lease_holder} (me {c.client_id}), "
                    f"lease_left {st.lease_left_ms:.0f} ms, state {st.state}",
                    flush=True,
                )
                lease_lost += 1
                c._holding = False
                c.acquire()
                c.reset()
            if (trial + 1) % 100 == 0:
                print(f"  {trial + 1} trials: {single_lost} single datagrams lost, {lost} stops lost", flush=True)
    eng.terminate()
    eng.wait(10)
    import numpy as np

    lat = np.array(latency) * 1e3
    print(
        f"stops after bursts: {TRIALS} trials of {BURST} HOLD/RESUME + one ESTOP datagram: the single datagram's "
        f"stop lost {single_lost} times; stops lost with the client's re-send (Client.estop) {lost} "
        f"(target 0: {'met' if lost == 0 else 'NOT met'}); {unanswered} replies not received; "
        f"ESTOP seen in status after p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms, "
        f"max {lat.max():.1f} ms (from the end of the burst); the holder's lease ran out {lease_lost} times; "
        f"{time.monotonic() - t_start:.0f} s"
    )
    return 0 if lost == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
