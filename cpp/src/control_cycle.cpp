#include "densort/control_cycle.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

ControlCycle::ControlCycle(const RobotModel& robot, std::unique_ptr<Controller> controller, double dt,
                           double velocity_cutoff_hz, int velocity_order)
    : n_(robot.n),
      dt_(dt),
      qd_max_(robot.qd_max()),
      qdd_max_(robot.qdd_max()),
      tau_max_(robot.tau_max()),
      torque_per_amp_(robot.n),
      est_(robot.n, velocity_cutoff_hz, velocity_order),
      traj_(robot.q_min(), robot.q_max()),
      rec_(robot.n),
      old_out_(robot.n),
      eps_keep_(VectorJ::Zero(robot.n)),
      eps_old_gains_(VectorJ::Zero(robot.n)),
      action_keep_(VectorJ::Zero(robot.n)) {
  if (!controller || controller->dof() != n_) throw ConfigError("ControlCycle: controller/robot mismatch");
  const int k = static_cast<int>(controller->kind());
  if (k < 1 || k >= kMaxLaws) throw ConfigError("ControlCycle: controller id out of range");
  controllers_[k] = std::move(controller);
  active_ = controllers_[k].get();
  new_pid_ = active_->pid();
  new_vs_ = active_->vs();
  if (!(dt > 0.0)) throw ConfigError("ControlCycle: dt must be > 0");
  for (int i = 0; i < n_; ++i) torque_per_amp_(i) = robot.drive[i].gear_ratio * robot.drive[i].torque_constant;
  set_motion_limits(0.9, TimeScaling::kScale);
}

void ControlCycle::set_motion_limits(double factor, TimeScaling policy) {
  if (!(factor > 0.0 && factor <= 1.0)) throw ConfigError("ControlCycle: motion limit factor must be in (0, 1]");
  traj_.set_motion_limits(qd_max_, qdd_max_, factor, policy);
}

void ControlCycle::reset(const VectorJ& q_measured, const VectorJ& q_ref) noexcept {
  end_excitation();
  est_.reset(q_measured);
  last_stamp_us_ = -1;
  traj_.reset(q_ref);
  for (auto& c : controllers_)
    if (c) c->reset();
  rec_ = CycleRecord(n_);
  rec_.q = q_measured;  // what the supervisor checks until the first fresh sample
  rec_.q_d = q_ref;
  blend_left_ = 0.0;
  old_ = nullptr;
  old_gains_ = false;
  pending_ = nullptr;
  pending_gains_ = false;
}

void ControlCycle::add_controller(std::unique_ptr<Controller> c) {
  if (!c || c->dof() != n_) throw ConfigError("ControlCycle: controller/robot mismatch");
  const int k = static_cast<int>(c->kind());
  if (k < 1 || k >= kMaxLaws) throw ConfigError("ControlCycle: controller id out of range");
  if (controllers_[k].get() == active_) throw ConfigError("ControlCycle: that controller kind is the active one");
  controllers_[k] = std::move(c);
}

bool ControlCycle::has_controller(ControllerKind k) const noexcept {
  const int i = static_cast<int>(k);
  return i >= 1 && i < kMaxLaws && controllers_[i] != nullptr;
}

Controller* ControlCycle::controller(ControllerKind k) noexcept {
  return has_controller(k) ? controllers_[static_cast<int>(k)].get() : nullptr;
}

bool ControlCycle::request_switch(ControllerKind k, double blend_time) noexcept {
  Controller* c = controller(k);
  if (!c) return false;
  if (c == active_ && !pending_) return true;
  pending_ = c;
  pending_blend_ = blend_time;
  return true;
}

void ControlCycle::request_gains(const PidGains& pid, const VsGains& vs, double blend_time) noexcept {
  new_pid_ = pid;
  new_vs_ = vs;
  pending_gains_ = true;
  pending_blend_ = blend_time;
}

bool ControlCycle::hold(double T) noexcept {
  if (!excitation_) return traj_.stop(T);
  // the excitation hands over C^2: the natural stop starts from its reference state
  if (!traj_.stop_from(rec_.q_d, rec_.qd_d, rec_.qdd_d, T)) return false;
  end_excitation();
  return true;
}

TargetError ControlCycle::set_target(const VectorJ& q, double T) noexcept {
  if (!excitation_) return traj_.set_target(q, T);
  // the excitation hands over C^2: the move starts from its last reference state
  const TargetError e = traj_.set_target_from(rec_.q_d, rec_.qd_d, rec_.qdd_d, q, T);
  if (e == TargetError::kNone) end_excitation();
  return e;
}

bool ControlCycle::start_excitation(ExcitationTrajectory& e) noexcept {
  if (excitation_ || traj_.moving() || e.dof() != n_ || (traj_.q() - e.start()).cwiseAbs().maxCoeff() > 1e-6)
    return false;
  e.start_playing();
  excitation_ = &e;
  return true;
}

void ControlCycle::end_excitation() noexcept {
  if (excitation_) excitation_->abort();
  excitation_ = nullptr;
}

void ControlCycle::reprime(const VectorJ& q_measured) noexcept {
  end_excitation();
  est_.reset(q_measured);
  last_stamp_us_ = -1;
  rec_.q = q_measured;
  rec_.qd.setZero();
  traj_.reset(q_measured);
  for (auto& c : controllers_)
    if (c) c->reset();
  blend_left_ = 0.0;
  old_ = nullptr;
  old_gains_ = false;
  pending_ = nullptr;
  pending_gains_ = false;
}

