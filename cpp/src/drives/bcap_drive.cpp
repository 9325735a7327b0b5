#include "densort/drives/bcap_drive.hpp"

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
}  // namespace

std::uint32_t BcapDrive::call(const char* what, std::size_t len, bool throw_on_fail) {
  if (len == 0) throw std::runtime_error(std::string("b-CAP drive: cannot encode ") + what);
  const std::uint16_t want = static_cast<std::uint16_t>(tx_[5] | (tx_[6] << 8));
  const int tries = cfg_.transport == Transport::kUdp ? 3 : 1;
  const double per_try = deadline_ns_ > 0 ? kShutdownCallTimeout : cfg_.call_timeout;
  for (int t = 0; t < tries; ++t) {
    if (deadline_ns_ > 0 && mono_ns() >= deadline_ns_) break;  // shutdown: out of time
    if (!link_.send(tx_, len)) break;
    ++stats_.sent;
    timespec t0, now;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
      clock_gettime(CLOCK_MONOTONIC, &now);
      double left = per_try - ((now.tv_sec - t0.tv_sec) + 1e-9 * (now.tv_nsec - t0.tv_nsec));
      if (deadline_ns_ > 0) left = std::min(left, (deadline_ns_ - mono_ns()) * 1e-9);
      if (left <= 0) break;
      if (!link_.wait(static_cast<long>(left * 1e9))) continue;
      long n;
      while ((n = link_.recv(rx_, sizeof rx_)) > 0) {
        if (bcap::decode(rx_, static_cast<std::size_t>(n), reply_) != bcap::Error::kNone) {
          ++stats_.rejected;
          continue;
        }
        if (reply_.serial != want || reply_.id == bcap::kSExecuting) continue;  // another reply, or "still running"
        ++stats_.received;
        if (bcap::failed(reply_.id) && throw_on_fail)
          throw std::runtime_error(std::string("b-CAP drive: ") + what + " failed with HRESULT " + hex(reply_.id));
        return reply_.id;
      }
      if (n < 0) {
        if (throw_on_fail)
          throw std::runtime_error(std::string("b-CAP drive: ") + what + ": controller at " + cfg_.host + ":" +
                                   std::to_string(cfg_.port) + " unreachable");
        return bcap::kEFail;
      }
    }
  }
  if (throw_on_fail)
    throw std::runtime_error(std::string("b-CAP drive: ") + what + ": no reply from " + cfg_.host + ":" +
                             std::to_string(cfg_.port));
  return bcap::kEFail;
}

std::size_t BcapDrive::build_execute(std::int32_t id, std::int32_t handle, const char* cmd, int param_kind,
                                     std::int32_t param) {
  const std::uint16_t s = serial();
  bcap::Writer w(tx_, sizeof tx_);
  w.begin(s, cfg_.transport == Transport::kUdp ? s : 0, static_cast<std::uint32_t>(id));
  w.add_i4(handle);
  w.add_bstr(cmd);
  if (param_kind == 2) w.add_i2(static_cast<std::int16_t>(param));
  else if (param_kind == 4) w.add_i4(param);
  else w.add_empty();
  return w.finish();
}

