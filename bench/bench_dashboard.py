"""Benchmark (not a test) of the dashboard's load on the engine. Run
inside a private network namespace: `tools/bench dashboard`.

Two wall-clock 1 kHz engine runs of DURATION s each (default 30,
DENSORT_BENCH_SECONDS), `--realtime` where permitted, in one benchmark run:

  A. the engine and an independent status subscriber (densort.udpm) only;
  B. the same, plus `densort dashboard` and Debian's headless chromium with the
     token page open for the whole run.

Per run: the engine's own count of published and dropped status (its exit
line), the subscriber's gaps in the cycle counter, the engine's wake-up
latency and overruns (its last timing_t), and for B the dashboard's own count
of received and missing status, the frames the page drew, and the CPU time of
the dashboard and of the browser (all its processes), from /proc.
"""

from __future__ import annotations

import os
import re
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
DURATION = float(os.environ.get("DENSORT_BENCH_SECONDS", "30"))
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(root_pid: int) -> float:
    """utime + stime of a process and all its descendants [s] (/proc/PID/stat)."""
    parent, cpu = {}, {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d)] = int(fields[1])
        cpu[int(d)] = (int(fields[11]) + int(fields[12])) / TICK
    total = 0.0
    for pid in cpu:
        p = pid
        while p and p != root_pid:
            p = parent.get(p, 0)
        if p == root_pid:
            total += cpu[pid]
    return total


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-proxy-server",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        "--window-size=1500,1250",
    ):
        opts.add_argument(a)
    opts.binary_location = "/usr/bin/chromium"
    service = Service("/usr/bin/chromedriver")
    return webdriver.Chrome(service=service, options=opts), service


def run(duration: float, with_page: bool) -> dict:
    exe = Path(sys.executable).parent / "densort-engine"
    eng = subprocess.Popen(
        [
            str(exe),
            "--config",
            str(densort.data_path("engine/thesis.yaml")),
            "--lcm-url",
            URL,
            "--realtime",
            "--duration",
            str(duration + 3),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    from densort.lcmtypes import status_t
    from densort.udpm import Receiver

    out = {}
    with Client(URL, timeout=10.0) as c:
        c.status()
        cycles = []
        rx = Receiver(URL, {"DENSORT_STATUS"})
        stop = threading.Event()

        def pump():
            while not stop.is_set():
                for _, d in rx.receive(0.05):
                    cycles.append(status_t.decode(d).cycle)

        th = threading.Thread(target=pump, daemon=True)
        th.start()
        dash = driver = None
        t0 = c.timing()
        if with_page:
            dash = subprocess.Popen(
                [sys.executable, "-m", "densort.cli", "dashboard", "--url", URL, "--port", "0"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            m = re.search(r"(http://\S+)\?token=(\w+)", dash.stdout.readline())
            driver, service = browser()
            driver.get(m.group(1) + "?token=" + m.group(2))
            while not driver.execute_script("return window.densort.nFrames > 0"):
                time.sleep(0.05)
            cpu0 = cpu_seconds(dash.pid), cpu_seconds(service.process.pid)
            frames0 = driver.execute_script("return window.densort.nFrames")
        wall0 = time.monotonic()
        s0 = c.status()
        time.sleep(duration)
        wall = time.monotonic() - wall0
        s1 = c.status()
        timing = c.timing()
        if with_page:
            cpu1 = cpu_seconds(dash.pid), cpu_seconds(service.process.pid)
            frames = driver.execute_script("return window.densort.nFrames") - frames0
            totals = driver.execute_script("return window.densort.last.totals")
            driver.quit()
            dash.terminate()
            dash.wait(10)
            out.update(
                dash_cpu=(cpu1[0] - cpu0[0]) / wall,
                browser_cpu=(cpu1[1] - cpu0[1]) / wall,
                fps=frames / wall,
                dash_received=totals["received"],
                dash_missing=totals["missing"],
            )
        stop.set()
        th.join(2)
    eng.send_signal(2)
    err = eng.communicate(timeout=15)[1]
    m = re.search(r"(\d+) status published, (\d+) dropped", err)
    cyc = np.array(cycles)
    out.update(
        published=int(m.group(1)) if m else -1,
        dropped=int(m.group(2)) if m else -1,
        sub_n=len(cyc),
        sub_gaps=int((np.diff(cyc) != 1).sum()),
        sub_missing=int(np.clip(np.diff(cyc) - 1, 0, None).sum()),
        rate=(s1.cycle - s0.cycle) / ((s1.utime - s0.utime) * 1e-6),
        timing=timing,
        overruns=timing.overruns - (t0.overruns if t0 is not None else 0),
    )
    return out


def main() -> int:
    if os.environ.get("DENSORT_IN_NETNS") != "1":
        print("run inside tools/netns-run (tools/bench dashboard does)")
        return 2
    auth.ensure_key()
    a = run(DURATION, with_page=False)
    b = run(DURATION, with_page=True)
    rt = a["timing"].realtime
    print(
        f"dashboard load on densort-engine: two {DURATION:.0f} s wall-clock runs at 1 kHz, SCHED_FIFO "
        f"{'in effect' if rt else 'NOT permitted'}; A: engine + subscriber; B: A + densort dashboard + "
        f"headless chromium with the page open"
    )
    print(
        "| run | status published / dropped (engine) | subscriber gaps | cycles per engine second | overruns | "
        "wake p50 / p99 / p99.9 / max [us] |"
    )
    print("|---|---|---|---|---|---|")
    for name, r in (("A, no dashboard", a), ("B, dashboard + page", b)):
        t = r["timing"]
        print(
            f"| {name} | {r['published']} / {r['dropped']} | {r['sub_gaps']} ({r['sub_missing']} missing) | "
            f"{r['rate']:.0f} | {r['overruns']} | {t.wake_p50_us:.0f} / {t.wake_p99_us:.0f} / "
            f"{t.wake_p999_us:.0f} / {t.wake_max_us:.0f} |"
        )
    print(
        f"  B: the dashboard received {b['dash_received']} status, {b['dash_missing']} missing; the page drew "
        f"{b['fps']:.1f} frames/s; CPU: dashboard {100 * b['dash_cpu']:.1f} %, browser {100 * b['browser_cpu']:.1f} % "
        f"of one core"
    )
    p99a, p99b = a["timing"].wake_p99_us, b["timing"].wake_p99_us
    print(f"  wake-up p99 with / without the dashboard: {p99b:.0f} / {p99a:.0f} us ({p99b / max(p99a, 1e-9):.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
