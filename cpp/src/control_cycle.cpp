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
      controller_(std::move(controller)),
      rec_(robot.n) {
  if (!controller_ || controller_->dof() != n_) throw std::invalid_argument("ControlCycle: controller/robot mismatch");
  if (!(dt > 0.0)) throw std::invalid_argument("ControlCycle: dt must be > 0");
  for (int i = 0; i < n_; ++i) torque_per_amp_(i) = robot.drive[i].gear_ratio * robot.drive[i].torque_constant;
}

void ControlCycle::reset(const VectorJ& q_measured, const VectorJ& q_ref) noexcept {
  est_.reset(q_measured);
  traj_.reset(q_ref);
  controller_->reset();
  rec_ = CycleRecord(n_);
}

void ControlCycle::step(const DriveState& s, DriveCommand& cmd) noexcept {
  rec_.q = s.q;
  rec_.qd = est_.update(s.q, dt_);                                  // estimate
  traj_.step(dt_, rec_.q_d, rec_.qd_d, rec_.qdd_d);                 // trajectory
  const ControlInput in{&rec_.q, &rec_.qd, &rec_.q_d, &rec_.qd_d, &rec_.qdd_d, dt_};
  controller_->compute(in, rec_.ctrl);                              // controller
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
