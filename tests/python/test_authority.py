"""Who may move the arm (docs/engine.md "Authentication and
authority"), tried through the real engine process over LCM as an attacker on
the same host would: without the key, with a wrong key, by replaying, without
the lease, by spoofing status; and what any authenticated client may still do
(HOLD, ESTOP)."""

import os
import struct
import subprocess
import time

import numpy as np
import pytest

from densort.client import Client, EngineTimeout, Refused
from densort.lcmtypes import setpoint_t, status_t
from densort.link import auth
from engine_procs import URL, engine_binary, need_netns, pace_on_cycles

pytestmark = pytest.mark.process  # every test here starts processes (tiers.py)

START = np.radians([0, 0, 90, 0, 0, 0])
MOVED = np.radians([30, 30, 120, 30, 30, 30])


def _setpoint(q, duration):
    m = setpoint_t()
    m.q, m.duration = list(map(float, q)), float(duration)
    return m


def _still(client, seconds=0.3):
    """No move was started for `seconds` of status (event-driven: a window of
    cycles): the reference and the target stay where they were. (The arm itself
    creeps: CT + PID on the scenario's wrong model settles over tens of s.)"""
    s0 = client.status()
    s1 = client.wait_for(lambda st: st.cycle >= s0.cycle + int(seconds * 1000), seconds + 2.0)
    return (
        not s1.moving
        and np.array_equal(s1.target, s0.target)
        and np.array_equal(s1.q_ref, s0.q_ref)
        and np.abs(np.array(s1.target) - MOVED).max() > 0.1
    )


@need_netns
def test_a_client_without_the_key_or_with_a_wrong_one_cannot_move_the_arm(procs, client):
    procs.engine()
    client.status()
    # no key at all: raw, well-formed setpoints with a zero MAC
    m = _setpoint(MOVED, 1.0)
    m.client_id, m.seq, m.instance, m.engine_time_ms = (
        12345,
        1,
        client.status().instance,
        client.status().engine_time_ms,
    )
    m.mac = bytes(32)
    before = client.status()
    for k in range(20):
        m.seq = k + 1
        client.publish_raw("DENSORT_SETPOINT", m.encode())
    s = client.wait_for(lambda st: st.refusals >= before.refusals + 20, 2.0)
    assert s.last_refusal == 14  # unauthenticated
    assert _still(client)
    # a wrong key: the client learns why (an unverified reply: it cannot check the engine's MAC)
    with Client(URL, key=os.urandom(32), timeout=1.0, instance=s.instance) as wrong:
        with pytest.raises(EngineTimeout, match="did not verify"):
            wrong.status(0.3)  # the engine's status does not verify under its key
        wrong.instance = s.instance
        wrong._status = client.status()  # (borrow the clock echo; the forgery still fails)
        seq = wrong._send("setpoint", _setpoint(MOVED, 1.0))
        with pytest.raises(Refused, match="unauthenticated") as e:
            wrong.wait_reply(seq, "setpoint", 2.0)
        assert e.value.code == 14 and "[reply not verified]" in str(e.value)
    assert _still(client)


