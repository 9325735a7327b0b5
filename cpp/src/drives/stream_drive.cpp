#include "densort/drives/stream_drive.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>

#include "wire.hpp"

namespace densort {

using wire::mono_ns;

long StreamDrive::frame_length(const std::uint8_t* b, std::size_t len) noexcept {
  if (len < 4) return 0;
  const std::uint32_t m = wire::get32(b);
  if (m == stream::kStateMagic) return static_cast<long>(stream::kStateSize);
  if (m == stream::kCommandMagic) return static_cast<long>(stream::kCommandSize);
  return -1;
}

StreamDrive::StreamDrive(const StreamDriveConfig& cfg, int n) : n_(n), cfg_(cfg) {
  const std::string key_path = cfg.key_file.empty() ? auth::default_key_path() : cfg.key_file;
  try {
    key_ = auth::load_or_create_key(key_path);
  } catch (const std::runtime_error&) {
    key_ = auth::load_key(key_path);  // another process created it at the same moment
  }
  if (n != stream::kJoints)
    throw ConfigError("stream drive: the frame carries 6 joints, the robot has " + std::to_string(n));
  if (cfg.max_misses < 1) throw ConfigError("stream drive: max_misses must be >= 1");
  for (const VectorJ* g : {&cfg.kp, &cfg.ki, &cfg.kd})
    if (g->size() != 0 && (g->size() != n || !g->allFinite()))
      throw ConfigError("stream drive: servo gains need 6 finite values");
  if (cfg.torque_per_amp.size() != n || !(cfg.torque_per_amp.array() > 0).all())
    throw ConfigError("stream drive: torque_per_amp (G Kt) needs one positive value per joint");
  key_path_ = key_path;
}

void StreamDrive::activate(double timeout_s) {
  const StreamDriveConfig& cfg = cfg_;
  const int n = n_;
  const double timeout = std::min(timeout_s, cfg.connect_timeout);
  link_ = FrameLink::connect(cfg.transport, cfg.host, cfg.port, timeout, &StreamDrive::frame_length);
  active_ = true;  // write() sends the hello
  // Hello: motor-off commands until the RC7M side answers with a state frame.
  timespec t0, now;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  DriveCommand off(n);
  for (;;) {
    write(off);  // session 0: a hello, motor off
    if (link_.wait(20'000'000L)) {
      drain();
      if (have_pending_) {
        last_ = pending_;
        last_seq_ = pending_.seq;
        session_ = pending_.session;
        have_pending_ = false;
        break;
      }
      if (down_) {
        // UDP: the port was unreachable; retry until the timeout (the emulator may be starting)
        down_ = false;
        link_ = FrameLink::connect(cfg.transport, cfg.host, cfg.port, timeout, &StreamDrive::frame_length);
      }
    }
    clock_gettime(CLOCK_MONOTONIC, &now);
    if ((now.tv_sec - t0.tv_sec) + 1e-9 * (now.tv_nsec - t0.tv_nsec) > timeout) {
      active_ = false;
      throw DriveError("stream drive: no authenticated state frame from " +
                       std::string(cfg.transport == Transport::kUdp ? "udp://" : "tcp://") + cfg.host + ":" +
                       std::to_string(cfg.port) + " within " + std::to_string(timeout) +
                       " s (is it running, with the same key as " + key_path_ + "?)");
    }
  }
  stats_ = DriveStats{};
}

void StreamDrive::drain() noexcept {
  stream::StateFrame f;
  long len;
  while ((len = link_.recv(rx_, sizeof rx_)) > 0) {
    if (stream::decode(rx_, static_cast<std::size_t>(len), key_, f) != stream::Error::kNone) {
      ++stats_.rejected;  // corrupt, unauthenticated, wrong size / version, NaN
      continue;
    }
    if (session_ != 0 && f.session != session_) {
      ++stats_.rejected;  // another session's frame (a replay, or another RC7M side)
      continue;
    }
    if (!stream::acceptable(f.seq, have_pending_ ? pending_.seq : last_seq_)) {
      ++stats_.rejected;  // duplicate, older than one already used, or an unbounded jump
      continue;
    }
    pending_ = f;
    have_pending_ = true;
  }
  if (len < 0) down_ = true;
}

bool StreamDrive::wait(long timeout_ns) noexcept {
  const std::int64_t end = mono_ns() + timeout_ns;
  for (;;) {
    if (have_pending_) return true;
    const std::int64_t left = end - mono_ns();
    if (left <= 0) return false;
    if (down_) {  // the peer is gone: nothing will come; sleep out the timeout
      timespec ts{static_cast<time_t>(left / 1000000000LL), static_cast<long>(left % 1000000000LL)};
      clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, nullptr);
      return false;
    }
    if (!link_.wait(static_cast<long>(left))) return false;
    drain();
  }
}

