// The b-CAP calls the emulated controller serves (bcap_server.hpp).
#include <strings.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "bcap_server.hpp"

namespace densort::emu {

namespace {

/// The function's name (nullptr if the emulator does not know it).
const char* function_name(std::int32_t id) noexcept {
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
                                    {bcap::kControllerGetRobotNames, "Controller_GetRobotNames"},
                                    {bcap::kControllerGetTaskNames, "Controller_GetTaskNames"},
                                    {bcap::kControllerExecute, "Controller_Execute"},
                                    {bcap::kRobotGetVariable, "Robot_GetVariable"},
                                    {bcap::kRobotExecute, "Robot_Execute"},
                                    {bcap::kRobotRelease, "Robot_Release"},
                                    {bcap::kTaskGetVariable, "Task_GetVariable"},
                                    {bcap::kTaskStart, "Task_Start"},
                                    {bcap::kTaskStop, "Task_Stop"},
                                    {bcap::kTaskRelease, "Task_Release"},
                                    {bcap::kVariableGetValue, "Variable_GetValue"},
                                    {bcap::kVariablePutValue, "Variable_PutValue"},
                                    {bcap::kVariablePutId, "Variable_PutID"},
                                    {bcap::kVariableRelease, "Variable_Release"}};
  for (const Name& k : kNames)
    if (k.id == id) return k.name;
  return nullptr;
}

bool is_execute(std::int32_t id) noexcept { return id == bcap::kRobotExecute || id == bcap::kControllerExecute; }

/// Service_Start's option value of `key` (",WDT=400,InvokeTimeout=180000": comma-separated
/// key=value, keys in any case); false if absent or not a number.
bool option_value(const char* opt, const char* key, long& v) noexcept {
  const std::size_t klen = std::strlen(key);
  for (const char* s = opt; *s;) {
    while (*s == ',' || *s == ' ') ++s;
    if (strncasecmp(s, key, klen) == 0 && s[klen] == '=') {
      char* end = nullptr;
      v = std::strtol(s + klen + 1, &end, 10);
      return end != s + klen + 1 && (*end == '\0' || *end == ',' || *end == ' ');
    }
    while (*s && *s != ',') ++s;
  }
  return false;
}

}  // namespace

void BcapServer::call_name(const bcap::Packet& p, char* out, std::size_t cap) noexcept {
  const std::int32_t id = static_cast<std::int32_t>(p.id);
  if (is_execute(id) && p.argc > 1 && bcap::get_string(p.args[1], out, cap)) return;
  if (const char* name = function_name(id)) std::snprintf(out, cap, "%s", name);
  else std::snprintf(out, cap, "id %d", id);
}

void BcapServer::handle(const bcap::Packet& p) noexcept {
  ++c_.requests;
  log_call(p);
  Client& cl = clients_[cur_client_];
  std::int32_t h = 0;
  const bool handle_ok = p.argc > 0 && bcap::get_int(p.args[0], h);  // I4 (Denso's client) or UI4
  switch (static_cast<std::int32_t>(p.id)) {
    case bcap::kServiceStart: return service_start(p);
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
    case bcap::kControllerDisconnect: return reply(p, handle_ok && h == 1 ? bcap::kSOk : bcap::kEHandle);
    case bcap::kRobotRelease: return reply(p, handle_ok && h == 3 ? bcap::kSOk : bcap::kEHandle);
    case bcap::kTaskStart:
    case bcap::kTaskStop:
    case bcap::kTaskRelease:
      if (!(handle_ok && h == 2)) return reply(p, bcap::kEHandle);
      if (static_cast<std::int32_t>(p.id) != bcap::kTaskRelease)
        cl.task_running = static_cast<std::int32_t>(p.id) == bcap::kTaskStart;
      return reply(p, bcap::kSOk);
    case bcap::kControllerExecute:
      if (!(handle_ok && h == 1 && p.argc > 1)) return reply(p, bcap::kEInvalidArg);
      return controller_execute(p);
    case bcap::kRobotExecute:
      if (!(handle_ok && h == 3 && p.argc > 1)) return reply(p, bcap::kEHandle);
      return robot_execute(p);
    default:
      if (objects(p)) return;
      ++c_.unknown;
      return reply(p, bcap::kENotImpl);
  }
}