BcapDrive::BcapDrive(const BcapDriveConfig& cfg, int n) : n_(n), cfg_(cfg) {
  if (n < 1 || n > 7) throw std::invalid_argument("b-CAP drive: 1..7 joints");
  if (cfg.max_misses < 1) throw std::invalid_argument("b-CAP drive: max_misses must be >= 1");
  if (cfg.period_cycles < 1 || cfg.period_cycles > 100) throw std::invalid_argument("b-CAP drive: period_cycles must be 1..100");
  link_ = FrameLink::connect(cfg.transport, cfg.host, cfg.port, cfg.call_timeout, &bcap::peek_length);
  const bool udp = cfg.transport == Transport::kUdp;
  auto start = [&](std::int32_t id) {
    const std::uint16_t s = serial();
    bcap::Writer w(tx_, sizeof tx_);
    w.begin(s, udp ? s : 0, static_cast<std::uint32_t>(id));
    return w;
  };
  auto handle = [&](const char* what) {
    std::int32_t h = 0;
    if (reply_.argc < 1 || !bcap::get_int(reply_.args[0], h))
      throw std::runtime_error(std::string("b-CAP drive: ") + what + " returned no handle");
    return h;
  };
  { auto w = start(bcap::kServiceStart); call("Service_Start", w.finish()); }
  {
    auto w = start(bcap::kControllerConnect);
    w.add_bstr("");
    w.add_bstr("CaoProv.DENSO.RC7");
    w.add_bstr("localhost");
    w.add_bstr("");
    call("Controller_Connect", w.finish());
    h_ctrl_ = handle("Controller_Connect");
  }
  call("Controller_Execute PutAutoMode", build_execute(bcap::kControllerExecute, h_ctrl_, "PutAutoMode", 2, 2));
  {
    auto w = start(bcap::kControllerGetTask);
    w.add_i4(h_ctrl_);
    w.add_bstr(cfg.task.c_str());
    w.add_bstr("");
    call("Controller_GetTask", w.finish());
    h_task_ = handle("Controller_GetTask");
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
    w.add_bstr(cfg.robot.c_str());
    w.add_bstr("");
    call("Controller_GetRobot", w.finish());
    h_robot_ = handle("Controller_GetRobot");
  }
  {
    auto w = start(bcap::kRobotGetVariable);
    w.add_i4(h_robot_);
    w.add_bstr("@CURRENT_ANGLE");
    w.add_bstr("");
    call("Robot_GetVariable @CURRENT_ANGLE", w.finish());
    h_var_ = handle("Robot_GetVariable");
  }
  {
    auto w = start(bcap::kVariableGetValue);
    w.add_i4(h_var_);
    call("Variable_GetValue @CURRENT_ANGLE", w.finish());
    int m = 0;
    if (reply_.argc < 1 || !bcap::get_reals(reply_.args[0], q_deg_, 8, m) || m < n)
      throw std::runtime_error("b-CAP drive: @CURRENT_ANGLE is not an array of " + std::to_string(n) + " angles");
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(q_deg_[i])) throw std::runtime_error("b-CAP drive: @CURRENT_ANGLE not finite");
  }
  call("Robot_Execute Motor 1", build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 1));
  call("Robot_Execute slvChangeMode", build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, cfg.mode));
  last_reply_serial_ = serial_;
  prime_ = (cfg.mode >> 8) == 1 ? 0 : 2;
  stats_ = DriveStats{};
}

BcapDrive::~BcapDrive() { shutdown(); }

void BcapDrive::send_phase_packet() noexcept {
  std::size_t len = 0;
  switch (phase_) {
    case Phase::kStopping: len = build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, 0); break;
    case Phase::kClearing: len = build_execute(bcap::kControllerExecute, h_ctrl_, "ClearError", 0, 0); break;
    case Phase::kMotorOn: len = build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 1); break;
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

