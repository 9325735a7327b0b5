"""The end-to-end demo (tools/demo): the dissertation's +45° experiment through
the real processes. Must run inside a private network namespace
(tools/netns-run): starts lcm-logger and densort-engine (thesis scenario, wall
clock), drives the arm over LCM with CT + PID and then CT + PID + VS, stops
both, reads the log and writes figures and a metrics table.

    tools/netns-run .venv/bin/python -m densort.cli.demo --out out/demo
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from densort.model.data import data_path

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
START = np.radians([0, 0, 90, 0, 0, 0])
MOVED = np.radians([45, 45, 135, 45, 45, 45])


def _bin(name: str) -> str:
    p = Path(sys.executable).parent / name
    if p.exists():
        return str(p)
    w = shutil.which(name)
    if not w:
        raise SystemExit(f"demo: {name} not found (run tools/setup)")
    return w


def _segment_metrics(st: dict, mask: np.ndarray) -> list:
    e = np.degrees(st["e"][mask])
    tau = st["tau_cmd"][mask]
    return [
        {
            "joint": j + 1,
            "peak": float(np.abs(e[:, j]).max()),
            "rms": float(np.sqrt(np.mean(e[:, j] ** 2))),
            "tau": float(np.abs(tau[:, j]).max()),
        }
        for j in range(e.shape[1])
    ]


def _report(log_path: Path, out: Path, windows: dict) -> None:
    """metrics.md and each controller's figures, from the demo's log."""
    from densort.link.logs import read_log
    from densort.viz.plots import plot_status

    log = read_log(log_path)
    st = log["DENSORT_STATUS"]
    md = [
        "# densort demo: the +45° experiment through densort-engine over LCM",
        "",
        f"Log: `{log_path}` ({len(st['cycle'])} status messages, "
        f"{int((np.diff(st['cycle']) != 1).sum())} gaps in the cycle counter).",
        "",
    ]
    if "DENSORT_TIMING" in log:
        t = log["DENSORT_TIMING"]
        md += [
            f"RT loop: wake-up latency p50 {t['wake_p50_us'][-1]:.0f} us, p99 {t['wake_p99_us'][-1]:.0f} us, "
            f"max {t['wake_max_us'][-1]:.0f} us; compute p50 {t['compute_p50_us'][-1]:.0f} us; "
            f"overruns {int(t['overruns'][-1])} of {int(t['cycles'][-1])} cycles "
            f"(standard kernel, shared VM; SCHED_FIFO {'on' if t['realtime'][-1] else 'not permitted'}).",
            "",
        ]
    md += ["Each controller's record starts with the arm at rest (|e| < 0.5°) at the start pose.", ""]
    for cid, key, name in ((2, "ctpid", "CT + PID (3.5)"), (3, "ctpid_vs", "CT + PID + VS, certified (docs/lmi.md)")):
        if key not in windows:
            continue
        lo, hi = windows[key]
        mask = (st["cycle"] >= lo) & (st["cycle"] <= hi) & (st["controller"] == cid)
        if not mask.any():
            continue
        seg = {k: v[mask] for k, v in st.items() if isinstance(v, np.ndarray) and len(v) == len(mask)}
        plot_status(seg, out / f"controller_{cid}", title=f"densort-engine, {name}")
        md += [
            f"## {name}",
            "",
            "| joint | peak abs(e) [deg] | RMS e [deg] | peak abs(tau) [N m] |",
            "|---|---|---|---|",
        ]
        md += [
            f"| {r['joint']} | {r['peak']:.3f} | {r['rms']:.3f} | {r['tau']:.2f} |" for r in _segment_metrics(st, mask)
        ]
        md += ["", f"![tracking](controller_{cid}/tracking.png)", ""]
    (out / "metrics.md").write_text("\n".join(md))
    print("\n".join(md))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="densort.cli.demo")
    ap.add_argument("--out", default="out/demo")
    ap.add_argument("--move", type=float, default=2.0, help="move duration [s]")
    ap.add_argument("--hold", type=float, default=6.0, help="hold after each move [s]")
    args = ap.parse_args(argv)
    if os.environ.get("DENSORT_IN_NETNS") != "1":
        raise SystemExit("demo: run me inside tools/netns-run (LCM multicast stays on a private loopback)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "demo.lcmlog"
    if log_path.exists():
        log_path.unlink()
    from densort.link import auth

    auth.ensure_key()  # the engine and this client share the default key (docs/engine.md)
    from densort.link.lcm_tools import start_logger, stop_logger

    logger = start_logger(URL, log_path)  # returns once it has logged a marker: it is subscribed
    engine = subprocess.Popen(
        [
            _bin("densort-engine"),
            "--config",
            str(data_path("engine/thesis.yaml")),
            "--lcm-url",
            URL,
            "--realtime",
        ]
    )
    from densort.link.client import Client, describe

    windows = {}
    try:
        with Client(URL, timeout=10.0) as c:
            s = c.status()
            print(f"demo: engine up — {describe(s).splitlines()[0]}")
            # the certified VS law first, from rest; then CT + PID. (Either order works: a switch carries the
            # integral's action over, not eps, docs/engine.md "Switching laws and gains".)
            c.select_controller("ctpid_vs")
            for name in ("ctpid_vs", "ctpid"):
                if name == "ctpid_vs":
                    print(
                        "demo: the VS law is the certified one of the engine config (gains/certified.yaml: the "
                        "switching term inside M_hat, docs/lmi.md)"
                    )
                c.select_controller(name)
                # start each controller's record from rest: let the previous transient die out
                c.wait_for(lambda st: np.degrees(np.abs(st.e)).max() < 0.5, 30.0)
                first = c.status().cycle
                print(f"demo: {name}: +45° on every joint in {args.move} s, hold {args.hold} s, return")
                c.move(MOVED, args.move)
                time.sleep(args.hold)
                c.move(START, args.move)
                time.sleep(args.hold)
                windows[name] = (first, c.status().cycle)
                print(f"demo: {name} done — max |e| now {np.degrees(np.abs(c.status().e)).max():.3f}°")
    finally:
        engine.send_signal(signal.SIGINT)
        engine.wait(10)
        stop_logger(URL, logger, log_path)  # once it has logged everything the engine sent
    _report(log_path, out, windows)
    print(f"\ndemo: figures and table in {out.resolve()}/ (metrics.md, controller_2/, controller_3/)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
