"""``densort dashboard``: watch the arm live in a browser (docs/dashboard.md).

A local web server (aiohttp) that bridges the engine's LCM stream to a page
over a WebSocket. The engine publishes status every cycle (1 kHz); a browser
draws 30-60 frames per second, so the server aggregates every status of a
frame into one message: the cycle range it covers, how many statuses it
holds and how many cycles are missing, min / max / last of each joint
signal, every supervisor state change and refusal, the drive link's counters
(cumulative, so nothing between frames is lost) and the newest loop timing.
A slow page gets merged frames (same rules), never dropped ones.

Authority (docs/engine.md): the server is one ``densort.Client`` of the
engine. HOLD and ESTOP from the page are sent on the stop channel (no lease
needed, re-sent until confirmed); RESUME needs the command lease, which the
server takes for that one request and gives back at once (refused, and the
page says so, while another client holds it). Moving the arm stays with the
clients.

Who may act: the page acts only with the dashboard token, an HMAC-SHA-256 of
a fixed label under the engine's key (as Jupyter's token, but derived, so it
is the same for every run with the same key and no one without the key can
compute it). ``densort dashboard`` prints the URL that carries it. A page
opened without it, or with a wrong one, is view-only: it shows what any
process on the LCM group can read anyway (status is signed, not secret), and
its buttons are refused by the server, not only greyed out. Bound to a
non-loopback address (``--host``), the server shows nothing without the
token. It answers only requests whose Host header names it (no DNS
rebinding) and WebSocket upgrades from its own origin (no cross-site
WebSocket hijacking).
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import ipaddress
import json
import math
import secrets
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from densort._version import __version__
from densort.errors import ConfigError
from densort.model.kinematics import load_chain
from densort.model.robots import vp6242

TOKEN_LABEL = b"densort dashboard token v1"
WEB_DIR = Path(__file__).resolve().parent / "web"
STATIC_FILES = {"index.html": "text/html", "dashboard.js": "application/javascript", "dashboard.css": "text/css"}
SERIES = (
    ("q", "q", True),
    ("q_ref", "q_ref", True),
    ("e", "e", True),
    ("tau", "tau_cmd", False),
    ("tau_meas", "tau_meas", False),
)  # (name on the page, status field, radians -> degrees)
COMMANDS = ("hold", "resume", "estop")
MAX_PAGES = 32  # pages served at once (each costs a frame's JSON 30 times a second)


def page_token(key: Optional[bytes]) -> str:
    """The dashboard token: HMAC-SHA-256(key, TOKEN_LABEL), 32 hex digits (128 bits).
    Without a key (an --insecure engine) a random token for this run."""
    if key is None:
        return secrets.token_hex(16)
    return hmac.new(key, TOKEN_LABEL, hashlib.sha256).hexdigest()[:32]


def _names():
    from densort.control.reasons import CONTROLLER_NAMES, DRIVES, STATES, reason

    return STATES, CONTROLLER_NAMES, DRIVES, reason


# ------------------------------------------------------------------ aggregation
class Aggregator:
    """Collects every status (from the client's receive thread) and turns the
    ones received since the last call into one frame (:meth:`take`)."""

    def __init__(self, history: int = 200):
        self._lock = threading.Lock()
        self._pending: List = []
        self._timing = None
        self._timing_new = False
        self.last_cycle: Optional[int] = None
        self.last_utime: Optional[int] = None
        self.last_state = None
        self.last_fault = 0
        self.last_refusals = None
        self.received = 0
        self.missing = 0
        self.frames = 0
        self.events: deque = deque(maxlen=history)
        self.last_receive = 0.0
        self._notes: List[dict] = []

    def note(self, text: str) -> None:
        """An event of the dashboard's own (shown with the next frame)."""
        with self._lock:
            self._notes.append({"cycle": self.last_cycle or 0, "kind": "note", "text": text})

    def restart(self) -> None:
        """Forget the followed engine instance's counters (a new instance starts from cycle 0)."""
        with self._lock:
            self._pending = []
            self.last_cycle = self.last_utime = self.last_refusals = self.last_state = None
            self.last_fault = 0
            self.last_receive = time.monotonic()

    # called from the LCM receive thread: as little work as possible
    def add(self, kind: str, msg) -> None:
        with self._lock:
            if kind == "status":
                self._pending.append(msg)
                self.last_receive = time.monotonic()
            elif kind == "timing":
                self._timing, self._timing_new = msg, True

    def take(self) -> Optional[dict]:
        """The frame of every status received since the last call (None if none)."""
        with self._lock:
            batch, self._pending = self._pending, []
            timing, new_timing = self._timing, self._timing_new
            self._timing_new = False
            notes, self._notes = self._notes, []
        if not batch and not new_timing and not notes:
            return None
        STATES, CONTROLLERS, DRIVES, reason = _names()
        frame: dict = {"type": "frame"}
        if new_timing:
            frame["timing"] = {
                f: getattr(timing, f)
                for f in (
                    "cycles",
                    "overruns",
                    "status_dropped",
                    "wake_p50_us",
                    "wake_p99_us",
                    "wake_p999_us",
                    "wake_max_us",
                    "compute_p50_us",
                    "compute_p99_us",
                    "compute_max_us",
                    "realtime",
                    "virtual_clock",
                )
            }
        if notes:
            self.events.extend(notes)
            frame["notes"] = notes
        if not batch:
            return frame
        batch.sort(key=lambda m: m.cycle)
        events, states, kept = [], [], []
        gaps = 0
        fresh = 0
        refused: Dict[int, int] = {}
        for m in batch:
            if self.last_cycle is not None:
                if m.cycle > self.last_cycle + 1:
                    gaps += m.cycle - self.last_cycle - 1
                elif m.cycle <= self.last_cycle:  # a duplicate datagram: counted once
                    continue
            self.last_cycle = m.cycle
            kept.append(m)
            fresh += bool(m.drive_fresh)
            if m.state != self.last_state or (m.fault_code != self.last_fault and m.fault_code):
                text = STATES.get(m.state, str(m.state))
                if self.last_state is not None:
                    text = f"{STATES.get(self.last_state, self.last_state)} -> {text}"
                if m.fault_code:
                    text += f": {reason(m.fault_code)} ({m.fault_code})"
                events.append({"cycle": m.cycle, "kind": "state", "state": int(m.state), "text": text})
                states.append([int(m.cycle), int(m.state), int(m.fault_code)])
                self.last_state, self.last_fault = m.state, m.fault_code
            if self.last_refusals is not None and m.refusals > self.last_refusals:
                refused[m.last_refusal] = refused.get(m.last_refusal, 0) + int(m.refusals - self.last_refusals)
            self.last_refusals = m.refusals
        if not kept:
            return frame if len(frame) > 1 else None
        batch = kept
        last = batch[-1]
        for code, n in refused.items():
            events.append(
                {
                    "cycle": int(last.cycle),
                    "kind": "refusal",
                    "text": f"refused {n} message{'s' if n > 1 else ''}: {reason(code)} ({code})",
                }
            )
        n = len(batch)
        self.received += n
        self.missing += gaps
        self.frames += 1
        series = {}
        for name, fld, deg in SERIES:
            a = np.array([getattr(m, fld) for m in batch], float)
            if deg:
                a = np.degrees(a)
            series[name] = {"min": a.min(0).tolist(), "max": a.max(0).tolist(), "last": a[-1].tolist()}
        ut = np.array([m.utime for m in batch], np.int64)
        periods = (
            np.diff(np.concatenate([[self.last_utime], ut]))
            if self.last_utime is not None and gaps == 0
            else np.diff(ut)
        )
        self.last_utime = int(ut[-1])
        frame.update(
            {
                "cycles": [int(batch[0].cycle), int(last.cycle)],
                "n": n,
                "gaps": gaps,
                "t": last.utime * 1e-6,
                "period_ms": [float(periods.min()) * 1e-3, float(periods.max()) * 1e-3] if len(periods) else None,
                "series": series,
                "state": int(last.state),
                "state_name": STATES.get(last.state, str(last.state)),
                "states": states,
                "fault_code": int(last.fault_code),
                "fault": reason(last.fault_code) if last.fault_code else "",
                "last_refusal": int(last.last_refusal),
                "refusal": reason(last.last_refusal) if last.last_refusal else "",
                "refusals": int(last.refusals),
                "accepted": int(last.accepted),
                "controller": CONTROLLERS.get(last.controller, str(last.controller)),
                "moving": bool(last.moving),
                "saturated": sum(bool(m.saturated) for m in batch),
                # 64-bit ids as decimal strings: a JavaScript number holds 53 bits ("" for no holder)
                "blending": bool(last.blending),
                "lease_holder": str(last.lease_holder) if last.lease_holder else "",
                "lease_left_ms": float(last.lease_left_ms),
                "authenticated": bool(last.authenticated),
                "instance": str(last.instance),
                "move_duration": float(last.move_duration),
                "drive": {
                    "kind": DRIVES.get(last.drive, str(last.drive)),
                    "fresh": fresh,
                    "n": n,
                    "misses_max": max(int(m.drive_misses) for m in batch),
                    "missed": int(last.drive_missed),
                    "lost": int(last.drive_lost),
                    "received": int(last.drive_received),
                    "rejected": int(last.drive_rejected),
                    "resends": int(last.drive_resends),
                    "error": int(last.drive_error) & 0xFFFFFFFF,
                    "rtt_last": float(last.drive_rtt_us),
                    "rtt_max": max(float(m.drive_rtt_us) for m in batch),
                    "slave_misses": int(last.drive_slave_misses),
                    "foreign": int(last.drive_foreign),
                },
                "events": events,
                "totals": {"received": self.received, "missing": self.missing, "frames": self.frames},
            }
        )
        self.events.extend(events)
        return frame


def merge(a: Optional[dict], b: dict) -> dict:
    """Two consecutive frames as one (for a page that could not take the first in
    time): cycle range and counts added, min of mins, max of maxes, the newest
    of everything else, every event kept."""
    if a is None:
        return b
    notes = a.get("notes", []) + b.get("notes", [])
    out = _merge(a, b)
    if notes:
        out["notes"] = notes
    return out


def _merge(a: dict, b: dict) -> dict:
    if "cycles" not in a:
        out = dict(b)
        if "timing" in a and "timing" not in b:
            out["timing"] = a["timing"]
        return out
    if "cycles" not in b:
        out = dict(a)
        out["timing"] = b.get("timing", a.get("timing"))
        return out
    out = dict(b)
    out["cycles"] = [a["cycles"][0], b["cycles"][1]]
    out["n"] = a["n"] + b["n"]
    out["gaps"] = a["gaps"] + b["gaps"]
    out["saturated"] = a["saturated"] + b["saturated"]
    if a.get("period_ms") and b.get("period_ms"):
        out["period_ms"] = [min(a["period_ms"][0], b["period_ms"][0]), max(a["period_ms"][1], b["period_ms"][1])]
    out["series"] = {
        k: {
            "min": np.minimum(a["series"][k]["min"], v["min"]).tolist(),
            "max": np.maximum(a["series"][k]["max"], v["max"]).tolist(),
            "last": v["last"],
        }
        for k, v in b["series"].items()
    }
    out["states"] = a["states"] + b["states"]
    out["events"] = a["events"] + b["events"]
    d = dict(b["drive"])
    d["fresh"] = a["drive"]["fresh"] + d["fresh"]
    d["n"] = a["drive"]["n"] + d["n"]
    d["misses_max"] = max(a["drive"]["misses_max"], d["misses_max"])
    d["rtt_max"] = max(a["drive"]["rtt_max"], d["rtt_max"])
    out["drive"] = d
    if "timing" not in b and "timing" in a:
        out["timing"] = a["timing"]
    return out


# ------------------------------------------------------------------ the server
def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Dashboard:
    """The server: one engine client, one aggregator, the pages connected."""

    def __init__(
        self,
        url=None,
        key=None,
        insecure: bool = False,
        host: str = "127.0.0.1",
        port: int = 8765,
        rate: float = 30.0,
        robot=None,
        timeout: float = 5.0,
    ):
        import os

        from densort.link import auth
        from densort.link.client import DEFAULT_URL

        if not (1.0 <= rate <= 120.0):
            raise ConfigError(f"--rate {rate}: frames per second must be within 1..120")
        self.url = url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL)
        self.key = auth.resolve_key(key, insecure)
        self.insecure = insecure
        self.token = page_token(self.key)
        self.host, self.port, self.rate, self.timeout = host, port, rate, timeout
        self.loopback = _is_loopback(host)
        self.agg = Aggregator()
        self.client = None
        self.pages: Dict[object, dict] = {}
        self._resume_lock = threading.Lock()
        self._robot = robot
        self._model = None
        self.actions: List[dict] = []

    # the engine side
    def _connect(self):
        from densort.link.client import Client

        c = Client(self.url, key=self.key, insecure=self.insecure, timeout=self.timeout)
        c.add_listener(self.agg.add)
        return c

    def hello(self, can_act: bool) -> dict:
        if self._model is None:
            m = self._robot or vp6242()  # a RobotModel
            self._model = {
                "chain": load_chain().as_json(),
                "limits": {
                    "tau_max": np.asarray(m.tau_max).tolist(),
                    "q_min_deg": np.degrees(m.q_min).tolist(),
                    "q_max_deg": np.degrees(m.q_max).tolist(),
                },
            }
        return {
            "type": "hello",
            "can_act": can_act,
            "rate": self.rate,
            "url": self.url,
            "view_only_reason": ""
            if can_act
            else "view-only: opened without the dashboard token (the URL `densort dashboard` prints carries it)",
            **self._model,
            "events": list(self.agg.events),
            "version": __version__,
            "insecure": self.insecure,
        }

    def act(self, name: str, peer: str) -> dict:
        """HOLD / ESTOP (stop channel, no lease) or RESUME (lease taken and given back)."""
        from densort.link.client import EngineTimeout, Refused

        c = self.client
        t0 = time.monotonic()
        try:
            if name == "resume":
                with self._resume_lock:
                    try:
                        r = c.resume()
                    finally:
                        if c.holds_lease:
                            try:
                                c.release()
                            except (Refused, EngineTimeout):
                                pass
            else:
                r = c.hold() if name == "hold" else c.estop()
            cycle = getattr(r, "cycle", None)
            out = {"ok": True, "text": f"{name.upper()} applied" + (f" at cycle {cycle}" if cycle is not None else "")}
        except (Refused, EngineTimeout, ValueError) as e:
            out = {"ok": False, "text": f"{name.upper()}: {e}"}
        out["ms"] = round((time.monotonic() - t0) * 1e3, 1)
        self.actions.append({"name": name, "peer": peer, **out})
        print(f"densort dashboard: {name.upper()} from {peer}: {out['text']}", file=sys.stderr, flush=True)
        return out

    # the web side
    def _allowed_hosts(self):
        names = {self.host, "127.0.0.1", "localhost", "[::1]"} if self.loopback else {self.host}
        if ":" in self.host and not self.host.startswith("["):
            names.add(f"[{self.host}]")
        return {f"{n}:{self.port}" for n in names}

    def app(self):
        from aiohttp import web

        @web.middleware
        async def guard(request, handler):
            if request.host not in self._allowed_hosts():  # DNS rebinding: a foreign name for our address
                return web.Response(status=403, text="densort dashboard: unexpected Host header\n")
            resp = await handler(request)
            resp.headers["Cache-Control"] = "no-store"
            resp.headers["Referrer-Policy"] = "no-referrer"  # the token is in the URL
            resp.headers["X-Frame-Options"] = "DENY"  # no clickjacking of the buttons
            resp.headers["X-Content-Type-Options"] = "nosniff"
            resp.headers["Content-Security-Policy"] = (
                "default-src 'self'; connect-src 'self'; img-src 'self' data:; "
                "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
            )
            return resp

        async def static(request):
            name = request.match_info.get("name", "index.html")
            if name not in STATIC_FILES:
                raise web.HTTPNotFound()
            return web.Response(body=(WEB_DIR / name).read_bytes(), content_type=STATIC_FILES[name])

        app = web.Application(middlewares=[guard])
        app.router.add_get("/", static)
        app.router.add_get("/static/{name}", static)
        app.router.add_get("/ws", self._ws)

        async def health(request):
            return web.json_response(
                {
                    "received": self.agg.received,
                    "missing": self.agg.missing,
                    "frames": self.agg.frames,
                    "pages": len(self.pages),
                }
            )

        app.router.add_get("/health", health)
        app.on_startup.append(self._start)
        app.on_cleanup.append(self._stop)
        return app

    def _token_ok(self, request) -> bool:
        given = request.query.get("token", "")
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def _ws(self, request):
        from aiohttp import WSMsgType, web

        origin = request.headers.get("Origin")
        if origin is not None and origin not in {f"http://{h}" for h in self._allowed_hosts()}:
            return web.Response(status=403, text="densort dashboard: cross-origin WebSocket refused\n")
        can_act = self._token_ok(request)
        if not can_act and not self.loopback:
            return web.Response(status=403, text="densort dashboard: the token is required on this address\n")
        if len(self.pages) >= MAX_PAGES:
            return web.Response(status=503, text=f"densort dashboard: {MAX_PAGES} pages open already\n")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        page = {"pending": None, "wake": asyncio.Event(), "can_act": can_act}
        self.pages[ws] = page
        peer = request.remote or "?"
        sender = asyncio.ensure_future(self._send_loop(ws, page))
        refused = 0
        try:
            await ws.send_str(json.dumps(_finite(self.hello(can_act)), allow_nan=False))
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    req = json.loads(msg.data)
                    name, rid = req["command"], req.get("id")
                except (ValueError, KeyError, TypeError):
                    await ws.send_str(json.dumps({"type": "reply", "ok": False, "text": "malformed request"}))
                    continue
                if name not in COMMANDS:
                    out = {"ok": False, "text": f"unknown command {str(name)[:20]!r}: {', '.join(COMMANDS)}"}
                elif not can_act:
                    out = {
                        "ok": False,
                        "text": f"{str(name).upper()} refused: this page is view-only "
                        f"(opened without the dashboard token)",
                    }
                    refused += 1
                    if refused <= 10:  # said, but a page cannot flood the terminal
                        print(
                            f"densort dashboard: {name.upper()} from {peer} refused: view-only page",
                            file=sys.stderr,
                            flush=True,
                        )
                else:
                    out = await asyncio.get_running_loop().run_in_executor(None, self.act, name, peer)
                await ws.send_str(json.dumps({"type": "reply", "id": rid, "command": name, **out}))
        finally:
            sender.cancel()
            self.pages.pop(ws, None)
        return ws

    async def _send_loop(self, ws, page):
        try:
            while not ws.closed:
                await page["wake"].wait()
                page["wake"].clear()
                frame, page["pending"] = page["pending"], None
                if frame is not None:
                    await ws.send_str(json.dumps(_finite(frame), allow_nan=False))
        except asyncio.CancelledError:
            pass
        except Exception:  # a page gone mid-send: close it, the others go on
            await ws.close()

    async def _broadcast(self):
        period = 1.0 / self.rate
        nxt = time.monotonic()
        while True:
            nxt += period
            await asyncio.sleep(max(0.0, nxt - time.monotonic()))
            if nxt < time.monotonic() - 1.0:
                nxt = time.monotonic()
            frame = self.agg.take()
            c = self.client
            if frame is not None:
                frame["totals"] = {
                    "received": self.agg.received,
                    "missing": self.agg.missing,
                    "frames": self.agg.frames,
                    "bad": c.bad_messages,
                    "other_instances": len(c.other_instances),
                }
                for page in list(self.pages.values()):
                    page["pending"] = merge(page["pending"], frame)
                    page["wake"].set()
            # the engine restarted (a new instance): follow the new one
            if c.other_instances and time.monotonic() - self.agg.last_receive > 1.0:
                old = c.instance
                self.agg.restart()
                self.client = self._connect()
                await asyncio.get_running_loop().run_in_executor(None, c.close)
                self.agg.note(f"engine instance {old} went silent: following the next instance")

    async def _start(self, app):
        self.client = self._connect()
        self._task = asyncio.ensure_future(self._broadcast())

    async def _stop(self, app):
        self._task.cancel()
        for ws in list(self.pages):
            await ws.close()
        self.client.close()

    def urls(self, port: int):
        host = f"[{self.host}]" if ":" in self.host else self.host
        base = f"http://{host}:{port}/"
        return base + "?token=" + self.token, base

    def run(self, print_urls: bool = True):
        from aiohttp import web

        async def main():
            runner = web.AppRunner(self.app(), access_log=None)
            await runner.setup()
            site = web.TCPSite(runner, self.host, self.port)
            await site.start()
            port = runner.addresses[0][1]
            self.port = port
            act, view = self.urls(port)
            if print_urls:
                if not self.loopback:
                    print(
                        f"densort dashboard: WARNING: serving on {self.host}, not on loopback: anyone who can "
                        f"reach it and has the token can ESTOP, HOLD and RESUME the arm",
                        file=sys.stderr,
                    )
                print(f"densort dashboard: {act}", flush=True)
                print(
                    f"densort dashboard: view-only (no token): {view}"
                    if self.loopback
                    else "densort dashboard: the token is required on this address",
                    flush=True,
                )
                print(f"densort dashboard: engine {self.url}, {self.rate:g} frames/s; Ctrl-C stops", flush=True)
            try:
                await asyncio.Event().wait()
            finally:
                await runner.cleanup()

        try:
            asyncio.run(main())
        except KeyboardInterrupt:
            pass


def _finite(o):
    """JSON has no NaN or inf: they go to the page as null (a non-finite status faults the engine, 22)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o