@need_netns
def test_replayed_and_stale_messages_are_refused(procs, client):
    procs.engine()
    client.acquire()
    data = client.sign("DENSORT_SETPOINT", _setpoint(MOVED, 1.0))
    seq = struct.unpack(">q", data[-56:-48])[0]
    client.publish_raw("DENSORT_SETPOINT", data)
    r = client.wait_reply(seq, "setpoint")
    assert r.result == 0
    client.wait_for(lambda st: not st.moving and st.last_setpoint_seq == seq, 4.0)
    client.move(START, 0.5)
    # the same bytes again: seq not newer than the client's last
    client.publish_raw("DENSORT_SETPOINT", data)
    with pytest.raises(Refused) as e:
        client.wait_reply(seq, "setpoint", 2.0)
    assert e.value.code == 15
    # a fresh seq with an engine clock echo older than the freshness window (10 s)
    m = _setpoint(MOVED, 1.0)
    m.utime, m.client_id, m.seq = 0, client.client_id, client._next_seq()
    m.instance, m.engine_time_ms, m.mac = client.instance, client.status().engine_time_ms - 60_000, bytes(32)
    raw = m.encode()
    raw = raw[:-32] + auth.sign(auth.load_key(), "DENSORT_SETPOINT", raw[:-32])
    client.publish_raw("DENSORT_SETPOINT", raw)
    with pytest.raises(Refused) as e:
        client.wait_reply(m.seq, "setpoint", 2.0)
    assert e.value.code == 15
    # a message for another engine instance (a restarted engine, say)
    m.seq, m.engine_time_ms, m.instance = client._next_seq(), client.status().engine_time_ms, client.instance + 1
    raw = m.encode()
    raw = raw[:-32] + auth.sign(auth.load_key(), "DENSORT_SETPOINT", raw[:-32])
    client.publish_raw("DENSORT_SETPOINT", raw)
    with pytest.raises(Refused) as e:
        client.wait_reply(m.seq, "setpoint", 2.0)
    assert e.value.code == 35
    # a valid message replayed on another channel does not verify there
    client.publish_raw("DENSORT_GAINS", data)
    assert _still(client)


@need_netns
def test_only_the_lease_holder_commands_and_any_client_may_stop(procs, client):
    procs.engine()
    client.acquire()
    with Client(URL, timeout=2.0) as other:
        other.status()
        with pytest.raises(Refused) as e:
            other.acquire()
        assert e.value.code == 17  # lease held by another client
        for call in (
            lambda: other._request("setpoint", _setpoint(MOVED, 1.0), "setpoint", True, 2.0),
            lambda: other._command_raw("select_controller", 1, 3, True, 2.0),
            lambda: other._command_raw("reset", 5, 0, True, 2.0),
            lambda: other._command_raw("resume", 3, 0, True, 2.0),
        ):
            with pytest.raises(Refused) as e:
                call()
            assert e.value.code == 16  # not the lease holder
        assert client.status().controller == 2
        # the holder moves; the other client may still stop the arm
        client.move(MOVED, 3.0, wait=False)
        client.wait_for(lambda st: st.moving, 2.0)
        r = other.estop()
        assert r.result == 0
        s = other.status_after(r)
        assert s.state == 5 and s.fault_code == 24 and all(t == 0 for t in s.tau_cmd)
        with pytest.raises(Refused) as e:
            other._command_raw("reset", 5, 0, True, 2.0)  # but only the holder may reset
        assert e.value.code == 16
    r = client.reset()
    assert client.status_after(r).state == 1


@need_netns
def test_lease_expiry_holds_the_arm(procs, client):
    procs.engine()
    client.move(MOVED, 3.0, wait=False)
    client.wait_for(lambda st: st.moving, 2.0)
    client._renew_period = 1e9  # stop renewing (a hung client)
    t0 = client.status()
    s = client.wait_for(lambda st: st.state == 3 and st.lease_holder == 0, 3.0)
    held_after = (s.cycle - t0.cycle) * 1e-3
    assert 0.3 < held_after < 1.5, held_after  # the 0.5 s lease, on a shared VM
    s = client.wait_for(lambda st: not st.moving, 2.0)
    assert np.abs(np.degrees(np.array(s.q) - MOVED)).max() > 5.0  # held on the way, not at the target
    client._holding = False
    with pytest.raises(Refused) as e:
        client._request("setpoint", _setpoint(START, 1.0), "setpoint", True, 2.0)
    assert e.value.code == 16