void ControlCycle::start_blend(const VectorJ& q) noexcept {
  // Called on a fresh cycle with no fade in progress and a request pending.
  // What carries over is the integral's action, the model error it holds at
  // rest (Controller::integral_action, docs/engine.md "Switching laws and
  // gains"), not eps; the old law (or the old gains) keeps its own eps for the fade.
  if (pending_ && pending_ != active_) {
    active_->integral_action(q, action_keep_);
    pending_->set_integral_action(q, action_keep_);
    old_ = active_;
    active_ = pending_;
  } else if (pending_gains_) {
    old_pid_ = active_->pid();
    old_vs_ = active_->vs();
    active_->integral_action(q, action_keep_);
    eps_old_gains_ = active_->integral();
    active_->set_gains_unchecked(new_pid_, new_vs_);
    active_->set_integral_action(q, action_keep_);
    old_gains_ = true;
  }
  if (old_ || old_gains_) blend_total_ = blend_left_ = pending_blend_ > dt_ ? pending_blend_ : dt_;
  if (pending_ == active_ || old_) pending_ = nullptr;
  if (old_gains_) pending_gains_ = false;
}

void ControlCycle::step(const DriveState& s, DriveCommand& cmd) noexcept {
  // trajectory: one period per cycle, or per fresh sample when the drive is the
  // clock (a cycle without its sample is not a period of the robot's time)
  if (!follow_drive_clock_ || s.fresh) advance_reference();
  cmd.q = rec_.q_d;
  if (!s.fresh) {
    // No new sample: hold the last command (what the RC7M does with no new one).
    cmd.tau = rec_.tau_cmd;
    cmd.motor_on = !rec_.fault;
    return;
  }
  estimate(s);
  run_law();
  apply_limits(s);
  cmd.tau = rec_.tau_cmd;
  cmd.motor_on = !rec_.fault;
}

void ControlCycle::advance_reference() noexcept {
  if (!excitation_) return traj_.step(dt_, rec_.q_d, rec_.qd_d, rec_.qdd_d);
  // identification: the excitation is the reference, then the quintic holds its end
  excitation_->step(dt_, rec_.q_d, rec_.qd_d, rec_.qdd_d);
  if (!excitation_->moving()) {
    traj_.reset(excitation_->start());
    excitation_ = nullptr;
  }
}

void ControlCycle::estimate(const DriveState& s) noexcept {
  double h = dt_ * (s.age > 1 ? s.age : 1);  // time since the last fresh sample
  // Where the drive stamps its samples on its own clock (b-CAP RC8, DriveState::stamp_us), the
  // time between the two positions is the controller's, when it took them: the engine's periods
  // count it short after a stall of the engine's host (lost periods), and long after one of the
  // controller's. Taken within [h/3, 3h] of the engine's count only: a longer step divides
  // the velocity the supervisor checks, so a broken or hostile clock may scale it by 3 at
  // most, and a longer stall of the engine's host falls back to the periods, which read the
  // speed high, the safe side (docs/engine.md).
  if (s.stamp_us >= 0 && last_stamp_us_ >= 0) {
    const double hs = static_cast<double>(s.stamp_us - last_stamp_us_) * 1e-6;
    if (hs >= h / 3.0 && hs <= h * 3.0) h = hs;
  }
  last_stamp_us_ = s.stamp_us;
  rec_.q = s.q;
  rec_.qd = est_.update(s.q, h);
}

void ControlCycle::run_law() noexcept {
  const ControlInput in{&rec_.q, &rec_.qd, &rec_.q_d, &rec_.qd_d, &rec_.qdd_d, dt_};
  if (blend_left_ <= 0.0 && (pending_ || pending_gains_)) start_blend(rec_.q);
  rec_.blending = blend_left_ > 0.0;
  if (!rec_.blending) return active_->compute(in, rec_.ctrl);
  // Cross-fade: the old law (another controller, or the old gains) and the
  // new one both run on this cycle's input; l = 0 on the switch cycle.
  const double l = 1.0 - blend_left_ / blend_total_;
  if (old_) {
    old_->compute(in, old_out_);  // the old law, on its own integral
  } else {
    eps_keep_ = active_->integral();  // the old gains, on the old gains' integral
    active_->set_gains_unchecked(old_pid_, old_vs_);
    active_->set_integral(eps_old_gains_);
    active_->compute(in, old_out_);
    eps_old_gains_ = active_->integral();
    active_->set_integral(eps_keep_);
    active_->set_gains_unchecked(new_pid_, new_vs_);
  }
  active_->compute(in, rec_.ctrl);  // the new law
  rec_.ctrl.tau = (1.0 - l) * old_out_.tau + l * rec_.ctrl.tau;
  blend_left_ -= dt_;
  if (blend_left_ < 1e-12) {
    blend_left_ = 0.0;
    old_ = nullptr;
    old_gains_ = false;
  }
}

void ControlCycle::apply_limits(const DriveState& s) noexcept {
  rec_.fault = !s.q.allFinite() || !rec_.ctrl.tau.allFinite();
  rec_.saturated = false;
  for (int i = 0; i < n_; ++i) {
    double t = rec_.fault ? 0.0 : rec_.ctrl.tau(i);
    if (std::abs(t) > tau_max_(i)) {
      t = std::copysign(tau_max_(i), t);
      rec_.saturated = true;
    }
    rec_.tau_cmd(i) = t;
    rec_.current_cmd(i) = t / torque_per_amp_(i);  // i = tau / (G Kt)
  }
}

}  // namespace densort
