"""A b-CAP client for the tests, written from Denso's public description of the
protocol (docs/rc7m.md, "b-CAP slave mode"), not from densort's own codec.

Packet: SOH, uint32 total length, uint16 serial, uint16 reserved, uint32 function
ID (the HRESULT in a reply), uint16 argument count, the arguments (uint32 length,
uint16 VARTYPE, uint32 element count, data), EOT; all little-endian.

The client behaves as Denso's own (bcap_core's bcap_client.c, DENSORobot/denso_robot_ros):
every try takes a new serial; over UDP the reserved field carries the first try's
serial on every try (over TCP it is 0 and there is one try); a reply is taken only
if it carries the serial of the try in flight; S_EXECUTING (0x900) restarts the
wait; a try that times out is retried."""

from __future__ import annotations

import socket
import struct
import time
from dataclasses import dataclass, field

EMPTY, I2, I4, R4, R8, BSTR, BOOL, VARIANT, UI1, UI4 = 0, 2, 3, 4, 5, 8, 11, 12, 17, 19
ARRAY = 0x2000
S_EXECUTING = 0x00000900

SERVICE_START, SERVICE_STOP = 1, 2
CONTROLLER_CONNECT, CONTROLLER_DISCONNECT = 3, 4
CONTROLLER_GETROBOT, CONTROLLER_GETTASK, CONTROLLER_GETVARIABLE = 7, 8, 9
CONTROLLER_GETROBOTNAMES, CONTROLLER_GETTASKNAMES = 13, 14
CONTROLLER_EXECUTE = 17
ROBOT_GETVARIABLE, ROBOT_EXECUTE, ROBOT_RELEASE = 62, 64, 84
TASK_GETVARIABLE, TASK_RELEASE = 85, 99
VARIABLE_GETVALUE, VARIABLE_PUTVALUE, VARIABLE_RELEASE = 101, 102, 111


def arg(vt: int, count: int, data: bytes) -> bytes:
    return struct.pack("<IHI", 6 + len(data), vt, count) + data


def bstr(s: str) -> bytes:
    b = s.encode("utf-16-le")
    return arg(BSTR, 1, struct.pack("<I", len(b)) + b)


def empty() -> bytes:
    return arg(EMPTY, 1, b"")


def i2(v: int) -> bytes:
    return arg(I2, 1, struct.pack("<h", v))


def i4(v: int) -> bytes:
    return arg(I4, 1, struct.pack("<i", v))


def ui4(v: int) -> bytes:
    return arg(UI4, 1, struct.pack("<I", v))


def boolean(v: bool) -> bytes:
    return arg(BOOL, 1, struct.pack("<h", -1 if v else 0))  # VARIANT_TRUE is -1


def i4s(vs) -> bytes:
    return arg(ARRAY | I4, len(vs), struct.pack(f"<{len(vs)}i", *vs))


def r8s(vs) -> bytes:
    return arg(ARRAY | R8, len(vs), struct.pack(f"<{len(vs)}d", *vs))


def r4s(vs) -> bytes:
    return arg(ARRAY | R4, len(vs), struct.pack(f"<{len(vs)}f", *vs))


def e_i4(v: int):
    """A VARIANT array's element: (vt, count, data)."""
    return (I4, 1, struct.pack("<i", v))


def e_r8s(vs):
    return (ARRAY | R8, len(vs), struct.pack(f"<{len(vs)}d", *vs))


def e_r4s(vs):
    return (ARRAY | R4, len(vs), struct.pack(f"<{len(vs)}f", *vs))


def e_ui1s(vs):
    return (ARRAY | UI1, len(vs), bytes(vs))


def variant(elems) -> bytes:
    """A VARIANT array of elements (vt, count, data bytes)."""
    return arg(ARRAY | VARIANT, len(elems), b"".join(struct.pack("<HI", vt, c) + d for vt, c, d in elems))


def packet(serial: int, reserved: int, fid: int, args) -> bytes:
    body = struct.pack("<HHIH", serial, reserved, fid, len(args)) + b"".join(args)
    return b"\x01" + struct.pack("<I", len(body) + 6) + body + b"\x04"


_FIXED = {I2: ("h", 2), I4: ("i", 4), R4: ("f", 4), R8: ("d", 8), BOOL: ("h", 2), UI1: ("B", 1), UI4: ("I", 4)}


