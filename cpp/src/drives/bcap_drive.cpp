#include "densort/drives/bcap_drive.hpp"
#include "densort/error.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "wire.hpp"

namespace densort {

namespace {
constexpr double kDeg = M_PI / 180.0;
std::string hex(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}
using wire::mono_ns;
/// u16 serial arithmetic (serials wrap 65535 -> 1): a newer than b.
bool serial_newer(std::uint16_t a, std::uint16_t b) {
  const std::uint16_t d = static_cast<std::uint16_t>(a - b);
  return d != 0 && d < 0x8000u;
}
/// The receive format densort asks an RC8 for: joint pose (J, 8 values) and
/// the motor currents (8 values), Denso's bits 0x0002 | 0x0040.
constexpr std::int32_t kRecvJointCurrent = 0x0042;
constexpr std::int32_t kRecvPoseMask = 0x000F, kRecvTime = 0x0010, kRecvCurrent = 0x0040;
}  // namespace

BcapController parse_bcap_controller(const std::string& s) {
  if (s == "rc7m") return BcapController::kRc7m;
  if (s == "rc8") return BcapController::kRc8;
  throw ConfigError("controller must be 'rc7m' or 'rc8', not '" + s + "'");
}

bcap::Writer BcapDrive::start(std::int32_t id) {
  const std::uint16_t s = serial();
  bcap::Writer w(tx_, sizeof tx_);
  w.begin(s, cfg_.transport == Transport::kUdp ? s : 0, static_cast<std::uint32_t>(id));
  return w;
}

std::uint32_t BcapDrive::call(const char* what, std::size_t len, bool throw_on_fail) {
  answered_ = false;
  if (len == 0) throw DriveError(std::string("b-CAP drive: cannot encode ") + what);
  const std::uint16_t first = static_cast<std::uint16_t>(tx_[5] | (tx_[6] << 8));
  std::uint16_t tried[3] = {first, 0, 0};
  const bool udp = cfg_.transport == Transport::kUdp;
  const int tries = udp ? 3 : 1;
  const double per_try = deadline_ns_ > 0 ? kShutdownCallTimeout : cfg_.call_timeout;
  bool unreachable = false;
  for (int t = 0; t < tries && !unreachable; ++t) {
    if (deadline_ns_ > 0 && mono_ns() >= deadline_ns_) break;  // shutdown: out of time
    if (t > 0) {
      // Denso's retry rule (the b-CAP protocol; Denso's server, bcap_server.c): a retry
      // carries a new serial and the first try's serial in the reserved field;
      // the controller then answers with its stored reply, not a second run.
      tried[t] = serial();
      wire::put16(tx_ + 5, tried[t]);
      wire::put16(tx_ + 7, first);
    }
    if (!link_.send(tx_, len)) break;
    ++stats_.sent;
    const std::int64_t t0 = mono_ns();
    for (;;) {
      double left = per_try - (mono_ns() - t0) * 1e-9;
      if (deadline_ns_ > 0) left = std::min(left, (deadline_ns_ - mono_ns()) * 1e-9);
      if (left <= 0) break;
      if (!link_.wait(static_cast<long>(left * 1e9))) continue;
      long n;
      while ((n = link_.recv(rx_, sizeof rx_)) > 0) {
        if (bcap::decode(rx_, static_cast<std::size_t>(n), reply_) != bcap::Error::kNone) {
          ++stats_.rejected;
          continue;
        }
        bool ours = false;
        for (int k = 0; k <= t; ++k) ours = ours || reply_.serial == tried[k];
        if (!ours || reply_.id == bcap::kSExecuting) continue;  // another reply, or "still running"
        ++stats_.received;
        answered_ = true;
        if (bcap::failed(reply_.id) && throw_on_fail)
          throw DriveError(std::string("b-CAP drive: ") + what + " failed with HRESULT " + hex(reply_.id));
        return reply_.id;
      }
      if (n < 0) {
        unreachable = true;  // UDP: port unreachable; TCP: closed
        break;
      }
    }
  }
  if (throw_on_fail)
    throw DriveError(std::string("b-CAP drive: ") + what + ": " +
                     (unreachable ? "controller unreachable at " : "no reply from ") + cfg_.host + ":" +
                     std::to_string(cfg_.port));
  return bcap::kEFail;
}

std::size_t BcapDrive::build_execute(std::int32_t id, std::int32_t handle, const char* cmd, int param_kind,
                                     std::int32_t param) {
  bcap::Writer w = start(id);
  w.add_i4(handle);
  w.add_bstr(cmd);
  if (param_kind == 2) w.add_i2(static_cast<std::int16_t>(param));
  else if (param_kind == 4) w.add_i4(param);
  else w.add_empty();
  return w.finish();
}

std::size_t BcapDrive::build_take_arm() {
  bcap::Writer w = start(bcap::kRobotExecute);
  w.add_i4(h_robot_);
  w.add_bstr("TakeArm");
  const std::int32_t arg[2] = {0, 1};  // arm group 0, keep the speed settings (Denso's driver)
  w.add_i4_array(arg, 2);
  return w.finish();
}

void BcapDrive::read_start_pose() {
  {
    auto w = start(bcap::kRobotGetVariable);
    w.add_i4(h_robot_);
    w.add_bstr("@CURRENT_ANGLE");
    w.add_bstr("");
    call("Robot_GetVariable @CURRENT_ANGLE", w.finish());
    if (reply_.argc < 1 || !bcap::get_int(reply_.args[0], h_var_))
      throw DriveError("b-CAP drive: Robot_GetVariable returned no handle");
  }
  auto w = start(bcap::kVariableGetValue);
  w.add_i4(h_var_);
  call("Variable_GetValue @CURRENT_ANGLE", w.finish());
  int m = 0;
  if (reply_.argc < 1 || !bcap::get_reals(reply_.args[0], q_deg_, 8, m) || m < n_)
    throw DriveError("b-CAP drive: @CURRENT_ANGLE is not an array of " + std::to_string(n_) + " angles");
  for (int i = 0; i < n_; ++i)
    if (!std::isfinite(q_deg_[i])) throw DriveError("b-CAP drive: @CURRENT_ANGLE not finite");
}

void BcapDrive::setup_rc7m() {
  auto handle = [&](const char* what, std::int32_t& h) {
    if (reply_.argc < 1 || !bcap::get_int(reply_.args[0], h))
      throw DriveError(std::string("b-CAP drive: ") + what + " returned no handle");
  };
  {
    auto w = start(bcap::kServiceStart);
    call("Service_Start", w.finish());
  }
  {
    auto w = start(bcap::kControllerConnect);
    w.add_bstr("");
    w.add_bstr("CaoProv.DENSO.RC7");
    w.add_bstr("localhost");
    w.add_bstr("");
    call("Controller_Connect", w.finish());
    handle("Controller_Connect", h_ctrl_);
  }
  call("Controller_Execute PutAutoMode", build_execute(bcap::kControllerExecute, h_ctrl_, "PutAutoMode", 2, 2));
  {
    auto w = start(bcap::kControllerGetTask);
    w.add_i4(h_ctrl_);
    w.add_bstr(cfg_.task.c_str());
    w.add_bstr("");
    call("Controller_GetTask", w.finish());
    handle("Controller_GetTask", h_task_);
  }
  {
    auto w = start(bcap::kTaskStart);
    w.add_i4(h_task_);
    w.add_i4(1);
    w.add_bstr("");
    call("Task_Start", w.finish());
  }
  {
    auto w = start(bcap::kControllerGetRobot);
    w.add_i4(h_ctrl_);
    w.add_bstr(cfg_.robot.c_str());
    w.add_bstr("");
    call("Controller_GetRobot", w.finish());
    handle("Controller_GetRobot", h_robot_);
  }
  read_start_pose();
  call("Robot_Execute Motor 1", build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 1));
  call("Robot_Execute slvChangeMode", build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, cfg_.mode));
}