bool BcapDrive::read(DriveState& s) noexcept {
  bool got = false, down = false;
  std::int64_t sample_cycle = -1;  // request cycle of the newest position read now
  long len;
  while ((len = link_.recv(rx_, sizeof rx_)) > 0) {
    if (bcap::decode(rx_, static_cast<std::size_t>(len), reply_) != bcap::Error::kNone) {
      ++stats_.rejected;
      continue;
    }
    if (reply_.id == bcap::kSExecuting) continue;
    if (phase_ != Phase::kStreaming && phase_ != Phase::kStopped && reply_.serial == phase_serial_) {
      ++stats_.received;
      // recovery / stop sequence: next step on success; a failed step retries from ClearError
      if (bcap::failed(reply_.id) && phase_ != Phase::kStopping) {
        error_ = reply_.id;
        phase_ = Phase::kClearing;
      } else if (phase_ == Phase::kStopping) {
        phase_ = Phase::kStopped;
        const std::size_t l = build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 0);
        if (l && link_.send(tx_, l)) ++stats_.sent;
        continue;
      } else if (phase_ == Phase::kClearing) {
        phase_ = Phase::kMotorOn;
      } else if (phase_ == Phase::kMotorOn) {
        phase_ = Phase::kChangingMode;
      } else {
        phase_ = Phase::kStreaming;
        fault_ = false;
        error_ = 0;
        fifo_n_ = 0;
        prime_ = (cfg_.mode >> 8) == 1 ? 0 : 2;
        last_reply_serial_ = serial_;
        last_sample_cycle_ = -1;
        continue;
      }
      send_phase_packet();
      continue;
    }
    if (phase_ != Phase::kStreaming || !serial_newer(reply_.serial, last_reply_serial_) ||
        serial_newer(reply_.serial, serial_)) {
      ++stats_.rejected;  // stale, duplicate, or not ours
      continue;
    }
    last_reply_serial_ = reply_.serial;
    if (reply_.serial == last_move_serial_) stats_.rtt_us = (mono_ns() - move_sent_ns_) * 1e-3;
    int idx = -1;  // which queued target this answers (none: an older send of a resent one)
    for (int i = 0; i < fifo_n_; ++i)
      if (at(i).serial == reply_.serial) idx = i;
    if (reply_.id == bcap::kEBufFull) {
      ++stats_.resends;  // refused: that target is sent again next cycle
      room_ = false;
      if (idx >= 0) at(idx).serial = 0;
      continue;
    }
    if (idx >= 0 && !bcap::failed(reply_.id)) {
      if (idx > 0) may_skip_ = false;  // an older one still open is skipped (never sent after it)
      else may_skip_ = true;
      fifo_pop(idx + 1);
    }
    room_ = reply_.id == bcap::kSOk;
    if (bcap::failed(reply_.id)) {
      fault_ = true;
      error_ = reply_.id;
      ++stats_.received;
      continue;
    }
    int m = 0;
    double v[8];
    if (reply_.argc < 1 || !bcap::get_reals(reply_.args[0], v, 8, m) || m < n_) {
      ++stats_.rejected;
      continue;
    }
    bool finite = true;
    for (int i = 0; i < n_; ++i) finite = finite && std::isfinite(v[i]);
    if (!finite) {
      ++stats_.rejected;
      continue;
    }
    for (int i = 0; i < n_; ++i) q_deg_[i] = v[i];
    ++stats_.received;
    const Sent& at_send = sent_[reply_.serial % kSentRing];
    sample_cycle = at_send.serial == reply_.serial ? at_send.cycle : cycle_;
    got = true;
  }
  if (len < 0) down = true;
  if (phase_ != Phase::kStreaming && phase_ != Phase::kStopped && ++phase_wait_ > 100) send_phase_packet();  // retry
  const bool streaming = phase_ == Phase::kStreaming && !fault_;
  const bool expected = expect_reply_;
  if (got) expect_reply_ = false;
  if (got || !streaming || !expected) {
    stats_.consecutive_misses = 0;
  } else {
    ++stats_.missed;
    ++stats_.consecutive_misses;
    if (stats_.consecutive_misses > stats_.max_consecutive_misses) stats_.max_consecutive_misses = stats_.consecutive_misses;
  }
  s.fresh = got;
  s.age = 1;
  if (got) {
    // periods since the position last reported (several replies read in one
    // cycle: only the newest is reported, so the step runs from the last one used)
    s.age = last_sample_cycle_ < 0 ? cfg_.period_cycles
                                   : static_cast<int>(std::clamp<std::int64_t>(sample_cycle - last_sample_cycle_, 1, 1000));
    last_sample_cycle_ = sample_cycle;
  }
  for (int i = 0; i < n_; ++i) {
    s.q(i) = q_deg_[i] * kDeg;  // controller degrees map 1:1 to the native joint angles
    s.current(i) = 0.0;         // slave mode over b-CAP on the RC7M gives no currents
  }
  // during ClearError recovery the old error is not reported again (RESET would re-trip on it)
  s.status = (streaming ? kStatusMotorOn : 0u) | (fault_ && phase_ == Phase::kStreaming ? kStatusFault : 0u);
  s.error = error_;
  return !down && stats_.consecutive_misses < cfg_.max_misses;
}