DriveResult StreamDrive::read(DriveState& s) noexcept {
  if (!active_) return DriveResult::kNotActive;
  drain();
  const bool got = have_pending_;
  if (got) {
    const stream::StateFrame& best = pending_;
    have_pending_ = false;
    s.age = static_cast<int>(std::min<std::uint32_t>(best.seq - last_seq_, stream::kMaxSeqJump));
    stats_.lost += static_cast<std::uint64_t>(s.age - 1);
    const int k = static_cast<int>(best.ack % kTimes);
    if (best.ack != 0 && sent_seq_[k] == best.ack) stats_.rtt_us = (mono_ns() - sent_ns_[k]) * 1e-3;
    last_ = best;
    last_seq_ = best.seq;
    ++stats_.received;
    stats_.consecutive_misses = 0;
    s.fresh = true;
  } else {
    ++stats_.missed;
    ++stats_.consecutive_misses;
    if (stats_.consecutive_misses > stats_.max_consecutive_misses)
      stats_.max_consecutive_misses = stats_.consecutive_misses;
    s.fresh = false;
  }
  if (recovering_ > 0 && (--recovering_ == 0 || (got && !stream::newer(ack_seq_, last_.ack)))) recovering_ = 0;
  std::uint32_t status = 0, error = 0;
  for (int i = 0; i < n_; ++i) {
    s.q(i) = last_.q[i];
    s.current(i) = last_.current[i];
    status |= last_.status[i];
    if (!error) error = last_.error[i];
    s.joint_status[i] = last_.status[i];
    s.joint_error[i] = last_.error[i];
  }
  if (last_.flags & stream::kStMotorOn) status |= kStatusMotorOn;
  if (last_.flags & stream::kStEstop) status |= kStatusEstop | kStatusFault;
  if (last_.flags & stream::kStWatchdog) status |= kStatusWatchdog | kStatusFault;
  if (last_.flags & stream::kStFault) status |= kStatusFault;
  if (recovering_ > 0) {  // the frame predates the ACK: its latched flags are stale
    status &= ~(kStatusFault | kStatusEstop | kStatusWatchdog);
    error = 0;
  }
  if (recovering_ > 0)
    for (int i = 0; i < n_; ++i) {
      s.joint_status[i] &= ~kStatusFault;
      s.joint_error[i] = 0;
    }
  s.status = status;
  s.error = error;
  s.current_measured = true;  // the state frame's currents are the RC7M side's measurement ("Denso Read")
  return !down_ && stats_.consecutive_misses < cfg_.max_misses ? DriveResult::kOk : DriveResult::kLinkDown;
}

DriveResult StreamDrive::write(const DriveCommand& cmd) noexcept {
  if (!active_) return DriveResult::kNotActive;
  seq_ = stream::next_seq(seq_);
  out_.seq = seq_;
  out_.session = session_;
  out_.flags = (cmd.motor_on ? stream::kCmdMotorOn : 0u) | (ack_cycles_ > 0 ? stream::kCmdAck : 0u);
  if (ack_cycles_ > 0) --ack_cycles_;
  bool gains = false;
  for (int i = 0; i < n_; ++i) {
    // the wire's unit: the motor current, i = tau / (G Kt) (Table 6.1)
    const double c = cmd.tau(i) / cfg_.torque_per_amp(i);
    out_.current[i] = std::isfinite(c) ? c : 0.0;
    out_.q_target[i] = std::isfinite(cmd.q(i)) ? cmd.q(i) : last_.q[i];
    out_.kp[i] = cfg_.kp.size() ? cfg_.kp(i) : 0.0;
    out_.ki[i] = cfg_.ki.size() ? cfg_.ki(i) : 0.0;
    out_.kd[i] = cfg_.kd.size() ? cfg_.kd(i) : 0.0;
    gains = gains || out_.kp[i] != 0.0 || out_.ki[i] != 0.0 || out_.kd[i] != 0.0;
  }
  if (cfg_.velocity_mode) {
    // Denso's velocity mode: the increment of the reference per cycle; the
    // RC7M side's servo integrates it from the measured position (a first
    // cycle, or a target that is not finite, sends 0)
    for (int i = 0; i < n_; ++i) {
      const bool ok = have_prev_target_ && std::isfinite(cmd.q(i));
      out_.dq[i] = ok ? cmd.q(i) - prev_target_[i] : 0.0;
      if (std::isfinite(cmd.q(i))) prev_target_[i] = cmd.q(i);
    }
    have_prev_target_ = cmd.motor_on;
    if (cmd.motor_on) out_.flags |= stream::kCmdVelocityValid;
  } else if (gains) {
    out_.flags |= stream::kCmdPositionValid;
  }
  stream::encode(out_, key_, tx_);
  ++stats_.sent;
  sent_seq_[seq_ % kTimes] = seq_;
  sent_ns_[seq_ % kTimes] = mono_ns();
  if (!link_.send(tx_, sizeof tx_)) down_ = true;
  return down_ ? DriveResult::kLinkDown : DriveResult::kOk;
}

void StreamDrive::deactivate() noexcept {
  if (!active_) return;
  DriveCommand off(n_);
  for (int k = 0; k < 3; ++k) write(off);  // motor power off, a few times (UDP)
  active_ = false;
}

}  // namespace densort