void BcapDrive::setup_rc8() {
  auto handle = [&](const char* what, std::int32_t& h) {
    if (reply_.argc < 1 || !bcap::get_int(reply_.args[0], h))
      throw DriveError(std::string("b-CAP drive: ") + what + " returned no handle");
  };
  {
    auto w = start(bcap::kServiceStart);
    const std::string opt = ",WDT=" + std::to_string(cfg_.wdt_ms) + ",InvokeTimeout=180000";
    w.add_bstr(opt.c_str());
    call("Service_Start", w.finish());
  }
  {
    auto w = start(bcap::kControllerConnect);
    w.add_bstr("");
    w.add_bstr("CaoProv.DENSO.VRC");
    w.add_bstr("localhost");
    w.add_bstr("");
    call("Controller_Connect", w.finish());
    handle("Controller_Connect", h_ctrl_);
  }
  {
    auto w = start(bcap::kControllerGetRobot);
    w.add_i4(h_ctrl_);
    w.add_bstr(cfg_.robot.c_str());
    w.add_bstr("");
    call("Controller_GetRobot", w.finish());
    handle("Controller_GetRobot", h_robot_);
  }
  read_start_pose();
  call("Robot_Execute Motor 1", build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 1));
  // Denso's order into slave mode: slvSendFormat, slvRecvFormat, TakeArm, slvChangeMode
  call("Robot_Execute slvSendFormat", build_execute(bcap::kRobotExecute, h_robot_, "slvSendFormat", 4, 0));
  const std::int32_t recv = (cfg_.current_readback ? kRecvJointCurrent : 0x0002) | (cfg_.time_stamp ? kRecvTime : 0);
  if (recv & kRecvTime) {
    // with a time format, the argument is the array [format, time format]; 1: the stamp in us
    bcap::Writer w = start(bcap::kRobotExecute);
    w.add_i4(h_robot_);
    w.add_bstr("slvRecvFormat");
    const std::int32_t arg[2] = {recv, 1};
    w.add_i4_array(arg, 2);
    call("Robot_Execute slvRecvFormat", w.finish());
  } else {
    call("Robot_Execute slvRecvFormat", build_execute(bcap::kRobotExecute, h_robot_, "slvRecvFormat", 4, recv));
  }
  recv_format_ = recv;
  stamp_ = -1;
  call("Robot_Execute TakeArm", build_take_arm());
  call("Robot_Execute slvChangeMode", build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, cfg_.mode));
}

