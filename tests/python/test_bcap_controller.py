"""densort-rc7m-emu as a stock controller (docs/rc7m.md, "The emulator" and "Slave-mode
errors"): the calls, variables, argument shapes, errors, retries and timing that Denso's
own software uses, tried with a b-CAP client written from the public protocol
(bcap_client.py), and Denso's ROS driver's call sequence, call for call."""

import numpy as np
import pytest

import densort
from bcap_client import (
    ARRAY,
    BOOL,
    BSTR,
    CONTROLLER_CONNECT,
    CONTROLLER_DISCONNECT,
    CONTROLLER_EXECUTE,
    CONTROLLER_GETROBOT,
    CONTROLLER_GETROBOTNAMES,
    CONTROLLER_GETTASK,
    CONTROLLER_GETTASKNAMES,
    CONTROLLER_GETVARIABLE,
    I4,
    R8,
    ROBOT_EXECUTE,
    ROBOT_GETVARIABLE,
    ROBOT_RELEASE,
    SERVICE_START,
    SERVICE_STOP,
    TASK_GETVARIABLE,
    TASK_RELEASE,
    UI1,
    VARIABLE_GETVALUE,
    VARIABLE_PUTVALUE,
    VARIABLE_RELEASE,
    VARIANT,
    BcapClient,
    boolean,
    bstr,
    e_i4,
    e_r4s,
    e_r8s,
    e_ui1s,
    empty,
    i2,
    i4,
    i4s,
    r8s,
)
from engine_procs import need_netns

# every test here runs the emulator (and most the driver sequence against it): the process tier
pytestmark = pytest.mark.process

BCAP_CFG = densort.data_path("engine/bcap.yaml")
EMU = ["--realtime", "--controller", "rc8"]
DENSO_OPTION = ",WDT=400,InvokeTimeout=180000"  # Denso's driver's Service_Start option
S_OK, S_BUF_FULL, E_INVALIDARG, E_ARM_TAKEN = 0, 0x0F200501, 0x80070057, 0x83201485
MODE_WORD = 0x400000 | 0x3F  # Denso's driver since v3.1.0: the 9th value, 0x400000 | the arm's joint bits


def u32(v):
    return v & 0xFFFFFFFF


def _config(tmp_path, start_deg=None):
    """bcap.yaml with the scenario's path made absolute, and another start pose."""
    text = BCAP_CFG.read_text().replace(" scenarios/", f" {densort.data_path('scenarios')}/")
    if start_deg is not None:
        text = text.replace("start_q_deg: [0, 0, 90, 0, 0, 0]", f"start_q_deg: {list(start_deg)}")
    p = tmp_path / "emu.yaml"
    p.write_text(text)
    return p


def _emu(procs, tmp_path, extra=(), bcap="udp", start_deg=None):
    emu, _, port = procs.emulator(
        _config(tmp_path, start_deg), extra=EMU + list(extra), stats=tmp_path / "emu.json", stream="off", bcap=bcap
    )
    return emu, port


def _stats(procs, emu, tmp_path):
    import json

    procs.stop(emu)
    return json.loads((tmp_path / "emu.json").read_text())["bcap"]


def _connect(c, option=DENSO_OPTION):
    """Service_Start, Controller_Connect (VRC provider), Controller_GetRobot: (controller, robot) handles."""
    assert c.call(SERVICE_START, bstr(option)).hr == S_OK
    r = c.call(CONTROLLER_CONNECT, bstr(""), bstr("CaoProv.DENSO.VRC"), bstr("localhost"), bstr(""))
    assert r.hr == S_OK and r.vt == I4, r  # Denso's client takes a handle only as VT_I4
    rob = c.call(CONTROLLER_GETROBOT, i4(r.value), bstr("Arm"), bstr(""))
    assert rob.hr == S_OK and rob.vt == I4
    return r.value, rob.value


def _execute(c, hrob, cmd, param=None):
    return c.call(ROBOT_EXECUTE, i4(hrob), bstr(cmd), param if param is not None else empty())


def _slave(c, hrob, send_fmt=0x120, recv_fmt=0x124, mode=0x202):
    """Motor on, then Denso's order into slave mode: formats, TakeArm, slvChangeMode."""
    assert _execute(c, hrob, "Motor", i2(1)).hr == S_OK
    assert _execute(c, hrob, "slvSendFormat", i4(send_fmt)).hr == S_OK
    assert _execute(c, hrob, "slvRecvFormat", i4(recv_fmt)).hr == S_OK
    assert _execute(c, hrob, "TakeArm", i4s([0, 1])).hr == S_OK
    assert _execute(c, hrob, "slvChangeMode", i4(mode)).hr == S_OK


