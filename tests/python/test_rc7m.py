"""The RC7M drives against densort-rc7m-emu over real sockets:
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
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import _core
from densort.link.client import Refused
from densort.link.logs import read_log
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
    text = Path(base).read_text()
    for sub in ("scenarios/", "gains/"):
        text = text.replace(f" {sub}", f" {densort.data_path(sub.rstrip('/'))}/")
    p.write_text(text + "\n" + extra)
    return p


# ---------------------------------------------------------------- no network needed
@pytest.mark.process
def test_emulator_help_and_bad_arguments(tmp_path):
    out = subprocess.run([emulator_binary(), "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--watchdog-ms" in out.stdout and "--drop P" in out.stdout
    r = subprocess.run(
        [emulator_binary(), "--config", str(STREAM_CFG), "--drop", "1.5"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "--drop: Value 1.5 not in range" in r.stderr
    r = subprocess.run([emulator_binary(), "--config", str(tmp_path / "missing.yaml")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.yaml" in r.stderr


@pytest.mark.process
def test_emulator_dies_and_freezes_on_request(tmp_path):
    t0 = time.monotonic()
    r = subprocess.run(
        [
            emulator_binary(),
            "--config",
            str(STREAM_CFG),
            "--quiet",
            "--stream-port",
            "0",
            "--bcap-port",
            "0",
            "--die-after",
            "0.3",
        ],
        capture_output=True,
        text=True,
        timeout=10,
    )
    assert r.returncode == 3 and r.stdout.startswith("ready") and "ticks" not in r.stdout  # abrupt: no stats
    assert time.monotonic() - t0 < 5
    r = subprocess.run(
        [
            emulator_binary(),
            "--config",
            str(STREAM_CFG),
            "--quiet",
            "--stream-port",
            "0",
            "--bcap-port",
            "0",
            "--duration",
            "0.5",
            "--freeze-after",
            "0.2",
            "--freeze-for",
            "0.5",
            "--stats",
            str(tmp_path / "s.json"),
        ],
        capture_output=True,
        text=True,
        timeout=10,
    )
    s = stats(tmp_path / "s.json")
    assert r.returncode == 0 and s["ticks"] == 500 and s["wall_s"] >= 0.95  # 0.5 s of ticks + 0.5 s frozen
    assert 500.0 <= s["max_tick_gap_ms"] < 1000.0 * s["wall_s"]  # the 0.5 s freeze is the longest gap between ticks


@pytest.mark.process
@pytest.mark.parametrize(
    "args,message",
    [
        (["--drive", "bogus"], "drive 'bogus': expected sim, stream+udp://HOST:PORT"),
        (["--drive", "stream+udp://127.0.0.1:99999"], "port must be 1..65535"),
        (["--drive", "stream+sctp://127.0.0.1:5010"], "transport must be 'udp' or 'tcp'"),
        (["--drive", "bcap+udp://127.0.0.1:5007"], "torque controllers are refused"),  # stream.yaml runs ctpid_vs
    ],
)
def test_engine_refuses_a_bad_drive_url_naming_it(args, message):
    r = subprocess.run(
        [engine_binary(), "--config", str(STREAM_CFG)] + args, capture_output=True, text=True, timeout=20
    )
    assert r.returncode == 2 and message in r.stderr, r.stderr


@pytest.mark.parametrize(
    "edit,field",
    [
        (("mode: 0x102", "mode: 0x999"), "drive.mode"),
        (("type: bcap", "type: profibus"), "drive.type"),
        (("port: 5007", "port: 70000"), "drive.port"),
        (("period_ms: 1", "period_ms: 4"), "drive.period_ms"),
        (("controller: rc7m", "controller: rc9"), "drive.controller"),
        (("controller: rc7m", "controller: rc8"), "drive.period_ms"),  # an RC8's slave cycle is 8 ms
        (("max_misses: 10", "max_misses: 10\n  current_scale: -1"), "drive.current_scale"),
        (("max_misses: 10", "max_misses: 10\n  write: torque"), "drive.write"),
    ],
)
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


@pytest.mark.process
@need_netns
def test_engine_without_its_rc7m_exits_4_naming_the_peer(procs):
    eng = procs.engine(STREAM_CFG, extra=["--drive", "stream+udp://127.0.0.1:9"], quiet=False)
    _, err = eng.communicate(timeout=20)
    assert eng.returncode == 4 and "no authenticated state frame from udp://127.0.0.1:9" in err


# ---------------------------------------------------------------- tracking
@pytest.mark.process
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
    adds up to +1.4 deg on joint 5. Margin: every peak under 3 deg (the
    hardware bound, docs/experiments.md: < 2.5 deg), and, in a run the VM did
    not hold for 3 periods or more, within the in-process peak + 1.5 deg (a
    longer hold is the VM's, not the drive's: an RT kernel would not; the
    run's hold is printed). One run: never rerun."""
    cfg = config_with(
        tmp_path,
        STREAM_CFG,
        "moves.yaml",
        "schedule:\n  - {t: 1.0, q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0}\n"
        "  - {t: 4.5, q_deg: [0, 0, 90, 0, 0, 0], duration: 2.0}\n",
    )
    with densort.Engine(cfg, drive="sim") as local:  # the same Engine in-process, simulated plant
        ref = local.run(8.0).log()
    ref_peak = np.degrees(np.abs(ref["e"])).max(axis=0)
    log_path = tmp_path / "stream.lcmlog"
    logger = procs.logger(log_path)
    emu, sport, _ = procs.emulator(
        cfg, extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", stream=transport, bcap="off"
    )
    eng = procs.engine(
        cfg, duration=8.0, extra=["--drive", f"stream+{transport}://127.0.0.1:{sport}", "--realtime"], pin=True
    )
    assert eng.wait(40) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    assert (st["drive"] == 2).all() and (st["state"] != 4).all()
    peak = np.degrees(np.abs(st["e"])).max(axis=0)
    hold = 1 + int(np.diff(st["drive_lost"].astype(np.int64)).max())  # longest run of RC7M ticks on one command
    print(
        f"{transport}: peaks {peak.round(3)} deg, in-process {ref_peak.round(3)}; "
        f"longest hold {hold} periods; fresh {st['drive_fresh'].mean():.4f}, lost {st['drive_lost'][-1]}, "
        f"missed {st['drive_missed'][-1]}"
    )
    assert (peak < 3.0).all(), (peak, hold)
    if hold < 3:
        assert (peak < ref_peak + 1.5).all(), (peak, ref_peak, hold)
    ref_final = np.degrees(np.abs(ref["e"][-1]))
    assert (np.degrees(np.abs(st["e"][-1])) < ref_final + 1.0).all()  # settling back at the start pose, 1.5 s after
    assert st["drive_fresh"].mean() > 0.99
    assert st["drive_rejected"][-1] == 0
    # Table 6.1, written out here (the dissertation's values), not read from the drive file:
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


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("controller", ["rc7m", "rc8"])
def test_bcap_position_streaming_follows_the_quintic_reference(procs, client, tmp_path, controller):
    """RC7M: joint async slave mode 0x102 at 1 ms; RC8: the same mode at its 8 ms
    slave cycle (one target per 8 engine cycles, interpolated by the controller)."""
    cfg, emu_extra, bound = BCAP_CFG, [], 0.5
    if controller == "rc8":
        cfg = config_with(tmp_path, BCAP_CFG, "rc8.yaml", "")
        cfg.write_text(
            cfg.read_text()
            .replace("controller: rc7m", "controller: rc8")
            .replace("float32: true", "float32: false")
            .replace("period_ms: 1", "period_ms: 8")
        )
        emu_extra, bound = ["--controller", "rc8"], 1.5  # an 8 ms cycle of interpolation latency
    emu, _, bport = procs.emulator(cfg, extra=EMU_RT + emu_extra, stats=tmp_path / "emu.json", stream="off")
    log_path = tmp_path / "bcap.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    s = client.status()
    assert s.drive == 3 and s.controller == 5 and s.state == 1
    for name in ("ctpid", "ctpid_vs", "ct"):  # torque laws: refused, with the reason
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
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    moving = st["moving"].astype(bool)
    e = np.degrees(np.abs(st["q"] - st["q_ref"]))
    print(f"b-CAP {controller}: peak |q - q_ref| while moving {e[moving].max(axis=0).round(3)} deg")
    moving_cycles = st["cycle"][moving]
    assert moving_cycles[-1] - moving_cycles[0] > 1900  # the 2 s move, by the engine's cycle counter
    assert moving.sum() > 0.8 * (moving_cycles[-1] - moving_cycles[0])  # and most of its status in the log
    assert (e[moving].max(axis=0) < bound).all()  # the servo lags the reference by about a slave cycle
    assert (np.abs(st["tau_cmd"]) == 0).all()  # no torque on this drive
    s = stats(tmp_path / "emu.json")
    # a target every slave cycle through the 2 s move (1 ms RC7M, 8 ms RC8), with a 20 % margin for the VM's stalls
    assert s["bcap"]["moves"] > 0.8 * (2000 if controller == "rc7m" else 250) and s["bcap"]["malformed"] == 0
    assert s["bcap"]["slave_mode"] == -1 and not s["bcap"]["motor"]  # clean shutdown: slave mode left, motor off