BcapDrive::BcapDrive(const BcapDriveConfig& cfg, int n) : n_(n), cfg_(cfg) {
  if (n < 1 || n > 7) throw ConfigError("b-CAP drive: 1..7 joints");
  if (cfg.max_misses < 1) throw ConfigError("b-CAP drive: max_misses must be >= 1");
  if (cfg.period_cycles < 1 || cfg.period_cycles > 100) throw ConfigError("b-CAP drive: period_cycles must be 1..100");
  if (!(cfg.current_scale > 0 && std::isfinite(cfg.current_scale)))
    throw ConfigError("b-CAP drive: current_scale must be > 0");
  if (cfg.controller == BcapController::kRc8) cfg_.float32 = false;  // the RC8 takes R8 arrays of the format's size
}

void BcapDrive::activate(double) {
  // the set-up sequence; each call waits at most call_timeout for its reply
  link_ = FrameLink::connect(cfg_.transport, cfg_.host, cfg_.port, cfg_.call_timeout, &bcap::peek_length);
  if (cfg_.controller == BcapController::kRc8) setup_rc8();
  else setup_rc7m();
  last_reply_serial_ = serial_;
  prime_ = pipelined() ? 0 : 2;
  stats_ = DriveStats{};
  shut_ = false;
  active_ = true;
}

