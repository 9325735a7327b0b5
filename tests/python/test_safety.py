"""Safe under any input, through the real engine process over real
sockets: crafted LCM datagrams (fragments with wrapping offsets), densort 0.1's
network_t with forged string lengths, a FIFO or a too slow network, a RESET in
the shutdown window, stops after a burst, a fuzzer of mutated client messages
and raw LCM datagrams; config, log and plot errors that say what is wrong."""

import os
import re
import signal
import socket
import struct
import subprocess
import time

import numpy as np
import pytest

import densort
from densort.lcmtypes import command_t, setpoint_t
from densort.link.client import Client, Refused
from engine_procs import URL, engine_binary, need_netns, pace_on_cycles

MCAST = ("239.255.76.67", 7667)
START = np.radians([0, 0, 90, 0, 0, 0])


def _udp():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    return s


def _short(seq, channel, payload):
    """An LCM UDP datagram (lcm_udpm.c): magic 'LC02', seqno, channel\\0, payload."""
    return struct.pack(">II", 0x4C433032, seq) + channel.encode() + b"\0" + payload


def _fragment(seq, size, offset, number, count, payload, channel=None):
    """An LCM fragment: magic 'LC03', msg seqno, msg size, fragment offset, number, count."""
    h = struct.pack(">IIIIHH", 0x4C433033, seq, size, offset, number, count)
    return h + ((channel.encode() + b"\0") if number == 0 else b"") + payload


def _alive_and_publishing(client, cycles=200):
    c0 = client.status().cycle
    s = client.wait_for(lambda st: st.cycle >= c0 + cycles, 5.0)
    return s


@pytest.mark.process
@need_netns
def test_crafted_lcm_fragments_do_not_crash_the_engine_or_the_logger(procs, client, tmp_path):
    """Debian's liblcm 1.3.1 reassembled fragments with a wrapping bounds check
    (offset + size > total in 32 bits): an offset near 2^32 wrote past the heap
    buffer and segfaulted the engine. densort links LCM 1.5 (the PyPI wheel)."""
    log = procs.logger(tmp_path / "attack.lcmlog")
    eng = procs.engine()
    client.status()
    u = _udp()
    for seq in range(1, 200):
        size = 100_000 + seq
        u.sendto(_fragment(seq, size, 0, 0, 3, b"A" * 1000, "DENSORT_COMMAND"), MCAST)
        for off in (0xFFFFFF00, 0xFFFFF000, 0x80000000, 0xFFFFFFFF, size - 10, size, size + 1):
            u.sendto(_fragment(seq, size, off, 1, 3, b"B" * 1200), MCAST)
        u.sendto(_fragment(seq + 1000, 0xFFFFFFFF, 0, 0, 0xFFFF, b"C" * 64, "DENSORT_STOP"), MCAST)
        u.sendto(_fragment(seq + 2000, 8, 0, 0, 1, b"D" * 1400, "DENSORT_SETPOINT"), MCAST)  # longer than its message
    _alive_and_publishing(client)
    assert eng.poll() is None and log.poll() is None
    assert client.bad_messages == 0


@pytest.mark.process
@need_netns
def test_old_network_t_with_forged_string_lengths_is_refused_not_fatal(procs, client):
    """densort 0.1's network_t had a string; a length field of 0 or -1 aborted
    the engine (std::length_error), -2^31 segfaulted it. Every inbound type is
    fixed-size now, and the old fingerprint is refused with its reason (31)."""
    eng = procs.engine()
    before = client.status()
    fp = struct.pack(">Q", 0x5C2DC84A79C89A65)
    for n in (0, -1, -(2**31), 2**31 - 1, 7, 1 << 20):
        client.publish_raw("DENSORT_NETWORK", fp + bytes(16) + struct.pack(">i", n) + b"/x\0")
    s = client.wait_for(lambda st: st.refusals >= before.refusals + 6, 3.0)
    assert s.last_refusal == 31
    _alive_and_publishing(client)
    assert eng.poll() is None