@pytest.mark.process
@need_netns
def test_bcap_buffer_full_is_resent_and_the_velocity_estimate_holds(procs, client, tmp_path):
    """Mode 0 (0x002, 3-slot queue): the emulator's servo skips 5 ticks every
    0.25 s, the queue fills, slvMove gets E_BUF_FULL and the drive resends.
    A refused cycle brings no position, so the next one comes several periods
    later: the velocity estimate must use that step (DriveState::age), not one
    period, or the late sample reads as a spike (2.7x through the filter, which
    tripped the velocity limit, fault 21, in CI run 9). The move ends at its
    target, or, in mode 0 on two free-running clocks, with 0x84201482 if a
    stall of the engine's process (>= 2 ms on its clock, in the log) emptied
    the queue: the fault is accepted only with that stall logged before it."""
    cfg = config_with(tmp_path, BCAP_CFG, "mode0.yaml", "")
    cfg.write_text(cfg.read_text().replace("mode: 0x102", "mode: 0x002"))
    emu, _, bport = procs.emulator(
        cfg,
        extra=EMU_RT + ["--bcap-hiccup-every", "0.25", "--bcap-hiccup-ticks", "5"],
        stats=tmp_path / "emu.json",
        stream="off",
    )
    log_path = tmp_path / "mode0.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    client.status()
    client.move(MOVED, 1.5)
    s = client.wait_for(lambda st: st.drive_resends > 0 or st.state == 4, 3.0)
    assert s.drive_resends > 0
    if s.state != 4:
        s = client.wait_for(
            lambda st: st.state == 4 or (not st.moving and np.abs(np.degrees(np.array(st.q) - MOVED)).max() < 0.05), 3.0
        )
    procs.stop(eng, signal.SIGTERM)
    procs.stop_logger(logger)
    procs.stop(emu)
    log = read_log(log_path)["DENSORT_STATUS"]
    if s.state == 4:
        # Mode 0 on two free-running clocks: a cycle lost to a stall of the
        # engine's process empties the queue (0x84201482, docs/rc7m.md). Only
        # that fault, and only after such a stall; anything else is a bug.
        assert s.fault_code == 23 and s.drive_error == 0x84201482, (s.fault_code, hex(s.drive_error))
        k = int(np.flatnonzero(log["state"] == 4)[0])
        consecutive = np.diff(log["cycle"][: k + 1]) == 1  # not a gap the logger left
        stall_ms = np.diff(log["utime"][: k + 1])[consecutive].max() * 1e-3
        print(f"b-CAP mode 0: 0x84201482 after an engine stall of {stall_ms:.1f} ms")
        assert stall_ms >= 2.0, stall_ms
    else:
        assert s.state == 1
    st = stats(tmp_path / "emu.json")
    print(f"b-CAP mode 0: engine state {s.state}, emulator {st['bcap']}")
    assert st["bcap"]["e_buf_full"] > 0 and st["bcap"]["s_buf_full"] > 0
    assert st["bcap"]["speed_errors"] == 0  # no target was skipped
    # The estimate after refused cycles: the move's peak is 56 deg/s, the trip
    # level 1.2 qd_max (225-504 deg/s). Read as one period late samples gave
    # 0.65-0.75 of it on joint 2 in every run (and > 1 in CI); with the real
    # step 0.32-0.36 (the rest is the servo catching up after each hiccup).
    trip = 1.2 * _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml"))).plant.qd_max  # Supervisor
    ratio = np.abs(log["qd"]).max(axis=0) / trip
    print(f"b-CAP mode 0: peak |qd| / trip level {ratio.round(2)}, resends {log['drive_resends'].max()}")
    assert log["drive_resends"].max() > 0 and (ratio < 0.5).all(), ratio


@pytest.mark.process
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
    mark = procs.mark(emu)
    eng.send_signal(signal.SIGSTOP)  # the engine stalls: slvMove stops coming
    procs.wait_event(emu, "bcap_slave_left", 5.0, after=mark)  # the controller noticed the empty queue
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
    assert (s.state == 1 and s.drive_received - received > 200) or (s.state == 4 and s.drive_error == 0x84201482), (
        s.state,
        hex(s.drive_error),
        s.drive_received - received,
    )
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    st = stats(tmp_path / "emu.json")
    assert st["bcap"]["delay_errors"] >= 1 and st["bcap"]["clear_errors"] >= 1


