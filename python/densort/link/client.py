"""LCM client of densort-engine (docs/engine.md): setpoints, gains, controller
and mode changes, stops, and the latest status. Needs the ``lcm`` extra.

    import densort
    with densort.Client() as c:                        # the key from ~/.config/densort/key
        c.move([45, 45, 135, 45, 45, 45], duration=2.0, degrees=True)   # waits until done
        c.select_controller("ctpid_vs")
        print(c.status().e)

Every message is authenticated (HMAC-SHA-256 under the engine's key) and
every status and reply is verified; a status that does not verify, or comes
from another engine instance, is counted and ignored. Commanding calls take the
engine's command lease on first use and keep it renewed from a background
thread (``release()`` gives it up; an observer that only reads status never
takes it). Each request gets its own reply: a refusal raises :class:`Refused`
with the engine's reason code; no answer in time raises
:class:`EngineTimeout`, which says how to start an engine.

Units: radians in and out, unless ``degrees=True`` where offered.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from typing import Any, Callable, Dict, List, Optional, Sequence, Set

import numpy as np

from densort import _core
from densort.control.reasons import CODES, COMMANDS, CONTROLLER_NAMES, CONTROLLERS, DRIVES, STATES, Refused, reason
from densort.errors import ConfigError, DensortError, WaitTimeout
from densort.link import auth

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
CHANNELS = {
    "setpoint": "DENSORT_SETPOINT",
    "gains": "DENSORT_GAINS",
    "command": "DENSORT_COMMAND",
    "stop": "DENSORT_STOP",
    "network": "DENSORT_NETWORK",
}
LEASE_COMMANDS = {"acquire": 6, "renew": 7, "release": 8}


class EngineTimeout(WaitTimeout):
    """No answer from the engine in time (the message says on which URL, and how to start one)."""


class LcmUnavailable(DensortError, OSError):
    """LCM cannot be opened on this machine: for udpm, no route for the multicast group
    (``densort doctor`` says what to fix; docs/tutorial.md, "Running across processes")."""


def _types():
    from densort.lcmtypes import command_t, gains_t, network_t, reply_t, setpoint_t, status_t, timing_t  # lcm-gen

    return dict(
        command=command_t,
        gains=gains_t,
        network=network_t,
        reply=reply_t,
        setpoint=setpoint_t,
        status=status_t,
        timing=timing_t,
    )


def _no_engine(url: str, what: str) -> str:
    return (
        f"{what}: no engine answered on {url}. Start one, e.g. "
        f"`densort-engine --config $(python -c 'import densort; print(densort.data_path(\"engine/thesis.yaml\"))')`, "
        f"in the same network namespace as this client (tools/netns-run) or on a host with a multicast route "
        f"(`densort doctor`, docs/engine.md)"
    )


def _lcm_unavailable(url: str, err: BaseException) -> LcmUnavailable:
    return LcmUnavailable(
        f"LCM URL {url}: cannot open it ({err}). For udpm:// this machine needs a route for the "
        f"multicast group: run `densort doctor`, which says what to fix (e.g. once, as root: "
        f"`ip route add 224.0.0.0/4 dev lo`), or run inside tools/netns-run"
    )


class Client:
    """One client session of densort-engine (a random client id, its own seq).

    url: LCM URL (default ``$LCM_DEFAULT_URL`` or the engine's default udpm).
    key: the key (32 bytes) or its file; default: densort.auth.default_key_path().
    insecure: talk to an engine run with ``--insecure`` (no MAC on either side).
    instance: follow this engine instance; default: the first whose status verifies.
    timeout: seconds to wait for status and replies.
    renew_period: seconds between lease renewals while nothing else is sent
    (the engine's lease runs out after ``lease_timeout_ms``, 500 ms by default).

    Raises :class:`densort.auth.KeyFileError` (the key file is missing, too open
    or malformed; the message names the fix) and :class:`LcmUnavailable` (the URL
    cannot be opened on this machine). Opening does not wait for an engine: the
    first call that needs one does, and raises :class:`EngineTimeout`.

    Status messages are ``densort.lcmtypes.status_t`` (fields and units in
    lcm_types/densort/status_t.lcm: ``q``, ``qd``, ``q_ref``, ``e`` [rad, rad/s],
    ``tau_cmd`` [N m], ``state``, ``controller``, ``cycle``, ...);
    :func:`describe` prints one.
    """

    REPLIES_KEPT = 4096

    def __init__(
        self,
        url: Optional[str] = None,
        key=None,
        insecure: bool = False,
        timeout: float = 5.0,
        instance: Optional[int] = None,
        renew_period: float = 0.1,
    ):
        import lcm

        self.url = url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL)
        self.timeout = timeout
        self.insecure = insecure
        self._key = auth.resolve_key(key, insecure)
        self.client_id = auth.random_id()
        self.instance = instance
        try:
            self._lc = lcm.LCM(self.url)
        except (OSError, RuntimeError) as e:  # the binding raises RuntimeError("LCM initialization failed")
            raise _lcm_unavailable(self.url, e) from None
        self._t = _types()
        self._status = None
        self._timing = None
        self._n_status = 0
        self.bad_messages = 0  # undecodable or unverifiable messages received (ignored)
        self.other_instances: Dict[int, int] = {}  # other engine instances seen: instance -> status count
        # the newest replies by seq, at most REPLIES_KEPT (a client that sends without waiting must not
        # grow it without bound: 1.4 M kept replies made the garbage collector stall this process for
        # over 0.5 s, and the lease ran out)
        self._replies: OrderedDict[int, Any] = OrderedDict()  # reply_t by seq
        self._unverified: Set[int] = set()  # seqs whose (refusal) reply did not verify
        self._cond = threading.Condition()
        self._seq = time.time_ns() // 1000  # strictly increasing, also across restarts
        self._send_lock = threading.Lock()
        self._holding = False
        self._renew_period = renew_period
        self._last_sent = 0.0
        self._listeners: List[Callable] = []  # add_listener(): fn(kind, msg) for every verified message
        self.listener_errors = 0
        self._handlers = {
            "DENSORT_STATUS": self._on_status,
            "DENSORT_REPLY": self._on_reply,
            "DENSORT_TIMING": self._on_timing,
        }
        # udpm: a strict receiver of our own (densort.udpm: LCM 1.5.3's UDP receive path can be crashed by a
        # crafted datagram); the lcm instance then only publishes. Other providers (memq://, ...): lcm's.
        from densort.link.udpm import Receiver, parse_url

        try:
            self._rx = Receiver(self.url, self._handlers) if parse_url(self.url) else None
        except OSError as e:  # ENODEV on joining the group: no route for it
            raise _lcm_unavailable(self.url, e) from None
        self._subs = []
        if self._rx is None:
            self._subs = [self._lc.subscribe(ch, h) for ch, h in self._handlers.items()]
            for sub in self._subs:  # LCM keeps 30 per subscription by default: a burst of replies would drop some
                sub.set_queue_capacity(100_000)
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="densort-lcm", daemon=True)
        self._thread.start()
        self._renewer = threading.Thread(target=self._renew_loop, name="densort-lease", daemon=True)
        self._renewer.start()

    # ---------------------------------------------------------------- receive
    def _loop(self):
        while self._running:
            try:
                if self._rx is None:
                    self._lc.handle_timeout(50)
                    continue
                for channel, data in self._rx.receive(0.05):
                    self._handlers[channel](channel, data)
                if self._rx.bad:
                    with self._cond:
                        self.bad_messages += self._rx.bad
                    self._rx.bad = 0
            except Exception:  # a broken message never ends this thread
                with self._cond:
                    self.bad_messages += 1

    def _why_unverified(self) -> str:
        if self.bad_messages:
            return (
                f". {self.bad_messages} messages did not verify: the engine's key differs from this "
                f"client's, or the engine runs --insecure (then pass insecure=True)"
            )
        if self.other_instances:
            return f". Messages came from other engine instances {sorted(self.other_instances)} only"
        return ""

    def _verified(self, channel: str, data: bytes) -> bool:
        if self._key is None:
            return True
        return len(data) > auth.MAC_BYTES and auth.verify(
            self._key, channel, data[: -auth.MAC_BYTES], data[-auth.MAC_BYTES :]
        )

    def _decode(self, kind: str, channel: str, data: bytes):
        try:
            if not self._verified(channel, data):
                raise ConfigError("MAC")
            msg = self._t[kind].decode(data)
        except Exception:
            with self._cond:
                self.bad_messages += 1
            return None
        if self.instance is None:
            self.instance = msg.instance
        if msg.instance != self.instance:
            with self._cond:
                self.other_instances[msg.instance] = self.other_instances.get(msg.instance, 0) + 1
            return None
        return msg

    def _on_status(self, channel, data):
        msg = self._decode("status", channel, data)
        if msg is None:
            return
        if not (1 <= msg.njoints <= 6):
            with self._cond:
                self.bad_messages += 1
            return
        with self._cond:
            self._status = msg
            self._n_status += 1
            self._cond.notify_all()
        self._tell("status", msg)

    def add_listener(self, fn: Callable) -> None:
        """Call ``fn(kind, msg)`` with every verified status_t ("status") and timing_t
        ("timing") of the followed instance, in order, from the receive thread (keep it
        short: it delays the next message). An exception in fn is counted in
        ``listener_errors``, not raised."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable) -> None:
        """Stop calling a function given to :meth:`add_listener` (no error if it is not there)."""
        try:
            self._listeners.remove(fn)
        except ValueError:
            pass

    def record(self, max_messages: int = 600_000) -> Recording:
        """Record every verified status this client receives while the ``with`` block runs:

            with arm.record() as rec:
                arm.move([45, 45, 135, 45, 45, 45], duration=2.0, degrees=True)
            st = rec.arrays()                  # {field: array}, as densort.logs.read_log gives
            densort.plots.plot_status(st, "out")

        At most `max_messages` (600 000: 10 min at 1 kHz); beyond them ``rec.dropped`` counts."""
        return Recording(self, max_messages)

    def _tell(self, kind: str, msg) -> None:
        for fn in self._listeners:
            try:
                fn(kind, msg)
            except Exception:
                self.listener_errors += 1

    def _on_reply(self, channel, data):
        try:
            msg = self._t["reply"].decode(data)
        except Exception:
            with self._cond:
                self.bad_messages += 1
            return
        if msg.client_id != self.client_id:
            return
        ok = self._verified(channel, data) and (self.instance is None or msg.instance == self.instance)
        with self._cond:
            if len(self._replies) >= self.REPLIES_KEPT:
                old, _ = self._replies.popitem(last=False)
                self._unverified.discard(old)
            if ok:
                self._replies[msg.seq] = msg
            elif msg.result == CODES["unauthenticated"]:
                self._replies.setdefault(msg.seq, msg)  # unverified (our key is not the engine's): a hint only
                self._unverified.add(msg.seq)
            else:
                self.bad_messages += 1
            self._cond.notify_all()

    def _on_timing(self, channel, data):
        msg = self._decode("timing", channel, data)
        if msg is not None:
            self._timing = msg
            self._tell("timing", msg)

    def close(self):
        """Give the lease back (if held) and stop the receive thread. Idempotent; ``with`` calls it."""
        if self._holding:  # give the lease back (no wait: the engine may be gone already)
            self._holding = False
            try:
                self._command_raw("release", LEASE_COMMANDS["release"], 0, False, 0.0)
            except Exception:
                pass
        self._running = False
        self._thread.join(timeout=1.0)
        if self._rx is not None:
            self._rx.close()
        for s in self._subs:
            try:
                self._lc.unsubscribe(s)
            except Exception:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---------------------------------------------------------------- status
    def status(self, timeout: Optional[float] = None):
        """The latest verified status_t of the followed instance; waits up to `timeout` s
        (default: the client's) for the first one. Raises EngineTimeout."""
        return self.wait_for(lambda s: True, timeout, what="status")

    def status_after(self, reply, timeout: Optional[float] = None):
        """The first status that shows the effect of a request: `reply` (a reply_t, as the
        commanding calls return) names the cycle that applied it. Raises EngineTimeout."""
        return self.wait_for(lambda s: s.cycle >= reply.cycle, timeout, what="the status after a reply")

    def timing(self):
        """The latest timing_t (2 Hz: wake-up latency and compute percentiles [us], overruns), or None."""
        return self._timing

    @property
    def received(self) -> int:
        """How many verified status messages of the followed instance arrived so far."""
        return self._n_status

    def wait_for(self, predicate: Callable, timeout: Optional[float] = None, what: str = "a matching status"):
        """The first status (the latest, then each new one) for which `predicate(status)` is true;
        waits up to `timeout` s (default: the client's). Raises EngineTimeout naming `what`."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        with self._cond:
            while True:
                if self._status is not None and predicate(self._status):
                    return self._status
                left = deadline - time.monotonic()
                if left <= 0:
                    if self._status is None:
                        raise EngineTimeout(_no_engine(self.url, what) + self._why_unverified())
                    raise EngineTimeout(f"{what}: not seen within the timeout (url {self.url})")
                self._cond.wait(left)

    # ---------------------------------------------------------------- send
    def _next_seq(self) -> int:
        self._seq = max(self._seq + 1, time.time_ns() // 1000)
        return self._seq

    def _send(self, kind: str, msg, channel: Optional[str] = None, timeout: Optional[float] = None) -> int:
        """Fill the authentication trailer, sign and publish; returns the seq."""
        st = self._status if self._status is not None else self.status(timeout)
        channel = channel or CHANNELS[kind]
        self._last_sent = time.monotonic()  # any message from the holder keeps the lease
        with self._send_lock:
            data = self._seal(channel, msg, st, self._next_seq())
            self._lc.publish(channel, data)
            return msg.seq

    def wait_reply(self, seq: int, what: str, timeout: Optional[float] = None):
        """The engine's reply to request `seq`; raises Refused or EngineTimeout."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        with self._cond:
            while seq not in self._replies:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise EngineTimeout(
                        _no_engine(self.url, what)
                        if self._status is None
                        else f"{what}: no reply from the engine within the timeout (url {self.url})"
                    )
                self._cond.wait(left)
            r = self._replies.pop(seq)
            unverified = seq in self._unverified
            self._unverified.discard(seq)
        if r.result != 0:
            raise Refused(what, r.result, not unverified)
        return r

    def _request(self, kind: str, msg, what: str, wait: bool, timeout, channel: Optional[str] = None):
        seq = self._send(kind, msg, channel, timeout)
        return self.wait_reply(seq, what, timeout) if wait else seq

    # ---------------------------------------------------------------- the lease
    def acquire(self, timeout: Optional[float] = None):
        """Take the command lease; commanding calls do it on first use. Returns the reply.
        Raises Refused (lease_busy: another client holds it), EngineTimeout."""
        r = self._command_raw("acquire", LEASE_COMMANDS["acquire"], 0, True, timeout)
        self._holding = True
        return r

    def release(self, timeout: Optional[float] = None):
        """Give the command lease up (the arm keeps holding its pose). Raises Refused, EngineTimeout."""
        self._holding = False
        return self._command_raw("release", LEASE_COMMANDS["release"], 0, True, timeout)

    @property
    def holds_lease(self) -> bool:
        """Whether this client holds (and renews) the command lease."""
        return self._holding

    def _renew_loop(self):
        while self._running:
            time.sleep(self._renew_period / 2)
            # only when nothing else was sent for a period: the holder's every message renews the lease
            if self._holding and time.monotonic() - self._last_sent >= self._renew_period:
                try:
                    self._command_raw("renew", LEASE_COMMANDS["renew"], 0, False, None)
                except Exception:
                    pass

    def _ensure_lease(self, timeout):
        if not self._holding:
            self.acquire(timeout)

    # ---------------------------------------------------------------- commands
    def _command_raw(self, name: str, command: int, controller: int, wait: bool, timeout, channel=None):
        m = self._t["command"]()
        m.command, m.controller = int(command), int(controller)
        return self._request("command", m, name, wait, timeout, channel)

    def move(
        self,
        q: Sequence[float],
        duration: float,
        degrees: bool = False,
        wait: bool = True,
        timeout: Optional[float] = None,
    ):
        """Start a quintic move to q (6 joint angles: radians, or degrees) over `duration` s
        (the engine lengthens a move too fast for the joint limits). With wait: returns the
        status once the move is done; else the request's seq. Raises Refused, EngineTimeout."""
        qa = np.asarray(q, float)
        if degrees:
            qa = np.radians(qa)
        if qa.shape != (6,):
            raise ConfigError(f"q: expected 6 joint angles, got shape {qa.shape}")
        self._ensure_lease(timeout)
        m = self._t["setpoint"]()
        m.q = [float(x) for x in qa]
        m.duration = float(duration)
        seq = self._send("setpoint", m)
        if not wait:
            return seq
        r = self.wait_reply(seq, "setpoint", timeout)
        limit = (timeout if timeout is not None else self.timeout) + max(r.duration, duration)
        return self.wait_for(lambda s: s.last_setpoint_seq == seq and not s.moving, limit, what="the end of the move")

    def command(self, name: str, controller: int = 0, wait: bool = True, timeout: Optional[float] = None):
        """A mode change by name: select_controller, hold, resume, estop, reset
        (densort.reasons.COMMANDS); `controller` is the law's id for select_controller.
        Returns the reply (or the seq without wait). Raises ValueError (unknown name),
        Refused, EngineTimeout."""
        if name not in COMMANDS:
            raise ConfigError(f"unknown command '{name}' ({', '.join(COMMANDS)})")
        if name not in ("hold", "estop"):
            self._ensure_lease(timeout)
        return self._command_raw(name, COMMANDS[name], controller, wait, timeout)

    def select_controller(self, name_or_id, wait: bool = True, timeout: Optional[float] = None):
        """Switch the control law, by name ("ct", "ctpid", "ctpid_vs", ...: every law of
        densort.reasons.CONTROLLERS) or id; bumpless (docs/engine.md). With wait: returns the
        first status that runs it. Raises ValueError (unknown law), Refused (e.g. a torque law
        on b-CAP, a network law without a network), EngineTimeout."""
        cid = CONTROLLERS.get(name_or_id, name_or_id) if isinstance(name_or_id, str) else int(name_or_id)
        if isinstance(cid, str):
            raise ConfigError(f"unknown controller '{name_or_id}' ({', '.join(CONTROLLERS)})")
        r = self.command("select_controller", cid, wait, timeout)
        if wait:
            return self.wait_for(lambda st: st.controller == cid, timeout, what="the controller switch")
        return r

    def hold(self, **kw):
        """Stop smoothly and refuse setpoints until resume (any client; no lease needed)."""
        return self.stop("hold", **kw)

    def resume(self, **kw):
        """Accept setpoints again after HOLD (or a lease expiry); the target is re-issued. Holder only."""
        return self.command("resume", **kw)

    def estop(self, **kw):
        """E-stop: motor power off, latched until reset (any client; no lease needed)."""
        return self.stop("estop", **kw)

    def reset(self, **kw):
        """Leave FAULT or ESTOP: motors on, hold the measured pose, integrals zeroed. Holder only.
        Raises Refused (not_allowed_now outside FAULT/ESTOP), EngineTimeout."""
        return self.command("reset", **kw)

    def stop(self, name: str = "estop", wait: bool = True, timeout: Optional[float] = None, resend: float = 0.05):
        """HOLD or ESTOP on the stop channel, re-sent every `resend` s until the engine's
        reply confirms it (a datagram may be lost; a stop must not be)."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        seqs = []
        while True:
            seqs.append(self._command_raw(name, COMMANDS[name], 0, False, None, channel=CHANNELS["stop"]))
            if not wait:
                return seqs[0]
            end = min(deadline, time.monotonic() + resend)
            with self._cond:
                while not any(s in self._replies for s in seqs) and time.monotonic() < end:
                    self._cond.wait(max(0.0, end - time.monotonic()))
                got = [s for s in seqs if s in self._replies]
            if got:
                return self.wait_reply(got[0], name, 0.0)
            st = self._status  # or the status shows it (a reply is one datagram; status comes every cycle)
            if st is not None and st.state == (5 if name == "estop" else 3):
                return st
            if time.monotonic() >= deadline:
                raise EngineTimeout(f"{name}: not confirmed by the engine within the timeout (url {self.url})")

    def set_gains(
        self,
        pid=None,
        vs=None,
        force: bool = False,
        file: Optional[str] = None,
        wait: bool = True,
        timeout: Optional[float] = None,
    ):
        """Send PID and VS gains (densort._core.PidGains / VsGains, or `file`: a gains file
        from ``densort lmi design``, docs/lmi.md). kp [1/s²], kv [1/s], ki [1/s³] per joint;
        the engine cross-fades them in. `force` skips the Routh check where the engine's config
        allows it. Returns the reply. Raises ValueError, Refused (bad_gains, ...), EngineTimeout."""
        if file is not None:
            pid, vs, force = _core.load_gains(str(file))
        if pid is None or vs is None:
            raise ConfigError("set_gains needs pid and vs, or file=")
        self._ensure_lease(timeout)
        m = self._t["gains"]()
        m.kp, m.kv, m.ki = (list(map(float, v)) for v in (pid.kp, pid.kv, pid.ki))
        F = np.asarray(vs.F)
        m.f_eps, m.f_e, m.f_ed = list(map(float, F[:, 0])), list(map(float, F[:, 1])), list(map(float, F[:, 2]))
        m.alpha, m.beta = list(map(float, vs.alpha)), list(map(float, vs.beta))
        m.boundary_layer = float(vs.boundary_layer)
        m.vs_injection = 0 if vs.injection == "model" else 1  # inside M_hat (certified) | torque (§7.2)
        m.force = bool(force)
        return self._request("gains", m, "gains", wait, timeout)

    def load_network(self, path: str, wait: bool = True, timeout: Optional[float] = None):
        """Ask the engine to load a new weight file for NN + VS (``densort nn train``'s .json;
        a path on the engine's machine, made absolute here); swapped in atomically once loaded
        and timed. Returns the reply. Raises ValueError (path too long), Refused (bad_network,
        network_too_slow, no_network_law: the engine's config names no network), EngineTimeout."""
        path = os.path.abspath(str(path))
        raw = path.encode()
        if len(raw) >= 1024:
            raise ConfigError("network path: at most 1023 bytes")
        self._ensure_lease(timeout)
        m = self._t["network"]()
        m.path = raw + bytes(1024 - len(raw))
        return self._request("network", m, "network", wait, timeout if timeout is not None else max(self.timeout, 10.0))

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Publish raw bytes (for tests of the engine's input checks)."""
        self._lc.publish(channel, data)

    def sign(self, channel: str, msg, seq: Optional[int] = None) -> bytes:
        """Encode `msg` with this client's trailer and MAC (for tests that replay or alter bytes)."""
        return self._seal(channel, msg, self.status(), self._next_seq() if seq is None else seq)

    def _seal(self, channel: str, msg, st, seq: int) -> bytes:
        """The authentication trailer (docs/engine.md, "Authentication and authority"):
        time, client id, seq, the engine's instance and time, then the MAC over the
        channel and every byte before it (left zero when insecure)."""
        msg.utime = time.time_ns() // 1000
        msg.client_id = self.client_id
        msg.seq = seq
        msg.instance = self.instance
        msg.engine_time_ms = st.engine_time_ms
        msg.mac = bytes(auth.MAC_BYTES)
        data = msg.encode()
        if self._key is not None:
            data = data[: -auth.MAC_BYTES] + auth.sign(self._key, channel, data[: -auth.MAC_BYTES])
        return data


class Recording:
    """The status messages a :class:`Client` received, from ``with client.record()``'s
    start to its end, in order of arrival (see :meth:`Client.record`)."""

    def __init__(self, client: Client, max_messages: int = 600_000):
        self.client = client
        self.max_messages = int(max_messages)
        self.dropped = 0  # messages beyond max_messages (not kept)
        self._msgs: List[Any] = []
        self._recv_us: List[int] = []  # when each arrived here: CLOCK_REALTIME [us]

    def _on(self, kind, msg):
        if kind != "status":
            return
        if len(self._msgs) >= self.max_messages:
            self.dropped += 1
            return
        self._recv_us.append(time.time_ns() // 1000)
        self._msgs.append(msg)

    def __enter__(self):
        self.client.add_listener(self._on)
        return self

    def __exit__(self, *exc):
        self.client.remove_listener(self._on)

    def __len__(self):
        return len(self._msgs)

    def arrays(self) -> Dict[str, np.ndarray]:
        """{field of status_t: array over the messages} (the layout densort.logs.read_log
        gives a log's DENSORT_STATUS), plus ``recv_utime``: each one's arrival time at this
        client [us, CLOCK_REALTIME], beside the engine's own ``utime``. Raises ValueError
        when nothing was received."""
        msgs = list(self._msgs)
        if not msgs:
            raise ConfigError("no status received while recording (is an engine running? `densort status`)")
        out = {f: np.asarray([getattr(m, f) for m in msgs]) for f in type(msgs[0]).__slots__}
        out["recv_utime"] = np.asarray(self._recv_us[: len(msgs)], np.int64)
        return out


# The name the first releases used.
EngineClient = Client


def describe(status) -> str:
    """A status_t as text: state, controller, fault, q and e [deg], tau [N m], refusals, drive link."""
    return (
        f"cycle {status.cycle}  state {STATES.get(status.state, status.state)}  "
        f"controller {CONTROLLER_NAMES.get(status.controller, status.controller)}  "
        f"fault {reason(status.fault_code) if status.fault_code else 'none'}  "
        f"moving {bool(status.moving)}  instance {status.instance}"
        f"{'' if status.authenticated else '  INSECURE (no authentication)'}\n"
        f"  q [deg]  {np.round(np.degrees(status.q), 3).tolist()}\n"
        f"  e [deg]  {np.round(np.degrees(status.e), 4).tolist()}\n"
        f"  tau [Nm] {np.round(status.tau_cmd, 3).tolist()}\n"
        f"  refusals {status.refusals} (last: {reason(status.last_refusal)}), accepted {status.accepted}; "
        f"lease holder {status.lease_holder or 'none'}\n"
        f"  drive {DRIVES.get(status.drive, status.drive)}: fresh {bool(status.drive_fresh)}, "
        f"misses {status.drive_misses} (total {status.drive_missed}), lost {status.drive_lost}, "
        f"rejected {status.drive_rejected}, resends {status.drive_resends}, "
        f"round trip {status.drive_rtt_us:.0f} us, error 0x{status.drive_error & 0xFFFFFFFF:08X}"
    )
