#include "stream_server.hpp"

#include <cmath>
#include <stdexcept>

#include "densort/clock.hpp"
#include "densort/drives/stream_drive.hpp"

namespace densort::emu {

namespace {

auth::Key stream_key(const Options& o) {
  const std::string path = o.key.empty() ? auth::default_key_path() : o.key;
  try {
    return auth::load_or_create_key(path);
  } catch (const std::runtime_error&) {
    return auth::load_key(path);  // another process created it at the same moment
  }
}

std::int64_t wall_us() noexcept { return static_cast<std::int64_t>(monotonic_us()); }

}  // namespace

StreamServer::StreamServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick)
    : o_(o),
      arm_(arm),
      estop_(estop),
      tick_(tick),
      link_(FrameLink::listen(parse_transport(o.stream), o.host, o.stream_port, &StreamDrive::frame_length)),
      key_(stream_key(o)),
      session_(static_cast<std::uint64_t>(auth::random_id())),
      in_(o.misbehave, o.seed),
      out_(o.misbehave, o.seed + 1),
      watchdog_ticks_(std::max(1, static_cast<int>(std::lround(o.watchdog_ms * 1e-3 / arm.dt())))),
      q_vel_(VectorJ::Zero(arm.joints())),
      servo_int_(VectorJ::Zero(arm.joints())) {}

void StreamServer::receive() noexcept {
  long len;
  while ((len = link_.recv(rx_, sizeof rx_)) > 0) {
    if (!link_.from_peer()) {
      // Not the peer: only an authenticated frame takes a free (or stale)
      // link, at its hello; anything else is counted and dropped. No
      // last-sender-wins, and a TCP connect never displaces the peer.
      stream::CommandFrame f;
      if (stream::decode(rx_, static_cast<std::size_t>(len), key_, f) != stream::Error::kNone || !peer_stale()) {
        ++c_.foreign;
        continue;
      }
      link_.promote();
      ++c_.peer_locks;
      event(o_, "stream_peer locks=%llu", static_cast<unsigned long long>(c_.peer_locks));
      last_applied_ = 0;  // a new engine: its own sequence
      have_cmd_ = false;
      // and a new session, so no frame recorded from an earlier peer can be replayed to this one
      session_ = static_cast<std::uint64_t>(auth::random_id());
    }
    in_.push(tick_, rx_, static_cast<std::size_t>(len));
  }
  stream::CommandFrame f, best{};
  bool got = false;
  std::size_t m;
  while ((m = in_.pop(tick_, rx_)) > 0) {
    ++c_.received;
    if (stream::decode(rx_, m, key_, f) != stream::Error::kNone) {
      ++c_.corrupt;  // bit errors and frames not signed with the key
      continue;
    }
    if (f.session != session_ && f.session != 0) {
      ++c_.other_session;  // signed for another session of this side: a replay
      continue;
    }
    if (!stream::acceptable(f.seq, got ? best.seq : last_applied_)) {
      ++c_.stale;
      continue;
    }
    if (f.session == 0) {  // a hello: the engine has not heard this side yet; never moves the arm
      ++c_.hellos;
      f.flags &= ~(stream::kCmdMotorOn | stream::kCmdPositionValid | stream::kCmdVelocityValid);
    }
    best = f;
    got = true;
  }
  if (got) apply(best);
  else ++since_cmd_;
}

void StreamServer::apply(const stream::CommandFrame& f) noexcept {
  if (last_applied_ != 0 && !stream::newer(f.seq, last_applied_))
    ++c_.out_of_order_applied;  // never, by the check above
  last_applied_ = f.seq;
  applied_ = f;
  have_cmd_ = true;
  ++c_.applied;
  since_cmd_ = 0;
  last_cmd_wall_us_ = wall_us();
  if (f.flags & stream::kCmdAck) {
    ++c_.acks;
    watchdog_latched_ = false;
    if (!estop_.input) estop_.latched = false;
  }
  // velocity mode: the target advances by the increment of each command applied
  if (f.flags & stream::kCmdVelocityValid) {
    if (!vel_active_) q_vel_ = arm_.state().q;
    vel_active_ = true;
    for (int i = 0; i < arm_.joints(); ++i) q_vel_(i) += f.dq[i];
  } else {
    vel_active_ = false;
  }
}

