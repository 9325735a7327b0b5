// The controller's objects, their names, its @ variables and its error list
// (bcap_server.hpp): what Denso's driver reads and writes at start-up and after
// a failure (docs/rc7m.md, "The calls and variables served").
#include <strings.h>

#include <cstdio>
#include <cstring>

#include "bcap_errors.hpp"
#include "bcap_server.hpp"

namespace densort::emu {

namespace {

// The objects' handles: the controller 1, its task 2, its robot 3; variables 10 + their index.
constexpr std::int32_t kCtrl = 1, kTask = 2, kRobot = 3, kVarBase = 10;
enum Owner { kOfController, kOfRobot, kOfTask };

enum class Var {
  kVersion,
  kErrorCode,
  kMode,
  kLock,
  kEstop,  // the controller's
  kI,
  kF,
  kD,
  kS,
  kIO,
  kV,
  kP,
  kJ,
  kT,  // global variables (config.xml's wildcards)
  kAngle,
  kPosition,
  kServoOn,
  kSpeed,
  kAccel,
  kDecel,
  kExtSpeed,
  kTypeName,  // the robot's
  kStatus,
  kStart,
  kStop,  // the task's
};

struct VarDef {
  const char* name;
  Owner owner;
  Var var;
};

// Every variable of Denso's driver's config.xml, and those it adds (@VERSION, @TYPE_NAME)
constexpr VarDef kVars[] = {
    {"@VERSION", kOfController, Var::kVersion},
    {"@ERROR_CODE", kOfController, Var::kErrorCode},
    {"@MODE", kOfController, Var::kMode},
    {"@LOCK", kOfController, Var::kLock},
    {"@EMERGENCY_STOP", kOfController, Var::kEstop},
    {"I*", kOfController, Var::kI},
    {"F*", kOfController, Var::kF},
    {"D*", kOfController, Var::kD},
    {"S*", kOfController, Var::kS},
    {"IO*", kOfController, Var::kIO},
    {"V*", kOfController, Var::kV},
    {"P*", kOfController, Var::kP},
    {"J*", kOfController, Var::kJ},
    {"T*", kOfController, Var::kT},
    {"@CURRENT_ANGLE", kOfRobot, Var::kAngle},
    {"@HIGH_CURRENT_ANGLE", kOfRobot, Var::kAngle},
    {"@CURRENT_POSITION", kOfRobot, Var::kPosition},
    {"@HIGH_CURRENT_POSITION", kOfRobot, Var::kPosition},
    {"@SERVO_ON", kOfRobot, Var::kServoOn},
    {"@SPEED", kOfRobot, Var::kSpeed},
    {"@ACCEL", kOfRobot, Var::kAccel},
    {"@DECEL", kOfRobot, Var::kDecel},
    {"@EXTSPEED", kOfRobot, Var::kExtSpeed},
    {"@TYPE_NAME", kOfRobot, Var::kTypeName},
    {"@STATUS", kOfTask, Var::kStatus},
    {"@START", kOfTask, Var::kStart},
    {"@STOP", kOfTask, Var::kStop},
};
constexpr int kNumVars = static_cast<int>(sizeof kVars / sizeof kVars[0]);

int var_of_handle(std::int32_t h) noexcept { return h >= kVarBase && h < kVarBase + kNumVars ? h - kVarBase : -1; }

/// A variable of `owner` named by the BSTR `name` (names in any case, as Denso's are): its index, or -1.
int find_var(Owner owner, const bcap::Arg& name) noexcept {
  char s[40];
  if (!bcap::get_string(name, s, sizeof s)) return -1;
  for (int k = 0; k < kNumVars; ++k)
    if (kVars[k].owner == owner && strcasecmp(kVars[k].name, s) == 0) return k;
  return -1;
}

}  // namespace

bool BcapServer::objects(const bcap::Packet& p) noexcept {
  std::int32_t h = 0;
  const bool handle_ok = p.argc > 0 && bcap::get_int(p.args[0], h);
  switch (static_cast<std::int32_t>(p.id)) {
    case bcap::kControllerGetTask:  // any task name: the controller's one task
      reply(p, handle_ok && h == kCtrl ? bcap::kSOk : bcap::kEHandle, Answer::kI4, kTask);
      return true;
    case bcap::kControllerGetRobot:  // any robot name: the arm
      reply(p, handle_ok && h == kCtrl ? bcap::kSOk : bcap::kEHandle, Answer::kI4, kRobot);
      return true;
    case bcap::kControllerGetRobotNames:
    case bcap::kControllerGetTaskNames: {
      if (!(handle_ok && h == kCtrl)) return reply(p, bcap::kEHandle), true;
      // the robot's name as Denso's RC8 provider lists it; the task: RC7M RobSlave, RC8 a program
      const char* robots[] = {"Arm"};
      const char* tasks[] = {o_.rc8 ? "PRO1" : "RobSlave"};
      const bool robot = static_cast<std::int32_t>(p.id) == bcap::kControllerGetRobotNames;
      reply_with(p, bcap::kSOk, [&](bcap::Writer& w) { w.add_bstr_array(robot ? robots : tasks, 1); });
      return true;
    }
    case bcap::kControllerGetVariable: get_variable(p, handle_ok && h == kCtrl ? kOfController : -1); return true;
    case bcap::kRobotGetVariable: get_variable(p, handle_ok && h == kRobot ? kOfRobot : -1); return true;
    case bcap::kTaskGetVariable: get_variable(p, handle_ok && h == kTask ? kOfTask : -1); return true;
    case bcap::kVariableGetValue:
    case bcap::kVariablePutValue:
    case bcap::kVariablePutId:
    case bcap::kVariableRelease: {
      const int var = handle_ok ? var_of_handle(h) : -1;
      if (var < 0) return reply(p, bcap::kEHandle), true;
      const std::int32_t id = static_cast<std::int32_t>(p.id);
      if (id == bcap::kVariableGetValue) get_value(p, var);
      else if (id == bcap::kVariablePutValue) put_value(p, var);
      else reply(p, bcap::kSOk);  // PutID (the index of I*, P* ...), Release
      return true;
    }
    default: return false;
  }
}

void BcapServer::get_variable(const bcap::Packet& p, int owner) noexcept {
  if (owner < 0) return reply(p, bcap::kEHandle);
  const int var = p.argc > 1 ? find_var(static_cast<Owner>(owner), p.args[1]) : -1;
  if (var < 0) return reply(p, bcap::kEInvalidArg);  // no such variable (the emulator's code)
  return reply(p, bcap::kSOk, Answer::kI4, kVarBase + var);
}

void BcapServer::get_value(const bcap::Packet& p, int var) noexcept {
  reply_with(p, bcap::kSOk, [&](bcap::Writer& w) {
    double v[10] = {};
    switch (kVars[var].var) {
      case Var::kVersion: return w.add_bstr(o_.rc8 ? "2.5.0" : "1.0.0");
      case Var::kErrorCode: return w.add_i4(static_cast<std::int32_t>(error_));
      case Var::kMode: return w.add_i4(3);  // auto
      case Var::kLock: return w.add_bool(lock_);
      case Var::kEstop: return w.add_bool(estop_.input);
      case Var::kI: return w.add_i4(0);
      case Var::kF: return w.add_r4(0.0);
      case Var::kD: return w.add_r8(0.0);
      case Var::kS: return w.add_bstr("");
      case Var::kIO: return w.add_bool(false);
      case Var::kV: return w.add_r4_array(v, 3);
      case Var::kP: return w.add_r4_array(v, 7);
      case Var::kJ: return w.add_r4_array(v, 8);
      case Var::kT: return w.add_r4_array(v, 10);
      case Var::kAngle: return arm_.angles_deg(v), w.add_r8_array(v, 8);
      case Var::kPosition: return arm_.pose_p(v), w.add_r8_array(v, 7);
      case Var::kServoOn: return w.add_bool(motor_);
      case Var::kSpeed:
      case Var::kAccel:
      case Var::kDecel: return w.add_r4(100.0);
      case Var::kExtSpeed: return w.add_r4(ext_speed_);
      case Var::kTypeName: return w.add_bstr(o_.type_name.c_str());
      case Var::kStatus: return w.add_i4(clients_[cur_client_].task_running ? 3 : 1);  // running / stopped
      case Var::kStart:
      case Var::kStop: return w.add_i4(0);
    }
  });
}

void BcapServer::put_value(const bcap::Packet& p, int var) noexcept {
  ++c_.var_writes;
  std::int32_t iv = 0;
  double rv = 0;
  int m = 0;
  const bool is_int = p.argc > 1 && bcap::get_int(p.args[1], iv);  // I2, I4, BOOL (VARIANT_TRUE -1) ...
  const bool is_real = p.argc > 1 && bcap::get_reals(p.args[1], &rv, 1, m) && m == 1;
  Client& cl = clients_[cur_client_];
  switch (kVars[var].var) {
    case Var::kServoOn:  // Denso's driver's motor on: VT_BOOL TRUE
      if (!is_int) return reply(p, bcap::kEInvalidArg);
      if (arm_owner_ >= 0 && arm_owner_ != cur_client_) return (void)++c_.arm_refusals, reply(p, bcap::kEArmTaken);
      return reply(p, set_motor(iv != 0));
    case Var::kErrorCode:  // writing 0 clears the errors
      if (!is_int || iv != 0) return reply(p, bcap::kEInvalidArg);
      ++c_.clear_errors;
      error_ = 0;
      return reply(p, bcap::kSOk);
    case Var::kLock:
      if (!is_int) return reply(p, bcap::kEInvalidArg);
      lock_ = iv != 0;
      return reply(p, bcap::kSOk);
    case Var::kExtSpeed:
      if (!is_real || !(rv > 0 && rv <= 100)) return reply(p, bcap::kEInvalidArg);
      ext_speed_ = rv;
      return reply(p, bcap::kSOk);
    case Var::kStart:
    case Var::kStop:
      if (!is_int) return reply(p, bcap::kEInvalidArg);
      cl.task_running = kVars[var].var == Var::kStart;
      return reply(p, bcap::kSOk);
    default: return reply(p, bcap::kENotImpl);  // read-only here; the global variables are not stored
  }
}

void BcapServer::latch(std::uint32_t err) noexcept {
  if (!err) return;
  error_ = err;
  event(o_, "bcap_error code=0x%08x", static_cast<unsigned>(err));
}

void BcapServer::error_info(const bcap::Packet& p, bool count) noexcept {
  // Controller_Execute GetCurErrorCount -> I4; GetCurErrorInfo (I4 index) -> VARIANT[I4 code,
  // BSTR message]; GetErrorDescription (I4 code) -> BSTR. The emulator keeps one current error.
  if (count) return reply(p, bcap::kSOk, Answer::kI4, error_ ? 1 : 0);
  std::int32_t arg = 0;
  if (p.argc < 3 || !bcap::get_int(p.args[2], arg)) return reply(p, bcap::kEInvalidArg);
  const bool info = bcap::string_equals(p.args[1], "GetCurErrorInfo");
  if (info && (arg != 0 || !error_)) return reply(p, bcap::kEInvalidArg);
  const std::uint32_t code = info ? error_ : static_cast<std::uint32_t>(arg);
  char text[96];
  error_text(code, text, sizeof text);
  reply_with(p, bcap::kSOk, [&](bcap::Writer& w) {
    if (!info) return w.add_bstr(text);
    w.begin_variant_array(2);
    w.elem_i4(static_cast<std::int32_t>(code));
    w.elem_bstr(text);
    w.end_variant_array();
  });
}

}  // namespace densort::emu
