"""Benchmark (not a test) of densort-engine's wall clock and LCM path. Run
inside a private network namespace: `tools/bench engine`.

(1) A wall-clock 1 kHz run of DURATION s (default 60) with cyclictest (rt-tests)
    running at the same time, same priority (SCHED_FIFO 80 where permitted),
    1 ms interval: wake-up latency p50/p99/p99.9/max of both, the ratio of the
    p99.9s, the engine's compute time and overruns.
(2) In the same run, a Python subscriber counts status messages and cycle-
    counter gaps for the whole duration, and a client measures setpoint-sent to
    applied-in-loop latency (status.utime of the first cycle that reports the
    setpoint's seq, minus the send time; both CLOCK_REALTIME) for 200 setpoints.
(3) A second run of the same length with --insecure (no MAC checked or
    signed): the same gap count and latency, so the cost of authentication is
    a ratio within one benchmark run.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import densort
from densort import auth
from densort.client import Client

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
DURATION = float(os.environ.get("DENSORT_BENCH_SECONDS", "60"))


def cyclictest_hist(text: str):
    """Percentiles from cyclictest -h output (one line per us: 'us count')."""
    counts = {}
    for line in text.splitlines():
        m = re.match(r"^(\d+)\s+(\d+)\s*$", line.strip())
        if m:
            counts[int(m.group(1))] = int(m.group(2))
    over = re.search(r"# Histogram Overflows:\s+(\d+)", text)
    us = np.array(sorted(counts))
    c = np.array([counts[u] for u in us], float)
    overflow = int(over.group(1)) if over else 0
    mx = re.search(r"# Max Latencies:\s+(\d+)", text)
    total = c.sum() + overflow
    cum = np.cumsum(c) / total

    def pct(p):
        i = np.searchsorted(cum, p)
        return float(us[i]) if i < len(us) else float("inf")

    return {
        "p50": pct(0.5),
        "p99": pct(0.99),
        "p999": pct(0.999),
        "max": float(mx.group(1)) if mx else float("nan"),
        "samples": int(total),
    }


def engine_run(duration: float, insecure: bool, with_cyclictest: bool):
    # another build's engine (bench/compare_revision.sh): DENSORT_ENGINE_BIN and its own DENSORT_ENGINE_CONFIG
    exe = os.environ.get("DENSORT_ENGINE_BIN") or Path(sys.executable).parent / "densort-engine"
    config = os.environ.get("DENSORT_ENGINE_CONFIG") or densort.data_path("engine/thesis.yaml")
    eng = subprocess.Popen(
        [str(exe), "--config", str(config), "--lcm-url", URL, "--realtime", "--duration", str(duration + 2), "--quiet"]
        + (["--insecure"] if insecure else []),
        stderr=subprocess.PIPE,
        text=True,
    )
    ct = None
    if with_cyclictest:
        ct = subprocess.Popen(
            ["cyclictest", "-m", "-p", "80", "-i", "1000", "-h", "200000", "-q", "-D", f"{int(duration)}s"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
    with Client(URL, timeout=10.0, insecure=insecure) as c:
        c.status()
        # (2a) a separate subscriber (our strict udpm receiver) records every cycle counter
        from densort.lcmtypes import status_t
        from densort.udpm import Receiver

        cycles = []
        rx = Receiver(URL, {"DENSORT_STATUS"})
        sub_stop = threading.Event()

        def pump():
            while not sub_stop.is_set():
                for _, d in rx.receive(0.05):
                    cycles.append(status_t.decode(d).cycle)

        pump_thread = threading.Thread(target=pump, daemon=True)
        pump_thread.start()
        # (2b) setpoint latency
        lat = []
        t_end = time.monotonic() + duration
        targets = [np.radians([0, 0, 90, 0, 0, 0]), np.radians([5, 5, 95, 5, 5, 5])]
        k = 0
        c.acquire()
        while time.monotonic() < t_end and len(lat) < 200:
            k += 1
            t_sent = time.time() * 1e6
            sent = c.move(targets[k % 2], 0.2, wait=False)
            s = c.wait_for(lambda st: st.last_setpoint_seq == sent, 2.0)
            lat.append(s.utime - t_sent)
            time.sleep(0.05)
        while time.monotonic() < t_end:
            time.sleep(0.2)
        sub_stop.set()
        pump_thread.join(2)
        timing = c.timing()
    ct_out = ct.communicate(timeout=30)[0] if ct else ""
    eng.send_signal(signal.SIGINT)
    eng.wait(10)
    cyc = np.array(cycles)
    return dict(
        timing=timing,
        gaps=int((np.diff(cyc) != 1).sum()),
        n=len(cyc),
        span=int(cyc[-1] - cyc[0] + 1) if len(cyc) else 0,
        lat=np.array(lat) * 1e-3,
        ct=ct_out,
    )


def main() -> int:
    if os.environ.get("DENSORT_IN_NETNS") != "1":
        print("run inside tools/netns-run (tools/bench engine does)")
        return 2
    auth.ensure_key()
    a = engine_run(DURATION, insecure=False, with_cyclictest=True)
    b = engine_run(DURATION, insecure=True, with_cyclictest=False)
    timing, ctl = a["timing"], cyclictest_hist(a["ct"])
    print(
        f"densort-engine wall-clock run, {DURATION:.0f} s, 1 kHz, SCHED_FIFO 80 {'in effect' if timing.realtime else 'NOT permitted'}; "
        f"cyclictest -p 80 -i 1000 alongside; authenticated"
    )
    print(
        f"  engine wake-up latency [us]: p50 {timing.wake_p50_us:.0f}, p99 {timing.wake_p99_us:.0f}, "
        f"p99.9 {timing.wake_p999_us:.0f}, max {timing.wake_max_us:.0f}"
    )
    print(
        f"  cyclictest latency [us]:     p50 {ctl['p50']:.0f}, p99 {ctl['p99']:.0f}, p99.9 {ctl['p999']:.0f}, "
        f"max {ctl['max']:.0f} ({ctl['samples']} samples)"
    )
    ratio = timing.wake_p999_us / ctl["p999"] if np.isfinite(ctl["p999"]) and ctl["p999"] > 0 else float("nan")
    print(f"  engine p99.9 / cyclictest p99.9 = {ratio:.2f} (target <= 1.5: {'met' if ratio <= 1.5 else 'NOT met'})")
    print(
        f"  engine compute per cycle [us]: p50 {timing.compute_p50_us:.0f}, p99 {timing.compute_p99_us:.0f}, "
        f"max {timing.compute_max_us:.0f}; overruns {timing.overruns} of {timing.cycles} cycles; "
        f"status dropped by the engine {timing.status_dropped}"
    )
    for name, r in (("authenticated", a), ("--insecure", b)):
        lat = r["lat"]
        print(
            f"  {name:>13}: subscriber {r['n']} status over {r['span']} cycles, {r['gaps']} gaps "
            f"(target 0: {'met' if r['gaps'] == 0 else 'NOT met'}); setpoint sent -> applied [ms]: "
            f"p50 {np.percentile(lat, 50):.2f}, p99 {np.percentile(lat, 99):.2f}, max {lat.max():.2f} ({len(lat)})"
        )
    p99a, p99b = np.percentile(a["lat"], 99), np.percentile(b["lat"], 99)
    print(f"  authentication's cost on the p99 latency: {p99a:.2f} vs {p99b:.2f} ms ({p99a / p99b:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
