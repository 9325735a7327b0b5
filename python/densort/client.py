"""LCM client of densort-engine: setpoints, gains, controller and mode changes,
and the latest status. Needs the ``lcm`` extra.

    with densort.client.EngineClient() as c:          # LCM_DEFAULT_URL or the default udpm
        c.move([45, 45, 135, 45, 45, 45], duration=2.0, degrees=True)   # waits until done
        c.select_controller("ctpid_vs")
        print(c.status().e)

Every call that changes something waits (unless ``wait=False``) until the
engine's status shows it applied, and raises :class:`Refused` with the
engine's reason if it was refused. The engine is the authority: a restarted
client simply reads the status and carries on.
"""
from __future__ import annotations

import os
import threading
import time
from typing import Callable, Optional, Sequence

import numpy as np

from .reasons import CONTROLLER_NAMES, CONTROLLERS, DRIVES, STATES, reason

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"


class Refused(RuntimeError):
    """The engine refused a message; ``code`` is its reason code."""

    def __init__(self, what: str, code: int):
        super().__init__(f"{what} refused by the engine: {reason(code)} (code {code})")
        self.code = code


class EngineTimeout(TimeoutError):
    pass


def _types():
    from .lcmtypes import command_t, gains_t, setpoint_t, status_t, timing_t  # generated at build time (lcm-gen)
    return command_t, gains_t, setpoint_t, status_t, timing_t