def _move(c, hrob, pose_deg, word=MODE_WORD, io=True):
    """slvMove in Denso's driver's shape: VARIANT[R8 x 9, I4 mini I/O, I4 hand I/O] (send format 0x120)."""
    vals = list(pose_deg) + [0.0] * (8 - len(pose_deg)) + ([float(word)] if word is not None else [])
    arg = _variant([e_r8s(vals), e_i4(0), e_i4(0)]) if io else r8s(vals)
    return _execute(c, hrob, "slvMove", arg)


def _variant(elems):
    from bcap_client import variant

    return variant(elems)


def _get_var(c, get_fid, hobj, name):
    r = c.call(get_fid, i4(hobj), bstr(name), bstr(""))
    assert r.hr == S_OK and r.vt == I4, (name, hex(u32(r.hr)))
    return r.value


def _value(c, hvar):
    r = c.call(VARIABLE_GETVALUE, i4(hvar))
    assert r.hr == S_OK, hex(u32(r.hr))
    return r


START = [0.0, 0.0, 90.0, 0.0, 0.0, 0.0]


# ---------------------------------------------------------------- transports
@need_netns
def test_one_port_serves_udp_and_tcp_at_once_and_a_closed_connection_releases_the_arm(procs, tmp_path):
    """Denso's driver opens its ACT service over UDP and its WATCH service over TCP, to
    the same controller port at once: the emulator serves both (before: one transport
    per run, and the second service's Service_Start failed, 0x8091006F to the driver).
    A TCP client that closes without Service_Stop loses what it held, as Denso's
    server releases a connection's objects."""
    emu, port = _emu(procs, tmp_path, bcap="both")
    act, watch = BcapClient(port, "udp"), BcapClient(port, "tcp")
    hc_a, hr_a = _connect(act)
    hc_w, hr_w = _connect(watch)
    assert (hc_a, hr_a) == (hc_w, hr_w)  # one controller, one robot
    assert _execute(watch, hr_w, "TakeArm", i4s([0, 1])).hr == S_OK
    assert _execute(act, hr_a, "TakeArm", i4s([0, 1])).hr == E_ARM_TAKEN  # the arm is the TCP client's
    mark = procs.mark(emu)
    watch.close()  # no Service_Stop: the connection is gone
    procs.wait_event(emu, "bcap_client_closed", 5.0, after=mark)
    assert _execute(act, hr_a, "TakeArm", i4s([0, 1])).hr == S_OK
    assert _execute(act, hr_a, "GiveArm").hr == S_OK
    assert act.call(SERVICE_STOP).hr == S_OK
    act.close()
    b = _stats(procs, emu, tmp_path)
    assert b["transport"] == "both" and b["arm_refusals"] == 1 and b["tcp_closed"] == 1