def _nn_config(tmp_path, extra=""):
    d = densort.data_path
    cfg = tmp_path / "nn.yaml"
    cfg.write_text(
        f"scenario: {d('scenarios/thesis.yaml')}\ngains: {d('gains/thesis.yaml')}\ncontroller: ctpid\n"
        f"start_q_deg: [0, 0, 90, 0, 0, 0]\nfollowing_error_deg: 45\nnetwork: {d('nn/default.json')}\n{extra}"
    )
    return cfg


@pytest.mark.process
@need_netns
def test_a_fifo_as_network_file_stalls_nothing_and_the_engine_still_stops(procs, client, tmp_path):
    """The file was read on the I/O thread: a FIFO stopped status forever, made
    ESTOP impossible and made SIGTERM hang. Files are loaded on a loader
    thread now, and only regular files are read."""
    eng = procs.engine(_nn_config(tmp_path), quiet=False)
    client.acquire()
    fifo = tmp_path / "net.fifo"
    os.mkfifo(fifo)
    with pytest.raises(Refused) as e:
        client.load_network(fifo, timeout=3.0)
    assert e.value.code == 12  # not a regular file
    _alive_and_publishing(client, 500)  # status every cycle meanwhile
    r = client.estop()
    assert client.status_after(r).state == 5
    t0 = time.monotonic()
    assert procs.stop(eng, signal.SIGTERM) == 0
    assert time.monotonic() - t0 < 3.0
    assert "0 dropped" in eng.stderr.read()


@pytest.mark.process
@need_netns
def test_a_network_over_the_time_budget_is_refused_with_its_reason(procs, client, tmp_path):
    # the shipped default network evaluates in about 4 us (docs/benchmarks.md); a 1 us budget makes it too slow
    procs.engine(_nn_config(tmp_path, "network_budget_us: 1.0\n"))
    client.acquire()
    with pytest.raises(Refused) as e:
        client.load_network(densort.data_path("nn/default.json"))
    assert e.value.code == 19
    assert client.status().last_network_seq == -1


@pytest.mark.process
@need_netns
def test_reset_in_the_shutdown_window_cannot_clear_fault_25(procs, client):
    """A RESET right after SIGTERM cleared FAULT 25, and the engine exited
    HOLDING with motors on (3 of 3 tries). The stop is final now."""
    for _ in range(3):
        eng = procs.engine()
        client.instance = None
        client._status = None
        client.acquire()
        eng.send_signal(signal.SIGTERM)
        states = []
        t0 = time.monotonic()
        while eng.poll() is None and time.monotonic() - t0 < 5:
            try:
                client._command_raw("reset", 5, 0, False, 0.5)
            except Exception:
                pass
            states.append(client.status().state)
            pace_on_cycles(client, 2, 0.05)  # a RESET every 2 engine cycles, until it has stopped
        assert eng.wait(5) == 0
        last = client.status()
        assert last.state == 4 and last.fault_code == 25, (last.state, last.fault_code)
        assert all(t == 0 for t in last.tau_cmd)


@pytest.mark.process
@need_netns
def test_a_stop_after_a_burst_is_never_lost(procs, client):
    """ESTOP after a burst of HOLD/RESUME was lost in 3 of 5 tries (LCM's
    30-message queue). Stops have a channel and a path of their own: here 20
    trials of a 3000-message burst then one single ESTOP datagram, no resend.
    (bench/bench_stops.py runs 1000 trials of 10 000.)"""
    eng = procs.engine()
    client.acquire()
    lost, unanswered = 0, 0
    for _trial in range(20):
        hold, resume = command_t(), command_t()
        hold.command, resume.command = 2, 3
        for _k in range(1500):
            client._send("command", hold)
            client._send("command", resume)
        seq = client._command_raw("estop", 4, 0, False, None, channel="DENSORT_STOP")  # once
        try:  # lost = the engine never entered ESTOP (status, 1 kHz: robust to one lost datagram)
            client.wait_for(lambda st: st.state == 5, 3.0)
        except Exception:
            lost += 1
        try:
            client.wait_reply(seq, "estop", 1.0)
        except Exception:
            unanswered += 1  # the reply itself (UDP to this client under the burst's 3000 replies)
        r = client.reset()
        assert client.status_after(r).state in (1, 2, 3)
    print(f"stops: {lost} of 20 lost, {unanswered} replies not received")
    assert lost == 0, f"{lost} of 20 stops lost"
    assert eng.poll() is None