void StreamServer::watchdog() noexcept {
  if (motor_on() && since_cmd_ >= watchdog_ticks_ && !watchdog_latched_) {
    watchdog_latched_ = true;
    ++c_.watchdog_trips;
    c_.last_trip_ticks = since_cmd_;
    c_.last_trip_wall_ms = (wall_us() - last_cmd_wall_us_) * 1e-3;
    event(o_, "stream_watchdog ticks=%d", since_cmd_);
  }
}

bool StreamServer::motor_on() const noexcept {
  return have_cmd_ && (applied_.flags & stream::kCmdMotorOn) && !watchdog_latched_ && !estop_.latched;
}

void StreamServer::command(VectorJ& current) noexcept {
  // feed-forward current, plus the RC7M's own servo PID on q_target when the
  // command says POSITION_VALID (gains 0 by default, as the manufacturer advises)
  const bool velocity = vel_active_ && (applied_.flags & stream::kCmdVelocityValid) != 0;
  const bool servo = velocity || (applied_.flags & stream::kCmdPositionValid) != 0;
  const DriveState& st = arm_.state();
  for (int i = 0; i < arm_.joints(); ++i) {
    double c = applied_.current[i];
    if (servo) {
      const double e = (velocity ? q_vel_(i) : applied_.q_target[i]) - st.q(i);
      servo_int_(i) += e * arm_.dt();
      c += applied_.kp[i] * e + applied_.ki[i] * servo_int_(i) - applied_.kd[i] * arm_.plant().qd()(i);
    }
    current(i) = c;
  }
  if (velocity) ++c_.velocity_ticks;
  if (servo) ++c_.servo_ticks;
  else servo_int_.setZero();
}

void StreamServer::send() noexcept {
  if (!link_.has_peer()) return;  // states go to the locked peer only
  const DriveState& st = arm_.state();
  stream::StateFrame f;
  state_seq_ = stream::next_seq(state_seq_);
  f.seq = state_seq_;
  f.session = session_;
  f.ack = last_applied_;
  f.watchdog_us = static_cast<std::uint32_t>(watchdog_ticks_ * arm_.dt() * 1e6);
  f.flags = (st.status & kStatusMotorOn ? stream::kStMotorOn : 0u) | (estop_.latched ? stream::kStEstop : 0u) |
            (watchdog_latched_ ? stream::kStWatchdog : 0u) | (arm_.plant().faulted() ? stream::kStFault : 0u);
  for (int i = 0; i < arm_.joints() && i < stream::kJoints; ++i) {
    f.q[i] = st.q(i);
    f.current[i] = st.current(i);
    f.status[i] = st.status & (kStatusMotorOn | kStatusCurrentSaturated | kStatusFault);
    f.error[i] = watchdog_latched_ ? 0x57440000u : estop_.latched ? 0x45530000u : st.error;  // "WD", "ES"
  }
  std::uint8_t b[stream::kStateSize];
  stream::encode(f, key_, b);
  out_.push(tick_, b, sizeof b);
  std::size_t m;
  while ((m = out_.pop(tick_, b)) > 0)
    if (link_.send(b, m)) ++c_.states_sent;
}

nlohmann::ordered_json StreamServer::stats() const {
  return {{"received", c_.received},
          {"applied", c_.applied},
          {"corrupt", c_.corrupt},
          {"stale", c_.stale},
          {"out_of_order_applied", c_.out_of_order_applied},
          {"states_sent", c_.states_sent},
          {"last_applied_seq", last_applied_},
          {"watchdog_trips", c_.watchdog_trips},
          {"last_trip_ticks", c_.last_trip_ticks},
          {"last_trip_wall_ms", c_.last_trip_wall_ms},
          {"estops", estop_.presses},
          {"acks", c_.acks},
          {"servo_ticks", c_.servo_ticks},
          {"velocity_ticks", c_.velocity_ticks},
          {"foreign", c_.foreign},
          {"peer_locks", c_.peer_locks},
          {"other_session", c_.other_session},
          {"hellos", c_.hellos},
          {"inject_in", in_.stats()},
          {"inject_out", out_.stats()}};
}

}  // namespace densort::emu