# ---------------------------------------------------------------- the driver's calls
@need_netns
def test_the_calls_and_variables_densos_driver_uses_answer_in_its_types(procs, tmp_path):
    """Controller_GetRobotNames / GetTaskNames, the @ variables (read, and @SERVO_ON written
    VT_BOOL), ClearError, HighCurJntEx, GetCurErrorCount / GetCurErrorInfo, GetErrorDescription,
    TakeArm I4[0, 1] / GiveArm, every handle sent as VT_I4 (Denso's client encodes every handle
    so). Before, GetRobotNames was 0x80004001 and the driver stopped there."""
    emu, port = _emu(procs, tmp_path)
    c = BcapClient(port)
    hc, hrob = _connect(c)
    robots = c.call(CONTROLLER_GETROBOTNAMES, i4(hc), bstr(""))
    assert robots.hr == S_OK and robots.vt == ARRAY | BSTR and robots.value == ["Arm"]
    tasks = c.call(CONTROLLER_GETTASKNAMES, i4(hc), bstr(""))
    assert tasks.hr == S_OK and tasks.vt == ARRAY | BSTR and len(tasks.value) >= 1
    htask = c.call(CONTROLLER_GETTASK, i4(hc), bstr(tasks.value[0]), bstr("")).value
    version = _value(c, _get_var(c, CONTROLLER_GETVARIABLE, hc, "@VERSION"))
    assert version.vt == BSTR and len(version.value.split(".")) == 3
    type_name = _value(c, _get_var(c, ROBOT_GETVARIABLE, hrob, "@TYPE_NAME"))
    assert type_name.vt == BSTR and type_name.value == "VP-6242"
    herr = _get_var(c, CONTROLLER_GETVARIABLE, hc, "@ERROR_CODE")
    assert _value(c, herr).vt == I4 and _value(c, herr).value == 0
    for name, vt in (("@MODE", I4), ("@LOCK", BOOL), ("@EMERGENCY_STOP", BOOL), ("I*", I4), ("P*", ARRAY | 4)):
        assert _value(c, _get_var(c, CONTROLLER_GETVARIABLE, hc, name)).vt == vt, name
    for name in ("@STATUS", "@START", "@STOP"):
        _get_var(c, TASK_GETVARIABLE, htask, name)
    assert c.call(CONTROLLER_EXECUTE, i4(hc), bstr("ClearError"), empty()).hr == S_OK
    angles = _value(c, _get_var(c, ROBOT_GETVARIABLE, hrob, "@CURRENT_ANGLE"))
    jnt = _execute(c, hrob, "HighCurJntEx")
    assert jnt.hr == S_OK and jnt.vt == ARRAY | R8 and len(jnt.value) == 9  # Denso's driver drops element 0
    np.testing.assert_allclose(jnt.value[1:], angles.value, atol=1e-9)
    np.testing.assert_allclose(jnt.value[1:7], START, atol=0.05)
    hservo = _get_var(c, ROBOT_GETVARIABLE, hrob, "@SERVO_ON")
    assert _value(c, hservo).value == 0
    assert c.call(VARIABLE_PUTVALUE, i4(hservo), boolean(True)).hr == S_OK  # the driver's motor on
    assert _value(c, hservo).vt == BOOL and _value(c, hservo).value == -1
    assert _execute(c, hrob, "TakeArm", i4s([1, 1])).hr == E_INVALIDARG  # one arm group, 0
    assert _execute(c, hrob, "TakeArm", i4s([0, 1])).hr == S_OK
    assert _execute(c, hrob, "slvChangeMode", i4(0x202)).hr == S_OK  # the motor is on: @SERVO_ON did it
    assert _execute(c, hrob, "slvChangeMode", i4(0)).hr == S_OK
    count = c.call(CONTROLLER_EXECUTE, i4(hc), bstr("GetCurErrorCount"), empty())
    assert count.hr == S_OK and count.vt == I4 and count.value == 0
    desc = c.call(CONTROLLER_EXECUTE, i4(hc), bstr("GetErrorDescription"), i4(u32(0x83204071) - (1 << 32)))
    assert desc.hr == S_OK and desc.vt == BSTR and "J1" in desc.value
    assert _execute(c, hrob, "GiveArm").hr == S_OK
    assert c.call(VARIABLE_PUTVALUE, i4(hservo), boolean(False)).hr == S_OK
    assert c.call(SERVICE_STOP).hr == S_OK
    b = _stats(procs, emu, tmp_path)
    assert not b["motor"] and b["unknown"] == 0 and b["malformed"] == 0


# ---------------------------------------------------------------- slvMove's shapes
@need_netns
def test_slvmove_takes_the_8_and_the_9_value_shapes_and_answers_in_the_receive_formats_shape(procs, tmp_path):
    """Denso's driver v3.0.x sends 8 values; since v3.1.0 it sends 9, the 9th the mode word
    0x400000 | joint bits, inside VARIANT[R8 x 9, I4, I4] (send format 0x120). Before, the
    9-value shape was refused (0x80070057). Anything else is refused: a wrong count, type or
    mode word. The reply has exactly the receive format's elements."""
    emu, port = _emu(procs, tmp_path)
    c = BcapClient(port)
    _, hrob = _connect(c)
    _slave(c, hrob, 0x120, 0x124, 0x102)
    for word in (None, 0, MODE_WORD, 0x400000 | 0xFF):
        r = _move(c, hrob, START, word)
        assert r.hr == S_OK, (word, hex(u32(r.hr)))
        assert [vt for vt, _ in r.args[0][1]] == [ARRAY | R8, I4, I4]  # receive format 0x124: P + J, mini, hand
        pj = r.args[0][1][0][1]
        assert len(pj) == 7 + 8 and np.allclose(pj[7:13], START, atol=0.05)
    for word in (0x123, 0x400000, 0x400000 | 0x1F, 0x800000 | 0x3F):  # not a mode word; a joint of the arm left out
        assert _move(c, hrob, START, word).hr == E_INVALIDARG, hex(word)
    bad = [
        _variant([e_r8s(START + [0, 0, MODE_WORD]), e_i4(0)]),  # one element short
        _variant([e_r8s(START + [0, 0, MODE_WORD]), e_i4(0), e_i4(0), e_i4(0)]),  # one too many
        _variant([e_r4s(START + [0, 0, MODE_WORD]), e_i4(0), e_i4(0)]),  # R4: an RC8 takes R8
        _variant([e_r8s(START + [0]), e_i4(0), e_i4(0)]),  # 7 values
        _variant([e_r8s(START + [0, 0, MODE_WORD, 0]), e_i4(0), e_i4(0)]),  # 10
        r8s(START + [0, 0, MODE_WORD]),  # a bare array where the format asks for the VARIANT
    ]
    for arg in bad:
        assert _execute(c, hrob, "slvMove", arg).hr == E_INVALIDARG
    assert _execute(c, hrob, "slvChangeMode", i4(0)).hr == S_OK
    # send format 0, receive format 0x002: a bare R8 array each way, 8 or 9 values in
    assert _execute(c, hrob, "slvSendFormat", i4(0)).hr == S_OK
    assert _execute(c, hrob, "slvRecvFormat", i4(0x002)).hr == S_OK
    assert _execute(c, hrob, "slvChangeMode", i4(0x102)).hr == S_OK
    for word in (None, MODE_WORD):
        r = _move(c, hrob, START, word, io=False)
        assert r.hr == S_OK and r.vt == ARRAY | R8 and len(r.value) == 8
    assert _execute(c, hrob, "slvChangeMode", i4(0)).hr == S_OK
    b = _stats(procs, emu, tmp_path)
    assert b["bad_format"] == 4 + len(bad)


