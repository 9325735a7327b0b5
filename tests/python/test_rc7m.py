"""The RC7M drives against densort-rc7m-emu over real sockets (issue 7):
tracking over the current stream (UDP and TCP) within the in-process bounds,
b-CAP slave-mode position streaming, E_BUF_FULL resends, the missed-cycle
error and ClearError recovery, a killed / frozen emulator, injected frame
loss, delay, duplicates, reordering and corruption, e-stop, and the
emulator's watchdog when the engine dies."""
import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

import densort
from densort import _core
from densort.client import Refused
from densort.logs import read_log

from engine_procs import emulator_binary, engine_binary, need_netns

START = np.radians([0, 0, 90, 0, 0, 0])
MOVED = np.radians([45, 45, 135, 45, 45, 45])
STREAM_CFG = densort.data_path("engine/stream.yaml")
BCAP_CFG = densort.data_path("engine/bcap.yaml")
# Tests that are not about the watchdog give it room: on this shared VM a
# single vCPU stalls for several ms now and then (docs/rc7m.md).
LOOSE_WATCHDOG = ["--watchdog-ms", "100"]
EMU_RT = ["--realtime"]  # SCHED_FIFO 80 + mlockall, as the engine


@pytest.fixture(autouse=True)
def _stream_key(tmp_path_factory, monkeypatch):
    """The stream link's shared key (docs/rc7m.md): one private key file for
    these tests, handed to the engine and the emulator through DENSORT_KEY_FILE
    (their default key path), so no test reads or creates the user's own key."""
    path = tmp_path_factory.getbasetemp() / "rc7m-key"
    if not path.exists():
        path.write_text(os.urandom(32).hex() + "\n")
        path.chmod(0o600)
    monkeypatch.setenv("DENSORT_KEY_FILE", str(path))
    return path


def stats(path):
    return json.loads(open(path).read())


def config_with(tmp_path, base, name, extra: str):
    p = tmp_path / name
    text = open(base).read()
    for sub in ("scenarios/", "gains/"):
        text = text.replace(f" {sub}", f" {densort.data_path(sub.rstrip('/'))}/")
    p.write_text(text + "\n" + extra)
    return p


