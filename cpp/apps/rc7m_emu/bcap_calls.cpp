// The b-CAP calls the emulated controller serves (bcap_server.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "bcap_server.hpp"

namespace densort::emu {

void BcapServer::handle(const bcap::Packet& p) noexcept {
  ++c_.requests;
  log_call(p);
  Client& cl = clients_[cur_client_];
  auto arg_int = [&](int k, std::int32_t& v) { return p.argc > k && bcap::get_int(p.args[k], v); };
  std::int32_t h = 0;
  switch (static_cast<std::int32_t>(p.id)) {
    case bcap::kServiceStart: {
      // option ",WDT=n,InvokeTimeout=n" (Denso's driver): WDT is the interval of
      // S_EXECUTING while a call runs (bcap_server.c), not a dead-client timer
      cl.started = true;
      char opt[128] = {};
      if (p.argc > 0 && !bcap::get_string(p.args[0], opt, sizeof opt)) return reply(p, bcap::kEInvalidArg);
      if (const char* w = std::strstr(opt, "WDT=")) {
        const long v = std::strtol(w + 4, nullptr, 10);
        if (v < 1) return reply(p, bcap::kEInvalidArg);
        cl.wdt_ms = static_cast<std::uint32_t>(v);
      }
      return reply(p, bcap::kSOk);
    }
    case bcap::kServiceStop:
      release_client(cur_client_);
      cl.started = false;
      return reply(p, bcap::kSOk);
    case bcap::kControllerConnect: {
      // the provider names the controller kind
      const char* want = o_.rc8 ? "CaoProv.DENSO.VRC" : "CaoProv.DENSO.RC7";
      if (p.argc < 2 || !bcap::string_equals(p.args[1], want)) return reply(p, bcap::kEInvalidArg);
      return reply(p, bcap::kSOk, Answer::kI4, 1);
    }
    case bcap::kControllerDisconnect:
    case bcap::kRobotRelease: return reply(p, arg_int(0, h) ? bcap::kSOk : bcap::kEInvalidArg);
    case bcap::kTaskStart:
    case bcap::kTaskStop:
    case bcap::kTaskRelease:
      if (!(arg_int(0, h) && h == 2)) return reply(p, bcap::kEHandle);
      cl.task_running = static_cast<std::int32_t>(p.id) == bcap::kTaskStart;
      return reply(p, bcap::kSOk);
    case bcap::kVariableRelease: return reply(p, arg_int(0, h) && (h == 4 || h == 5) ? bcap::kSOk : bcap::kEHandle);
    case bcap::kControllerGetTask:
      return reply(p, arg_int(0, h) && h == 1 ? bcap::kSOk : bcap::kEHandle, Answer::kI4, 2);
    case bcap::kControllerGetRobot:
      return reply(p, arg_int(0, h) && h == 1 ? bcap::kSOk : bcap::kEHandle, Answer::kI4, 3);
    case bcap::kControllerGetVariable:  // @VERSION, as Denso's driver reads it at start
      if (!(arg_int(0, h) && h == 1 && p.argc > 1 && bcap::string_equals(p.args[1], "@VERSION")))
        return reply(p, bcap::kEInvalidArg);
      return reply(p, bcap::kSOk, Answer::kI4, 5);
    case bcap::kRobotGetVariable:
      if (!(arg_int(0, h) && h == 3 && p.argc > 1 && bcap::string_equals(p.args[1], "@CURRENT_ANGLE")))
        return reply(p, bcap::kEInvalidArg);
      return reply(p, bcap::kSOk, Answer::kI4, 4);
    case bcap::kVariableGetValue: {
      if (arg_int(0, h) && h == 5)
        return reply(p, bcap::kSOk, Answer::kString, 0, nullptr, 0, false, o_.rc8 ? "2.5.0" : "1.0.0");
      if (!(arg_int(0, h) && h == 4)) return reply(p, bcap::kEHandle);
      double v[8];
      arm_.angles_deg(v);
      return reply(p, bcap::kSOk, Answer::kReals, 0, v, 8, false);
    }
    case bcap::kControllerExecute:
      if (!(arg_int(0, h) && h == 1 && p.argc > 1)) return reply(p, bcap::kEInvalidArg);
      if (bcap::string_equals(p.args[1], "ClearError")) {
        ++c_.clear_errors;
        error_ = 0;
        return reply(p, bcap::kSOk);
      }
      if (bcap::string_equals(p.args[1], "PutAutoMode")) return reply(p, bcap::kSOk);
      ++c_.unknown;
      return reply(p, bcap::kENotImpl);
    case bcap::kRobotExecute:
      if (!(arg_int(0, h) && h == 3 && p.argc > 1)) return reply(p, bcap::kEHandle);
      return robot_execute(p);
    default: ++c_.unknown; return reply(p, bcap::kENotImpl);
  }
}

void BcapServer::robot_execute(const bcap::Packet& p) noexcept {
  const bcap::Arg& c = p.args[1];
  auto is = [&](const char* name) { return bcap::string_equals(c, name); };
  std::int32_t param = 0;
  const bool has_param = p.argc > 2 && bcap::get_int(p.args[2], param);
  // While a client holds the arm, only it may move it (TakeArm's exclusivity)
  const bool moves_arm =
      is("Motor") || is("slvChangeMode") || is("slvMove") || is("slvSendFormat") || is("slvRecvFormat");
  if ((moves_arm || is("TakeArm")) && arm_owner_ >= 0 && arm_owner_ != cur_client_) {
    ++c_.arm_refusals;
    return reply(p, bcap::kEArmTaken);
  }
  if (is("TakeArm")) {
    arm_owner_ = cur_client_;
    return reply(p, bcap::kSOk);
  }
  if (is("GiveArm")) {
    if (arm_owner_ != cur_client_) return reply(p, arm_owner_ < 0 ? bcap::kSOk : bcap::kEArmTaken);
    if (slave_mode_ != kNoSlave) leave_slave(0);  // giving the arm back ends slave mode
    arm_owner_ = -1;
    return reply(p, bcap::kSOk);
  }
  if (is("slvSendFormat") || is("slvRecvFormat")) return set_format(p, is("slvRecvFormat"));
  if (is("Motor")) {
    ++c_.motor_cmds;
    if (!has_param) return reply(p, bcap::kEInvalidArg);
    if (param && (estop_.input || error_)) return reply(p, error_ ? error_ : bcap::kEFail);
    if (motor_ != (param != 0)) event(o_, "bcap_motor on=%d", param != 0);
    motor_ = param != 0;
    if (!motor_) leave_slave(0);
    return reply(p, bcap::kSOk);
  }
  if (is("slvGetMode")) return reply(p, bcap::kSOk, Answer::kI4, slave_mode_ == kNoSlave ? 0 : mode_word_);
  if (is("slvChangeMode")) {
    if (!has_param) return reply(p, bcap::kEInvalidArg);
    return change_mode(p, param);
  }
  if (is("slvMove")) return slv_move(p);
  ++c_.unknown;
  return reply(p, bcap::kENotImpl);
}

void BcapServer::set_format(const bcap::Packet& p, bool recv) noexcept {
  if (!o_.rc8) return reply(p, bcap::kENotImpl);  // the RC7M's slave mode has no formats (its driver sets none)
  if (slave_mode_ != kNoSlave) return reply(p, bcap::kEAccessDenied);  // not while streaming
  std::int32_t vals[2] = {0, 0};
  int m = 0;
  if (p.argc < 3 || !(bcap::get_int(p.args[2], vals[0]) || (bcap::get_ints(p.args[2], vals, 2, m) && m == 2)))
    return reply(p, bcap::kEInvalidArg);
  if (!recv) {
    if (vals[0] & ~0x0320) return (void)++c_.bad_format, reply(p, bcap::kEInvalidArg);
    send_fmt_ = vals[0];
  } else {
    const int pose = vals[0] & 0xF;
    if ((vals[0] & ~0x037F) || pose < 1 || pose > 5 || (m == 2 && (vals[1] < 0 || vals[1] > 1)))
      return (void)++c_.bad_format, reply(p, bcap::kEInvalidArg);
    recv_fmt_ = vals[0];
    recv_time_fmt_ = m == 2 ? vals[1] : 0;
  }
  return reply(p, bcap::kSOk);
}

void BcapServer::log_call(const bcap::Packet& p) noexcept {
  if (n_calls_ >= kCalls) return;
  struct Name {
    std::int32_t id;
    const char* name;
  };
  static constexpr Name kNames[] = {{bcap::kServiceStart, "Service_Start"},
                                    {bcap::kServiceStop, "Service_Stop"},
                                    {bcap::kControllerConnect, "Controller_Connect"},
                                    {bcap::kControllerDisconnect, "Controller_Disconnect"},
                                    {bcap::kControllerGetRobot, "Controller_GetRobot"},
                                    {bcap::kControllerGetTask, "Controller_GetTask"},
                                    {bcap::kControllerGetVariable, "Controller_GetVariable"},
                                    {bcap::kRobotGetVariable, "Robot_GetVariable"},
                                    {bcap::kVariableGetValue, "Variable_GetValue"},
                                    {bcap::kVariableRelease, "Variable_Release"},
                                    {bcap::kTaskStart, "Task_Start"},
                                    {bcap::kTaskStop, "Task_Stop"},
                                    {bcap::kTaskRelease, "Task_Release"},
                                    {bcap::kRobotRelease, "Robot_Release"}};
  char what[40] = {};
  const std::int32_t id = static_cast<std::int32_t>(p.id);
  std::snprintf(what, sizeof what, "id %d", id);
  for (const Name& k : kNames)
    if (k.id == id) std::snprintf(what, sizeof what, "%s", k.name);
  if ((id == bcap::kRobotExecute || id == bcap::kControllerExecute) && p.argc > 1) {
    char cmd[24] = "?";
    (void)bcap::get_string(p.args[1], cmd, sizeof cmd);
    if (std::strcmp(cmd, "slvMove") == 0) {
      if (logged_move_) return;
      logged_move_ = true;
    }
    std::snprintf(what, sizeof what, "%s %s", id == bcap::kRobotExecute ? "Robot_Execute" : "Controller_Execute", cmd);
  }
  std::memcpy(calls_[n_calls_++], what, sizeof what);
}

/// The slvMove argument by the send format: a bare array of the pose (send
/// format 0), or Denso's VARIANT array [pose R8, mini I/O I4, send user I/O
/// (I4 offset, I4 size, UI1 array), receive user I/O (I4 offset, I4 size),
/// hand I/O I4] in the order of its bits. False if it does not fit.
bool BcapServer::move_target(const bcap::Arg& arg, double* v, bool& r4, int& nv) noexcept {
  int m = 0;
  if (send_fmt_ == 0 || !o_.rc8) {
    const std::uint16_t base = arg.vt & ~bcap::kVtArray;
    r4 = base == bcap::kVtR4;
    if (!(arg.vt & bcap::kVtArray) || !(base == bcap::kVtR4 || base == bcap::kVtR8)) return false;
    if (!bcap::get_reals(arg, v, 8, m)) return false;
    nv = m;
    return o_.rc8 ? (m == 8 && !r4) : (m == 7 || m == 8);  // RC8: J pose, 8 R8 values; RC7M: J1..J6 + 0 (+ 0)
  }
  const bool mini = send_fmt_ & 0x100, suser = send_fmt_ & 0x200, ruser = recv_fmt_ & 0x200, hand = send_fmt_ & 0x20;
  const int count = 1 + mini + 3 * suser + 2 * ruser + hand;
  if (arg.vt != (bcap::kVtVariant | bcap::kVtArray) || arg.count != static_cast<std::uint32_t>(count)) return false;
  bcap::Arg e;
  int k = 0;
  if (!bcap::variant_element(arg, k++, e) || e.vt != (bcap::kVtR8 | bcap::kVtArray) || !bcap::get_reals(e, v, 8, m) ||
      m != 8)
    return false;
  r4 = false;
  nv = 8;
  std::int32_t iv = 0;
  auto int_elem = [&](std::int32_t& out) {
    return bcap::variant_element(arg, k++, e) && e.vt == bcap::kVtI4 && bcap::get_int(e, out);
  };
  if (mini && !int_elem(iv)) return false;
  if (suser) {
    std::int32_t off = 0, size = 0;
    if (!int_elem(off) || !int_elem(size)) return false;
    if (!bcap::variant_element(arg, k++, e) || e.vt != (bcap::kVtUi1 | bcap::kVtArray) ||
        e.count != static_cast<std::uint32_t>(size))
      return false;
  }
  if (ruser) {
    std::int32_t off = 0, size = 0;
    if (!int_elem(off) || !int_elem(size) || size < 0 || size > 256) return false;
    recv_uio_size_ = size;
  }
  if (hand && !int_elem(iv)) return false;
  return true;
}

/// The slvMove answer: RC7M, or an RC8 asked for the pose alone, a bare array;
/// otherwise Denso's VARIANT array, in its order: time stamp (I4), pose(s)
/// (one R8 array), mini I/O (I4), user I/O (UI1 array), hand I/O (I4), motor
/// current (R8 x 8).
void BcapServer::move_answer(bcap::Writer& w, bool r4, int nv) noexcept {
  double j[8];
  arm_.angles_deg(j);
  if (!o_.rc8 || recv_fmt_ == 0) {
    if (r4) w.add_r4_array(j, nv);
    else w.add_r8_array(j, nv);
    return;
  }
  double pose[18] = {};
  int np = 0;
  switch (recv_fmt_ & 0xF) {
    case 1:
      arm_.pose_p(pose);
      np = 7;
      break;
    case 2:
      std::memcpy(pose, j, sizeof j);
      np = 8;
      break;
    case 3:
      arm_.pose_t(pose);
      np = 10;
      break;
    case 4:
      arm_.pose_p(pose);
      std::memcpy(pose + 7, j, sizeof j);
      np = 15;
      break;
    case 5:
      arm_.pose_t(pose);
      std::memcpy(pose + 10, j, sizeof j);
      np = 18;
      break;
  }
  const bool ts = recv_fmt_ & 0x10, hand = recv_fmt_ & 0x20, cur = recv_fmt_ & 0x40, mini = recv_fmt_ & 0x100,
             user = recv_fmt_ & 0x200;
  const int count = 1 + ts + hand + cur + mini + user;
  if (count == 1) {
    w.add_r8_array(pose, np);
    return;
  }
  w.begin_variant_array(count);
  if (ts) w.elem_i4(static_cast<std::int32_t>(recv_time_fmt_ == 1 ? tick_ * 1000 : tick_));  // ms or us
  w.elem_r8_array(pose, np);
  if (mini) w.elem_i4(0);
  if (user) {
    std::uint8_t zeros[256] = {};
    w.elem_ui1_array(zeros, std::clamp(recv_uio_size_, 0, 256));
  }
  if (hand) w.elem_i4(0);
  if (cur) {
    double c[8];
    readback_current(c);  // the servo's motor current [A] over the last slave cycle, quantised (record_current)
    w.elem_r8_array(c, 8);
  }
  w.end_variant_array();
}

}  // namespace densort::emu