@need_netns
def test_user_io_in_densos_shape_offset_size_in_bits_and_the_bytes(procs, tmp_path):
    """Send format 0x200: [I4 offset, I4 size in bits = bytes x 8, UI1[bytes]], as Denso's
    driver builds it (offset 128, one byte: [128, 8, UI1[1]]); receive format 0x200:
    [I4 offset, I4 size in bits] in, UI1[bytes] out. Before, the emulator wanted the
    array's length to equal the size field."""
    _, port = _emu(procs, tmp_path)
    c = BcapClient(port)
    _, hrob = _connect(c)
    _slave(c, hrob, 0x200, 0x202, 0x102)

    def move(out_off, out_bits, out_bytes, in_off=128, in_bits=16):
        pose = e_r8s(START + [0, 0, MODE_WORD])
        return _execute(
            c,
            hrob,
            "slvMove",
            _variant([pose, e_i4(out_off), e_i4(out_bits), e_ui1s(out_bytes), e_i4(in_off), e_i4(in_bits)]),
        )

    r = move(128, 8, [0x5A])
    assert r.hr == S_OK, hex(u32(r.hr))
    assert [vt for vt, _ in r.args[0][1]] == [ARRAY | R8, ARRAY | UI1]  # J pose, then the user inputs
    assert len(r.args[0][1][1][1]) == 2  # 16 bits asked for: 2 bytes
    assert move(136, 24, [1, 2, 3]).hr == S_OK
    for args in ((128, 1, [0x5A]), (128, 8, [1, 2]), (130, 8, [1]), (64, 8, [1]), (128, 0, [])):
        assert move(*args).hr == E_INVALIDARG, args  # size not bytes x 8; offset below 128 or off the 8-bit grid
    assert move(128, 8, [1], in_bits=12).hr == E_INVALIDARG
    assert _execute(c, hrob, "slvChangeMode", i4(0)).hr == S_OK


# ---------------------------------------------------------------- software limits
def _ramp(c, hrob, start, joint, step, n):
    """slvMove in mode 0x202 from `start`, joint `joint` by `step` deg per cycle; the
    replies' J angles, until the first failure: (angles, the failing HRESULT or 0)."""
    pose, seen = list(start), []
    for _ in range(n):
        pose[joint] += step
        r = _move(c, hrob, pose, word=None)  # the 8-value shape: the subject here is the limit
        if r.hr != S_OK:
            return seen, u32(r.hr)
        seen.append(r.args[0][1][0][1][7:13])
    return seen, 0


@need_netns
def test_a_target_beyond_a_joint_limit_is_a_software_limit_error_and_clear_error_recovers(procs, tmp_path):
    """A target beyond a joint's limit is refused with 0x83204070 + the joint (J1..J8), not
    clamped (before: S_OK, and the arm stopped at the limit): slave mode is left, the arm
    holds where its last valid target put it with the motor on, and every slvMove after it
    gets the error until Controller_Execute ClearError and slvChangeMode again (Denso's
    driver and docs/rc7m.md, "Slave-mode errors")."""
    emu, port = _emu(procs, tmp_path, start_deg=[155, 0, 90, -155, 0, 0])
    c = BcapClient(port)
    hc, hrob = _connect(c)
    _slave(c, hrob)
    seen, hr = _ramp(c, hrob, [155, 0, 90, -155, 0, 0], 0, 0.5, 40)  # J1 at 62.5 deg/s toward 175 (limit 160)
    print(f"J1 ramp: {len(seen)} targets taken, then {hex(hr)}; J1 read back up to {np.max(np.array(seen)[:, 0]):.3f}")
    assert hr == 0x83204071, hex(hr)
    j1 = np.array(seen)[:, 0]
    assert j1.max() <= 160.0 and len(seen) == 10  # targets 155.5 .. 160 taken, 160.5 refused
    herr = _get_var(c, CONTROLLER_GETVARIABLE, hc, "@ERROR_CODE")
    assert u32(_value(c, herr).value) == 0x83204071
    count = c.call(CONTROLLER_EXECUTE, i4(hc), bstr("GetCurErrorCount"), empty())
    info = c.call(CONTROLLER_EXECUTE, i4(hc), bstr("GetCurErrorInfo"), i4(0))
    assert count.value == 1 and info.vt == ARRAY | VARIANT
    (code_vt, code), (msg_vt, msg) = info.value[:2]
    assert code_vt == I4 and u32(code) == 0x83204071 and msg_vt == BSTR and "J1" in msg
    assert u32(_move(c, hrob, [160, 0, 90, -155, 0, 0]).hr) == 0x83204071  # latched: slave mode was left
    assert u32(_execute(c, hrob, "slvChangeMode", i4(0x202)).hr) == 0x83204071  # not before ClearError
    held = _value(c, _get_var(c, ROBOT_GETVARIABLE, hrob, "@CURRENT_ANGLE")).value[:6]
    assert 155.0 < held[0] <= 160.0  # the arm holds short of the limit (the targets still queued were dropped)
    assert c.call(CONTROLLER_EXECUTE, i4(hc), bstr("ClearError"), empty()).hr == S_OK
    assert _value(c, herr).value == 0
    assert _execute(c, hrob, "slvChangeMode", i4(0x202)).hr == S_OK  # recovered: stream again
    seen, hr = _ramp(c, hrob, held, 3, -0.5, 40)  # from where it holds, J4 toward -175 (limit -160)
    assert hr == 0x83204074 and np.array(seen)[:, 3].min() >= -160.0, hex(hr)
    b = _stats(procs, emu, tmp_path)
    assert b["limit_errors"] == 2 and b["motor"] and b["slave_mode"] == -1
    assert b["speed_errors"] == 0 and b["clear_errors"] == 1


