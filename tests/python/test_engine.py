"""densort-engine as a process, driven over LCM in a private network namespace:
end to end with lcm-logger, hostile input, a killed client, and
virtual clock == in-process simulation, bit for bit."""

import signal
import struct
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import densort
from densort import _core
from densort.lcmtypes import command_t, gains_t, setpoint_t
from densort.link.client import Refused
from densort.link.logs import read_log
from engine_procs import URL, engine_binary, need_netns, pace_on_cycles

START = np.radians([0, 0, 90, 0, 0, 0])
MOVED = np.radians([45, 45, 135, 45, 45, 45])


# ---------------------------------------------------------------- no network needed
@pytest.mark.process
def test_engine_help_and_bad_config(tmp_path):
    out = subprocess.run([engine_binary(), "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--clock" in out.stdout and "wall,virtual" in out.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"scenario: {densort.data_path('scenarios/thesis.yaml')}\ncontroller: pid_deluxe\n")
    r = subprocess.run([engine_binary(), "--config", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and "field 'controller'" in r.stderr and "pid_deluxe" in r.stderr
    bad.write_text(f"scenario: {densort.data_path('scenarios/thesis.yaml')}\nstart_q_deg: [0, 0, 0, 0, 0, 0]\n")
    r = subprocess.run([engine_binary(), "--config", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and "start_q_deg[2]" in r.stderr and "outside the joint limits" in r.stderr
    r = subprocess.run([engine_binary(), "--config", str(bad), "--clock", "sundial"], capture_output=True, text=True)
    assert r.returncode == 2 and "sundial not in {wall,virtual}" in r.stderr
    with pytest.raises(ValueError, match="start_q_deg"):
        _core.check_engine_config(str(bad))


# ---------------------------------------------------------------- end to end
@pytest.mark.process
@need_netns
def test_end_to_end_engine_logger_client(procs, client, tmp_path):
    log_path = tmp_path / "run.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine()
    s = client.status()
    assert s.state == 1 and s.controller == 2 and s.njoints == 6
    client.move(MOVED, 1.0)
    client.select_controller("ctpid_vs")
    client.move(START, 2.0)
    settled = client.wait_for(lambda st: np.abs(np.degrees(st.e)).max() < 0.5, 5.0)  # VS settles fast
    assert np.abs(np.degrees(np.array(settled.q) - START)).max() < 0.5
    assert procs.stop(eng, signal.SIGTERM) == 0  # safe stop, clean exit
    procs.stop_logger(logger)
    log = read_log(log_path)
    assert not log.errors
    st = log["DENSORT_STATUS"]
    cyc = st["cycle"]
    assert len(cyc) > 1500
    assert (np.diff(cyc) == 1).mean() > 0.995  # the 1 kHz stream, almost no UDP loss
    assert set(np.unique(st["controller"])) == {2, 3}
    assert np.abs(np.degrees(st["q"][-1] - START)).max() < 1.0
    assert st["state"][-1] == 4 and st["fault_code"][-1] == 25  # FAULT by signal: motors off
    assert "DENSORT_TIMING" in log and log["DENSORT_TIMING"]["status_dropped"][-1] == 0
    from densort.design import lmi

    beta = lmi.beta_from_engine_log(log_path)  # beta sized from an engine log
    assert beta.shape == (6,) and np.all(np.isfinite(beta)) and np.all(beta > 0)
    assert beta[1] > 1.0  # joint 2 carries the 1 kg payload the model lacks
    from densort.cli import main

    # torque injection: the engine applies gains over LCM with its config's law (gains_t
    # carries no injection setting yet), the dissertation's here
    assert (
        main(
            ["lmi", "design", "-o", str(tmp_path / "g.yaml"), "--injection", "torque", "--beta-from-log", str(log_path)]
        )
        == 0
    )
    from densort.viz.plots import plot_log

    paths = plot_log(log_path, tmp_path / "plots")
    assert all(p.stat().st_size > 5000 for p in paths)


# ---------------------------------------------------------------- hostile input
def _setpoint(q, duration):
    m = setpoint_t()
    m.q, m.duration = list(map(float, q)), float(duration)
    return m


def _command(command, controller=0):
    c = command_t()
    c.command, c.controller = command, controller
    return c


@pytest.mark.process
@need_netns
def test_hostile_input_is_refused_with_reasons_and_the_engine_keeps_publishing(procs, client):
    eng = procs.engine(quiet=False)
    client.acquire()

    def refused_with(data, channel, code):
        """Bytes that cannot name a client: refused without a reply; the status counter tells."""
        before = client.status()
        client.publish_raw(channel, data)
        s = client.wait_for(lambda st: st.refusals > before.refusals, 2.0)
        assert s.last_refusal == code, (channel, s.last_refusal, code)

    def answered(kind, msg, code):
        """A valid, signed request the engine's checks refuse: its own reply names the reason."""
        with pytest.raises(Refused) as e:
            client._request(kind, msg, kind, True, 2.0)
        assert e.value.code == code, (kind, e.value.code, code)

    good = client.sign("DENSORT_SETPOINT", _setpoint(START, 1.0))
    refused_with(b"\x00" * 8 + good[8:], "DENSORT_SETPOINT", 1)  # wrong fingerprint
    refused_with(good[:-5], "DENSORT_SETPOINT", 1)  # truncated
    refused_with(good + b"extra bytes", "DENSORT_SETPOINT", 2)  # oversized
    refused_with(struct.pack(">Q", 0xAF938A9F28D29A15) + bytes(72), "DENSORT_SETPOINT", 31)  # densort 0.1's type
    answered("setpoint", _setpoint([0, 0, np.nan, 0, 0, 0], 1.0), 3)
    answered("setpoint", _setpoint([0, 0, np.inf, 0, 0, 0], 1.0), 3)
    answered("setpoint", _setpoint(np.radians([0, 0, 10, 0, 0, 0]), 1.0), 4)
    answered("setpoint", _setpoint(START, -1.0), 5)
    answered("command", _command(1, 9), 6)  # unknown controller id
    answered("command", _command(42), 7)
    g = gains_t()
    g.kp, g.kv, g.ki = [1.0] * 6, [1.0] * 6, [100.0] * 6  # fails Routh
    g.f_eps, g.f_e, g.f_ed, g.alpha, g.beta, g.boundary_layer = [1.73] * 6, [2.05] * 6, [0.9] * 6, [1] * 6, [1] * 6, 0.1
    answered("gains", g, 8)
    g.force = True
    answered("gains", g, 30)  # force: not allowed by this config
    with pytest.raises(Refused, match="outside the joint limits"):
        client.move(np.radians([0, 0, 170, 0, 0, 0]), 1.0)

    # A flood of 10,000 signed setpoints per second for 3 s from the lease holder,
    # valid targets, and one controller command in the middle: every cycle still
    # published, a late setpoint applied, the command applied.
    n_before = client.received
    cyc_before = client.status().cycle
    t0 = time.monotonic()
    k, cmd_seq = 0, []
    rng = np.random.default_rng(0)
    lo, hi = np.radians([-30, -30, 60, -30, -30, -30]), np.radians([30, 30, 120, 30, 30, 30])
    while time.monotonic() - t0 < 3.0:
        for _ in range(100):
            k += 1
            client._send("setpoint", _setpoint(rng.uniform(lo, hi), 0.5))
        if len(cmd_seq) < 2 and time.monotonic() - t0 > 1.5:  # mid-flood, twice: UDP may drop one datagram
            cmd_seq.append(client._send("command", _command(1, 3)))
        pace_on_cycles(client, 10)  # 100 setpoints per 10 engine cycles: 10 kHz on the engine's clock
    rate = k / (time.monotonic() - t0)
    # a setpoint sent after the flood is the one that wins, with its own reply
    s = client.move(np.radians([5, 5, 95, 5, 5, 5]), 0.5)
    print(f"flood: {k} setpoints at {rate:.0f}/s")
    s = client.wait_for(lambda st: st.controller == 3, 2.0)
    assert s.state in (1, 2)
    cycles = s.cycle - cyc_before
    received = client.received - n_before
    assert received >= 0.97 * cycles, (received, cycles)  # our own subscriber under flood load
    assert client.bad_messages == 0  # every status verified
    assert eng.poll() is None  # alive
    assert procs.stop(eng) == 0
    import re

    summary = re.search(r"stopped after (\d+) cycles \((\d+) status published, (\d+) dropped", eng.stderr.read())
    assert summary, "no stop summary from the engine"
    ran, published, dropped = map(int, summary.groups())
    assert published == ran and dropped == 0  # the engine published every cycle, flood or not


# ---------------------------------------------------------------- a dead client
@pytest.mark.process
@need_netns
def test_a_killed_client_loses_the_lease_the_engine_holds_and_a_new_client_resumes(procs, client, tmp_path):
    eng = procs.engine()
    client.status()
    script = tmp_path / "mover.py"
    script.write_text(
        textwrap.dedent(f"""
        import numpy as np, signal
        from densort.link.client import Client
        c = Client({URL!r})
        c.move(np.radians([45, 45, 135, 45, 45, 45]), 3.0, wait=False)
        print("moving", flush=True)
        signal.pause()   # until the test kills it
    """)
    )
    mover = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert mover.stdout.readline().strip() == "moving"
    s = client.wait_for(lambda st: st.moving and st.lease_holder != 0, 2.0)
    holder = s.lease_holder
    mover.kill()
    mover.wait()
    # no renewal for the lease timeout (0.5 s): the engine HOLDs, well before the 3 s move would end
    s = client.wait_for(lambda st: st.state == 3 and st.lease_holder == 0, 2.0)
    s = client.wait_for(lambda st: not st.moving, 2.0)  # the natural stop ended
    assert np.abs(np.degrees(np.array(s.q) - MOVED)).max() > 5.0  # stopped on the way
    assert s.state == 3
    # a new client takes the free lease and resumes: the interrupted target is re-issued
    client.acquire()
    assert client.wait_for(lambda st: st.lease_holder == client.client_id, 1.0).lease_holder != holder
    client.resume()
    s = client.wait_for(lambda st: st.moving, 2.0)
    s = client.wait_for(lambda st: not st.moving and st.state == 1, 8.0)
    assert np.abs(np.degrees(np.array(s.target) - MOVED)).max() < 1e-9
    assert procs.stop(eng) == 0


# ---------------------------------------------------------------- e-stop latch
@pytest.mark.process
@need_netns
def test_estop_latches_until_reset(procs, client):
    procs.engine()
    c0 = client.status().cycle
    client.move(MOVED, 3.0, wait=False)
    client.wait_for(lambda st: st.moving and st.cycle >= c0 + 500, 5.0)
    client.estop()
    s = client.wait_for(lambda st: st.state == 5, 1.0)
    assert s.fault_code == 24 and all(t == 0 for t in s.tau_cmd)
    with pytest.raises(Refused, match="not allowed in the current state"):
        client.move(START, 1.0)
    c1 = client.status().cycle
    assert client.wait_for(lambda st: st.cycle >= c1 + 300, 2.0).state == 5  # still latched
    client.reset()
    client.wait_for(lambda st: st.state == 1, 1.0)
    client.move(START, 1.0)


# ---------------------------------------------------------------- virtual clock
@pytest.mark.process
@need_netns
def test_virtual_clock_engine_is_bit_identical_to_the_in_process_simulation(procs, tmp_path):
    cfg = tmp_path / "virtual.yaml"
    d = densort.data_path
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {d("scenarios/thesis.yaml")}
        gains: {d("gains/thesis.yaml")}
        controller: ctpid_vs
        start_q_deg: [0, 0, 90, 0, 0, 0]
        schedule:
          - {{t: 0.5, q_deg: [45, 45, 135, 45, 45, 45], duration: 1.0}}
          - {{t: 1.2, q_deg: [10, -20, 100, 30, -40, 60], duration: 1.0}}
    """)
    )
    duration = 3.0
    log_path = tmp_path / "virtual.lcmlog"
    # lcm-logger at real-time priority: at 5000 cycles per wall second LCM 1.5's logger keeps up on a
    # quiet machine (Debian's 1.3 dropped above ~1 kHz); at normal priority on a loaded one it kept 1338 of 3000
    logger = procs.logger(log_path, realtime=True)
    eng = procs.engine(cfg, clock="virtual", duration=duration, extra=["--max-rate", "5000"], quiet=False)
    assert eng.wait(60) == 0
    assert "3000 status published, 0 dropped" in eng.stderr.read()  # the engine published every cycle
    procs.stop_logger(logger)
    st = read_log(log_path)["DENSORT_STATUS"]
    # the reference: the same Engine in-process (densort.Engine, virtual clock)
    with densort.Engine(cfg) as local:
        ref = local.run(duration - 1e-3).log()  # cycles 0 .. 2999, as the process ran
    cyc = st["cycle"]
    assert len(ref["cycle"]) == 3000 and np.array_equal(ref["cycle"], np.arange(3000))
    # The claim is bit identity on every cycle the logger kept (the engine published all 3000, above);
    # what the logger keeps is the logger's: at least half, spread over the whole run.
    assert len(cyc) >= 0.5 * len(ref["cycle"]), (len(cyc), len(ref["cycle"]))
    assert cyc.min() < 100 and cyc.max() > 2900 and np.diff(cyc).max() < 300, (cyc.min(), cyc.max())
    for field in ("q", "qd", "q_ref", "qd_ref", "tau_cmd", "Y", "e", "current_cmd", "state", "moving", "utime"):
        np.testing.assert_array_equal(st[field], ref[field][cyc], err_msg=field)


# ---------------------------------------------------------------- NN + VS in the engine
@pytest.mark.process
@need_netns
def test_nn_vs_selectable_and_network_swapped_at_run_time(procs, client, tmp_path):
    d = densort.data_path
    cfg = tmp_path / "nn.yaml"
    cfg.write_text(
        f"scenario: {d('scenarios/thesis.yaml')}\ngains: {d('gains/thesis.yaml')}\n"
        f"controller: ctpid\nstart_q_deg: [0, 0, 90, 0, 0, 0]\nnetwork: {d('nn/default.json')}\n"
    )
    procs.engine(cfg)
    client.status()
    client.select_controller("nn_vs")  # law 4 selectable at run time
    client.move(np.radians([20, 20, 110, 20, 20, 20]), 1.0)
    bad = tmp_path / "corrupt.json"
    bad.write_text(d("nn/default.json").read_text()[:3000])
    with pytest.raises(Refused, match="network file refused"):
        client.load_network(bad)
    s = client.status()
    assert s.controller == 4 and s.state in (1, 2)  # the running controller keeps running
    r = client.load_network(d("nn/thesis.json"))  # swapped in atomically between two cycles
    s = client.wait_for(lambda st: st.last_network_seq == r.seq, 2.0)
    assert s.controller == 4
    end = client.move(START, 1.0)
    assert end.state in (1, 2) and np.isfinite(end.tau_cmd).all()


def test_a_network_for_an_engine_without_the_nn_law_names_that_cause():
    """An engine whose config names no network has no NN + VS law to swap a
    network into: the refusal says that (no_network_law), not "file refused",
    which would send the user to inspect a file that is fine."""
    with densort.Engine("engine/thesis.yaml") as eng:
        with pytest.raises(Refused, match="no NN \\+ VS law") as err:
            eng.load_network(densort.data_path("nn/default.json"))
        assert err.value.code == densort.control.reasons.CODES["no_network_law"]


# ---------------------------------------------------------------- the CLI verbs, as a user types them
@pytest.mark.process
@need_netns
def test_cli_verbs_drive_the_engine(procs, tmp_path):
    procs.engine()
    exe = [sys.executable, "-m", "densort.cli"]

    def run(*args):
        r = subprocess.run(exe + list(args) + ["--url", URL], capture_output=True, text=True, timeout=60)
        return r.returncode, r.stdout + r.stderr

    rc, out = run("move", "20", "20", "110", "20", "20", "20", "--duration", "0.5")
    assert rc == 0 and "HOLDING" in out, out
    gains = tmp_path / "designed.yaml"
    from densort.cli import main

    assert (
        main(["lmi", "design", "-o", str(gains), "--injection", "torque", "--beta", "2", "20", "20", "2", "6.67", "4"])
        == 0
    )
    rc, out = run("gains", str(gains))
    assert rc == 0 and "gains applied" in out, out
    rc, out = run("controller", "ctpid_vs")
    assert rc == 0 and "controller ctpid_vs" in out, out
    rc, out = run("estop")
    assert rc == 0 and "ESTOP" in out, out
    rc, out = run("move", "0", "0", "90", "0", "0", "0")
    assert rc == 1 and "not allowed in the current state" in out, out
    rc, out = run("reset")
    assert rc == 0 and "HOLDING" in out, out
    rc, out = run("move", "0", "0", "170", "0", "0", "0")
    assert rc == 1 and "outside the joint limits" in out, out
    rc, out = run("status")
    assert rc == 0 and "refusals" in out, out


@pytest.mark.process
@need_netns
def test_client_record_is_what_the_engine_sent(procs, client, tmp_path):
    """Client.record(): every status received while recording, in order, the same bytes'
    values lcm-logger wrote for those cycles; nothing after the block; at most max_messages."""
    log_path = tmp_path / "rec.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine()
    client.status()
    with client.record() as rec:
        client.move(MOVED, 0.5)
    n = len(rec)
    st = rec.arrays()
    with client.record(max_messages=10) as small:
        c = client.status().cycle
        client.wait_for(lambda s: s.cycle >= c + 50)
    assert len(small) == 10 and small.dropped >= 40
    assert len(rec) == n  # the listener is gone after the block
    assert n > 400 and (np.diff(st["cycle"]) > 0).all()  # 0.5 s at 1 kHz, in order
    assert (st["recv_utime"] >= st["utime"]).all()  # received after the engine stamped it
    assert st["q"].shape == (n, 6) and not st["moving"][-1]
    assert procs.stop(eng, signal.SIGTERM) == 0
    procs.stop_logger(logger)
    logged = read_log(log_path)["DENSORT_STATUS"]
    common, i, j = np.intersect1d(st["cycle"], logged["cycle"], return_indices=True)
    assert len(common) > 0.95 * n
    for k in ("q", "q_ref", "e", "tau_cmd", "utime", "state"):
        np.testing.assert_array_equal(st[k][i], logged[k][j], err_msg=k)
    with pytest.raises(ValueError, match="no status received"):
        client.record().arrays()