BcapDrive::~BcapDrive() { deactivate(); }

void BcapDrive::send_phase_packet() noexcept {
  std::size_t len = 0;
  switch (phase_) {
    case Phase::kStopping: len = build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, 0); break;
    case Phase::kClearing: len = build_execute(bcap::kControllerExecute, h_ctrl_, "ClearError", 0, 0); break;
    case Phase::kMotorOn: len = build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 1); break;
    case Phase::kTakingArm: len = build_take_arm(); break;
    case Phase::kChangingMode: len = build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, cfg_.mode); break;
    default: return;
  }
  phase_serial_ = serial_;
  phase_wait_ = 0;
  if (len && link_.send(tx_, len)) ++stats_.sent;
}

void BcapDrive::recover() noexcept {
  phase_ = Phase::kClearing;
  send_phase_packet();
}

bool BcapDrive::parse_reply(double* q, double* cur, std::int32_t& stamp) noexcept {
  int m = 0;
  stamp = 0;
  if (reply_.argc < 1) return false;
  const bcap::Arg& a = reply_.args[0];
  if (recv_format_ == 0 || a.vt == (bcap::kVtR8 | bcap::kVtArray) || a.vt == (bcap::kVtR4 | bcap::kVtArray)) {
    // a bare pose array: RC7M, or an RC8 asked for the pose only
    if (!bcap::get_reals(a, q, 8, m) || m < n_) return false;
    return (recv_format_ & ~kRecvPoseMask) == 0;
  }
  // Denso's order: [time stamp I4] [pose R8 x 8] ... [current R8 x 8]
  int k = 0;
  bcap::Arg e;
  if (recv_format_ & kRecvTime) {
    if (!bcap::variant_element(a, k++, e) || e.vt != bcap::kVtI4 || !bcap::get_int(e, stamp)) return false;
  }
  if (!bcap::variant_element(a, k++, e) || e.vt != (bcap::kVtR8 | bcap::kVtArray) || !bcap::get_reals(e, q, 8, m) ||
      m != 8)
    return false;
  if (recv_format_ & kRecvCurrent) {
    if (!bcap::variant_element(a, k++, e) || e.vt != (bcap::kVtR8 | bcap::kVtArray) || !bcap::get_reals(e, cur, 8, m) ||
        m != 8)
      return false;
  }
  return static_cast<std::uint32_t>(k) == a.count;
}

DriveResult BcapDrive::read(DriveState& s) noexcept {
  if (!active_) return DriveResult::kNotActive;
  bool got = false;
  std::int64_t sample_cycle = -1;  // request cycle of the newest position read now
  long len;
  while ((len = link_.recv(rx_, sizeof rx_)) > 0) {
    if (bcap::decode(rx_, static_cast<std::size_t>(len), reply_) != bcap::Error::kNone) {
      ++stats_.rejected;
      continue;
    }
    if (reply_.id == bcap::kSExecuting) continue;
    if (phase_ != Phase::kStreaming && phase_ != Phase::kStopped && reply_.serial == phase_serial_) on_phase_reply();
    else if (on_stream_reply(sample_cycle)) got = true;
  }
  if (phase_ != Phase::kStreaming && phase_ != Phase::kStopped && ++phase_wait_ > 100) send_phase_packet();  // retry
  return report(s, got, sample_cycle, len < 0);
}