def _mutate(rng, b):
    b = bytearray(b)
    for _ in range(1 + rng.integers(4)):
        op = rng.integers(5)
        if op == 0 and b:
            b[rng.integers(len(b))] ^= 1 << rng.integers(8)
        elif op == 1:
            del b[rng.integers(len(b) + 1) :]
        elif op == 2:
            b.insert(rng.integers(len(b) + 1), int(rng.integers(256)))
        elif op == 3 and len(b) >= 4:
            at = rng.integers(len(b) - 3)
            b[at : at + 4] = struct.pack(">I", int(rng.choice([0, 1, 0xFFFFFFFF, 0x80000000, 0x7FFFFFFF, len(b)])))
        elif b:
            b[rng.integers(len(b))] = int(rng.integers(256))
    return bytes(b)


@pytest.mark.process
@need_netns
def test_fuzzed_client_messages_and_raw_datagrams_never_move_crash_or_stall_the_engine(procs, client):
    """Mutated real client messages (signed, then altered) on every channel,
    and raw LCM datagrams with mutated headers and fragment fields: the engine
    keeps publishing every cycle, accepts none of them, and nothing moves."""
    eng = procs.engine(quiet=False)
    client.status()
    rng = np.random.default_rng(11)
    seeds = []
    sp = setpoint_t()
    sp.q, sp.duration = list(np.radians([30, 30, 120, 30, 30, 30])), 1.0
    seeds.append(("DENSORT_SETPOINT", client.sign("DENSORT_SETPOINT", sp)))
    for c in (1, 2, 3, 4, 5, 6, 7, 8):
        cm = command_t()
        cm.command, cm.controller = c, 3
        seeds.append(("DENSORT_COMMAND", client.sign("DENSORT_COMMAND", cm)))
    channels = ["DENSORT_SETPOINT", "DENSORT_GAINS", "DENSORT_COMMAND", "DENSORT_STOP", "DENSORT_NETWORK"]
    u = _udp()
    before = client.status()
    sent = 0
    t_end = time.monotonic() + 4.0
    while time.monotonic() < t_end:
        for _ in range(200):
            ch, b = seeds[rng.integers(len(seeds))]
            m = _mutate(rng, b)
            if m == b:
                continue
            if rng.random() < 0.5:
                client.publish_raw(channels[rng.integers(len(channels))] if rng.random() < 0.2 else ch, m)
            else:  # raw datagrams: a short message or a fragment, header fields mutated
                if rng.random() < 0.5:
                    d = _mutate(rng, _short(int(rng.integers(1 << 32)), ch, m))
                else:
                    size = int(rng.choice([len(m), 0, 0xFFFFFFFF, 1 << 31, len(m) + 1]))
                    off = int(rng.choice([0, 0xFFFFFF00, 0x80000000, len(m), size]))
                    d = _fragment(
                        int(rng.integers(1 << 32)),
                        size & 0xFFFFFFFF,
                        off & 0xFFFFFFFF,
                        int(rng.integers(3)),
                        int(rng.integers(4)),
                        m,
                        ch,
                    )
                u.sendto(d[:65000], MCAST)
            sent += 1
        pace_on_cycles(client, 2)  # a batch every 2 engine cycles; the engine must keep publishing
    s = _alive_and_publishing(client)
    assert s.accepted == before.accepted  # nothing altered was accepted
    assert not s.moving and np.array_equal(s.target, before.target)
    assert s.state == before.state
    assert procs.stop(eng) == 0
    m = re.search(r"stopped after (\d+) cycles \((\d+) status published, (\d+) dropped", eng.stderr.read())
    assert m and int(m.group(1)) == int(m.group(2)) and int(m.group(3)) == 0
    print(f"fuzz: {sent} mutated messages and datagrams in 4 s; engine published every cycle")


