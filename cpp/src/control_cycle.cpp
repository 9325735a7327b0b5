#include "densort/control_cycle.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

ControlCycle::ControlCycle(const RobotModel& robot, std::unique_ptr<Controller> controller, double dt,
                           double velocity_cutoff_hz, int velocity_order)
    : n_(robot.n),
      dt_(dt),
      tau_max_(robot.tau_max()),
      torque_per_amp_(robot.n),
      est_(robot.n, velocity_cutoff_hz, velocity_order),
      traj_(robot.q_min(), robot.q_max()),
      rec_(robot.n),
      offset_(VectorJ::Zero(robot.n)),
      tau_old_(VectorJ::Zero(robot.n)),
      eps_old_(VectorJ::Zero(robot.n)) {
  if (!controller || controller->dof() != n_) throw std::invalid_argument("ControlCycle: controller/robot mismatch");
  const int k = static_cast<int>(controller->kind()) - 1;
  controllers_[k] = std::move(controller);
  active_ = controllers_[k].get();
  new_pid_ = active_->pid();
  new_vs_ = active_->vs();
  if (!(dt > 0.0)) throw std::invalid_argument("ControlCycle: dt must be > 0");
  for (int i = 0; i < n_; ++i) torque_per_amp_(i) = robot.drive[i].gear_ratio * robot.drive[i].torque_constant;
}

void ControlCycle::reset(const VectorJ& q_measured, const VectorJ& q_ref) noexcept {
  end_excitation();
  est_.reset(q_measured);
  traj_.reset(q_ref);
  for (auto& c : controllers_)
    if (c) c->reset();
  rec_ = CycleRecord(n_);
  rec_.q = q_measured;  // what the supervisor checks until the first fresh sample
  rec_.q_d = q_ref;
  offset_.setZero();
  blend_left_ = 0.0;
  pending_ = nullptr;
  pending_gains_ = false;
}

void ControlCycle::add_controller(std::unique_ptr<Controller> c) {
  if (!c || c->dof() != n_) throw std::invalid_argument("ControlCycle: controller/robot mismatch");
  const int k = static_cast<int>(c->kind()) - 1;
  if (controllers_[k].get() == active_) throw std::invalid_argument("ControlCycle: that controller kind is the active one");
  controllers_[k] = std::move(c);
}

bool ControlCycle::has_controller(ControllerKind k) const noexcept {
  const int i = static_cast<int>(k) - 1;
  return i >= 0 && i < kControllerKinds && controllers_[i] != nullptr;
}

Controller* ControlCycle::controller(ControllerKind k) noexcept {
  return has_controller(k) ? controllers_[static_cast<int>(k) - 1].get() : nullptr;
}

bool ControlCycle::request_switch(ControllerKind k, double blend_time) noexcept {
  Controller* c = controller(k);
  if (!c) return false;
  if (c == active_) return true;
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

void ControlCycle::hold(double T) noexcept { (void)set_target(excitation_ ? rec_.q_d : traj_.q(), T); }

TargetError ControlCycle::set_target(const VectorJ& q, double T) noexcept {
  if (!excitation_) return traj_.set_target(q, T);
  // the excitation hands over C^2: the move starts from its last reference state
  const TargetError e = traj_.set_target_from(rec_.q_d, rec_.qd_d, rec_.qdd_d, q, T);
  if (e == TargetError::kNone) end_excitation();
  return e;
}

bool ControlCycle::start_excitation(ExcitationTrajectory& e) noexcept {
  if (excitation_ || traj_.moving() || e.dof() != n_ || (traj_.q() - e.start()).cwiseAbs().maxCoeff() > 1e-6) return false;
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
  rec_.q = q_measured;
  rec_.qd.setZero();
  traj_.reset(q_measured);
  for (auto& c : controllers_)
    if (c) c->reset();
  offset_.setZero();
  blend_left_ = 0.0;
  pending_ = nullptr;
  pending_gains_ = false;
}

void ControlCycle::step(const DriveState& s, DriveCommand& cmd) noexcept {
  // trajectory: one period per cycle, or per fresh sample when the drive is the
  // clock (a cycle without its sample is not a period of the robot's time)
  if (!follow_drive_clock_ || s.fresh) {
    if (excitation_) {  // identification: the excitation is the reference, then the quintic holds its end
      excitation_->step(dt_, rec_.q_d, rec_.qd_d, rec_.qdd_d);
      if (!excitation_->moving()) {
        traj_.reset(excitation_->start());
        excitation_ = nullptr;
      }
    } else {
      traj_.step(dt_, rec_.q_d, rec_.qd_d, rec_.qdd_d);
    }
  }
  cmd.q_target = rec_.q_d;
  if (!s.fresh) {
    // No new sample: hold the last command (what the RC7M does with no new one).
    cmd.current = rec_.current_cmd;
    cmd.motor_on = !rec_.fault;
    return;
  }
  const double h = dt_ * (s.age > 1 ? s.age : 1);                  // time since the last fresh sample
  rec_.q = s.q;
  rec_.qd = est_.update(s.q, h);                                    // estimate
  const ControlInput in{&rec_.q, &rec_.qd, &rec_.q_d, &rec_.qd_d, &rec_.qdd_d, dt_};
  if (pending_ || pending_gains_) {
    // Bumpless switch: evaluate the old law and the new one on this cycle's
    // input; fade their difference out over the blend time.
    eps_old_ = active_->integral();
    active_->compute(in, rec_.ctrl);
    tau_old_ = rec_.ctrl.tau + (blend_left_ > 0.0 ? VectorJ(offset_ * (blend_left_ / blend_total_)) : VectorJ(VectorJ::Zero(n_)));
    if (pending_) {
      pending_->set_integral(eps_old_);
      active_ = pending_;
    } else {
      active_->set_integral(eps_old_);
      active_->set_gains_unchecked(new_pid_, new_vs_);
    }
    active_->compute(in, rec_.ctrl);                                // controller (new)
    offset_ = tau_old_ - rec_.ctrl.tau;
    blend_total_ = blend_left_ = pending_blend_ > dt_ ? pending_blend_ : dt_;
    pending_ = nullptr;
    pending_gains_ = false;
  } else {
    active_->compute(in, rec_.ctrl);                                // controller
  }
  rec_.blending = blend_left_ > 0.0;
  if (rec_.blending) {
    rec_.ctrl.tau += offset_ * (blend_left_ / blend_total_);
    blend_left_ -= dt_;
    if (blend_left_ < 1e-12) blend_left_ = 0.0;
  }
  rec_.fault = !s.q.allFinite() || !rec_.ctrl.tau.allFinite();
  rec_.saturated = false;
  for (int i = 0; i < n_; ++i) {                                    // limits
    double t = rec_.fault ? 0.0 : rec_.ctrl.tau(i);
    if (std::abs(t) > tau_max_(i)) {
      t = std::copysign(tau_max_(i), t);
      rec_.saturated = true;
    }
    rec_.tau_cmd(i) = t;
    rec_.current_cmd(i) = t / torque_per_amp_(i);                   // i = tau / (G Kt)
  }
  cmd.current = rec_.current_cmd;
  cmd.motor_on = !rec_.fault;
}

}  // namespace densort