void BcapDrive::on_phase_reply() noexcept {
  ++stats_.received;
  // recovery / stop sequence: next step on success; a failed step retries from ClearError
  if (bcap::failed(reply_.id) && phase_ != Phase::kStopping) {
    error_ = reply_.id;
    phase_ = Phase::kClearing;
  } else if (phase_ == Phase::kStopping) {
    phase_ = Phase::kStopped;
    const std::size_t l = build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 0);
    if (l && link_.send(tx_, l)) ++stats_.sent;
    return;
  } else if (phase_ == Phase::kClearing) {
    phase_ = Phase::kMotorOn;
  } else if (phase_ == Phase::kMotorOn) {
    phase_ = cfg_.controller == BcapController::kRc8 ? Phase::kTakingArm : Phase::kChangingMode;
  } else if (phase_ == Phase::kTakingArm) {
    phase_ = Phase::kChangingMode;
  } else {
    phase_ = Phase::kStreaming;
    fault_ = false;
    error_ = 0;
    fifo_n_ = 0;
    prime_ = pipelined() ? 0 : 2;
    last_reply_serial_ = serial_;
    last_sample_cycle_ = -1;
    sent_any_ = false;
    return;
  }
  send_phase_packet();
}

bool BcapDrive::on_stream_reply(std::int64_t& sample_cycle) noexcept {
  const Sent& at_send = sent_[reply_.serial % kSentRing];
  const bool known = at_send.serial == reply_.serial && at_send.ns != 0;
  if (!known && !(phase_ != Phase::kStreaming || reply_.serial == phase_serial_)) {
    ++stats_.foreign;  // answers no request of ours: another client, or a spoofed reply
    ++stats_.rejected;
    return false;
  }
  if (phase_ != Phase::kStreaming || !serial_newer(reply_.serial, last_reply_serial_) ||
      serial_newer(reply_.serial, serial_)) {
    ++stats_.rejected;  // stale, duplicate
    return false;
  }
  last_reply_serial_ = reply_.serial;
  ++replies_since_boundary_;
  if (known) stats_.rtt_us = (mono_ns() - at_send.ns) * 1e-3;  // this reply's own round trip
  int idx = -1;  // modes 0/2: which queued target this answers (none: an older send of a resent one)
  for (int i = 0; i < fifo_n_; ++i)
    if (at(i).serial == reply_.serial) idx = i;
  if (reply_.id == bcap::kEBufFull) {
    ++stats_.resends;  // refused: that target is sent again next cycle
    room_ = false;
    if (idx >= 0) at(idx).serial = 0;
    return false;
  }
  if (idx >= 0 && !bcap::failed(reply_.id)) {
    may_skip_ = idx == 0;  // an older one still open is skipped (never sent after it)
    fifo_pop(idx + 1);
  }
  room_ = reply_.id == bcap::kSOk;
  if (bcap::failed(reply_.id)) {
    fault_ = true;
    error_ = reply_.id;
    ++stats_.received;
    return false;
  }
  double v[8] = {}, c[8] = {};
  std::int32_t raw = 0;
  if (!parse_reply(v, c, raw)) {
    ++stats_.rejected;  // element count or types differ from the receive format: an error, as to Denso's driver
    return false;
  }
  bool finite = true;
  for (int i = 0; i < n_; ++i) finite = finite && std::isfinite(v[i]) && std::isfinite(c[i]);
  if (!finite) {
    ++stats_.rejected;
    return false;
  }
  for (int i = 0; i < n_; ++i) {
    q_deg_[i] = v[i];
    current_[i] = c[i] * cfg_.current_scale;
  }
  have_current_ = (recv_format_ & kRecvCurrent) != 0;
  if (recv_format_ & kRecvTime) {
    const auto u = static_cast<std::uint32_t>(raw);
    stamp_ = unwrap_stamp(stamp_, stamp_raw_, u);
    stamp_raw_ = u;
  }
  ++stats_.received;
  sample_cycle = known ? at_send.cycle : cycle_;
  return true;
}