# ---------------------------------------------------------------- link faults
def _faults_log(procs, client, tmp_path, action, transport="udp", after_fault=0):
    """Engine (CT+PID+VS, holding) on the emulator; `action(emu)` after 1000
    cycles on fresh states; returns the status records of the engine's log
    once the engine has faulted (and run `after_fault` cycles more)."""
    log_path = tmp_path / "fault.lcmlog"
    logger = procs.logger(log_path)
    emu, sport, _ = procs.emulator(
        extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", stream=transport, bcap="off"
    )
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+{transport}://127.0.0.1:{sport}", "--realtime"], pin=True)
    client.wait_for(lambda st: st.cycle >= 1000 and st.drive_fresh, 20.0)
    action(emu)
    fault = client.wait_for(lambda st: st.state == 4, 5.0)
    client.wait_for(lambda st: st.cycle >= fault.cycle + after_fault, 5.0 + after_fault * 1e-2)
    assert eng.poll() is None  # the engine survives a dead peer
    procs.stop(eng, signal.SIGTERM)
    procs.stop_logger(logger)
    return read_log(log_path)["DENSORT_STATUS"]


def _last_fresh_then_fault(st):
    fresh = st["drive_fresh"].astype(bool)
    fault = np.flatnonzero(st["state"] == 4)
    assert len(fault), "the engine never left the running states"
    k_fault = fault[0]
    k_fresh = np.flatnonzero(fresh[:k_fault])[-1]
    return st["cycle"][k_fresh], st["cycle"][k_fault], st["fault_code"][k_fault], k_fresh, k_fault


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_killed_emulator_faults_the_engine_within_2_cycles(procs, client, tmp_path, transport):
    st = _faults_log(procs, client, tmp_path, lambda emu: emu.send_signal(signal.SIGKILL), transport)
    c_fresh, c_fault, code, _, _ = _last_fresh_then_fault(st)
    print(f"{transport}: last fresh state at cycle {c_fresh}, DRIVE_LINK_LOST at cycle {c_fault}")
    assert code == 26 and c_fault - c_fresh <= 2


@pytest.mark.process
@need_netns
def test_frozen_emulator_is_noticed_at_once_and_faults_after_max_misses(procs, client, tmp_path):
    st = _faults_log(procs, client, tmp_path, lambda emu: emu.send_signal(signal.SIGSTOP))
    c_fresh, c_fault, code, k_fresh, k_fault = _last_fresh_then_fault(st)
    # noticed: the very next cycle reports no fresh state, with the miss count
    assert st["cycle"][k_fresh + 1] - c_fresh == 1 and not st["drive_fresh"][k_fresh + 1]
    assert st["drive_misses"][k_fresh + 1] == 1
    # safe state after max_misses (10) consecutive misses, with the reason
    assert code == 26 and c_fault - c_fresh == 10
    assert st["drive_misses"][k_fault] == 10
    assert (st["tau_cmd"][k_fault:] == 0).all()  # motors off from the fault on