# ---------------------------------------------------------------- retries
@need_netns
def test_retries_under_host_stalls_are_answered_from_the_stored_reply_never_run_twice(procs, tmp_path):
    """Mode 0x202 (a held reply) with Denso's slave-mode client (16 ms per try, 3 tries)
    and the emulator's host held 20 ms every 100 ms: tries time out, and every retry
    (a new serial, the first try's in the reserved field) is answered from the stored
    reply. Before, a retry of a held slvMove ran a second time (5 of 5 in the issue's
    run). Counted: the moves the emulator ran equal the calls the client made."""
    emu, port = _emu(procs, tmp_path, extra=["--host-stall-every", "0.1", "--host-stall-ms", "20"])
    c = BcapClient(port)
    _, hrob = _connect(c)
    _slave(c, hrob)
    c.timeout, c.retries = 0.016, 3
    first = len(c.first_serials)
    pose, answered = list(START), 0
    for _ in range(200):  # about 1.6 s of 8 ms slave cycles: 16 stalls
        pose[0] += 0.01
        answered += _move(c, hrob, pose, word=None).hr == S_OK  # the 8-value shape: the subject is the retry
    moves = len(c.first_serials) - first
    c.timeout, c.retries = 3.0, 5
    assert _execute(c, hrob, "slvChangeMode", i4(0)).hr == S_OK
    b = _stats(procs, emu, tmp_path)
    print(
        f"host stalls: {moves} calls, {c.retried} retried, {answered} answered; emulator ran {b['moves']}, "
        f"held {b.get('held_replies')} replies, answered {b['retries']} retries from the store"
    )
    assert c.retried >= 3  # the stalls made the client retry
    assert b["moves"] == moves  # each call ran once, however often it was tried
    assert b["retries"] >= 3 and b["held_replies"] > 0  # answered from the store; mode 2 held replies


# ---------------------------------------------------------------- watchdog interval, S_EXECUTING
@need_netns
@pytest.mark.parametrize(
    "option,hr",
    [
        (",WDT=79", E_INVALIDARG),  # below Denso's server's minimum, 80 ms (MIN_WDT_INTERVAL)
        (",WDT=80", S_OK),
        (",WDT=400,InvokeTimeout=79", E_INVALIDARG),  # the same minimum
        (DENSO_OPTION, S_OK),
        ("", S_OK),  # no WDT: no S_EXECUTING
    ],
)
def test_service_start_refuses_a_watchdog_interval_below_80_ms(procs, tmp_path, option, hr):
    """Before, WDT=50 was accepted (the minimum was 1 ms); Denso's server refuses it."""
    _, port = _emu(procs, tmp_path)
    c = BcapClient(port)
    assert c.call(SERVICE_START, bstr(option)).hr == hr