class EngineClient:
    def __init__(self, url: Optional[str] = None, timeout: float = 5.0):
        import lcm

        self.url = url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL)
        self.timeout = timeout
        self._lc = lcm.LCM(self.url)
        self._types = _types()
        self._status = None
        self._timing = None
        self._n_status = 0
        self._cond = threading.Condition()
        self._seq = int(time.time() * 1e6)  # unique across client restarts
        self._subs = [self._lc.subscribe("DENSORT_STATUS", self._on_status),
                      self._lc.subscribe("DENSORT_TIMING", self._on_timing)]
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="densort-lcm", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- plumbing
    def _loop(self):
        while self._running:
            self._lc.handle_timeout(50)

    def _on_status(self, channel, data):
        msg = self._types[3].decode(data)
        with self._cond:
            self._status = msg
            self._n_status += 1
            self._cond.notify_all()

    def _on_timing(self, channel, data):
        self._timing = self._types[4].decode(data)

    def close(self):
        self._running = False
        self._thread.join(timeout=1.0)
        for s in self._subs:
            try:
                self._lc.unsubscribe(s)
            except Exception:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    # ---------------------------------------------------------------- status
    def status(self, timeout: Optional[float] = None):
        """The latest status_t (waits for the first one)."""
        return self.wait_for(lambda s: True, timeout)

    def timing(self):
        return self._timing

    @property
    def received(self) -> int:
        return self._n_status

    def wait_for(self, predicate: Callable, timeout: Optional[float] = None):
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        with self._cond:
            while True:
                if self._status is not None and predicate(self._status):
                    return self._status
                left = deadline - time.monotonic()
                if left <= 0:
                    raise EngineTimeout(f"no matching status from the engine within the timeout (url {self.url})")
                self._cond.wait(left)

    def _wait_applied(self, field: str, seq: int, refusals0: int, what: str, timeout):
        def done(s):
            return getattr(s, field) == seq or s.refusals > refusals0
        s = self.wait_for(done, timeout)
        if getattr(s, field) != seq:
            # refused: the counter moved; confirm our seq never shows up
            try:
                s = self.wait_for(lambda st: getattr(st, field) == seq, 0.05)
                return s
            except EngineTimeout:
                raise Refused(what, s.last_refusal) from None
        return s

    # ---------------------------------------------------------------- commands
    def move(self, q: Sequence[float], duration: float, degrees: bool = False, wait: bool = True,
             timeout: Optional[float] = None):
        """Start a quintic move to q (rad, or degrees) over duration s. With
        wait: returns the status when the move is done (raises Refused)."""
        command_t, gains_t, setpoint_t, status_t, timing_t = self._types
        q = np.asarray(q, float)
        if degrees:
            q = np.radians(q)
        if q.shape != (6,):
            raise ValueError(f"q: expected 6 joint angles, got shape {q.shape}")
        before = self.status(timeout)
        m = setpoint_t()
        m.utime = int(time.time() * 1e6)
        m.seq = self._next_seq()
        m.q = [float(x) for x in q]
        m.duration = float(duration)
        self._lc.publish("DENSORT_SETPOINT", m.encode())
        if not wait:
            return m.seq
        self._wait_applied("last_setpoint_seq", m.seq, before.refusals, "setpoint", timeout)
        limit = (timeout if timeout is not None else self.timeout) + duration
        return self.wait_for(lambda s: s.last_setpoint_seq == m.seq and not s.moving, limit)

    def command(self, name: str, controller: int = 0, wait: bool = True, timeout: Optional[float] = None):
        from .reasons import COMMANDS

        command_t = self._types[0]
        if name not in COMMANDS:
            raise ValueError(f"unknown command '{name}' ({', '.join(COMMANDS)})")
        before = self.status(timeout)
        m = command_t()
        m.utime = int(time.time() * 1e6)
        m.seq = self._next_seq()
        m.command = COMMANDS[name]
        m.controller = int(controller)
        self._lc.publish("DENSORT_COMMAND", m.encode())
        if not wait:
            return m.seq
        s = self._wait_applied("last_command_seq", m.seq, before.refusals, name, timeout)
        # a command can be accepted by the I/O thread and refused in the loop (e.g. RESUME when not paused)
        if s.refusals > before.refusals and s.last_refusal in (6, 9):
            s2 = self.status()
            if s2.refusals > before.refusals:
                raise Refused(name, s2.last_refusal)
        return s

    def select_controller(self, name_or_id, wait: bool = True, timeout: Optional[float] = None):
        cid = CONTROLLERS.get(name_or_id, name_or_id) if isinstance(name_or_id, str) else int(name_or_id)
        if isinstance(cid, str):
            raise ValueError(f"unknown controller '{name_or_id}' ({', '.join(CONTROLLERS)})")
        s = self.command("select_controller", cid, wait, timeout)
        if wait:
            s = self.wait_for(lambda st: st.controller == cid, timeout)
        return s

    def hold(self, **kw):
        return self.command("hold", **kw)

    def resume(self, **kw):
        return self.command("resume", **kw)

    def estop(self, **kw):
        return self.command("estop", **kw)

    def reset(self, **kw):
        return self.command("reset", **kw)

    def set_gains(self, pid=None, vs=None, force: bool = False, file: Optional[str] = None, wait: bool = True,
                  timeout: Optional[float] = None):
        """Send PID / VS gains (densort._core.PidGains / VsGains, or a gains file)."""
        from . import _core

        gains_t = self._types[1]
        if file is not None:
            pid, vs, force = _core.load_gains(str(file))
        if pid is None or vs is None:
            raise ValueError("set_gains needs pid and vs, or file=")
        before = self.status(timeout)
        m = gains_t()
        m.utime = int(time.time() * 1e6)
        m.seq = self._next_seq()
        m.kp, m.kv, m.ki = (list(map(float, v)) for v in (pid.kp, pid.kv, pid.ki))
        F = np.asarray(vs.F)
        m.f_eps, m.f_e, m.f_ed = list(map(float, F[:, 0])), list(map(float, F[:, 1])), list(map(float, F[:, 2]))
        m.alpha, m.beta = list(map(float, vs.alpha)), list(map(float, vs.beta))
        m.boundary_layer = float(vs.boundary_layer)
        m.force = bool(force)
        self._lc.publish("DENSORT_GAINS", m.encode())
        if not wait:
            return m.seq
        return self._wait_applied("last_gains_seq", m.seq, before.refusals, "gains", timeout)

    def load_network(self, path: str, wait: bool = True, timeout: Optional[float] = None):
        """Ask the engine to load a new weight file for NN + VS (swapped in atomically)."""
        from .lcmtypes import network_t

        before = self.status(timeout)
        m = network_t()
        m.utime = int(time.time() * 1e6)
        m.seq = self._next_seq()
        m.path = str(path)
        self._lc.publish("DENSORT_NETWORK", m.encode())
        if not wait:
            return m.seq
        return self._wait_applied("last_network_seq", m.seq, before.refusals, "network", timeout)

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Publish raw bytes (for tests of the engine's input checks)."""
        self._lc.publish(channel, data)


def describe(status) -> str:
    return (f"cycle {status.cycle}  state {STATES.get(status.state, status.state)}  "
            f"controller {CONTROLLER_NAMES.get(status.controller, status.controller)}  "
            f"fault {reason(status.fault_code) if status.fault_code else 'none'}  "
            f"moving {bool(status.moving)}\n"
            f"  q [deg]  {np.round(np.degrees(status.q), 3).tolist()}\n"
            f"  e [deg]  {np.round(np.degrees(status.e), 4).tolist()}\n"
            f"  tau [Nm] {np.round(status.tau_cmd, 3).tolist()}\n"
            f"  refusals {status.refusals} (last: {reason(status.last_refusal)}), accepted {status.accepted}\n"
            f"  drive {DRIVES.get(status.drive, status.drive)}: fresh {bool(status.drive_fresh)}, "
            f"misses {status.drive_misses} (total {status.drive_missed}), lost {status.drive_lost}, "
            f"rejected {status.drive_rejected}, resends {status.drive_resends}, "
            f"round trip {status.drive_rtt_us:.0f} us, error 0x{status.drive_error & 0xFFFFFFFF:08X}")