void BcapServer::service_start(const bcap::Packet& p) noexcept {
  // option ",WDT=n,InvokeTimeout=n" (Denso's driver): WDT is the interval of S_EXECUTING
  // while a call runs, InvokeTimeout how long a call may run; both at least 80 ms
  // (Denso's server, bcap_server.c: MIN_WDT_INTERVAL). No WDT: no S_EXECUTING (INFINITE).
  constexpr long kMinInterval = 80;
  Client& cl = clients_[cur_client_];
  char opt[128] = {};
  if (p.argc > 0 && p.args[0].vt != bcap::kVtEmpty && !bcap::get_string(p.args[0], opt, sizeof opt))
    return reply(p, bcap::kEInvalidArg);
  long wdt = 0, invoke = 180000;
  const bool has_wdt = option_value(opt, "WDT", wdt);
  if ((has_wdt && wdt < kMinInterval) || (option_value(opt, "InvokeTimeout", invoke) && invoke < kMinInterval))
    return reply(p, bcap::kEInvalidArg);
  cl.started = true;
  cl.wdt_ms = has_wdt ? static_cast<std::uint32_t>(std::min(wdt, 3600000L)) : 0;
  cl.invoke_ms = static_cast<std::uint32_t>(std::min(invoke, 3600000L));
  return reply(p, bcap::kSOk);
}

void BcapServer::controller_execute(const bcap::Packet& p) noexcept {
  const bcap::Arg& c = p.args[1];
  auto is = [&](const char* name) { return bcap::string_equals(c, name); };
  if (is("ClearError")) {
    ++c_.clear_errors;
    error_ = 0;
    return reply(p, bcap::kSOk);
  }
  if (is("PutAutoMode")) return reply(p, bcap::kSOk);
  if (is("GetCurErrorCount") || is("GetCurErrorInfo") || is("GetErrorDescription"))
    return error_info(p, is("GetCurErrorCount"));
  ++c_.unknown;
  return reply(p, bcap::kENotImpl);
}

std::uint32_t BcapServer::set_motor(bool on) noexcept {
  // Robot_Execute "Motor" and a write of @SERVO_ON (Denso's driver's way)
  ++c_.motor_cmds;
  if (on && (estop_.input || error_)) return error_ ? error_ : bcap::kEFail;
  if (motor_ != on) event(o_, "bcap_motor on=%d", on ? 1 : 0);
  motor_ = on;
  if (!motor_) leave_slave(0);
  return bcap::kSOk;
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
    // [arm group, keep]: I4[0, 1] from Denso's driver; one arm group here, 0
    std::int32_t v[2] = {0, 0};
    int m = 0;
    const bool none = p.argc < 3 || p.args[2].vt == bcap::kVtEmpty;
    if (!none && !(bcap::get_ints(p.args[2], v, 2, m) && m >= 1 && v[0] == 0)) return reply(p, bcap::kEInvalidArg);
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
  if (is("Motor")) return reply(p, has_param ? set_motor(param != 0) : bcap::kEInvalidArg);
  if (is("HighCurJntEx")) {  // [time stamp (ms), J1..J8]: Denso's driver takes elements 1..8
    double v[9];
    v[0] = static_cast<double>(tick_) * dt_ * 1e3;
    arm_.angles_deg(v + 1);
    return reply(p, bcap::kSOk, Answer::kReals, 0, v, 9, false);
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

void BcapServer::log_call(const bcap::Packet& p) noexcept {
  if (n_calls_ >= kCalls) return;
  char what[40] = {};
  const std::int32_t id = static_cast<std::int32_t>(p.id);
  if (is_execute(id) && p.argc > 1) {
    char cmd[24] = "?";
    (void)bcap::get_string(p.args[1], cmd, sizeof cmd);
    if (std::strcmp(cmd, "slvMove") == 0) {
      if (logged_move_) return;
      logged_move_ = true;
    }
    std::snprintf(what, sizeof what, "%s %s", id == bcap::kRobotExecute ? "Robot_Execute" : "Controller_Execute", cmd);
  } else {
    call_name(p, what, sizeof what);
  }
  std::memcpy(calls_[n_calls_++], what, sizeof what);
}

}  // namespace densort::emu