@need_netns
@pytest.mark.parametrize("wdt,executing", [(400, 2), (100, 9)])
def test_a_slow_call_sends_s_executing_every_wdt_and_its_retry_is_not_run_again(procs, tmp_path, wdt, executing):
    """--slow-call Motor=1000: the Motor call takes 1 s, and while it runs the emulator sends
    S_EXECUTING every WDT ms (Denso's server; the client restarts its wait on each), so a
    client whose timeout is shorter than the call but longer than WDT succeeds. A retry
    sent during the call is answered from its stored reply: the motor switched once."""
    emu, port = _emu(procs, tmp_path, extra=["--slow-call", "Motor=1000"])
    c = BcapClient(port)
    _, hrob = _connect(c, f",WDT={wdt}")
    c.timeout = 0.6
    r = _execute(c, hrob, "Motor", i2(1))
    assert r.hr == S_OK and r.tries == 1 and r.executing == executing, r
    c.timeout = 0.3  # shorter than WDT=400: tries time out while the call runs
    r = _execute(c, hrob, "Motor", i2(0))
    c.timeout = 3.0
    assert r.hr == S_OK, r
    b = _stats(procs, emu, tmp_path)
    assert b["motor_cmds"] == 2 and b["slow_calls"] == 2 and not b["motor"]
    assert b["executing_sent"] >= executing