@pytest.mark.process
@need_netns
@pytest.mark.parametrize(
    "what,args",
    [
        ("drop", ["--drop", "0.1"]),
        ("delay", ["--delay-ms", "2"]),
        ("duplicate", ["--duplicate", "0.1"]),
        ("reorder", ["--reorder", "0.1"]),
        ("corrupt", ["--corrupt", "0.1"]),
    ],
)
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
    emu, sport, _ = procs.emulator(
        cfg, extra=EMU_RT + ["--watchdog-ms", "50", "--seed", "7"] + args, stats=tmp_path / "emu.json", bcap="off"
    )
    eng = procs.engine(cfg, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    c0 = client.status().cycle
    client.move(np.radians([10, 10, 100, 10, 10, 10]), 1.0, wait=False)
    s = client.wait_for(lambda st: st.cycle >= c0 + 2000, 20.0)  # the 1 s move and 1 s after it, or a fault
    assert eng.poll() is None
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")["stream"]
    print(
        f"{what}: engine state {s.state} fault {s.fault_code} rejected {s.drive_rejected} lost {s.drive_lost} "
        f"missed {s.drive_missed}; emulator {e}"
    )
    assert e["out_of_order_applied"] == 0
    assert s.controller == 2 and s.state in (1, 2), (s.state, s.fault_code)  # still running, on every injection
    if what == "drop":
        assert e["inject_in"]["dropped"] > 100 and e["inject_out"]["dropped"] > 100
        assert s.drive_lost > 100  # counted by sequence gaps
        assert s.drive_missed > 0  # 10 % loss alone never reaches 10 consecutive misses
    if what == "delay":
        assert e["inject_out"]["delayed"] > 1000
    if what == "duplicate":
        assert s.drive_rejected > 100 and e["stale"] > 100  # duplicates seen and dropped on both sides
    if what == "reorder":
        assert s.drive_rejected > 50 and e["stale"] > 50  # overtaken frames are never used
    if what == "corrupt":
        assert s.drive_rejected > 100 and e["corrupt"] > 100  # CRC catches them


# ---------------------------------------------------------------- RC7M-side safety
@pytest.mark.process
@need_netns
def test_killed_engine_makes_the_watchdog_cut_motor_power_within_3_ms(procs, client, tmp_path):
    emu, sport, _ = procs.emulator(extra=EMU_RT, stats=tmp_path / "emu.json", bcap="off")  # default 3 ms
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    client.wait_for(lambda st: st.drive == 2 and st.drive_fresh, 5.0)
    eng.send_signal(signal.SIGKILL)
    eng.wait()
    procs.wait_event(emu, "stream_watchdog", 5.0)
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")
    print(f"watchdog: {e['stream']}")
    assert e["watchdog_ms"] == 3.0
    assert e["stream"]["watchdog_trips"] >= 1 and 1 <= e["stream"]["last_trip_ticks"] <= 3
    assert not e["motor_on"]


@pytest.mark.process
@need_netns
def test_estop_input_faults_the_engine_and_needs_release_and_reset(procs, client, tmp_path):
    emu, sport, _ = procs.emulator(extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", bcap="off")
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    client.wait_for(lambda st: st.drive_fresh, 5.0)
    emu.send_signal(signal.SIGUSR1)  # press
    s = client.wait_for(lambda st: st.state == 4, 2.0)
    assert s.fault_code == 23 and s.drive_error == 0x45530000  # "ES"
    r = client.reset()
    assert client.wait_for(lambda st: st.cycle >= r.cycle + 100, 2.0).state == 4  # still pressed: the fault comes back
    mark = procs.mark(emu)
    emu.send_signal(signal.SIGUSR2)  # release
    procs.wait_event(emu, "estop_released", 2.0, after=mark)
    client.reset()  # the drive sends ACKs: the latch clears
    s = client.wait_for(lambda st: st.state == 1 and st.drive_error == 0, 2.0)
    client.move(np.radians([10, 10, 100, 10, 10, 10]), 1.0)
    procs.stop(eng, signal.SIGTERM)
    procs.stop(emu)
    assert stats(tmp_path / "emu.json")["stream"]["estops"] == 1


# ---------------------------------------------------------------- the frame, from the docs' tables
# An independent implementation of docs/rc7m.md's byte layout (struct + zlib.crc32),
# as a lab would write its RC7M side: it checks the docs against the emulator.
import hmac  # noqa: E402
import socket  # noqa: E402
import struct  # noqa: E402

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
    return {
        "seq": f[3],
        "ack": f[4],
        "flags": f[5],
        "watchdog_us": f[6],
        "q": np.array(f[7:13]),
        "current": np.array(f[13:19]),
        "status": np.array(f[19:25]),
        "error": np.array(f[25:31]),
        "session": f[31],
    }


@pytest.mark.process
def test_a_lab_side_written_from_the_docs_talks_to_the_emulator_and_its_servo_pid_holds_a_target(
    procs, tmp_path, _stream_key
):
    """Zero feed-forward, POSITION_VALID and PID gains [A/rad, A/(rad s), A s/rad]
    chosen per joint from G Kt (Table 6.1): the RC7M side's own servo moves every
    joint 3 deg and holds it against gravity and the payload."""
    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    gkt = np.array([d.gear_ratio * d.torque_constant for d in sc.plant.drives])
    kp, ki, kd = 300.0 / gkt, 600.0 / gkt, 6.0 / gkt  # 300 N m/rad, 600 N m/(rad s), 6 N m s/rad
    emu, sport, _ = procs.emulator(extra=["--watchdog-ms", "100"], stats=tmp_path / "emu.json", bcap="off", pin=False)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.connect(("127.0.0.1", sport))
    s.settimeout(2.0)
    key = bytes.fromhex(_stream_key.read_text().strip())
    target = START + np.radians(3.0)
    link = {"seq": 0, "session": 0}

    def exchange(flags, current, gains, seq=None):
        """One command, then the RC7M side's next state frame: it is the clock
        (one state per tick to its peer), as it is the engine's."""
        link["seq"] = seq if seq is not None else link["seq"] + 1
        s.send(_command(key, link["seq"], flags, current, target, *gains, link["session"]))
        st = _state(key, s.recv(512))
        link["session"] = st["session"]  # the hello is answered: its session
        return st

    pid = (kp, ki, kd)
    for _ in range(3000):  # 3 s of ticks
        last = exchange(0b101, [0.0] * 6, pid)  # MOTOR_ON | POSITION_VALID
    seq = link["seq"]
    assert last["flags"] & 1  # motor on
    assert 0 <= seq - last["ack"] < 50  # it answers the commands it applied
    assert last["watchdog_us"] == 100_000
    err = np.degrees(np.abs(last["q"] - target))
    print(f"RC7M-side PID: |q - target| after 3 s {err.round(3)} deg, currents {last['current'].round(3)} A")
    assert (err < 0.3).all(), err
    # a command beyond the motors' current limits: applied clamped, and the
    # state frame reports the clamped current
    i_max = np.array([d.current_max for d in sc.plant.drives])
    zero = ([0.0] * 6,) * 3
    got = [exchange(0b001, [5.0] * 6, zero) for _ in range(20)]  # MOTOR_ON only
    seq = link["seq"]
    clamped = [g for g in got if g["ack"] > seq - 15]
    assert clamped and all(np.allclose(g["current"], i_max, rtol=1e-12) for g in clamped[-5:]), [
        g["current"] for g in clamped[-5:]
    ]
    # a corrupt command (one bit) is refused, counted, and not applied: a good
    # one sent after it is acknowledged, so the emulator has read both
    bad = bytearray(_command(key, seq + 1, 0b101, [5.0] * 6, target, kp, ki, kd, link["session"]))
    bad[20] ^= 0x01
    s.send(bytes(bad))
    st = exchange(0b101, [0.0] * 6, pid, seq=seq + 2)
    while st["ack"] != seq + 2:
        st = _state(key, s.recv(512))
    s.close()
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")["stream"]
    assert e["servo_ticks"] > 2000 and e["corrupt"] == 1 and e["last_applied_seq"] == seq + 2


# ---------------------------------------------------------------- a dead peer, a bounded exit
def _status_period_after(st, k):
    """The median engine-clock period [us] between the status after index k,
    and the gaps in the cycle counter. The median: a stall of the VM moves a
    few periods, a spinning loop all of them (to ~0)."""
    return float(np.median(np.diff(st["utime"][k:]))), int((np.diff(st["cycle"][k:]) != 1).sum())


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("transport,how", [("udp", "kill"), ("tcp", "kill"), ("udp", "freeze")])
def test_after_its_peer_dies_the_stream_loop_keeps_its_period(procs, client, tmp_path, transport, how):
    """With the peer gone, ppoll returned at once and the
    SCHED_FIFO thread spun at ~600 000 cycles/s, dropping status. After the
    fault the loop must keep its 1 ms period: every status published (no
    gaps in the cycle counter), the median period 1 ms (a spin makes it ~0)."""
    sig = signal.SIGKILL if how == "kill" else signal.SIGSTOP
    st = _faults_log(procs, client, tmp_path, lambda emu: emu.send_signal(sig), transport, after_fault=500)
    _, _, code, _, k_fault = _last_fresh_then_fault(st)
    assert code == 26
    k = k_fault + 20  # from just after the fault to the end (0.5 s)
    period_us, gaps = _status_period_after(st, k)
    print(
        f"{transport} {how}: median period {period_us:.1f} us after the fault over {len(st['cycle']) - k} status, {gaps} gaps"
    )
    assert gaps == 0
    assert 900 < period_us < 1100, period_us


@pytest.mark.process
@need_netns
def test_shutdown_against_a_dead_bcap_controller_is_bounded(procs, client, tmp_path):
    """The exit sequence (seven calls, three tries of 0.5 s
    each) took 10.5 s against a controller that never answers. Now the whole
    sequence has 0.8 s and stops at the first unanswered call."""
    emu, _, bport = procs.emulator(BCAP_CFG, extra=EMU_RT, stream="off")
    eng = procs.engine(BCAP_CFG, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    client.wait_for(lambda s: s.drive == 3 and s.drive_fresh, 5.0)
    emu.send_signal(signal.SIGSTOP)  # alive (its port stays bound), never answering
    s = client.wait_for(lambda s: s.state == 4, 2.0)
    assert s.fault_code == 26
    t0 = time.monotonic()
    eng.send_signal(signal.SIGTERM)
    eng.wait(15)
    took = time.monotonic() - t0
    emu.send_signal(signal.SIGCONT)
    print(f"exit against a dead b-CAP controller: {took:.3f} s")
    # the sequence's budget is 0.8 s (BcapDrive::kShutdownBudget; measured 0.21 s,
    # docs/rc7m.md); 3 s leaves the shared VM its stalls and still fails the 10.5 s of the bug
    assert eng.returncode == 0 and took < 3.0, took


# ---------------------------------------------------------------- the stream link under attack
ATTACKER = Path(__file__).with_name("rc7m_attacker.py").read_text()
AS_NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "/usr/bin/python3", "-"]


def _attack(*args):
    """Run the attacker as uid 65534 (no access to the key file); its JSON line."""
    r = subprocess.run(AS_NOBODY + [str(a) for a in args], input=ATTACKER, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["uid"] == 65534
    return out


def _engine_udp_port(emu_port):
    """The engine's end of the UDP stream link: the socket connected to the emulator's port."""
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        f = line.split()
        local, remote = f[1], f[2]
        if int(remote.split(":")[1], 16) == emu_port:
            return int(local.split(":")[1], 16)
    raise AssertionError("no UDP socket connected to the emulator")


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_another_user_cannot_take_over_feed_or_drop_the_stream_link(procs, client, tmp_path, transport):
    """A uid-65534 process took over the link with one datagram (the
    emulator made the last sender its peer) and drove J1 to 505 deg; with
    SO_REUSEADDR it bound the port and fed the engine 1000 spoofed states; over
    TCP a bare connect dropped the engine. Now: it cannot bind the port, its
    commands (v1, or v2 under a key it made up) and its connects change
    nothing, its states are never used, and the engine holds throughout."""
    log_path = tmp_path / "attack.lcmlog"
    logger = procs.logger(log_path)
    emu, sport, _ = procs.emulator(
        extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", stream=transport, bcap="off"
    )
    eng = procs.engine(STREAM_CFG, extra=["--drive", f"stream+{transport}://127.0.0.1:{sport}", "--realtime"], pin=True)
    before = client.wait_for(lambda s: s.drive == 2 and s.drive_fresh and s.state == 1, 5.0)
    rejected0 = before.drive_rejected
    bound = _attack("bind", transport, sport)
    assert not bound["bound"], bound  # the port is not shared
    forged = _attack("forge", transport, sport, 300 if transport == "udp" else 40)
    assert forged["sent"] > 0 and forged["cycles_seen"] > 0  # spread over the engine's cycles
    fed = None
    if transport == "udp":
        fed = _attack("states", _engine_udp_port(sport), 1000)  # spoofed states at the engine's own port
        assert fed["sent"] == 1000 and fed["cycles_seen"] > 0
    c_end = client.status().cycle
    after = client.wait_for(lambda s: s.cycle >= c_end + 300, 5.0)  # 300 cycles after the attacks
    assert eng.poll() is None
    procs.stop(eng, signal.SIGTERM)
    procs.stop_logger(logger)
    procs.stop(emu)
    e = stats(tmp_path / "emu.json")["stream"]
    st = read_log(log_path)["DENSORT_STATUS"]
    st = {k: v[st["fault_code"] != 25] for k, v in st.items()}  # up to the SIGTERM that ends the run
    moved = np.degrees(np.abs(st["q"] - st["q"][0])).max(axis=0)
    print(
        f"{transport}: bind {bound}, forged {forged}, fed {fed}; emulator foreign {e['foreign']} corrupt {e['corrupt']} "
        f"peer_locks {e['peer_locks']}; engine state {after.state}, rejected {after.drive_rejected - rejected0}, "
        f"J moved {moved.round(3)} deg"
    )
    assert after.state == 1 and after.fault_code == 0  # never dropped, never faulted
    assert (st["state"] != 4).all() and st["drive_fresh"].mean() > 0.99
    assert e["peer_locks"] == 1  # the engine's hello, and nobody after it
    if transport == "udp":
        assert e["foreign"] >= 0.95 * forged["sent"]  # every forged datagram seen, counted, dropped
    else:
        assert e["foreign"] > 0  # forged frames on the candidate connections
    assert moved[0] < 0.05  # J1 (vertical, no gravity) holds: the forged 0.6 A never applied
    assert (np.degrees(np.abs(st["e"])).max(axis=0) < 3.0).all()  # and every joint holds as it does unattacked
    assert after.drive_rejected - rejected0 == 0  # the kernel delivers only the emulator's datagrams


# ---------------------------------------------------------------- b-CAP as Denso's own driver speaks it
def _barg(vt, count, data):
    return struct.pack("<IHI", 6 + len(data), vt, count) + data


def _bstr(s):
    b = s.encode("utf-16-le")
    return _barg(8, 1, struct.pack("<I", len(b)) + b)


def _i2(v):
    return _barg(2, 1, struct.pack("<h", v))


def _i4(v):
    return _barg(3, 1, struct.pack("<i", v))


def _ui4(v):
    return _barg(19, 1, struct.pack("<I", v))


def _i4s(vs):
    return _barg(0x2003, len(vs), struct.pack(f"<{len(vs)}i", *vs))


def _r8s(vs):
    return _barg(0x2005, len(vs), struct.pack(f"<{len(vs)}d", *vs))


def _variant(elems):
    """A VARIANT array: elements (vt, count, data bytes)."""
    return _barg(0x200C, len(elems), b"".join(struct.pack("<HI", vt, c) + d for vt, c, d in elems))


def _bpacket(serial, reserved, fid, args):
    body = struct.pack("<HHIH", serial, reserved, fid, len(args)) + b"".join(args)
    return b"\x01" + struct.pack("<I", len(body) + 6) + body + b"\x04"


_FIXED = {2: ("h", 2), 3: ("i", 4), 4: ("f", 4), 5: ("d", 8), 17: ("B", 1), 19: ("I", 4)}


def _bvalue(vt, count, data):
    """A decoded argument: numbers (scalar or list), a string, or a list of (vt, value) for VARIANT arrays."""
    base = vt & ~0x2000
    if base == 0:
        return None
    if base in _FIXED:
        code, size = _FIXED[base]
        assert len(data) == size * count
        vals = list(struct.unpack(f"<{count}{code}", data))
        return vals if vt & 0x2000 else vals[0]
    if base == 8:
        n = struct.unpack_from("<I", data)[0]
        return data[4 : 4 + n].decode("utf-16-le")
    if base == 12:
        out, off = [], 0
        for _ in range(count):
            evt, ec = struct.unpack_from("<HI", data, off)
            off += 6
            size = _FIXED[evt & ~0x2000][1] * ec
            out.append((evt, _bvalue(evt, ec, data[off : off + size])))
            off += size
        assert off == len(data)
        return out
    raise AssertionError(f"VARTYPE {vt}")


def _bparse(b):
    assert b[0] == 1 and b[-1] == 4 and struct.unpack_from("<I", b, 1)[0] == len(b)
    serial, reserved, hr, argc = struct.unpack_from("<HHIH", b, 5)
    off, args = 15, []
    for _ in range(argc):
        alen, vt, count = struct.unpack_from("<IHI", b, off)
        args.append((vt, _bvalue(vt, count, b[off + 10 : off + 4 + alen])))
        off += 4 + alen
    assert off == len(b) - 1
    return serial, reserved, hr, args


class _BcapClient:
    """A b-CAP client over UDP, written from Denso's documents (not from densort's code)."""

    def __init__(self, port):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.connect(("127.0.0.1", port))
        self.s.settimeout(1.0)
        self.serial = 0
        self.last = None

    def call(self, fid, *args, serial=None, reserved=None):
        if serial is None:
            self.serial = self.serial % 65535 + 1
            serial = self.serial
        pkt = _bpacket(serial, serial if reserved is None else reserved, fid, list(args))
        self.last = (fid, args, serial)
        self.s.send(pkt)
        while True:
            rs, _, hr, out = _bparse(self.s.recv(4096))
            if rs == serial and hr != 0x900:  # S_EXECUTING: still running
                return hr, (out[0][1] if out else None), out

    def close(self):
        self.s.close()


ROBOT_EXECUTE, CONTROLLER_CONNECT = 64, 3


@pytest.mark.process
@need_netns
def test_denso_drivers_rc8_call_sequence_through_slave_mode_with_current_readback_and_back_out(procs, tmp_path):
    """The order of Denso's public RC8 driver (denso_robot_core, as
    docs/rc7m.md gives it): Service_Start with its WDT/InvokeTimeout option;
    Controller_Connect on the VRC provider; Controller_GetRobot; Motor;
    slvSendFormat (0x120: hand + mini I/O), slvRecvFormat ([0x174, 1]: P + J
    poses, time stamp in us, hand + mini I/O, motor current); TakeArm; slvChangeMode
    0x202; slvMove as a VARIANT array; slvChangeMode 0; GiveArm. Handles as
    UI4, as that driver sends them; the misuses get their documented codes;
    a retry (new serial, the first in the reserved field) is answered without
    a second run; a second client cannot take the arm."""
    emu, _, bport = procs.emulator(
        BCAP_CFG, extra=EMU_RT + ["--controller", "rc8"], stats=tmp_path / "emu.json", stream="off"
    )
    c = _BcapClient(bport)
    hr, _, _ = c.call(1, _bstr(",WDT=400,InvokeTimeout=180000"))
    assert hr == 0
    hr, _, _ = c.call(CONTROLLER_CONNECT, _bstr(""), _bstr("CaoProv.DENSO.RC7"), _bstr("localhost"), _bstr(""))
    assert hr == 0x80070057  # the RC7M's provider on an RC8: refused
    hr, hc, _ = c.call(CONTROLLER_CONNECT, _bstr(""), _bstr("CaoProv.DENSO.VRC"), _bstr("localhost"), _bstr(""))
    assert hr == 0
    hr, hrob, _ = c.call(7, _ui4(hc), _bstr("Arm"), _bstr(""))
    assert hr == 0

    def execute(cmd, *param):
        return c.call(ROBOT_EXECUTE, _ui4(hrob), _bstr(cmd), *(param or (_barg(0, 1, b""),)))

    assert execute("Motor", _i2(1))[0] == 0
    assert execute("slvRecvFormat", _i4(0x0800))[0] == 0x80070057  # an undefined bit
    assert execute("slvSendFormat", _i4(0x120))[0] == 0
    assert execute("slvRecvFormat", _i4s([0x174, 1]))[0] == 0
    assert execute("slvChangeMode", _i4(0x202))[0] == 0x83201484  # RC8: no TakeArm yet
    assert execute("TakeArm", _i4s([0, 1]))[0] == 0
    assert execute("slvChangeMode", _i4(0x202))[0] == 0
    # slave mode: 8 ms cycle, sync (mode 2: the reply comes when a slot frees)
    hr, _, _ = c.call(ROBOT_EXECUTE, _ui4(hrob), _bstr("slvMove"), _r8s([0.0] * 7))
    assert hr == 0x80070057  # a bare 7-value array is not the VARIANT the format implies
    q0 = np.array([0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    replies, t_prev, t_first = [], None, None
    for k in range(250):  # 2 s: J1 to +5 deg
        pose = q0 + np.array([5.0 * min(1.0, k / 200.0)] + [0.0] * 7)
        move = _variant(
            [(0x2005, 8, struct.pack("<8d", *pose)), (3, 1, struct.pack("<i", 0)), (3, 1, struct.pack("<i", 0))]
        )
        hr, out, _ = c.call(ROBOT_EXECUTE, _ui4(hrob), _bstr("slvMove"), move)
        assert hr in (0, 0x0F200501), hex(hr)
        # the receive format's VARIANT array, in Denso's order: time stamp, poses, mini I/O, hand I/O, current
        assert [vt for vt, _ in out] == [3, 0x2005, 3, 3, 0x2005], out
        ts, poses, _, _, current = [v for _, v in out]
        assert len(poses) == 7 + 8 and len(current) == 8
        if t_prev is not None:
            assert ts >= t_prev  # microseconds, never back (two replies can share a tick)
        t_prev = t_prev if t_prev is not None and ts == t_prev else ts
        if k == 0:
            t_first = ts
        replies.append((np.array(poses[7:]), np.array(current), np.array(poses[:7])))
    assert 1.5e6 < t_prev - t_first < 3e6  # 250 cycles of 8 ms, in us
    joints, currents, p = replies[-1]
    assert abs(joints[0] - 5.0) < 0.5 and abs(joints[2] - 90.0) < 0.5 and joints[6] == joints[7] == 0.0
    # the motor currents: gravity loads J2 and J3 (not J1, a vertical axis); axes 7 and 8 do not exist
    assert abs(currents[1]) > 0.01 and abs(currents[2]) > 0.01 and currents[6] == currents[7] == 0.0
    assert np.all(np.isfinite(currents)) and np.all(np.abs(currents[:6]) <= 20.0)
    assert 50.0 < np.linalg.norm(p[:3]) < 1500.0  # a flange position in mm within the arm's reach
    # a retry of the last request, Denso's way: a new serial, the first one in the reserved field
    fid, args, first = c.last
    retry = c.call(fid, *args, serial=first + 1000, reserved=first)
    assert retry[0] in (0, 0x0F200501)
    # a second client: the arm is held
    other = _BcapClient(bport)
    assert other.call(1)[0] == 0
    _, hc2, _ = other.call(CONTROLLER_CONNECT, _bstr(""), _bstr("CaoProv.DENSO.VRC"), _bstr("localhost"), _bstr(""))
    _, hrob2, _ = other.call(7, _ui4(hc2), _bstr("Arm"), _bstr(""))
    assert other.call(ROBOT_EXECUTE, _ui4(hrob2), _bstr("TakeArm"), _i4s([0, 1]))[0] == 0x83201485
    assert other.call(ROBOT_EXECUTE, _ui4(hrob2), _bstr("slvChangeMode"), _i4(0))[0] == 0x83201485
    other.close()
    move = _variant(
        [(0x2005, 8, struct.pack("<8d", *pose)), (3, 1, struct.pack("<i", 0)), (3, 1, struct.pack("<i", 0))]
    )
    assert c.call(ROBOT_EXECUTE, _ui4(hrob), _bstr("slvMove"), move)[0] in (0, 0x0F200501)  # still ours
    # back out, in Denso's order: slvChangeMode 0, GiveArm; then motor off and the releases
    assert execute("slvChangeMode", _i4(0))[0] == 0
    assert execute("GiveArm")[0] == 0
    assert execute("Motor", _i2(0))[0] == 0
    assert c.call(84, _ui4(hrob))[0] == 0  # Robot_Release
    assert c.call(4, _ui4(hc))[0] == 0  # Controller_Disconnect
    assert c.call(2)[0] == 0  # Service_Stop
    c.close()
    procs.stop(emu)
    b = stats(tmp_path / "emu.json")["bcap"]
    print(f"Denso's RC8 sequence: {b['calls'][:14]} ...; moves {b['moves']}, retries {b['retries']}")
    assert b["controller"] == "rc8" and b["slave_mode"] == -1 and not b["motor"]
    assert b["retries"] == 1 and b["moves"] == 1 + 250 + 1  # the retry did not run again
    assert b["arm_refusals"] == 2 and b["malformed"] == 0 and b["unknown"] == 0
    assert b["calls"][:11] == [
        "Service_Start",
        "Controller_Connect",
        "Controller_Connect",
        "Controller_GetRobot",
        "Robot_Execute Motor",
        "Robot_Execute slvRecvFormat",
        "Robot_Execute slvSendFormat",
        "Robot_Execute slvRecvFormat",
        "Robot_Execute slvChangeMode",
        "Robot_Execute TakeArm",
        "Robot_Execute slvChangeMode",
    ]


def _rc8_config(tmp_path, extra=""):
    cfg = config_with(tmp_path, BCAP_CFG, "rc8.yaml", extra)
    cfg.write_text(
        cfg.read_text()
        .replace("controller: rc7m", "controller: rc8")
        .replace("float32: true", "float32: false")
        .replace("period_ms: 1", "period_ms: 8")
    )
    return cfg


@pytest.mark.process
@need_netns
def test_rc8_10_s_move_with_5_percent_datagram_loss_keeps_the_link_and_reads_the_currents(procs, tmp_path):
    """Misses counted in 1 ms engine cycles declared an RC8 link lost after
    1.25 slave cycles (fault 26 after 0.37 s at 5 % loss). Counted in slave
    cycles, 10 in a row at 5 % loss each way is a ~1e-10 event. The run also
    logs the motor currents and the time stamps the RC8 returns (slvRecvFormat
    0x0052: J, time stamp, current) and their
    torques G Kt i (Table 6.1, written out here)."""
    cfg = _rc8_config(tmp_path, "schedule:\n  - {t: 0.5, q_deg: [30, 20, 110, 20, 20, 20], duration: 10.0}\n")
    log_path = tmp_path / "rc8.lcmlog"
    logger = procs.logger(log_path)
    emu, _, bport = procs.emulator(
        cfg,
        extra=EMU_RT + ["--controller", "rc8", "--drop", "0.05", "--seed", "3"],
        stats=tmp_path / "emu.json",
        stream="off",
    )
    eng = procs.engine(cfg, duration=11.0, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    assert eng.wait(60) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    b = stats(tmp_path / "emu.json")["bcap"]
    print(
        f"RC8 at 5 % loss: states {np.unique(st['state'])}, slave misses {st['drive_slave_misses'][-1]}, "
        f"longest run {st['drive_misses'].max()}, rtt {st['drive_rtt_us'][-1]:.0f} us; emulator dropped "
        f"{b['inject_in']['dropped']} in, {b['inject_out']['dropped']} out"
    )
    assert (st["state"] != 4).all(), (st["fault_code"].max(), hex(int(st["drive_error"].max())))
    assert b["inject_in"]["dropped"] > 30 and b["inject_out"]["dropped"] > 30
    assert st["drive_slave_misses"][-1] > 0 and st["drive_misses"].max() < 10
    assert (st["drive_rtt_us"][-100:] > 0).all()  # measured, each reply's own round trip
    final = np.degrees(st["q"][-1])
    assert np.abs(final - [30, 20, 110, 20, 20, 20]).max() < 0.5
    meas = st["current_measured"].astype(bool)
    assert meas[len(meas) // 2 :].all()
    gkt = np.array([120, 160, 120, 100, 100, 100]) * np.array([0.38, 0.38, 0.22, 0.21, 0.21, 0.21])
    np.testing.assert_allclose(st["tau_meas"][meas], st["current_meas"][meas] * gkt, rtol=1e-12, atol=1e-12)
    assert np.abs(st["current_meas"][meas][:, 1]).max() > 0.05  # gravity on J2, measured
    # the controller's time stamp of each reply (us): on its 8 ms cycle, counting on across lost replies
    stamp = st["drive_stamp_us"][st["drive_fresh"].astype(bool) & (st["drive_stamp_us"] >= 0)]
    assert len(stamp) > 1000 and (np.diff(stamp) > 0).all()
    assert 7000 <= np.median(np.diff(stamp)) <= 9000, np.median(np.diff(stamp))
    assert b["recv_format"] == 0x52 and b["calls"][:11] == [
        "Service_Start",
        "Controller_Connect",
        "Controller_GetRobot",
        "Robot_GetVariable",
        "Variable_GetValue",
        "Robot_Execute Motor",
        "Robot_Execute slvSendFormat",
        "Robot_Execute slvRecvFormat",
        "Robot_Execute TakeArm",
        "Robot_Execute slvChangeMode",
        "Robot_Execute slvMove",
    ]
    assert b["calls"][-7:] == [
        "Robot_Execute slvChangeMode",
        "Robot_Execute GiveArm",
        "Robot_Execute Motor",
        "Variable_Release",
        "Robot_Release",
        "Controller_Disconnect",
        "Service_Stop",
    ]


@pytest.mark.process
@need_netns
def test_bcap_with_2_ms_delay_each_way_keeps_the_servo_within_the_following_error_limit(procs, tmp_path):
    """A 4 ms round trip on the RC7M's 1 ms cycle: targets went out in pairs
    every 2 ms and the servo ran 14 deg behind on J5, with drive_rtt_us at -1.
    Mode 1 now sends one target per slave cycle whatever the round trip, and
    the round trip is measured. The engine's following-error check (27) is the
    backstop: either the servo stays within the limit, or that fault stops it."""
    cfg = config_with(
        tmp_path, BCAP_CFG, "delay.yaml", "schedule:\n  - {t: 0.5, q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0}\n"
    )
    log_path = tmp_path / "delay.lcmlog"
    logger = procs.logger(log_path)
    emu, _, bport = procs.emulator(cfg, extra=EMU_RT + ["--delay-ms", "2"], stats=tmp_path / "emu.json", stream="off")
    eng = procs.engine(cfg, duration=3.5, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    assert eng.wait(60) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    e = np.degrees(np.abs(st["q"] - st["q_ref"]))
    limit = 10.0  # following_error_deg, the engine's default
    rtt = st["drive_rtt_us"][st["drive_rtt_us"] > 0]
    print(
        f"b-CAP, 2 ms each way: peak |q - q_ref| {e.max(axis=0).round(2)} deg, rtt median {np.median(rtt):.0f} us, "
        f"states {np.unique(st['state'])}, fault {st['fault_code'].max()}"
    )
    assert len(rtt) > 2000 and 4000 <= np.median(rtt) < 8000  # the delay, measured
    faulted = (st["state"] == 4).any()
    assert (not faulted and e.max() < limit) or st["fault_code"][st["state"] == 4][0] == 27
    assert not faulted  # and in fact: within it
    assert np.abs(np.degrees(st["q"][-1]) - [45, 45, 135, 45, 45, 45]).max() < 0.5


@pytest.mark.process
@need_netns
@pytest.mark.parametrize("controller", ["rc7m", "rc8"])
def test_killing_the_engine_stops_the_emulated_arm_within_the_bcap_watchdog(procs, client, tmp_path, controller):
    """Denso's protocol has no dead-client watchdog for slave mode (Service_Start's
    WDT is the interval of S_EXECUTING, docs/rc7m.md). What a controller does
    when commands stop: mode 1 holds the last target at once; the emulator's
    watchdog (100 ms, --bcap-watchdog-ms) then releases the silent client as
    Denso's server releases a client's objects: slave mode off, motor off
    (brakes), the arm given back."""
    cfg = BCAP_CFG if controller == "rc7m" else _rc8_config(tmp_path)
    emu, _, bport = procs.emulator(
        cfg, extra=EMU_RT + ["--controller", controller], stats=tmp_path / "emu.json", stream="off"
    )
    eng = procs.engine(cfg, extra=["--drive", f"bcap+udp://127.0.0.1:{bport}", "--realtime"], pin=True)
    c0 = client.wait_for(lambda s: s.drive == 3 and s.drive_fresh, 5.0).cycle
    client.move(np.radians([20, 20, 110, 20, 20, 20]), 2.0, wait=False)
    client.wait_for(lambda s: s.moving and s.cycle >= c0 + 1000, 10.0)  # mid-move
    eng.send_signal(signal.SIGKILL)
    eng.wait()
    procs.wait_event(emu, "bcap_client_lost", 5.0)
    procs.stop(emu)
    b = stats(tmp_path / "emu.json")
    w = b["bcap"]
    since = w["watchdog_trip_tick"] - w["last_request_tick"]
    print(
        f"{controller}: watchdog tripped {since} ms after the last request; q at trip {w['q_deg_at_trip']}, "
        f"at exit {b['q_deg']}"
    )
    assert w["watchdog_trips"] == 1 and w["watchdog_ms"] == 100.0
    assert 100 <= since <= 101  # the documented time, in controller ticks
    assert w["slave_mode"] == -1 and not w["motor"] and w["error"] == 0x83201487
    np.testing.assert_allclose(b["q_deg"], w["q_deg_at_trip"], atol=1e-9)  # braked from the trip on


# ---------------------------------------------------------------- the RC7M read side, velocity mode
@pytest.mark.process
@need_netns
@pytest.mark.parametrize("write", ["position", "velocity"])
def test_stream_velocity_mode_and_measured_currents_in_a_logged_run(procs, tmp_path, write):
    """The read side: the state frame's measured motor currents and per-joint
    words reach status and the log (they stopped at the drive), with τ = G Kt i
    (Table 6.1, written out here). Position write, no RC7M-side gains: the
    current measured at tick k+1 is the command of cycle k, clamped to the
    joint's limit. Velocity write (Denso's velocity mode, a position increment
    per cycle) with the RC7M side's PID: its servo integrates the increments and
    adds its own current, so measured and commanded differ by that PID."""
    gkt = np.array([120, 160, 120, 100, 100, 100]) * np.array([0.38, 0.38, 0.22, 0.21, 0.21, 0.21])
    extra = "schedule:\n  - {t: 0.5, q_deg: [10, 10, 100, 10, 10, 10], duration: 2.0}\n"
    cfg = config_with(tmp_path, STREAM_CFG, "rw.yaml", extra)
    text = cfg.read_text()
    if write == "velocity":
        kp, ki, kd = 300.0 / gkt, 0.0 * gkt, 6.0 / gkt
        text = text.replace(
            "  connect_timeout_s: 5.0",
            "  connect_timeout_s: 5.0\n  write: velocity\n"
            f"  servo_kp: {[float(x) for x in kp]}\n  servo_ki: {[float(x) for x in ki]}\n"
            f"  servo_kd: {[float(x) for x in kd]}",
        )
    cfg.write_text(text)
    log_path = tmp_path / "rw.lcmlog"
    logger = procs.logger(log_path)
    emu, sport, _ = procs.emulator(cfg, extra=EMU_RT + LOOSE_WATCHDOG, stats=tmp_path / "emu.json", bcap="off")
    eng = procs.engine(cfg, duration=3.5, extra=["--drive", f"stream+udp://127.0.0.1:{sport}", "--realtime"], pin=True)
    assert eng.wait(40) == 0
    procs.stop_logger(logger)
    procs.stop(emu)
    st = read_log(log_path)["DENSORT_STATUS"]
    e = stats(tmp_path / "emu.json")["stream"]
    assert st["current_measured"].all()
    np.testing.assert_allclose(st["tau_meas"], st["current_meas"] * gkt, rtol=1e-12, atol=1e-12)
    assert (st["joint_status"][10:][st["state"][10:] != 4] & 1).all()  # every joint's word: motor on while running
    peak = np.degrees(np.abs(st["e"])).max(axis=0)
    i_max = np.array(
        [d.current_max for d in _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml"))).plant.drives]
    )
    # cycle k's command is applied at tick k+1: compare where no frame was lost or missed in between
    nxt = (st["drive_fresh"][1:] & (np.diff(st["drive_lost"]) == 0) & st["drive_fresh"][:-1]).astype(bool)
    applied = np.clip(st["current_cmd"][:-1], -i_max, i_max)[nxt]
    match = np.isclose(st["current_meas"][1:][nxt], applied, rtol=1e-12, atol=1e-12).all(axis=1).mean()
    print(
        f"{write}: peaks {peak.round(3)} deg; measured = last command (clamped) on {match:.4f} of the clean cycles; "
        f"velocity ticks {e['velocity_ticks']}, servo ticks {e['servo_ticks']}"
    )
    if write == "position":
        assert match > 0.98 and e["velocity_ticks"] == 0
    else:
        assert e["velocity_ticks"] > 2500 and e["servo_ticks"] >= e["velocity_ticks"]
        assert match < 0.5  # the RC7M side's own PID adds its current
    assert (peak < 3.0).all() and np.abs(np.degrees(st["q"][-1]) - [10, 10, 100, 10, 10, 10]).max() < 1.0
    # and the plots draw them
    from densort.viz.plots import plot_log

    paths = plot_log(log_path, tmp_path / "plots")
    assert (tmp_path / "plots" / "currents.png") in paths and (
        tmp_path / "plots" / "currents.png"
    ).stat().st_size > 10_000
