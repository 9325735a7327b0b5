"""A strict receiver of LCM's UDP multicast (udpm://) short messages, for the
client's status, reply and timing channels.

Why not the lcm binding: LCM 1.5.3's UDP provider takes a short message's
channel name with strlen() on the receive buffer without bounding it to the
datagram (lcm_udpm.c, _recv_short_message). A datagram whose channel has no
NUL runs the name into whatever bytes follow in the ring buffer, and the
payload length becomes negative: the Python binding then copies ~4 GB and the
process dies (a segfault, found by tests/python/test_safety.py's fuzzer). The
engine is not exposed the same way: it accepts only messages of their exact
fixed size. This parser bounds everything to the datagram: magic 'LC02',
sequence number, a NUL-terminated channel of at most 63 bytes inside the
datagram, the payload the rest. Fragments ('LC03') are ignored: every message a
client receives (status_t, reply_t, timing_t) fits one datagram.
"""

from __future__ import annotations

import select
import socket
import struct
from typing import Iterator, Optional, Tuple
from urllib.parse import parse_qs, urlparse

from densort.errors import ConfigError

MAGIC_SHORT = 0x4C433032
MAX_CHANNEL = 63


def parse_url(url: str) -> Optional[Tuple[str, int, int]]:
    """(group, port, recv_buf_size) of a udpm:// URL, or None for another provider."""
    u = urlparse(url)
    if u.scheme != "udpm":
        return None
    group = u.hostname or "239.255.76.67"
    port = u.port or 7667
    q = parse_qs(u.query)
    rbuf = int(q.get("recv_buf_size", ["2097152"])[0])
    return group, port, rbuf


def parse_datagram(d: bytes) -> Optional[Tuple[str, bytes]]:
    """(channel, payload) of an LCM short message, or None if it is not one."""
    if len(d) < 9 or struct.unpack_from(">I", d)[0] != MAGIC_SHORT:
        return None
    end = d.find(b"\0", 8, 8 + MAX_CHANNEL + 1)
    if end < 0:
        return None
    try:
        channel = d[8:end].decode("ascii")
    except UnicodeDecodeError:
        return None
    return channel, d[end + 1 :]


class Receiver:
    """Joins the multicast group of a udpm:// URL and yields (channel, payload)
    of the wanted channels."""

    def __init__(self, url: str, channels):
        p = parse_url(url)
        if p is None:
            raise ConfigError(f"not a udpm:// URL: {url}")
        group, port, rbuf = p
        self.channels = set(channels)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        s.setsockopt(
            socket.SOL_SOCKET, socket.SO_REUSEADDR, 1
        )  # as LCM does: every process on the group shares the port
        if hasattr(socket, "SO_REUSEPORT"):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rbuf)
        except OSError:
            pass
        s.bind(("", port))
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + socket.inet_aton("0.0.0.0"))
        self.sock = s
        self.bad = 0

    def receive(self, timeout: float) -> Iterator[Tuple[str, bytes]]:
        r, _, _ = select.select([self.sock], [], [], timeout)
        if not r:
            return
        while True:
            try:
                d = self.sock.recv(65536, socket.MSG_DONTWAIT)
            except BlockingIOError:
                return
            m = parse_datagram(d)
            if m is None:
                if len(d) >= 4 and struct.unpack_from(">I", d)[0] != 0x4C433033:
                    self.bad += 1
                continue
            if m[0] in self.channels:
                yield m

    def close(self):
        self.sock.close()
