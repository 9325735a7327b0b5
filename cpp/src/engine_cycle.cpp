// One engine cycle, the RT path (densort/engine.hpp; docs/architecture.md,
// "One cycle"): requests -> cycle -> record, where the cycle is
// read -> trajectory -> estimate -> law -> limits -> supervise -> write.
// Nothing here allocates, locks or logs (tests/cpp RealTime.*).
#include <time.h>

#include <algorithm>

#include "densort/engine.hpp"
#include "densort/registry.hpp"

namespace densort {

namespace {

Reason to_reason(TargetError e) noexcept {
  switch (e) {
    case TargetError::kNone: return Reason::kNone;
    case TargetError::kWrongSize: return Reason::kWrongJointCount;
    case TargetError::kNotFinite: return Reason::kNotFinite;
    case TargetError::kOutOfLimits: return Reason::kOutOfLimits;
    case TargetError::kBadDuration: return Reason::kBadDuration;
    case TargetError::kBeyondLimits: return Reason::kBeyondMotionLimits;
  }
  return Reason::kNotFinite;
}

std::int64_t monotonic_ns() noexcept {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<std::int64_t>(now.tv_sec) * 1000000000LL + now.tv_nsec;
}

}  // namespace

void Engine::step(double t, std::int64_t utime) noexcept {
  if (!activated_) return;  // no drive to read or command yet
  take_requests(t);
  run_cycle();
  record(utime);
}

// ---------------------------------------------------------------- 1. requests

void Engine::take_requests(double t) noexcept {
  swap_network();
  CommandIn c;
  while (commands_.pop(c)) apply_command(c);
  apply_stops();  // after the queued commands: a stop wins over a RESET or RESUME of the same period
  check_lease();
  take_gains();
  run_schedule(t);
  start_excitation(t);
  take_setpoint();
}

/// A new network: a pointer swap; the old model is retired to the loader thread, which frees it.
void Engine::swap_network() noexcept {
  NeuralInverseModel* nm = nn_pending_.load(std::memory_order_acquire);
  if (!nm) return;
  const Requester who{nn_pending_client_.load(std::memory_order_relaxed),
                      nn_pending_seq_.load(std::memory_order_relaxed)};
  InverseModel* old = cycle_->controller(ControllerKind::kNnVs)->swap_model(nm);
  (void)nn_retired_.push(old);  // cannot be full: one swap per load, and every load drains it first
  nn_pending_.store(nullptr, std::memory_order_release);
  tally_.last_network_seq = who.seq;
  reply(who, RequestKind::kNetwork, Reason::kNone);
}

/// The stop path: counters, never queued (docs/engine.md, "Stops"), and the final stop of a signal.
void Engine::apply_stops() noexcept {
  if (const std::uint64_t g = hold_gen_.load(std::memory_order_acquire);
      g != hold_done_.load(std::memory_order_relaxed)) {
    if (!sup_.latched() && sup_.state() != SupervisorState::kPaused) pause_with_hold();
    hold_done_.store(g, std::memory_order_release);
  }
  if (const std::uint64_t g = estop_gen_.load(std::memory_order_acquire);
      g != estop_done_.load(std::memory_order_relaxed)) {
    sup_.estop();
    estop_done_.store(g, std::memory_order_release);
  }
  if (stop_requested_.load(std::memory_order_relaxed) && !stopping_) {
    stopping_ = true;
    sup_.shutdown();  // final: no RESET from here on
  }
}

/// The command lease: past its deadline without renewal, HOLD (once per lease).
void Engine::check_lease() noexcept {
  const std::int64_t d = lease_deadline_ns_.load(std::memory_order_acquire);
  if (d == 0 || d == lease_expired_at_ || monotonic_ns() <= d) return;
  lease_expired_at_ = d;
  lease_expiries_.fetch_add(1, std::memory_order_relaxed);
  if (!sup_.latched() && sup_.state() != SupervisorState::kPaused) pause_with_hold();
}

/// The newest gains (older ones are answered kSuperseded): every other law
/// takes them at once, the active one cross-fades.
void Engine::take_gains() noexcept {
  GainsIn g;
  bool have_gains = false;
  while (gains_.pop(g)) {
    if (have_gains) reply(rt_gains_who_, RequestKind::kGains, Reason::kSuperseded);
    rt_gains_who_ = g.who;
    have_gains = true;
    unpack_gains(g, n_, rt_pid_, rt_vs_);
  }
  if (!have_gains) return;
  for (const LawInfo& law : laws()) {
    Controller* ck = law.needs_network ? nullptr : cycle_->controller(law.id);
    if (ck && ck != &cycle_->controller()) ck->set_gains_unchecked(rt_pid_, rt_vs_);
  }
  cycle_->request_gains(rt_pid_, rt_vs_, cfg_.blend_time);
  tally_.last_gains_seq = rt_gains_who_.seq;
  reply(rt_gains_who_, RequestKind::kGains, Reason::kNone);
}

/// The schedule's setpoints due at t; a refusal is counted and kept, never dropped silently.
void Engine::run_schedule(double t) noexcept {
  while (next_sched_ < cfg_.schedule.size() && cfg_.schedule[next_sched_].t <= t + 1e-12) {
    const std::size_t k = next_sched_++;
    const Setpoint& sp = cfg_.schedule[k];
    const TargetError e = sup_.accepts_setpoints() ? cycle_->set_target(sp.q, sp.duration) : TargetError::kNone;
    const Reason r = !sup_.accepts_setpoints() ? Reason::kNotAllowedNow : to_reason(e);
    if (k < schedule_outcome_.size()) schedule_outcome_[k] = r;
    if (r != Reason::kNone) {
      refuse(r);
      continue;
    }
    for (int i = 0; i < n_; ++i) last_target_.q[i] = sp.q(i);
    last_target_.duration = sp.duration;
    have_last_target_ = true;
  }
}

/// Identification: the excitation, tried once at its time (refused unless the reference rests at its start).
void Engine::start_excitation(double t) noexcept {
  if (!excitation_ || excitation_tried_ || t < excitation_start_ - 1e-12 || !sup_.accepts_setpoints()) return;
  excitation_tried_ = true;
  if (cycle_->start_excitation(*excitation_)) return;
  excitation_refused_ = true;
  refuse(Reason::kNotAllowedNow);
}

/// The newest setpoint (older ones are answered kSuperseded).
void Engine::take_setpoint() noexcept {
  SetpointIn s;
  bool have_sp = false;
  while (setpoints_.pop(s)) {
    if (have_sp) reply(rt_sp_.who, RequestKind::kSetpoint, Reason::kSuperseded);
    rt_sp_ = s;
    have_sp = true;
  }
  if (!have_sp) return;
  if (!sup_.accepts_setpoints()) {
    reply(rt_sp_.who, RequestKind::kSetpoint, sup_.final() ? Reason::kShuttingDown : Reason::kNotAllowedNow);
    return;
  }
  for (int i = 0; i < n_; ++i) target_buf_(i) = rt_sp_.q[i];
  const TargetError e = cycle_->set_target(target_buf_, rt_sp_.duration);
  if (e == TargetError::kNone) {
    tally_.last_setpoint_seq = rt_sp_.who.seq;
    last_target_ = rt_sp_;
    have_last_target_ = true;
  }
  reply(rt_sp_.who, RequestKind::kSetpoint, to_reason(e), 0, cycle_->trajectory().duration());
}

// ---------------------------------------------------------------- 2. the cycle

void Engine::run_cycle() noexcept {
  const bool got = drive_->read(st_) == DriveResult::kOk;  // read
  cycle_->step(st_, cmd_);                                 // trajectory -> estimate -> law -> limits
  supervise(got);                                          // supervise
  if (drive_->write(cmd_) != DriveResult::kOk) sup_.trip(Reason::kDriveLinkLost);  // write
}

/// The supervisor's checks; latched, the motors are off and the reference stays where the arm is.
void Engine::supervise(bool got) noexcept {
  const CycleRecord& r = cycle_->record();
  if (!got) sup_.trip(Reason::kDriveLinkLost);
  if (r.fault) sup_.trip(Reason::kNonFiniteState);  // a non-finite state or torque is the loop's, not the drive's
  sup_.check(r.q, r.qd, r.q_d, r.tau_cmd, (st_.status & kStatusFault) != 0);
  if (sup_.latched()) {
    // Motors off, brakes on: no move is in progress, and the reference stays
    // where the arm is (RESET re-primes there).
    cmd_.motor_on = false;
    cmd_.tau.setZero();
    cycle_->end_excitation();
    cycle_->trajectory().reset(r.q);
  }
  tally_.moving = cycle_->trajectory().moving() || cycle_->exciting();  // an excitation is a move too
  sup_.set_tracking(tally_.moving);
}

// ---------------------------------------------------------------- 3. record

void Engine::record(std::int64_t utime) noexcept {
  tally_.utime = utime;
  tally_.cycle = cycles_.load(std::memory_order_relaxed);
  tally_.lease_holder = lease_holder_.load(std::memory_order_relaxed);
  tally_.lease_left_ms = 0.0;
  if (const std::int64_t d = lease_deadline_ns_.load(std::memory_order_relaxed); d != 0 && tally_.lease_holder != 0)
    tally_.lease_left_ms = std::max(0.0, (d - monotonic_ns()) * 1e-6);
  const DriveStats ds = drive_->stats();
  const StatusSources s{tally_,
                        cycle_->record(),
                        st_,
                        ds,
                        cycle_->trajectory().target(),
                        tau_per_amp_,
                        sup_.motor_on(),
                        static_cast<std::int8_t>(cycle_->controller().kind()),
                        static_cast<std::int8_t>(sup_.state()),
                        static_cast<std::int8_t>(drive_->kind()),
                        static_cast<std::int32_t>(sup_.fault()),
                        cycle_->trajectory().duration(),
                        n_};
  fill_status(s, status_sample_);
  if (!status_.push(status_sample_)) dropped_.fetch_add(1, std::memory_order_relaxed);
  state_atomic_.store(static_cast<std::int8_t>(sup_.state()), std::memory_order_relaxed);
  cycles_.fetch_add(1, std::memory_order_relaxed);
}

// ---------------------------------------------------------------- commands and replies (RT thread)

void Engine::reply(const Requester& who, RequestKind kind, Reason r, int command, double duration) noexcept {
  if (r != Reason::kNone) refuse(r);
  if (who.client_id == 0) return;  // internal (schedule, lease expiry): nobody to answer
  ReplyEvent e;
  e.who = who;
  e.request = static_cast<std::int8_t>(kind);
  e.command = static_cast<std::int8_t>(command);
  e.result = static_cast<std::int32_t>(r);
  e.state = static_cast<std::int8_t>(sup_.state());
  e.duration = duration;
  e.cycle = cycles_.load(std::memory_order_relaxed);
  if (!replies_.push(e)) replies_dropped_.fetch_add(1, std::memory_order_relaxed);
}

void Engine::pause_with_hold() noexcept {
  (void)cycle_->hold(cfg_.hold_time);  // false: no stop keeps the limits, the move ends at its (valid) target
  sup_.pause();
}

void Engine::apply_command(const CommandIn& c) noexcept {
  tally_.last_command_seq = c.who.seq;
  Reason r = Reason::kNone;
  switch (static_cast<Command>(c.command)) {
    case Command::kSelectController:
      if (!cycle_->request_switch(static_cast<ControllerKind>(c.controller), cfg_.blend_time))
        r = Reason::kUnknownController;
      break;
    case Command::kHold:
      if (sup_.latched()) r = Reason::kNotAllowedNow;
      else pause_with_hold();
      break;
    case Command::kResume:
      if (sup_.state() != SupervisorState::kPaused) {
        r = Reason::kNotAllowedNow;
        break;
      }
      if (have_last_target_) {
        for (int i = 0; i < n_; ++i) target_buf_(i) = last_target_.q[i];
        (void)cycle_->set_target(target_buf_, last_target_.duration);
      }
      sup_.resume(cycle_->trajectory().moving());
      break;
    case Command::kReset:
      if (sup_.final()) {
        r = Reason::kShuttingDown;
        break;
      }
      if (!sup_.latched()) {
        r = Reason::kNotAllowedNow;
        break;
      }
      drive_->recover();
      drive_->read(st_);
      cycle_->reprime(st_.q);
      have_last_target_ = false;
      (void)sup_.reset();
      break;
    default: r = Reason::kUnknownCommand;
  }
  reply(c.who, RequestKind::kCommand, r, c.command);
}

}  // namespace densort