# ---------------------------------------------------------------- Denso's driver, call for call
class DensoDriver:
    """Denso's ROS driver for an RC8, call for call: denso_robot_core and
    denso_robot_control v3.3.0 (DENSORobot/denso_robot_ros: denso_robot_core/src/
    denso_controller.cpp, denso_controller_rc8.cpp, denso_base.cpp, denso_robot.cpp,
    denso_variable.cpp, denso_task.cpp; denso_robot_control/src/denso_robot_hw.cpp;
    bcap_service/src/bcap_service.cpp; bcap_core/src/bCAPClient/bcap_client.c), with
    its default launch values (config.xml, send format 0x120, receive format 0x124).
    Written from those sources' order and argument types; no code copied.

    Two services to the same port: ACT (UDP) and WATCH (TCP), each 3000 ms x 5 tries
    and Service_Start ",WDT=400,InvokeTimeout=180000". Every handle goes out as VT_I4
    (bcap_client encodes them so). In slave mode ACT's timeout is 16 ms (sync) or 8 ms
    (async), 3 tries; over TCP (one try, never lost) the test gives it 1 s, so that the
    shared host's scheduling does not fail a call that TCP delivers anyway."""

    ACT, WATCH = 0, 1
    CTRL_VARS = (
        "I*",
        "F*",
        "D*",
        "S*",
        "IO*",
        "V*",
        "P*",
        "J*",
        "T*",
        "@MODE",
        "@LOCK",
        "@ERROR_CODE",
        "@EMERGENCY_STOP",
    )
    ROBOT_VARS = ("@CURRENT_POSITION", "@CURRENT_ANGLE", "@SERVO_ON", "@SPEED", "@ACCEL", "@DECEL", "@EXTSPEED")
    TASK_VARS = ("@STATUS", "@START", "@STOP")

    def __init__(self, port, act="udp", robot_name="VP-6242"):
        self.srv = [BcapClient(port, act, 3.0, 5), BcapClient(port, "tcp", 3.0, 5)]
        self.robot_name = robot_name
        self.log = []  # (service, call, HRESULT), in order
        self.created = ([], [])  # per service: (release function, handle), in creation order
        self.h_ctrl, self.h_rob, self.vars, self.mode = [0, 0], [0, 0], {}, 0

    def call(self, s, what, fid, *args):
        r = self.srv[s].call(fid, *args)
        self.log.append((s, what, u32(r.hr)))
        return r

    def add_object(self, get_fid, name, parent, release):
        """DensoBase::AddObject: the object on ACT, then on WATCH; its handles."""
        handles = []
        for s in (self.ACT, self.WATCH):
            r = self.call(s, name, get_fid, i4(parent[s]), bstr(name), bstr(""))
            assert r.hr == S_OK and r.vt == I4, (name, hex(u32(r.hr)))
            handles.append(r.value)
            self.created[s].append((release, r.value))
        return handles

    def names(self, fid, what):
        r = self.call(self.WATCH, what, fid, i4(self.h_ctrl[self.WATCH]), bstr(""))
        assert r.hr == S_OK and r.vt in (ARRAY | BSTR, ARRAY | VARIANT), (what, r)
        return r.value if r.vt == ARRAY | BSTR else [v for _, v in r.value]

    def execute(self, s, fid, h, cmd, param=None):
        return self.call(s, cmd, fid, i4(h), bstr(cmd), param if param is not None else empty())

    def start(self):
        """DensoRobotCore::Initialize, then DensoRobotHW::Initialize up to the slave mode."""
        for s in (self.ACT, self.WATCH):  # BCAPService::Connect
            assert self.call(s, "Service_Start", SERVICE_START, bstr(DENSO_OPTION)).hr == S_OK
        for s in (self.ACT, self.WATCH):  # DensoControllerRC8::AddController
            r = self.call(
                s, "Controller_Connect", CONTROLLER_CONNECT, *map(bstr, ("", "CaoProv.DENSO.VRC", "localhost", ""))
            )
            assert r.hr == S_OK and r.vt == I4
            self.h_ctrl[s] = r.value
            self.created[s].append((CONTROLLER_DISCONNECT, r.value))
        for name in self.CTRL_VARS:  # config.xml's controller variables
            self.vars[name] = self.add_object(CONTROLLER_GETVARIABLE, name, self.h_ctrl, VARIABLE_RELEASE)
        robots = self.names(CONTROLLER_GETROBOTNAMES, "Controller_GetRobotNames")
        assert robots, "no robot"
        for name in robots:  # AddRobot: each robot, then its config.xml variables
            self.h_rob = self.add_object(CONTROLLER_GETROBOT, name, self.h_ctrl, ROBOT_RELEASE)
            for v in self.ROBOT_VARS:
                self.vars[v] = self.add_object(ROBOT_GETVARIABLE, v, self.h_rob, VARIABLE_RELEASE)
        for name in self.names(CONTROLLER_GETTASKNAMES, "Controller_GetTaskNames"):
            h_task = self.add_object(CONTROLLER_GETTASK, name, self.h_ctrl, TASK_RELEASE)
            for v in self.TASK_VARS:
                self.add_object(TASK_GETVARIABLE, v, h_task, VARIABLE_RELEASE)
        self.vars["@VERSION"] = self.add_object(CONTROLLER_GETVARIABLE, "@VERSION", self.h_ctrl, VARIABLE_RELEASE)
        version = self.get_value("@VERSION")
        assert version.vt == BSTR and all(p.isdigit() for p in version.value.split(".")), version
        # DensoRobotHW::Initialize: CheckRobotType, @ERROR_CODE (added already), ClearError, HighCurJntEx, @SERVO_ON
        self.vars["@TYPE_NAME"] = self.add_object(ROBOT_GETVARIABLE, "@TYPE_NAME", self.h_rob, VARIABLE_RELEASE)
        type_name = self.get_value("@TYPE_NAME").value
        n = min(len(type_name), len(self.robot_name))
        assert type_name[:n] == self.robot_name[:n], type_name
        assert self.clear_error().hr == S_OK
        jnt = self.execute(self.WATCH, ROBOT_EXECUTE, self.h_rob[self.WATCH], "HighCurJntEx")
        assert jnt.hr == S_OK and jnt.vt == ARRAY | R8
        self.joints = jnt.value[1:]
        r = self.call(self.WATCH, "@SERVO_ON", VARIABLE_PUTVALUE, i4(self.vars["@SERVO_ON"][self.WATCH]), boolean(True))
        assert r.hr == S_OK

    def get_value(self, name):
        r = self.call(self.WATCH, name, VARIABLE_GETVALUE, i4(self.vars[name][self.WATCH]))
        assert r.hr == S_OK, (name, hex(u32(r.hr)))
        return r

    def clear_error(self):
        return self.execute(self.WATCH, CONTROLLER_EXECUTE, self.h_ctrl[self.WATCH], "ClearError")

    def robot(self, cmd, param=None):
        return self.execute(self.ACT, ROBOT_EXECUTE, self.h_rob[self.ACT], cmd, param)

    def change_mode(self, mode):
        """DensoRobotHW::ChangeModeWithClearError -> DensoRobot::ChangeMode: the HRESULT."""
        act = self.srv[self.ACT]
        if mode:
            hr = S_OK
            for cmd, param in (
                ("slvSendFormat", i4(0x120)),
                ("slvRecvFormat", i4(0x124)),  # an I4: the time format is 0 (ms), so no [format, 1] array
                ("TakeArm", i4s([0, 1])),
                ("slvChangeMode", i4(mode)),
            ):
                hr = u32(self.robot(cmd, param).hr)
                if hr != S_OK:
                    break
            if hr == S_OK:
                act.timeout = (0.016 if mode & 0x200 else 0.008) if act.transport == "udp" else 1.0
                act.retries = 3
        else:
            act.timeout, act.retries = 3.0, 5
            hr = u32(self.robot("slvChangeMode", i4(0)).hr)
            self.robot("GiveArm")
        if hr != S_OK:
            self.clear_error()
        self.mode = mode if hr == S_OK else 0
        return hr

    def write(self, pose_deg):
        """DensoRobotHW::write: one slvMove (9 values: J1..J8 and the mode word), the reply
        parsed strictly (receive format 0x124: VARIANT[R8 x 15, I4 mini I/O, I4 hand I/O]).
        A failure other than E_BUF_FULL: @ERROR_CODE; if set, slave mode off, the errors read."""
        vals = list(pose_deg) + [0.0] * (8 - len(pose_deg)) + [float(MODE_WORD)]
        r = self.robot("slvMove", _variant([e_r8s(vals), e_i4(0), e_i4(0)]))
        hr = u32(r.hr)
        if hr == S_OK:
            assert [vt for vt, _ in r.value] == [ARRAY | R8, I4, I4] and len(r.value[0][1]) == 15, r.value
            self.joints = r.value[0][1][7:]
            return hr, None
        if hr == 0x83201483:  # E_BUF_FULL: try again next cycle
            return hr, None
        err = u32(self.get_value("@ERROR_CODE").value)
        if err == 0:
            return hr, None
        self.change_mode(0)
        count = self.execute(self.WATCH, CONTROLLER_EXECUTE, self.h_ctrl[self.WATCH], "GetCurErrorCount")
        assert count.hr == S_OK and count.vt == I4
        infos = []
        for i in reversed(range(count.value)):
            info = self.execute(self.WATCH, CONTROLLER_EXECUTE, self.h_ctrl[self.WATCH], "GetCurErrorInfo", i4(i))
            assert info.hr == S_OK and info.vt == ARRAY | VARIANT
            infos.append(info.value)
        return hr, (err, infos)

    def exit(self):
        """BCAPService::Disconnect on each service: its objects released in the order they
        were made (Controller_Disconnect first), then Service_Stop."""
        for s in (self.ACT, self.WATCH):
            for fid, h in self.created[s]:
                self.call(s, "release", fid, i4(h))
            self.call(s, "Service_Stop", SERVICE_STOP)
            self.srv[s].close()


