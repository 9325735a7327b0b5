"""A hostile local user against the RC7M stream link, run by the
tests as another uid (setpriv --reuid=65534). Standard library only: it must
run with the system's Python, without the densort package or its key.

usage: rc7m_attacker.py bind udp|tcp PORT          try to bind the link's port
       rc7m_attacker.py forge udp|tcp PORT N       N command frames (motor on, 0.6 A on J1), v1 and v2
       rc7m_attacker.py states PORT N              N state frames to an engine's UDP port
Prints one JSON line with what it managed.

The attack is paced by the engine it attacks: one burst per status message the
engine multicasts (LCM's group, readable by anyone on the host), so the
forgeries are spread over the engine's own cycles ("cycles_seen" in its line).
If no status comes within a second it goes on unpaced."""

import json
import os
import select
import socket
import struct
import sys
import zlib


def _v1_command(seq):
    body = struct.pack("<IHHII6d6d6d6d6d", 0x43534E44, 1, 6, seq, 1, 0.6, *([0.0] * 5), *([0.0] * 24))
    return body + struct.pack("<I", zlib.crc32(body))


def _v2_command(seq, session):
    # the documented layout, with a MAC under a key the attacker made up
    body = struct.pack(
        "<IHHII6d6d6d6d6dQ6d", 0x43534E44, 2, 6, seq, 1, 0.6, *([0.0] * 5), *([0.0] * 24), session, *([0.0] * 6)
    )
    return body + os.urandom(32)


def _v2_state(seq):
    body = struct.pack(
        "<IHHIIII6d6d6I6IQ", 0x53534E44, 2, 6, seq, 0, 1, 3000, *([0.5] * 6), *([0.0] * 6), *([0] * 12), 1
    )
    return body + os.urandom(32)


class Cycles:
    """The engine's status datagrams on LCM's default group (udpm://239.255.76.67:7667):
    wait() returns at the next one (each is one engine cycle); after a second
    without one, at once from then on (no engine to pace on)."""

    def __init__(self, group="239.255.76.67", port=7667):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            self.s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        self.s.bind(("", port))
        mreq = struct.pack("4s4s", socket.inet_aton(group), socket.inet_aton("0.0.0.0"))
        self.s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        self.s.setblocking(False)
        self.seen = 0
        self.silent = False

    def wait(self, cycles=1):
        for _ in range(cycles):
            if self.silent or not select.select([self.s], [], [], 1.0)[0]:
                self.silent = True
                return
            try:
                while True:  # everything queued counts once: the next cycle is what is waited for
                    self.s.recv(65536)
                    self.seen += 1
            except BlockingIOError:
                pass


def main(argv):
    what = argv[1]
    out = {"uid": os.getuid()}
    if what == "bind":
        kind, port = argv[2], int(argv[3])
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            out["bound"] = True
        except OSError as e:
            out["bound"] = False
            out["error"] = e.strerror
    elif what == "forge":
        kind, port, n = argv[2], int(argv[3]), int(argv[4])
        sent, cycles = 0, Cycles()
        if kind == "udp":
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            for k in range(n):
                for frame in (_v1_command(10**6 + k), _v2_command(10**6 + k, k)):
                    try:
                        s.sendto(frame, ("127.0.0.1", port))
                        sent += 1
                    except OSError:
                        pass
                cycles.wait()  # one pair per engine cycle: forgeries spread over the run
        else:
            conns = []
            for k in range(n):  # many connects, each with a forged frame; bare connects held open
                try:
                    c = socket.create_connection(("127.0.0.1", port), timeout=1.0)
                    c.sendall(_v2_command(1 + k, 0) if k % 2 else b"\x00" * 7)
                    sent += 1
                    conns.append(c)
                except OSError:
                    pass
                if len(conns) > 8:
                    conns.pop(0).close()
                cycles.wait(5)
        out["sent"], out["cycles_seen"] = sent, cycles.seen
    elif what == "states":
        port, n = int(argv[2]), int(argv[3])
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sent, cycles = 0, Cycles()
        for k in range(n):
            try:
                s.sendto(_v2_state(10**6 + k), ("127.0.0.1", port))
                sent += 1
            except OSError:
                pass
            cycles.wait()
        out["sent"], out["cycles_seen"] = sent, cycles.seen
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv)