bool BcapDrive::write(const DriveCommand& cmd) noexcept {
  if (!cmd.motor_on) {
    if (phase_ == Phase::kStreaming) {
      phase_ = Phase::kStopping;
      send_phase_packet();
    }
    return true;
  }
  if (phase_ != Phase::kStreaming || fault_) return true;
  ++cycle_;
  if (cfg_.period_cycles > 1 && cycle_ % cfg_.period_cycles != 0) return true;  // RC8: one target per slave cycle
  // this cycle's reference joins the FIFO (full: the oldest goes, a skipped target)
  if (fifo_n_ == kFifo) fifo_pop();
  Target& t = at(fifo_n_);
  const double* prev = fifo_n_ > 0 ? at(fifo_n_ - 1).deg : q_deg_;
  for (int i = 0; i < n_; ++i) t.deg[i] = std::isfinite(cmd.q_target(i)) ? cmd.q_target(i) / kDeg : prev[i];
  t.serial = 0;
  ++fifo_n_;
  // The controller consumes one target per tick, so a backlog (its servo fell
  // behind) never drains by itself: beyond 4 targets, drop the oldest unsent
  // one, but never two adjacent ones (one skip doubles one step, well inside
  // the speed limit; adjacent skips would not be): the next drop waits until a
  // target after the dropped one has been accepted.
  if (fifo_n_ > 4 && at(0).serial == 0 && may_skip_) {
    fifo_pop();
    may_skip_ = false;
    ++stats_.skipped;
  }
  // Send, oldest first, targets not sent yet or unanswered for 3 cycles (a lost
  // reply: a resend is at worst a repeated target, never a skipped one): one per
  // cycle, two while catching up with room (S_OK); modes 0/2 after (re)entering
  // send the first three times (priming).
  const int budget = prime_ > 0 ? 1 : (room_ && fifo_n_ > 1 ? 2 : 1);
  const int copies = prime_ > 0 ? 1 + prime_ : 1;
  prime_ = 0;
  room_ = false;
  const int m = n_ < 7 ? 7 : n_;  // J1..J6 and a 0 (7 values, as the RC7M expects)
  int sent = 0;
  for (int i = 0; i < fifo_n_ && sent < budget; ++i) {
    Target& e = at(i);
    if (e.serial != 0 && cycle_ - e.sent_cycle < 3) break;  // in flight: nothing newer may overtake it
    for (int c = 0; c < copies; ++c) {
      const std::uint16_t s = serial();
      bcap::Writer w(tx_, sizeof tx_);
      w.begin(s, cfg_.transport == Transport::kUdp ? s : 0, bcap::kRobotExecute);
      w.add_i4(h_robot_);
      w.add_bstr("slvMove");
      double v[8] = {};
      for (int j = 0; j < n_; ++j) v[j] = e.deg[j];
      if (cfg_.float32) w.add_r4_array(v, m);
      else w.add_r8_array(v, m);
      const std::size_t len = w.finish();
      if (!len || !link_.send(tx_, len)) return false;
      ++stats_.sent;
      last_move_serial_ = s;
      move_sent_ns_ = mono_ns();
      e.serial = s;  // the last copy's reply accepts it
      expect_reply_ = true;
      e.sent_cycle = cycle_;
      sent_[s % kSentRing] = Sent{s, cycle_};
    }
    ++sent;
  }
  return true;
}

void BcapDrive::shutdown() noexcept {
  if (shut_) return;
  shut_ = true;
  // Bounded (issue 11): the whole sequence gets kShutdownBudget, each try
  // kShutdownCallTimeout; once a call goes unanswered the controller is taken
  // for dead and the rest is skipped.
  deadline_ns_ = mono_ns() + static_cast<std::int64_t>(kShutdownBudget * 1e9);
  try {
    call("slvChangeMode 0", build_execute(bcap::kRobotExecute, h_robot_, "slvChangeMode", 4, 0), false);
    call("Motor 0", build_execute(bcap::kRobotExecute, h_robot_, "Motor", 2, 0), false);
    const bool udp = cfg_.transport == Transport::kUdp;
    auto simple = [&](std::int32_t id, std::int32_t h, const char* what, bool extra) {
      const std::uint16_t s = serial();
      bcap::Writer w(tx_, sizeof tx_);
      w.begin(s, udp ? s : 0, static_cast<std::uint32_t>(id));
      if (id != bcap::kServiceStop) w.add_i4(h);
      if (extra) {
        w.add_i4(4);
        w.add_bstr("");
      }
      call(what, w.finish(), false);
    };
    simple(bcap::kTaskStop, h_task_, "Task_Stop", true);
    call("PutAutoMode 1", build_execute(bcap::kControllerExecute, h_ctrl_, "PutAutoMode", 2, 1), false);
    simple(bcap::kRobotRelease, h_robot_, "Robot_Release", false);
    simple(bcap::kControllerDisconnect, h_ctrl_, "Controller_Disconnect", false);
    simple(bcap::kServiceStop, 0, "Service_Stop", false);
  } catch (...) {
    // shutdown is best effort: the controller may be gone already
  }
}

}  // namespace densort