@need_netns
@pytest.mark.parametrize("mode", [0x202, 0x102])
@pytest.mark.parametrize("act", ["udp", "tcp"])
def test_densos_driver_starts_streams_fails_recovers_and_exits_against_the_emulated_rc8(procs, tmp_path, act, mode):
    """Denso's driver (DensoDriver above) against `densort-rc7m-emu --controller rc8`: its
    start-up (two services, config.xml's variables, robot and task names, @VERSION,
    @TYPE_NAME, ClearError, HighCurJntEx, @SERVO_ON), slave mode (0x120 / 0x124 / TakeArm /
    slvChangeMode), 9-value slvMoves, a target beyond J1's limit and the driver's failure
    handling (@ERROR_CODE, slave mode off, GiveArm, GetCurErrorCount / Info), its re-entry
    (ClearError after the refused slvChangeMode, then in again), more slvMoves, and its exit.
    Every call S_OK but the two the error makes fail; before, 18 of 53 calls failed and the
    driver stopped at Controller_GetRobotNames."""
    emu, port = _emu(procs, tmp_path, bcap="both")
    d = DensoDriver(port, act)
    d.start()
    np.testing.assert_allclose(d.joints[:6], START, atol=0.05)
    assert d.change_mode(mode) == S_OK
    pose = list(START)
    ramp = 0.05 if mode == 0x202 else 0.0  # 0x102 streams unpaced here: its slot keeps the newest target
    for _ in range(120):
        pose[0] += ramp
        assert d.write(pose)[0] == S_OK
    hr, error = d.write([170.0] + pose[1:])  # beyond J1's limit (160 deg)
    assert hr == 0x83204071 and error[0] == 0x83204071, (hex(hr), error)
    (code_vt, code), (msg_vt, msg) = error[1][0][:2]
    assert code_vt == I4 and u32(code) == 0x83204071 and msg_vt == BSTR and msg
    assert d.mode == 0
    assert d.change_mode(mode) == 0x83204071  # the error is latched: the driver clears it after the refusal
    assert d.change_mode(mode) == S_OK
    for _ in range(60):
        pose[0] += ramp
        assert d.write(pose)[0] == S_OK
    np.testing.assert_allclose(d.joints[0], pose[0], atol=0.5)
    d.exit()
    b = _stats(procs, emu, tmp_path)
    expected_failures = [(0, "slvMove", 0x83204071), (0, "slvChangeMode", 0x83204071)]
    failures = [(s, w, hr) for s, w, hr in d.log if hr != S_OK]
    print(f"Denso's driver ({act}, 0x{mode:x}): {len(d.log)} calls, failures {failures}; emulator {b['moves']} moves")
    assert failures == expected_failures, failures
    extra_tries = d.srv[0].tries - len(d.srv[0].first_serials)
    assert len(d.log) > 120 and b["unknown"] == 0 and b["malformed"] == 0 and b["retries"] == extra_tries
    assert b["moves"] == 120 + 1 + 60 and b["limit_errors"] == 1
    assert b["slave_mode"] == -1 and not b["motor"]  # Service_Stop released the slave client: motor off
    starts = [c for c in b["calls"] if c == "Service_Start"]
    assert len(starts) == 2 and b["calls"][:6] == [
        "Service_Start",
        "Service_Start",
        "Controller_Connect",
        "Controller_Connect",
        "Controller_GetVariable",
        "Controller_GetVariable",
    ]
    assert "Controller_GetRobotNames" in b["calls"] and "Variable_PutValue" in b["calls"]