# ---------------------------------------------------------------- config, logs, plots
@pytest.mark.process
@pytest.mark.parametrize(
    "text,match",
    [
        ("contoller: ctpid\n", "unknown field (did you mean 'controller'?)"),
        ("controller: ctpid\ncontroller: ctpid_vs\n", "field 'controller': written twice"),
        ("position_margin_deg: 1e9\n", "position_margin_deg"),
        ("following_error_deg: 0\n", "following_error_deg"),
        ("setpoint_limits: sometimes\n", "setpoint_limits"),
        ("drive: {type: sim, prot: 5}\n", "drive.prot': unknown field (did you mean 'drive.port'?)"),
        ("schedule:\n  - {t: 1, q_deg: [0, 0, 170, 0, 0, 0], duration: 1}\n", "schedule[0].q_deg[2]"),
        ("schedule:\n  - {t: 1, q_deg: [0, 0, 90, 0, 0, 0], duration: 0}\n", "schedule[0].duration"),
        (
            "schedule:\n  - {t: 2, q_deg: [0, 0, 90, 0, 0, 0], duration: 1}\n  - {t: 1, q_deg: [0, 0, 90, 0, 0, 0], duration: 1}\n",
            "time order",
        ),
        ("schedule:\n  - {t: 1, q: [0, 0, 90, 0, 0, 0], duration: 1}\n", "schedule[0].q'"),
    ],
)
def test_config_errors_are_refused_by_name(tmp_path, text, match):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(f"scenario: {densort.data_path('scenarios/thesis.yaml')}\n{text}")
    r = subprocess.run([engine_binary(), "--config", str(cfg)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and match in r.stderr, r.stderr


@pytest.mark.process
def test_a_fifo_config_is_refused_not_read(tmp_path):
    fifo = tmp_path / "cfg.yaml"
    os.mkfifo(fifo)
    r = subprocess.run([engine_binary(), "--config", str(fifo)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "not a regular file" in r.stderr


@pytest.mark.slow
def test_logs_say_what_was_read_and_where_the_file_broke(tmp_path):
    import lcm

    from densort.lcmtypes import status_t
    from densort.link.logs import read_log
    from densort.viz.plots import plot_log

    good = tmp_path / "good.lcmlog"
    ev = lcm.EventLog(str(good), "w", overwrite=True)
    m = status_t()
    m.njoints = 6
    for k in range(50):
        m.cycle, m.utime = k, 1000 * k
        ev.write_event(1000 * k, "DENSORT_STATUS", m.encode())
    ev.close()
    data = good.read_bytes()
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[: len(data) - 37])  # truncated mid-message
    log = read_log(cut)
    assert len(log["DENSORT_STATUS"]["cycle"]) == 49
    assert log.errors and "after 49 complete events" in log.errors[0] and "breaks at byte" in log.errors[0]
    with pytest.raises(ValueError, match="breaks at byte"):
        read_log(cut, strict=True)
    noise = tmp_path / "noise.lcmlog"
    noise.write_bytes(np.random.default_rng(1).bytes(5000))
    with pytest.raises(ValueError, match="not an LCM log"):
        read_log(noise)
    with pytest.raises(ValueError, match="not an LCM log"):
        plot_log(noise, tmp_path / "p")
    (tmp_path / "empty.lcmlog").write_bytes(b"")
    with pytest.raises(ValueError, match="empty file"):
        read_log(tmp_path / "empty.lcmlog")
    bad = tmp_path / "njoints.lcmlog"
    ev = lcm.EventLog(str(bad), "w", overwrite=True)
    for n in (7, 0, -3):
        m.njoints = n
        ev.write_event(0, "DENSORT_STATUS", m.encode())
    ev.close()
    log = read_log(bad)
    assert "DENSORT_STATUS" not in log and len(log.errors) == 3 and "njoints = 7" in log.errors[0]
    with pytest.raises(ValueError, match="no DENSORT_STATUS messages"):
        plot_log(bad, tmp_path / "p")
    from densort.viz.plots import plot_status

    with pytest.raises(ValueError, match="njoints = 7"):
        plot_status({"utime": np.zeros(3), "njoints": np.array([7, 7, 7])}, tmp_path / "p")


@pytest.mark.process
@need_netns
def test_short_datagrams_with_an_unterminated_channel_crash_nothing(procs, client, tmp_path):
    """LCM 1.5.3 takes a short message's channel with an unbounded strlen: a
    datagram 'LC02' + seq + 'DENSORT_STATUS' with no NUL gives a negative
    payload length, and the lcm Python binding segfaulted on it (found by the
    fuzzer above). The client parses udpm datagrams itself (densort.udpm), the
    engine accepts only exact sizes."""
    log = procs.logger(tmp_path / "l.lcmlog")
    eng = procs.engine()
    client.status()
    u = _udp()
    for seq in range(1, 300):
        for name in ("DENSORT_STATUS", "DENSORT_REPLY", "DENSORT_TIMING", "DENSORT_SETPOINT", "DENSORT_STOP"):
            u.sendto(struct.pack(">II", 0x4C433032, seq) + name.encode(), MCAST)
            u.sendto(struct.pack(">II", 0x4C433032, seq) + name.encode() + b"\xff" * (seq % 7), MCAST)
    s = _alive_and_publishing(client)
    assert client.bad_messages > 0 and eng.poll() is None and log.poll() is None
    with Client(URL) as c2:  # a fresh client too
        assert c2.status().instance == s.instance


@pytest.mark.process
@need_netns
def test_loading_a_network_does_not_stall_status(procs, client, tmp_path):
    """A 338 KB weight file read on the I/O thread stalled status for 87 ms.
    Loaded and timed on the loader thread, it leaves the I/O thread alone: the
    largest gap between two status messages arriving here stays small."""
    import threading

    from densort.lcmtypes import status_t
    from densort.link.udpm import Receiver

    procs.engine(_nn_config(tmp_path))
    client.acquire()
    rx = Receiver(URL, {"DENSORT_STATUS"})
    arrivals, stop = [], threading.Event()

    def watch():
        while not stop.is_set():
            for _, d in rx.receive(0.05):
                arrivals.append((time.monotonic(), status_t.decode(d).cycle))

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    client.wait_for(lambda st: len(arrivals) > 100, 2.0)
    big = densort.data_path("nn/default.json")  # the 338 KB file of the measurement
    for _ in range(5):
        r = client.load_network(big)
        client.wait_for(lambda st, r=r: st.last_network_seq == r.seq, 2.0)
    stop.set()
    th.join(2)
    t = np.array([a[0] for a in arrivals])
    c = np.array([a[1] for a in arrivals])
    print(
        f"status arrivals over 5 loads of {big.stat().st_size // 1024} KB: {len(c)}, largest gap {np.diff(t).max() * 1e3:.1f} ms, "
        f"cycle steps {np.unique(np.diff(c))[:5]}"
    )
    assert (np.diff(c) == 1).mean() > 0.99
    assert np.diff(t).max() < 0.04  # 87 ms before; this receiver's own jitter on the shared VM is ~10 ms
