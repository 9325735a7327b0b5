"""The verbs of the tools around the engine: doctor, dashboard, convert, live (docs/dashboard.md)."""

from __future__ import annotations

import json
import time
from dataclasses import asdict

from densort.errors import RunError
from densort.link.doctor import FAIL, report, run
from densort.link.export import convert
from densort.link.live import FoxgloveBridge
from densort.viz.dashboard import Dashboard


def add_doctor(sub) -> None:
    d = sub.add_parser(
        "doctor",
        help="check this machine for running densort across processes: LCM route, "
        "real-time priority, key file, LCM version; say what to fix",
    )
    doctor_arguments(d)
    d.set_defaults(func=run_doctor)


def doctor_arguments(p) -> None:
    p.add_argument("--url", default=None, help="LCM URL to check (default: $LCM_DEFAULT_URL, else the engine's)")
    p.add_argument("--key", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    p.add_argument("--json", action="store_true", help="one JSON object per check, for scripts")


def run_doctor(args) -> int:
    """Exit 0 when no check fails (warnings allowed), 1 otherwise."""
    checks = run(args.url, args.key)
    if args.json:
        print(json.dumps([asdict(c) for c in checks], indent=1))
    else:
        print(report(checks))
    return 1 if any(c.status == FAIL for c in checks) else 0


def add_dashboard(sub) -> None:
    d = sub.add_parser("dashboard", help="a live view of the arm in the browser (docs/dashboard.md)")
    d.add_argument("--url", default=None, help="LCM URL (default: $LCM_DEFAULT_URL or udpm)")
    d.add_argument("--key", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    d.add_argument("--insecure", action="store_true", help="watch an engine run with --insecure")
    d.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this host only)")
    d.add_argument("--port", type=int, default=8765, help="TCP port (0: any free port)")
    d.add_argument("--rate", type=float, default=30.0, help="frames per second sent to the page (1..120)")
    d.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the engine's replies")
    d.set_defaults(func=_run_dashboard)


def _run_dashboard(args) -> int:
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        raise RunError("densort dashboard needs aiohttp: pip install 'densort[view]'") from None
    Dashboard(
        args.url,
        key=args.key,
        insecure=args.insecure,
        host=args.host,
        port=args.port,
        rate=args.rate,
        timeout=args.timeout,
    ).run()
    return 0


def add_convert(sub) -> None:
    c = sub.add_parser("convert", help="an lcm-logger file to MCAP (Foxglove and other viewers; docs/dashboard.md)")
    c.add_argument("log", help="lcm-logger file")
    c.add_argument("out", help="the .mcap file to write")
    c.add_argument("--tf-every", type=int, default=10, help="/tf for every N-th status (default 10: 100 Hz)")
    c.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    c.set_defaults(func=_run_convert)


def _run_convert(args) -> int:
    try:
        import mcap  # noqa: F401
    except ImportError:
        raise RunError("densort convert needs the mcap library: pip install 'densort[view]'") from None
    counts = convert(args.log, args.out, args.tf_every, args.compression)
    print(f"wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in counts.items()))
    return 0


def add_live(sub) -> None:
    lv = sub.add_parser("live", help="stream the engine live to a viewer (--foxglove: a Foxglove WebSocket server)")
    lv.add_argument(
        "--foxglove",
        action="store_true",
        required=True,
        help="serve the Foxglove WebSocket protocol (open ws://HOST:PORT in Foxglove)",
    )
    lv.add_argument("--url", default=None, help="LCM URL (default: $LCM_DEFAULT_URL or udpm)")
    lv.add_argument("--key", default=None, help="key file (default: $DENSORT_KEY_FILE or ~/.config/densort/key)")
    lv.add_argument("--insecure", action="store_true", help="watch an engine run with --insecure")
    lv.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this host only)")
    lv.add_argument("--port", type=int, default=8766, help="TCP port (0: any free port)")
    lv.add_argument("--tf-every", type=int, default=10, help="/tf for every N-th status (default 10: 100 Hz)")
    lv.set_defaults(func=_run_live)


def _run_live(args) -> int:
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise RunError("densort live --foxglove needs foxglove-sdk: pip install 'densort[view]'") from None
    b = FoxgloveBridge(
        args.url, key=args.key, insecure=args.insecure, host=args.host, port=args.port, tf_every=args.tf_every
    )
    print(
        f"densort live: Foxglove WebSocket on ws://{args.host}:{b.port} (view-only); engine {b.client.url}; "
        f"Ctrl-C stops",
        flush=True,
    )
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        b.close()
    return 0