def _value(vt: int, count: int, data: bytes):
    base = vt & ~ARRAY
    if base == EMPTY:
        return None
    if base in _FIXED:
        code, size = _FIXED[base]
        assert len(data) == size * count, (vt, count, len(data))
        vals = list(struct.unpack(f"<{count}{code}", data))
        return vals if vt & ARRAY else vals[0]
    if base == BSTR:
        out, off = [], 0
        for _ in range(count):
            n = struct.unpack_from("<I", data, off)[0]
            out.append(data[off + 4 : off + 4 + n].decode("utf-16-le"))
            off += 4 + n
        assert off == len(data)
        return out if vt & ARRAY else out[0]
    if base == VARIANT:
        out, off = [], 0
        for _ in range(count):
            evt, ec = struct.unpack_from("<HI", data, off)
            off += 6
            eb = evt & ~ARRAY
            if eb == BSTR:
                size = 0
                for _ in range(ec):
                    size += 4 + struct.unpack_from("<I", data, off + size)[0]
            else:
                size = _FIXED[eb][1] * ec if eb != EMPTY else 0
            out.append((evt, _value(evt, ec, data[off : off + size])))
            off += size
        assert off == len(data)
        return out
    raise AssertionError(f"VARTYPE {vt}")


def parse(b: bytes):
    """(serial, reserved, hresult, [(vt, value), ...]) of one packet; asserts its framing."""
    assert b[0] == 1 and b[-1] == 4 and struct.unpack_from("<I", b, 1)[0] == len(b), b[:16]
    serial, reserved, hr, argc = struct.unpack_from("<HHIH", b, 5)
    off, args = 15, []
    for _ in range(argc):
        alen, vt, count = struct.unpack_from("<IHI", b, off)
        args.append((vt, _value(vt, count, b[off + 10 : off + 4 + alen])))
        off += 4 + alen
    assert off == len(b) - 1
    return serial, reserved, hr, args


@dataclass
class Reply:
    hr: int
    args: list = field(default_factory=list)
    tries: int = 1
    executing: int = 0  # S_EXECUTING packets seen while waiting

    @property
    def value(self):
        return self.args[0][1] if self.args else None

    @property
    def vt(self):
        return self.args[0][0] if self.args else None


class BcapClient:
    """One b-CAP connection: `transport` "udp" or "tcp"; `timeout` [s] per try;
    `retries`: tries per call over UDP (Denso's client: 5 at start, 3 in slave mode;
    1 over TCP). Counters: `tries`, `retried` (calls that needed more than one try),
    `executing` (S_EXECUTING packets), `first_serials` (each call's first serial)."""

    def __init__(self, port: int, transport: str = "udp", timeout: float = 3.0, retries: int = 5, host="127.0.0.1"):
        self.transport = transport
        kind = socket.SOCK_DGRAM if transport == "udp" else socket.SOCK_STREAM
        self.s = socket.socket(socket.AF_INET, kind)
        if transport == "tcp":
            self.s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.s.settimeout(5.0)
        self.s.connect((host, port))
        self.timeout, self.retries = timeout, retries
        self.serial = 1
        self.tries = self.retried = self.executing = 0
        self.first_serials: list[int] = []
        self._buf = b""

    def _next_serial(self) -> int:
        s = self.serial
        self.serial = 1 if self.serial == 65535 else self.serial + 1
        return s

    def _recv(self, timeout: float) -> bytes | None:
        self.s.settimeout(max(timeout, 1e-4))
        try:
            if self.transport == "udp":
                return self.s.recv(65536)
            while True:
                if len(self._buf) >= 5:
                    n = struct.unpack_from("<I", self._buf, 1)[0]
                    if len(self._buf) >= n:
                        out, self._buf = self._buf[:n], self._buf[n:]
                        return out
                chunk = self.s.recv(65536)
                if not chunk:
                    raise ConnectionError("b-CAP: the controller closed the connection")
                self._buf += chunk
        except (socket.timeout, TimeoutError):
            return None

    def call(self, fid: int, *args: bytes) -> Reply:
        tries = self.retries if self.transport == "udp" else 1
        first = None
        executing = 0
        for t in range(tries):
            serial = self._next_serial()
            if first is None:
                first = serial
                self.first_serials.append(first)
            reserved = first if self.transport == "udp" else 0
            self.s.send(packet(serial, reserved, fid, list(args)))
            self.tries += 1
            if t == 1:
                self.retried += 1
            deadline = time.monotonic() + self.timeout
            while True:
                b = self._recv(deadline - time.monotonic())
                if b is None:
                    break  # this try timed out
                rs, _, hr, out = parse(b)
                if rs != serial:
                    continue  # the answer to an earlier try, or to another call: not this try's
                if hr == S_EXECUTING:
                    executing += 1
                    self.executing += 1
                    deadline = time.monotonic() + self.timeout  # still running: wait again
                    continue
                return Reply(hr, out, t + 1, executing)
        return Reply(-1, [], tries, executing)

    def close(self):
        self.s.close()