@need_netns
def test_a_spoofed_status_does_not_fool_the_client(procs, client):
    eng = procs.engine()
    client.acquire()
    s = client.status()
    # a forged "done" status: the real instance and cycle, but no valid MAC
    fake = status_t()
    fake.njoints, fake.instance, fake.cycle, fake.state = 6, s.instance, s.cycle + 10, 1
    fake.moving, fake.last_setpoint_seq, fake.engine_time_ms = False, client._seq + 1, s.engine_time_ms
    fake.authenticated, fake.mac = True, bytes(32)
    bad0 = client.bad_messages
    stop = [False]

    def spoof():
        while not stop[0]:
            fake.cycle += 1
            client.publish_raw("DENSORT_STATUS", fake.encode())
            pace_on_cycles(client, 1, 0.1)  # one forgery per real cycle (forgeries never count as one)

    import threading

    th = threading.Thread(target=spoof, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        end = client.move(MOVED, 2.0)  # waits for the real end of the move
        took = time.monotonic() - t0
    finally:
        stop[0] = True
        th.join()
    assert took > 1.9, took  # a spoofed "done" made a 4 s move return at 0.18 s
    assert end.authenticated and not end.moving
    assert np.abs(np.array(end.target) - MOVED).max() < 1e-9
    assert client.bad_messages > bad0 + 100  # every forgery counted and dropped
    # garbage on the status channel: the receive thread survives and counts it
    for n in (0, 1, 8, 50, 700, 5000):
        client.publish_raw("DENSORT_STATUS", os.urandom(n))
    c0 = client.status().cycle
    assert client.wait_for(lambda st: st.cycle > c0 + 10, 2.0)
    assert eng.poll() is None


@need_netns
def test_a_status_of_another_instance_is_ignored(procs, client):
    procs.engine()
    s = client.status()
    fake = status_t()
    fake.njoints, fake.instance, fake.cycle, fake.state, fake.engine_time_ms = 6, s.instance + 1, 0, 4, 0
    raw = fake.encode()
    raw = raw[:-32] + auth.sign(auth.load_key(), "DENSORT_STATUS", raw[:-32])  # a key holder's, but not this engine
    for _ in range(5):
        client.publish_raw("DENSORT_STATUS", raw)
    c0 = client.status().cycle
    s = client.wait_for(lambda st: st.cycle > c0 + 20, 2.0)
    assert s.instance != fake.instance and s.state == 1
    assert client.other_instances.get(fake.instance, 0) >= 1


@need_netns
def test_a_second_engine_on_the_url_refuses_to_start(procs, client):
    procs.engine()
    client.status()
    r = subprocess.run(
        [
            engine_binary(),
            "--config",
            str(__import__("densort").data_path("engine/thesis.yaml")),
            "--lcm-url",
            URL,
            "--duration",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert r.returncode == 5 and "another engine" in r.stderr, r.stderr
    assert client.other_instances == {}  # it never published


@need_netns
def test_insecure_is_loud_and_says_so_in_status(procs):
    eng = procs.engine(extra=["--insecure"], quiet=False)
    with Client(URL, insecure=True) as c:
        s = c.status()
        assert not s.authenticated and s.mac == bytes(32)
        c.move(MOVED, 0.5)  # works without a key
    procs.stop(eng)
    assert "authentication is OFF" in eng.stderr.read()
    # and a keyed client does not accept it
    procs.engine(extra=["--insecure"])
    with Client(URL, timeout=0.5) as keyed, pytest.raises(EngineTimeout, match="insecure"):
        keyed.status()


@need_netns
def test_the_engine_makes_its_key_private_and_refuses_an_open_one(tmp_path):
    import densort

    cfg = str(densort.data_path("engine/thesis.yaml"))
    key = tmp_path / "k" / "key"
    r = subprocess.run(
        [engine_binary(), "--config", cfg, "--lcm-url", URL, "--duration", "0.05", "--probe", "0"],
        capture_output=True,
        text=True,
        timeout=20,
        env={**os.environ, "DENSORT_KEY_FILE": str(key)},
    )
    assert r.returncode == 0, r.stderr
    assert "created a new key" in r.stderr and (key.stat().st_mode & 0o777) == 0o600
    os.chmod(key, 0o644)
    r = subprocess.run(
        [engine_binary(), "--config", cfg, "--lcm-url", URL, "--duration", "0.05", "--probe", "0", "--key", str(key)],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert r.returncode == 6 and "chmod 600" in r.stderr
