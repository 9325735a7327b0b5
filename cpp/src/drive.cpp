#include "densort/drive.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

SimDrive::SimDrive(Plant& plant, double dt, bool quantise)
    : plant_(plant), dt_(dt), quantise_(quantise), current_(VectorJ::Zero(plant.dof())), tau_(VectorJ::Zero(plant.dof())) {
  if (!(dt > 0.0)) throw std::invalid_argument("SimDrive: dt must be > 0");
}

bool SimDrive::read(DriveState& s) noexcept {
  const RobotModel& m = plant_.dynamics().model();
  for (int i = 0; i < m.n; ++i) {
    const double quantum = m.drive[i].encoder_quantum();
    const double q = plant_.q()(i);
    s.q(i) = (quantise_ && quantum > 0.0) ? std::round(q / quantum) * quantum : q;  // encoder counts
  }
  s.current = current_;
  s.status = (motor_on_ ? kStatusMotorOn : 0u) | (saturated_ ? kStatusCurrentSaturated : 0u) |
             (plant_.faulted() ? kStatusFault : 0u);
  s.error = plant_.faulted() ? 1u : 0u;
  s.fresh = true;
  s.age = 1;
  return true;
}

bool SimDrive::write(const DriveCommand& cmd) noexcept {
  const RobotModel& m = plant_.dynamics().model();
  saturated_ = false;
  motor_on_ = cmd.motor_on;
  for (int i = 0; i < m.n; ++i) {
    double c = cmd.motor_on && std::isfinite(cmd.current(i)) ? cmd.current(i) : 0.0;
    const double lim = m.drive[i].current_max;
    if (std::abs(c) > lim) {
      c = std::copysign(lim, c);
      saturated_ = true;
    }
    if (noise_ > 0.0 && cmd.motor_on) c += noise_ * normal_(rng_);  // the current that flows
    current_(i) = c;
    tau_(i) = m.drive[i].gear_ratio * m.drive[i].torque_constant * c;  // tau = G Kt i
  }
  if (!cmd.motor_on) {
    // Motor power off: the brakes hold every joint where it is (RC7M behaviour).
    plant_.brake();
    return !plant_.faulted();
  }
  return plant_.step(tau_, dt_);
}

}  // namespace densort
