// Slave mode and its buffer (bcap_server.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "bcap_server.hpp"

namespace densort::emu {

void BcapServer::change_mode(const bcap::Packet& p, std::int32_t param) noexcept {
  ++c_.mode_changes;
  if (param == 0) {
    leave_slave(0);
    return reply(p, bcap::kSOk);
  }
  const int mode = (param >> 8) & 0xF, pose = param & 0xF;
  if (pose != 2 || mode > 2 || (param & ~0xF0F)) return reply(p, bcap::kEInvalidArg);  // joint pose type only
  if (!motor_) return reply(p, bcap::kEMotorOff);
  if (error_) return reply(p, error_);
  if (o_.rc8 && arm_owner_ != cur_client_) return reply(p, bcap::kENotTakeArm);
  if (!o_.rc8 && !clients_[cur_client_].task_running) return reply(p, bcap::kENoSlaveTask);
  slave_mode_ = mode;
  slave_client_ = cur_client_;
  mode_word_ = param;
  q_len_ = 0;
  slot_new_ = false;
  slave_started_ = false;
  release_due_ = false;
  q_t_ = arm_.plant().q();
  q_t_prev_ = q_t_;
  q_last_ = q_t_;
  qd_t_.setZero();
  qd_t_prev_.setZero();
  reset_smoothing();
  have_target_ = true;
  c_.slave_entry_tick = tick_;
  stalled_ = false;
  have_prev_ = false;
  predicted_ = false;
  lag_.setZero();
  event(o_, "bcap_slave_entered mode=0x%x", static_cast<unsigned>(param));
  return reply(p, bcap::kSOk);
}

void BcapServer::slv_move(const bcap::Packet& p) noexcept {
  ++c_.moves;
  double v[8] = {};
  bool r4 = false;
  int nv = 0;
  if (p.argc < 3 || !move_target(p.args[2], v, r4, nv)) return (void)++c_.bad_format, reply(p, bcap::kEInvalidArg);
  for (int i = 0; i < n_; ++i)
    if (!std::isfinite(v[i])) return reply(p, bcap::kEInvalidArg);
  // after an error ended slave mode: the error itself, or (--after-error not-slave) a controller's "not in slave mode"
  if (error_) return reply(p, o_.not_slave_after_error && slave_mode_ == kNoSlave ? bcap::kENotSlave : error_);
  if (slave_mode_ == kNoSlave) return reply(p, bcap::kENotSlave);
  if (o_.rc8 && arm_owner_ != cur_client_) return reply(p, bcap::kENotTakeArm);
  c_.last_move_tick = tick_;
  if (c_.slave_entry_tick >= 0) {  // the first target since slave mode was entered
    c_.first_move_wait_ticks = std::max(c_.first_move_wait_ticks, tick_ - c_.slave_entry_tick);
    c_.slave_entry_tick = -1;
  }
  if (const std::uint32_t err = limit_error(v)) {  // refused, not clamped: slave mode ends, the arm holds
    ++c_.limit_errors;
    leave_slave(err);
    return reply(p, err);
  }
  if (slave_mode_ == 1) {  // one slot, overwritten
    std::memcpy(slot_, v, sizeof slot_);
    slot_new_ = true;
    slave_started_ = true;
    return reply(p, bcap::kSOk, Answer::kMove, 0, nullptr, nv, r4);
  }
  if (q_len_ == 3) {
    if (slave_mode_ == 0) {
      ++c_.buf_full;
      return reply(p, bcap::kEBufFull, Answer::kMove, 0, nullptr, nv, r4);
    }
    // mode 2, full: the call waits for a slot, and so does its reply; the client's next
    // requests wait behind it (read after it, as Denso's server reads them)
    Pending& q = clients_[cur_client_].pending;
    q.kind = Pending::Kind::kHeld;
    q.serial = p.serial;
    q.reserved = p.reserved;
    q.start = tick_;
    std::memcpy(q.target, v, sizeof q.target);
    q.r4 = r4;
    q.nv = nv;
    ++c_.held_replies;
    return;
  }
  std::memcpy(queue_[q_len_++], v, sizeof queue_[0]);
  slave_started_ = true;
  if (slave_mode_ == 0 && q_len_ == 3) {
    ++c_.s_buf_full;
    return reply(p, bcap::kSBufFull, Answer::kMove, 0, nullptr, nv, r4);
  }
  return reply(p, bcap::kSOk, Answer::kMove, 0, nullptr, nv, r4);
}

/// A target [deg] beyond a joint's limit (the model's range, the controller's software
/// limits): 0x83204070 + the first such joint (1..8), else 0.
std::uint32_t BcapServer::limit_error(const double* v) noexcept {
  constexpr double kTol = 1e-9;  // [rad]
  for (int i = 0; i < n_; ++i) {
    const double q = v[i] * kDeg;
    if (q > arm_.q_max()(i) + kTol || q < arm_.q_min()(i) - kTol)
      return bcap::kESoftLimitBase + static_cast<std::uint32_t>(i + 1);
  }
  return 0;
}

void BcapServer::leave_slave(std::uint32_t err) noexcept {
  latch(err);
  if (slave_mode_ != kNoSlave) {
    event(o_, "bcap_slave_left error=0x%08x", static_cast<unsigned>(err));
    if (o_.bcap_period > 1) q_t_ = q_f_;  // RC8: hold where the servo's smoothed reference is, no jump
  }
  slave_mode_ = kNoSlave;
  slave_client_ = -1;
  q_len_ = 0;
  slot_new_ = false;
  slave_started_ = false;
  release_due_ = false;
  // a held mode-2 slvMove ends with the error (or "not in slave mode"); its client's backlog goes on
  for (int ci = 0; ci < kClients; ++ci) {
    Pending& q = clients_[ci].pending;
    if (q.kind != Pending::Kind::kHeld) continue;
    q.kind = Pending::Kind::kNone;
    bcap::Packet p;
    p.serial = q.serial;
    p.reserved = q.reserved;
    reply(p, err ? err : (error_ ? error_ : bcap::kENotSlave), Answer::kEmpty, 0, nullptr, 0, false, nullptr, ci);
    drain_backlog(ci);
  }
}

void BcapServer::servo_tick() noexcept {
  if (slave_mode_ == kNoSlave) return;
  advance();
  if (o_.bcap_period > 1 && slave_mode_ != kNoSlave) smooth();
  if (release_due_) release_held();  // after this tick's target is taken: the held call may queue its own
}

/// Mode 2: a slot freed; the held slvMove's target is queued and its reply goes out
/// (the joint angles now, in the request's own array type), then its client's backlog.
void BcapServer::release_held() noexcept {
  release_due_ = false;
  int ci = -1;
  for (int k = 0; k < kClients; ++k)
    if (clients_[k].pending.kind == Pending::Kind::kHeld &&
        (ci < 0 || clients_[k].pending.start < clients_[ci].pending.start))
      ci = k;
  if (ci < 0 || q_len_ >= 3 || slave_mode_ != 2) return;
  Pending& q = clients_[ci].pending;
  q.kind = Pending::Kind::kNone;
  std::memcpy(queue_[q_len_++], q.target, sizeof queue_[0]);
  bcap::Packet p;
  p.serial = q.serial;
  p.reserved = q.reserved;
  reply(p, bcap::kSOk, Answer::kMove, 0, nullptr, q.nv, q.r4, nullptr, ci);
  drain_backlog(ci);
}

void BcapServer::reset_smoothing() noexcept {
  const int P = std::clamp(o_.bcap_period, 1, kMaxSmooth);
  for (int k = 0; k < kMaxSmooth; ++k) {
    ring_q0_[k] = ring_q1_[k] = q_t_;
    ring_v0_[k].setZero();
    ring_v1_[k].setZero();
  }
  sum_q0_ = sum_q1_ = P * q_t_;
  sum_v0_.setZero();
  sum_v1_.setZero();
  q_f_ = q_t_;
  qd_f_.setZero();
  qdd_f_.setZero();
  ring_at_ = 0;
}

void BcapServer::smooth() noexcept {
  const int P = std::clamp(o_.bcap_period, 1, kMaxSmooth);
  const int k = ring_at_;
  // stage 1: the mean of the line's last P samples (q and its velocity)
  sum_q0_ += q_t_ - ring_q0_[k];
  sum_v0_ += qd_t_ - ring_v0_[k];
  ring_q0_[k] = q_t_;
  ring_v0_[k] = qd_t_;
  const VectorJ q1 = sum_q0_ / P, v1 = sum_v0_ / P;
  // stage 2: the mean of stage 1's last P; its acceleration the difference of what enters and leaves
  qdd_f_ = (v1 - ring_v1_[k]) / (P * dt_);
  sum_q1_ += q1 - ring_q1_[k];
  sum_v1_ += v1 - ring_v1_[k];
  ring_q1_[k] = q1;
  ring_v1_[k] = v1;
  q_f_ = sum_q1_ / P;
  qd_f_ = sum_v1_ / P;
  ring_at_ = (k + 1) % P;
}

/// The line through the targets, one tick on: the target of each slave cycle by
/// the mode's buffer rule, the straight segment to it over the cycle (RC8).
void BcapServer::advance() noexcept {
  if (o_.bcap_period > 1 && tick_ % o_.bcap_period != 0) {  // RC8: between slave cycles, interpolate
    q_t_ += qd_t_ * dt_;
    qdd_t_.setZero();
    return;
  }
  if (hiccup_left_ > 0) {
    --hiccup_left_;
    return;
  }
  if (o_.hiccup_every > 0 && o_.hiccup_ticks > 0 && tick_ > 0 &&
      tick_ % std::max<std::int64_t>(1, std::llround(o_.hiccup_every / dt_)) == 0) {
    hiccup_left_ = o_.hiccup_ticks - 1;
    return;
  }
  double next[8];
  const bool have = next_target(next);
  if (!have && slave_mode_ != 1 && slave_started_) {
    ++c_.delay_errors;
    leave_slave(bcap::kECmdDelay);  // "command value creation delay"
    return;
  }
  follow(next, have);
}

/// The target of this slave cycle by the mode's buffer rule (false: none).
bool BcapServer::next_target(double* next) noexcept {
  if (slave_mode_ == 1) {
    if (!slot_new_) return false;
    std::memcpy(next, slot_, sizeof slot_);
    slot_new_ = false;
    return true;
  }
  if (q_len_ == 0) return false;
  std::memcpy(next, queue_[0], sizeof queue_[0]);
  for (int k = 1; k < q_len_; ++k) std::memcpy(queue_[k - 1], queue_[k], sizeof queue_[0]);
  --q_len_;
  release_due_ = true;  // mode 2: a held slvMove takes the free slot (release_held(), after this tick)
  return true;
}

/// The client's target [deg] as the reference takes it around a stall of the
/// emulator's own (host_stalled()): targets overwritten meanwhile made this step
/// span several client cycles. The excess over the client's last step, lag =
/// (target - previous) - last step, is not taken at once (the arm would follow
/// a step of k cycles in one, k times its speed, which no real controller
/// does); the reference goes on at the last step and takes the lag up over the
/// next cycles, each joint at most to kCatchUpSpeed of its speed limit beside
/// the client's own step. Mode 1 only: modes 0 and 2 queue their targets, and
/// what a stall does to them is the queue's (E_BUF_FULL, a dry queue). The lag is
/// not bounded: a client at 90 % of the limits leaves no room, and stalls that
/// come faster than it is taken up let the arm fall behind until the engine's
/// following-error check stops it. `next` is rewritten to the target less the lag left;
/// false: no target this cycle (mode 1), the reference holds.
bool BcapServer::catch_up(double* next, bool have, double T) noexcept {
  if (!have) {
    // Mode 1, a slave cycle without a new target while the client streams: its request came
    // a moment past the boundary (host jitter, its arrival near the boundary), and the next
    // cycle will hold two. Once, the reference takes the client's last step again, so the
    // next target is one step on, not two (a hold, then a double step at 78 % of the speed
    // limits, was 0x84204051); a second empty cycle holds, as before.
    if (slave_mode_ != 1 || !have_prev_ || predicted_) return false;
    predicted_ = true;
    ++c_.predicted_steps;
    target_prev_ += step_prev_;
    for (int i = 0; i < n_; ++i) next[i] = (target_prev_(i) - lag_(i)) / kDeg;
    return true;
  }
  predicted_ = false;
  VectorJ target(n_);
  for (int i = 0; i < n_; ++i) target(i) = next[i] * kDeg;
  VectorJ step = have_prev_ ? VectorJ(target - target_prev_) : VectorJ::Zero(n_);
  if (stalled_ && have_prev_ && slave_mode_ == 1) {  // only mode 1 overwrites: 0 and 2 keep their order
    ++c_.stall_steps;
    lag_ += step - step_prev_;
    step = step_prev_;  // the client's own step, as the reference sees it this cycle
  } else {
    const VectorJ& qd_max = arm_.qd_max();
    for (int i = 0; i < n_; ++i) {  // take up what the speed limit leaves beside the client's step
      const double room = std::max(0.0, kCatchUpSpeed * qd_max(i) * T - std::abs(step(i)));
      lag_(i) -= std::clamp(lag_(i), -room, room);
    }
  }
  stalled_ = false;
  target_prev_ = target;
  step_prev_ = step;
  have_prev_ = true;
  for (int i = 0; i < n_; ++i) next[i] = (target(i) - lag_(i)) / kDeg;
  return true;
}

/// The servo's reference from the new target: velocity and acceleration by
/// differences over the slave cycle T; a speed above the joint limit leaves
/// slave mode (0x84204051) and holds.
void BcapServer::follow(const double* next_in, bool have) noexcept {
  const double T = dt_ * o_.bcap_period;  // the slave cycle
  double next[8] = {};
  if (have) std::memcpy(next, next_in, sizeof next);
  have = catch_up(next, have, T);
  qd_t_prev_ = qd_t_;
  if (o_.bcap_period > 1) {
    // RC8 (8 ms): the segment from the last target to this one is interpolated
    // over the coming cycle (one slave cycle of latency)
    q_t_prev_ = q_last_;
    if (have)
      for (int i = 0; i < n_; ++i) q_last_(i) = next[i] * kDeg;
    q_t_ = q_t_prev_;
    qd_t_ = (q_last_ - q_t_prev_) / T;
  } else {
    q_t_prev_ = q_t_;
    if (have)
      for (int i = 0; i < n_; ++i) q_t_(i) = next[i] * kDeg;
    qd_t_ = (q_t_ - q_t_prev_) / T;
  }
  qdd_t_ = (qd_t_ - qd_t_prev_) / T;
  const VectorJ& qd_max = arm_.qd_max();
  for (int i = 0; i < n_; ++i) {
    if (std::abs(qd_t_(i)) <= qd_max(i)) continue;
    ++c_.speed_errors;
    if (!o_.quiet)
      std::fprintf(
          stderr, "densort-rc7m-emu: speed limit on joint %d: target %.4f -> %.4f deg, %.3f rad/s > %.3f (tick %lld)\n",
          i + 1, q_t_prev_(i) / kDeg, q_t_(i) / kDeg, qd_t_(i), qd_max(i), static_cast<long long>(tick_));
    q_t_ = q_t_prev_;
    qd_t_.setZero();
    leave_slave(bcap::kESpeedLimitBase + static_cast<std::uint32_t>(i + 1));
    return;
  }
}

}  // namespace densort::emu