DriveResult BcapDrive::report(DriveState& s, bool got, std::int64_t sample_cycle, bool down) noexcept {
  const bool streaming = phase_ == Phase::kStreaming && !fault_;
  if (!streaming) stats_.consecutive_misses = 0;
  s.fresh = got;
  s.age = 1;
  if (got) {
    // periods since the position last reported (several replies read in one
    // cycle: only the newest is reported, so the step runs from the last one used)
    s.age = last_sample_cycle_ < 0
                ? cfg_.period_cycles
                : static_cast<int>(std::clamp<std::int64_t>(sample_cycle - last_sample_cycle_, 1, 1000));
    last_sample_cycle_ = sample_cycle;
  }
  for (int i = 0; i < n_; ++i) {
    s.q(i) = q_deg_[i] * kDeg;  // controller degrees map 1:1 to the native joint angles
    s.current(i) = have_current_ ? current_[i] : 0.0;
  }
  s.current_measured = have_current_;
  s.stamp_us = stamp_;
  // during ClearError recovery the old error is not reported again (RESET would re-trip on it)
  const bool faulted = fault_ && phase_ == Phase::kStreaming;
  s.status = (streaming ? kStatusMotorOn : 0u) | (faulted ? kStatusFault : 0u);
  s.error = error_;
  for (int i = 0; i < n_; ++i) {
    s.joint_status[i] = s.status;
    s.joint_error[i] = faulted ? error_ : 0u;
  }
  return !down && stats_.consecutive_misses < cfg_.max_misses ? DriveResult::kOk : DriveResult::kLinkDown;
}

bool BcapDrive::send_move(const double* deg) noexcept {
  const std::uint16_t s = serial();
  bcap::Writer w(tx_, sizeof tx_);
  w.begin(s, cfg_.transport == Transport::kUdp ? s : 0, bcap::kRobotExecute);
  w.add_i4(h_robot_);
  w.add_bstr("slvMove");
  double v[8] = {};
  for (int j = 0; j < n_; ++j) v[j] = deg[j];
  // RC7M: J1..J6 and a 0 (7 values, as the public driver); RC8: the J pose, 8 values
  const int m = cfg_.controller == BcapController::kRc8 ? 8 : (n_ < 7 ? 7 : n_);
  if (cfg_.float32) w.add_r4_array(v, m);
  else w.add_r8_array(v, m);
  const std::size_t len = w.finish();
  if (!len || !link_.send(tx_, len)) return false;
  ++stats_.sent;
  sent_any_ = true;
  sent_[s % kSentRing] = Sent{s, cycle_, mono_ns()};
  return true;
}