# ---------------------------------------------------------------- no network needed
def test_emulator_help_and_bad_arguments(tmp_path):
    out = subprocess.run([emulator_binary(), "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--watchdog-ms" in out.stdout and "--drop P" in out.stdout
    r = subprocess.run([emulator_binary(), "--config", str(STREAM_CFG), "--drop", "1.5"], capture_output=True, text=True)
    assert r.returncode == 2 and "--drop must be a number in [0" in r.stderr
    r = subprocess.run([emulator_binary(), "--config", str(tmp_path / "missing.yaml")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.yaml" in r.stderr


def test_emulator_dies_and_freezes_on_request(tmp_path):
    t0 = time.monotonic()
    r = subprocess.run([emulator_binary(), "--config", str(STREAM_CFG), "--quiet", "--stream-port", "0", "--bcap-port", "0",
                        "--die-after", "0.3"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 3 and r.stdout.startswith("ready") and "ticks" not in r.stdout  # abrupt: no stats
    assert time.monotonic() - t0 < 5
    r = subprocess.run([emulator_binary(), "--config", str(STREAM_CFG), "--quiet", "--stream-port", "0", "--bcap-port", "0",
                        "--duration", "0.5", "--freeze-after", "0.2", "--freeze-for", "0.5", "--stats", str(tmp_path / "s.json")],
                       capture_output=True, text=True, timeout=10)
    s = stats(tmp_path / "s.json")
    assert r.returncode == 0 and s["ticks"] == 500 and s["wall_s"] >= 0.95   # 0.5 s of ticks + 0.5 s frozen
    assert 500.0 <= s["max_tick_gap_ms"] < 1000.0 * s["wall_s"]   # the 0.5 s freeze is the longest gap between ticks


@pytest.mark.parametrize("args,message", [
    (["--drive", "bogus"], "drive 'bogus': expected sim, stream+udp://HOST:PORT"),
    (["--drive", "stream+udp://127.0.0.1:99999"], "port must be 1..65535"),
    (["--drive", "stream+sctp://127.0.0.1:5010"], "transport must be 'udp' or 'tcp'"),
    (["--drive", "bcap+udp://127.0.0.1:5007"], "torque controllers are refused"),   # stream.yaml runs ctpid_vs
])
def test_engine_refuses_a_bad_drive_url_naming_it(args, message):
    r = subprocess.run([engine_binary(), "--config", str(STREAM_CFG)] + args, capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and message in r.stderr, r.stderr


@pytest.mark.parametrize("edit,field", [
    (("mode: 0x102", "mode: 0x999"), "drive.mode"),
    (("type: bcap", "type: profibus"), "drive.type"),
    (("port: 5007", "port: 70000"), "drive.port"),
    (("period_ms: 1", "period_ms: 4"), "drive.period_ms"),
])
def test_bad_drive_fields_in_a_config_are_refused_by_name(tmp_path, edit, field):
    cfg = config_with(tmp_path, BCAP_CFG, "bad.yaml", "")
    cfg.write_text(cfg.read_text().replace(*edit))
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        _core.check_engine_config(str(cfg))


def test_engine_refuses_torque_controllers_on_bcap_in_its_config(tmp_path):
    bad = config_with(tmp_path, BCAP_CFG, "bad.yaml", "")
    bad.write_text(bad.read_text().replace("controller: position", "controller: ctpid_vs"))
    with pytest.raises(ValueError, match="torque controllers are refused"):
        _core.check_engine_config(str(bad))


@need_netns
def test_engine_without_its_rc7m_exits_4_naming_the_peer(procs):
    eng = procs.engine(STREAM_CFG, extra=["--drive", "stream+udp://127.0.0.1:9"], quiet=False)
    _, err = eng.communicate(timeout=20)
    assert eng.returncode == 4 and "no authenticated state frame from udp://127.0.0.1:9" in err


# ---------------------------------------------------------------- tracking
@need_netns
@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_stream_drive_tracks_the_thesis_moves_like_the_in_process_drive(procs, tmp_path, transport):
    """CT + PID + VS, 2 s moves out and back over the stream drive, against the
    same config run in-process (lock-step). Latency: the command computed from
    RC7M tick k is applied at tick k+1, as in-process, and a cycle without a
    fresh state holds the reference. What differs is the VM's timing: when it
    holds up the engine for n ms while the RC7M side ticks on, the last command
    (its VS term at +-beta) acts n ms longer. Measured (docs/rc7m.md): runs
    without such a hold agree with in-process within 0.05 deg; a 3-6 ms hold
    adds up to +1.4 deg on joint 5. Margin: every peak within the in-process
    peak + 1.5 deg and under 3 deg (SPEC on hardware: < 2.5 deg). A run that
    misses it after the VM held the engine for >= 3 periods says nothing about
    the drive (an RT kernel would not): it is run again, at most 3 times in
    all, and each attempt's hold is printed."""
    cfg = config_with(tmp_path, STREAM_CFG, "moves.yaml",
                      "schedule:\n  - {t: 1.0, q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0}\n"
                      "  - {t: 4.5, q_deg: [0, 0, 90, 0, 0, 0], duration: 2.0}\n")
    ref = _core.simulate_engine_config(str(cfg), 8.0)
    ref_peak = np.degrees(np.abs(ref["e"])).max(axis=0)
    for attempt in range(3):
        log_path = tmp_path / f"stream{attempt}.lcmlog"
        logger = procs.logger(log_path)
        emu, sport, _ = procs.emulator(cfg, extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json",
                                       stream=transport, bcap="off")
        eng = procs.engine(cfg, duration=8.0, extra=["--drive", f"stream+{transport}://127.0.0.1:{sport}", "--realtime"],
                           pin=True)
        assert eng.wait(40) == 0
        time.sleep(0.3)
        procs.stop(logger)
        procs.stop(emu)
        st = read_log(log_path)["DENSORT_STATUS"]
        assert (st["drive"] == 2).all() and (st["state"] != 4).all()
        peak = np.degrees(np.abs(st["e"])).max(axis=0)
        hold = 1 + int(np.diff(st["drive_lost"].astype(np.int64)).max())   # longest run of RC7M ticks on one command
        ok = (peak < ref_peak + 1.5).all() and (peak < 3.0).all()
        print(f"{transport} attempt {attempt}: peaks {peak.round(3)} deg, in-process {ref_peak.round(3)}; "
              f"longest hold {hold} periods; fresh {st['drive_fresh'].mean():.4f}, lost {st['drive_lost'][-1]}, "
              f"missed {st['drive_missed'][-1]}")
        if ok or hold < 3:
            break
    assert ok, (peak, ref_peak, hold)
    ref_final = np.degrees(np.abs(ref["e"][-1]))
    assert (np.degrees(np.abs(st["e"][-1])) < ref_final + 1.0).all()   # settling back at the start pose, 1.5 s after
    assert st["drive_fresh"].mean() > 0.99
    assert st["drive_rejected"][-1] == 0
    # Table 6.1, written out here (SPEC §1), not read from the drive file:
    # tau = G Kt i on every cycle, and the angles that crossed the socket sit on
    # the encoder grid (counts per degree)
    gkt = np.array([120, 160, 120, 100, 100, 100]) * np.array([0.38, 0.38, 0.22, 0.21, 0.21, 0.21])
    counts_per_deg = np.array([43690.66667, 58254.22222, 43690.66667, 36408.88889, 36408.88889, 36408.88889])
    np.testing.assert_allclose(st["current_cmd"] * gkt, st["tau_cmd"], rtol=1e-12, atol=1e-12)
    counts = np.degrees(st["q"]) * counts_per_deg
    assert np.abs(counts - np.round(counts)).max() < 1e-4
    s = stats(tmp_path / "emu.json")
    assert s["stream"]["out_of_order_applied"] == 0 and s["stream"]["corrupt"] == 0
    assert s["stream"]["applied"] > 7900 and not s["motor_on"]  # the engine's exit cut motor power


@need_netns
@pytest.mark.parametrize("controller", ["rc7m", "rc8"])
def test_bcap_position_streaming_follows_the_quintic_reference(procs, client, tmp_path, controller):
    """RC7M: joint async slave mode 0x102 at 1 ms; RC8: the same mode at its 8 ms
    slave cycle (one target per 8 engine cycles, interpolated by the controller)."""
    cfg, emu_extra, bound = BCAP_CFG, [], 0.5
    if controller == "rc8":
        cfg = config_with(tmp_path, BCAP_CFG, "rc8.yaml", "")
        cfg.write_text(cfg.read_text().replace("controller: rc7m", "controller: rc8").replace("float32: true", "float32: false")
                       .replace("period_ms: 1", "period_ms: 8"))
        emu_extra, bound = ["--controller", "rc8"], 1.5   # an 8 ms cycle of interpolation latency
    emu, _, bport = procs.emulator(cfg, extra=EMU_RT + emu_extra, stats=tmp_path / "emu.json", stream="off")
    log_path = tmp_path / "bcap.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    s = client.status()
    assert s.drive == 3 and s.controller == 5 and s.state == 1
    for name in ("ctpid", "ctpid_vs", "ct"):                   # torque laws: refused, with the reason
        with pytest.raises(Refused) as r:
            client.select_controller(name)
        assert r.value.code == 13
    with pytest.raises(Refused) as r:
        client.set_gains(file=str(densort.data_path("gains/thesis.yaml")))
    assert r.value.code == 13
    client.move(MOVED, 2.0)
    done = client.wait_for(lambda st: np.abs(np.degrees(np.array(st.q) - MOVED)).max() < 0.05, 3.0)
    assert done.state == 1, (done.fault_code, hex(done.drive_error))
    assert procs.stop(eng, signal.SIGTERM) == 0
    time.sleep(0.3)
    procs.stop(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    moving = st["moving"].astype(bool)
    e = np.degrees(np.abs(st["q"] - st["q_ref"]))
    print(f"b-CAP {controller}: peak |q - q_ref| while moving {e[moving].max(axis=0).round(3)} deg")
    assert moving.sum() > 1900
    assert (e[moving].max(axis=0) < bound).all()               # the servo lags the reference by about a slave cycle
    assert (np.abs(st["tau_cmd"]) == 0).all()                  # no torque on this drive
    s = stats(tmp_path / "emu.json")
    assert s["bcap"]["moves"] > (2000 if controller == "rc7m" else 250) and s["bcap"]["malformed"] == 0
    assert s["bcap"]["slave_mode"] == -1 and not s["bcap"]["motor"]  # clean shutdown: slave mode left, motor off


@need_netns
def test_bcap_buffer_full_is_resent_and_tracking_goes_on(procs, client, tmp_path):
    """Mode 0 (0x002, 3-slot queue): the emulator's servo skips 5 ticks every
    0.25 s, the queue fills, slvMove gets E_BUF_FULL and the drive resends.
    A refused cycle brings no position, so the next one comes several periods
    later: the velocity estimate must use that step (DriveState::age), not one
    period, or the late sample reads as a spike (2.7x through the filter, which
    tripped the velocity limit, fault 21, in CI run 9)."""
    cfg = config_with(tmp_path, BCAP_CFG, "mode0.yaml", "")
    cfg.write_text(cfg.read_text().replace("mode: 0x102", "mode: 0x002"))
    emu, _, bport = procs.emulator(cfg, extra=EMU_RT + ["--bcap-hiccup-every", "0.25", "--bcap-hiccup-ticks", "5"],
                                   stats=tmp_path / "emu.json", stream="off")
    log_path = tmp_path / "mode0.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    client.status()
    client.move(MOVED, 1.5)
    s = client.wait_for(lambda st: st.drive_resends > 0 or st.state == 4, 3.0)
    assert s.drive_resends > 0
    # Mode 0 on two free-running clocks: a cycle lost to a stall of the engine's
    # process can empty the queue (0x84201482, docs/rc7m.md); anything else is a bug.
    if s.state != 4:
        s = client.wait_for(lambda st: st.state == 4 or
                            (not st.moving and np.abs(np.degrees(np.array(st.q) - MOVED)).max() < 0.05), 3.0)
    assert s.state == 1 or (s.fault_code == 23 and s.drive_error == 0x84201482), (s.state, s.fault_code, hex(s.drive_error))
    procs.stop(eng, signal.SIGTERM)
    time.sleep(0.3)
    procs.stop(logger)
    procs.stop(emu)
    st = stats(tmp_path / "emu.json")
    print(f"b-CAP mode 0: engine state {s.state}, emulator {st['bcap']}")
    assert st["bcap"]["e_buf_full"] > 0 and st["bcap"]["s_buf_full"] > 0
    assert st["bcap"]["speed_errors"] == 0                       # no target was skipped
    # The estimate after refused cycles: the move's peak is 56 deg/s, the trip
    # level 1.2 qd_max (225-504 deg/s). Read as one period late samples gave
    # 0.65-0.75 of it on joint 2 in every run (and > 1 in CI); with the real
    # step 0.32-0.36 (the rest is the servo catching up after each hiccup).
    log = read_log(log_path)["DENSORT_STATUS"]
    trip = 1.2 * _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml"))).plant.qd_max  # Supervisor
    ratio = np.abs(log["qd"]).max(axis=0) / trip
    print(f"b-CAP mode 0: peak |qd| / trip level {ratio.round(2)}, resends {log['drive_resends'].max()}")
    assert log["drive_resends"].max() > 0 and (ratio < 0.5).all(), ratio


@need_netns
def test_bcap_missed_cycle_faults_with_the_hresult_and_clear_error_recovers(procs, client, tmp_path):
    """Mode 2 (0x202): the engine is frozen for 50 ms, the queue runs dry, the
    emulator raises 0x84201482 and leaves slave mode; the engine faults with
    the code; RESET runs ClearError + Motor + slvChangeMode and streaming resumes."""
    cfg = config_with(tmp_path, BCAP_CFG, "mode2.yaml", "")
    cfg.write_text(cfg.read_text().replace("mode: 0x102", "mode: 0x202"))
    emu, _, bport = procs.emulator(cfg, extra=EMU_RT, stats=tmp_path / "emu.json", stream="off")
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    client.status()
    eng.send_signal(signal.SIGSTOP)
    time.sleep(0.05)
    eng.send_signal(signal.SIGCONT)
    s = client.wait_for(lambda st: st.state == 4, 3.0)
    assert s.fault_code == 23 and s.drive_error == 0x84201482
    client.reset()
    s = client.wait_for(lambda st: st.state == 1 and st.drive_fresh and st.drive_error == 0, 3.0)
    received = s.drive_received
    # streaming again: replies keep coming (200 of them; the time that takes is
    # the VM's business). Mode 2 on two free-running clocks may run dry again
    # later (docs/rc7m.md); then it is the same code, never anything else.
    s = client.wait_for(lambda st: st.state == 4 or st.drive_received - received > 200, 5.0)
    assert (s.state == 1 and s.drive_received - received > 200) or (s.state == 4 and s.drive_error == 0x84201482), \
        (s.state, hex(s.drive_error), s.drive_received - received)
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    st = stats(tmp_path / "emu.json")
    assert st["bcap"]["delay_errors"] >= 1 and st["bcap"]["clear_errors"] >= 1


# ---------------------------------------------------------------- link faults
def _faults_log(procs, tmp_path, action, transport="udp"):
    """Engine (CT+PID+VS, holding) on the emulator; `action(emu)` at 1.5 s;
    returns the status records of the engine's log."""
    log_path = tmp_path / "fault.lcmlog"
    logger = procs.logger(log_path)
    emu, sport, _ = procs.emulator(extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json",
                                   stream=transport, bcap="off")
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+{transport}://127.0.0.1:{sport}", "--realtime"], pin=True)
    time.sleep(1.5)
    action(emu)
    time.sleep(0.5)
    assert eng.poll() is None                                   # the engine survives a dead peer
    procs.stop(eng, signal.SIGTERM)
    time.sleep(0.3)
    procs.stop(logger)
    return read_log(log_path)["DENSORT_STATUS"]


def _last_fresh_then_fault(st):
    fresh = st["drive_fresh"].astype(bool)
    fault = np.flatnonzero(st["state"] == 4)
    assert len(fault), "the engine never left the running states"
    k_fault = fault[0]
    k_fresh = np.flatnonzero(fresh[:k_fault])[-1]
    return st["cycle"][k_fresh], st["cycle"][k_fault], st["fault_code"][k_fault], k_fresh, k_fault


@need_netns
@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_killed_emulator_faults_the_engine_within_2_cycles(procs, tmp_path, transport):
    st = _faults_log(procs, tmp_path, lambda emu: emu.send_signal(signal.SIGKILL), transport)
    c_fresh, c_fault, code, _, _ = _last_fresh_then_fault(st)
    print(f"{transport}: last fresh state at cycle {c_fresh}, DRIVE_LINK_LOST at cycle {c_fault}")
    assert code == 26 and c_fault - c_fresh <= 2


@need_netns
def test_frozen_emulator_is_noticed_at_once_and_faults_after_max_misses(procs, tmp_path):
    st = _faults_log(procs, tmp_path, lambda emu: emu.send_signal(signal.SIGSTOP))
    c_fresh, c_fault, code, k_fresh, k_fault = _last_fresh_then_fault(st)
    # noticed: the very next cycle reports no fresh state, with the miss count
    assert st["cycle"][k_fresh + 1] - c_fresh == 1 and not st["drive_fresh"][k_fresh + 1]
    assert st["drive_misses"][k_fresh + 1] == 1
    # safe state after max_misses (10) consecutive misses, with the reason
    assert code == 26 and c_fault - c_fresh == 10
    assert st["drive_misses"][k_fault] == 10
    assert (st["tau_cmd"][k_fault:] == 0).all()                 # motors off from the fault on


@need_netns
@pytest.mark.parametrize("what,args", [
    ("drop", ["--drop", "0.1"]),
    ("delay", ["--delay-ms", "2"]),
    ("duplicate", ["--duplicate", "0.1"]),
    ("reorder", ["--reorder", "0.1"]),
    ("corrupt", ["--corrupt", "0.1"]),
])
def test_injected_misbehaviour_is_counted_and_never_applied_out_of_order(procs, client, tmp_path, what, args):
    """The link under loss, delay, duplicates, reordering and corruption. The
    controller is CT + PID: the subject is the link, and the dissertation's
    pure-sign VS term (boundary layer 1e-13, beta 6.67 N m on joint 5) chatters
    at +-beta from the first cycle on this drive; a lost command frame holds
    that for an extra tick, and in about 1 run in 25 at 10 % loss (and in every
    run at 2 ms delay each way) the chatter grows until the supervisor's
    velocity limit stops the arm (21): docs/rc7m.md."""
    cfg = config_with(tmp_path, STREAM_CFG, "ctpid.yaml", "")
    cfg.write_text(cfg.read_text().replace("controller: ctpid_vs", "controller: ctpid"))
    emu, sport, _ = procs.emulator(cfg, extra=EMU_RT + ["--watchdog-ms", "50", "--seed", "7"] + args,
                                   stats=tmp_path / "emu.json", bcap="off")
    eng = procs.engine(cfg, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    client.status()
    client.move(np.radians([10, 10, 100, 10, 10, 10]), 1.0, wait=False)
    time.sleep(2.0)
    s = client.status()
    assert eng.poll() is None
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")["stream"]
    print(f"{what}: engine state {s.state} fault {s.fault_code} rejected {s.drive_rejected} lost {s.drive_lost} "
          f"missed {s.drive_missed}; emulator {e}")
    assert e["out_of_order_applied"] == 0
    assert s.controller == 2 and s.state in (1, 2), (s.state, s.fault_code)  # still running, on every injection
    if what == "drop":
        assert e["inject_in"]["dropped"] > 100 and e["inject_out"]["dropped"] > 100
        assert s.drive_lost > 100                                # counted by sequence gaps
        assert 0 < s.drive_missed                                # 10 % loss alone never reaches 10 consecutive misses
    if what == "delay":
        assert e["inject_out"]["delayed"] > 1000
    if what == "duplicate":
        assert s.drive_rejected > 100 and e["stale"] > 100       # duplicates seen and dropped on both sides
    if what == "reorder":
        assert s.drive_rejected > 50 and e["stale"] > 50         # overtaken frames are never used
    if what == "corrupt":
        assert s.drive_rejected > 100 and e["corrupt"] > 100     # CRC catches them


# ---------------------------------------------------------------- RC7M-side safety
@need_netns
def test_killed_engine_makes_the_watchdog_cut_motor_power_within_3_ms(procs, client, tmp_path):
    emu, sport, _ = procs.emulator(extra=EMU_RT, stats=tmp_path / "emu.json", bcap="off")  # default 3 ms
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    s = client.wait_for(lambda st: st.drive == 2 and st.drive_fresh, 5.0)
    eng.send_signal(signal.SIGKILL)
    eng.wait()
    time.sleep(0.3)
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")
    print(f"watchdog: {e['stream']}")
    assert e["watchdog_ms"] == 3.0
    assert e["stream"]["watchdog_trips"] >= 1 and 1 <= e["stream"]["last_trip_ticks"] <= 3
    assert not e["motor_on"]


@need_netns
def test_estop_input_faults_the_engine_and_needs_release_and_reset(procs, client, tmp_path):
    emu, sport, _ = procs.emulator(extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", bcap="off")
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    client.wait_for(lambda st: st.drive_fresh, 5.0)
    emu.send_signal(signal.SIGUSR1)                            # press
    s = client.wait_for(lambda st: st.state == 4, 2.0)
    assert s.fault_code == 23 and s.drive_error == 0x45530000  # "ES"
    client.reset()
    time.sleep(0.1)
    assert client.status().state == 4                           # still pressed: the fault comes back
    emu.send_signal(signal.SIGUSR2)                            # release
    time.sleep(0.05)
    client.reset()                                              # the drive sends ACKs: the latch clears
    s = client.wait_for(lambda st: st.state == 1 and st.drive_error == 0, 2.0)
    client.move(np.radians([10, 10, 100, 10, 10, 10]), 1.0)
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    assert stats(tmp_path / "emu.json")["stream"]["estops"] == 1


# ---------------------------------------------------------------- the frame, from the docs' tables
# An independent implementation of docs/rc7m.md's byte layout (struct + zlib.crc32),
# as a lab would write its RC7M side: it checks the docs against the emulator.
import socket  # noqa: E402
import struct  # noqa: E402
import zlib  # noqa: E402

import hmac  # noqa: E402

# version 2: magic, version, joints, seq, flags, current, q_target, kp, ki, kd, session, dq; then the MAC
CMD = struct.Struct("<IHHII6d6d6d6d6dQ6d")
# magic, version, joints, seq, ack, flags, watchdog_us, q, current, status, error, session; then the MAC
STATE = struct.Struct("<IHHIIII6d6d6I6IQ")


def _mac(key, prefix, body):
    return hmac.new(key, prefix + b"\0" + body, "sha256").digest()


def _command(key, seq, flags, current, q_target, kp, ki, kd, session=0, dq=(0.0,) * 6):
    body = CMD.pack(0x43534E44, 2, 6, seq, flags, *current, *q_target, *kp, *ki, *kd, session, *dq)
    assert len(body) == 312
    return body + _mac(key, b"densort.stream.command", body)


def _state(key, b):
    assert len(b) == STATE.size + 32 == 208
    assert hmac.compare_digest(b[-32:], _mac(key, b"densort.stream.state", b[:-32]))
    f = STATE.unpack(b[:-32])
    assert f[0] == 0x53534E44 and f[1] == 2 and f[2] == 6
    return {"seq": f[3], "ack": f[4], "flags": f[5], "watchdog_us": f[6], "q": np.array(f[7:13]),
            "current": np.array(f[13:19]), "status": np.array(f[19:25]), "error": np.array(f[25:31]), "session": f[31]}


def test_a_lab_side_written_from_the_docs_talks_to_the_emulator_and_its_servo_pid_holds_a_target(procs, tmp_path, _stream_key):
    """Zero feed-forward, POSITION_VALID and PID gains [A/rad, A/(rad s), A s/rad]
    chosen per joint from G Kt (Table 6.1): the RC7M side's own servo moves every
    joint 3 deg and holds it against gravity and the payload."""
    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    gkt = np.array([d.gear_ratio * d.torque_constant for d in sc.plant.drives])
    kp, ki, kd = 300.0 / gkt, 600.0 / gkt, 6.0 / gkt          # 300 N m/rad, 600 N m/(rad s), 6 N m s/rad
    emu, sport, _ = procs.emulator(extra=["--watchdog-ms", "100"], stats=tmp_path / "emu.json", bcap="off", pin=False)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.connect(("127.0.0.1", sport))
    s.setblocking(False)
    key = bytes.fromhex(_stream_key.read_text().strip())
    target = START + np.radians(3.0)
    seq, last, session = 0, None, 0
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        seq += 1
        s.send(_command(key, seq, 0b101, [0.0] * 6, target, kp, ki, kd, session))   # MOTOR_ON | POSITION_VALID
        time.sleep(0.001)
        try:
            while True:                                                # drain what arrived
                last = _state(key, s.recv(512))
                session = last["session"]                              # the hello is answered: its session
        except BlockingIOError:
            pass
    assert last is not None and last["flags"] & 1                      # motor on
    assert 0 <= seq - last["ack"] < 50                                 # it answers the commands it applied
    assert last["watchdog_us"] == 100_000
    err = np.degrees(np.abs(last["q"] - target))
    print(f"RC7M-side PID: |q - target| after 3 s {err.round(3)} deg, currents {last['current'].round(3)} A")
    assert (err < 0.3).all(), err
    # a command beyond the motors' current limits: applied clamped, and the
    # state frame reports the clamped current
    i_max = np.array([d.current_max for d in sc.plant.drives])
    got = []
    for _ in range(20):
        seq += 1
        s.send(_command(key, seq, 0b001, [5.0] * 6, target, [0.0] * 6, [0.0] * 6, [0.0] * 6, session))   # MOTOR_ON only
        time.sleep(0.001)
        try:
            while True:
                got.append(_state(key, s.recv(512)))
        except BlockingIOError:
            pass
    clamped = [g for g in got if g["ack"] > seq - 15]
    assert clamped and all(np.allclose(g["current"], i_max, rtol=1e-12) for g in clamped[-5:]), \
        [g["current"] for g in clamped[-5:]]
    # a corrupt command (one bit) is refused, counted, and not applied
    bad = bytearray(_command(key, seq + 1, 0b101, [5.0] * 6, target, kp, ki, kd, session))
    bad[20] ^= 0x01
    s.send(bytes(bad))
    time.sleep(0.05)
    s.close()
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")["stream"]
    assert e["servo_ticks"] > 2000 and e["corrupt"] == 1 and e["last_applied_seq"] == seq