DriveResult BcapDrive::write(const DriveCommand& cmd) noexcept {
  if (!active_) return DriveResult::kNotActive;
  if (!cmd.motor_on) {
    if (phase_ == Phase::kStreaming) {
      phase_ = Phase::kStopping;
      send_phase_packet();
    }
    return DriveResult::kOk;
  }
  if (phase_ != Phase::kStreaming || fault_) return DriveResult::kOk;
  ++cycle_;
  if (cfg_.period_cycles > 1 && cycle_ % cfg_.period_cycles != 0)
    return DriveResult::kOk;  // one target per slave cycle
  // A slave cycle has passed: was it answered? Misses count in slave cycles,
  // so an RC8's 8 ms cycle is not 8 misses.
  if (sent_any_ && replies_since_boundary_ == 0) {
    ++stats_.missed;
    ++stats_.slave_misses;
    ++stats_.consecutive_misses;
    stats_.max_consecutive_misses = std::max(stats_.max_consecutive_misses, stats_.consecutive_misses);
  } else {
    stats_.consecutive_misses = 0;
  }
  replies_since_boundary_ = 0;
  double deg[8];
  for (int i = 0; i < n_; ++i) deg[i] = std::isfinite(cmd.q(i)) ? cmd.q(i) / kDeg : q_deg_[i];
  if (pipelined())
    return send_move(deg) ? DriveResult::kOk
                          : DriveResult::kLinkDown;  // mode 1: this cycle's target, now, whatever the round trip

  // Modes 0/2: in order through the FIFO (full: the oldest goes, a skipped target)
  if (fifo_n_ == kFifo) fifo_pop();
  Target& t = at(fifo_n_);
  const double* prev = fifo_n_ > 0 ? at(fifo_n_ - 1).deg : q_deg_;
  for (int i = 0; i < n_; ++i) t.deg[i] = std::isfinite(cmd.q(i)) ? deg[i] : prev[i];
  t.serial = 0;
  ++fifo_n_;
  // The controller consumes one target per tick, so a backlog (its servo fell
  // behind) never drains by itself: beyond 4 targets, drop the oldest unsent
  // one, but never two adjacent ones (one skip doubles one step, well inside
  // the speed limit; adjacent skips would not be).
  if (fifo_n_ > 4 && at(0).serial == 0 && may_skip_) {
    fifo_pop();
    may_skip_ = false;
    ++stats_.skipped;
  }
  // Oldest first: targets not sent yet, or unanswered for two round trips (at
  // least 3 slave cycles: a lost reply; a resend is at worst a repeated target).
  const double rtt_cycles = stats_.rtt_us > 0 ? stats_.rtt_us * 1e-3 / cfg_.period_cycles : 1.0;
  const std::int64_t in_flight =
      std::max<std::int64_t>(3, static_cast<std::int64_t>(std::ceil(2 * rtt_cycles)) + 1) * cfg_.period_cycles;
  const int budget = prime_ > 0 ? 1 : (room_ && fifo_n_ > 1 ? 2 : 1);
  const int copies = prime_ > 0 ? 1 + prime_ : 1;
  prime_ = 0;
  room_ = false;
  int sent = 0;
  for (int i = 0; i < fifo_n_ && sent < budget; ++i) {
    Target& e = at(i);
    if (e.serial != 0 && cycle_ - e.sent_cycle < in_flight) break;  // in flight: nothing newer may overtake it
    for (int c = 0; c < copies; ++c) {
      if (!send_move(e.deg)) return DriveResult::kLinkDown;
      e.serial = serial_;  // the last copy's reply accepts it
      e.sent_cycle = cycle_;
    }
    ++sent;
  }
  return DriveResult::kOk;
}

void BcapDrive::deactivate() noexcept {
  if (shut_ || !active_) return;
  shut_ = true;
  active_ = false;
  // Bounded: the whole sequence gets kShutdownBudget and each try
  // kShutdownCallTimeout; once a call goes unanswered the controller is taken
  // for dead and the rest is skipped.
  deadline_ns_ = mono_ns() + static_cast<std::int64_t>(kShutdownBudget * 1e9);
  const bool rc8 = cfg_.controller == BcapController::kRc8;
  try {
    auto release = [&](std::int32_t id, std::int32_t h, const char* what) {
      auto w = start(id);
      if (id != bcap::kServiceStop) w.add_i4(h);
      call(what, w.finish(), false);
      return answered_;
    };
    if (!(call("slvChangeMode 0", build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, 0), false),
          answered_))
      return;
    if (rc8 && !(call("GiveArm", build_execute(bcap::kRobotExecute, h_robot_, "GiveArm", 0, 0), false), answered_))
      return;
    if (!(call("Motor 0", build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 0), false), answered_)) return;
    if (!rc8) {
      auto w = start(bcap::kTaskStop);
      w.add_i4(h_task_);
      w.add_i4(4);
      w.add_bstr("");
      if (!(call("Task_Stop", w.finish(), false), answered_)) return;
      if (!(call("PutAutoMode 1", build_execute(bcap::kControllerExecute, h_ctrl_, "PutAutoMode", 2, 1), false),
            answered_))
        return;
    }
    if (!release(bcap::kVariableRelease, h_var_, "Variable_Release")) return;
    if (!rc8 && !release(bcap::kTaskRelease, h_task_, "Task_Release")) return;
    if (!release(bcap::kRobotRelease, h_robot_, "Robot_Release")) return;
    if (!release(bcap::kControllerDisconnect, h_ctrl_, "Controller_Disconnect")) return;
    release(bcap::kServiceStop, 0, "Service_Stop");
  } catch (...) {
    // shutdown is best effort: the controller may be gone already
  }
}

}  // namespace densort
