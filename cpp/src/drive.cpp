#include "densort/drive.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace densort {

SimDrive::SimDrive(Plant& plant, double dt, bool quantise)
    : plant_(plant),
      dt_(dt),
      quantise_(quantise),
      current_(VectorJ::Zero(plant.dof())),
      tau_(VectorJ::Zero(plant.dof())) {
  if (!(dt > 0.0)) throw ConfigError("SimDrive: dt must be > 0");
}

DriveResult SimDrive::read(DriveState& s) noexcept {
  if (!active_) return DriveResult::kNotActive;
  const RobotModel& m = plant_.dynamics().model();
  for (int i = 0; i < m.n; ++i) {
    const double quantum = m.drive[i].encoder_quantum();
    double q = plant_.q()(i);
    if (enc_noise_ > 0.0 && quantum > 0.0)
      q += enc_noise_ * quantum * enc_normal_(enc_rng_);                            // plant.encoder_noise_counts
    s.q(i) = (quantise_ && quantum > 0.0) ? std::round(q / quantum) * quantum : q;  // encoder counts
  }
  s.current = current_;
  s.status = (motor_on_ ? kStatusMotorOn : 0u) | (saturated_ ? kStatusCurrentSaturated : 0u) |
             (plant_.faulted() ? kStatusFault : 0u);
  s.error = plant_.faulted() ? 1u : 0u;
  s.current_measured = true;  // the current the plant applies (the RC7M reports what its amplifiers drive)
  for (int i = 0; i < m.n; ++i) {
    s.joint_status[i] = (motor_on_ ? kStatusMotorOn : 0u) | (joint_saturated_[i] ? kStatusCurrentSaturated : 0u) |
                        (plant_.faulted() ? kStatusFault : 0u);
    s.joint_error[i] = s.error;
  }
  s.fresh = true;
  s.age = 1;
  return DriveResult::kOk;
}

DriveResult SimDrive::write(const DriveCommand& cmd) noexcept {
  if (!active_) return DriveResult::kNotActive;
  const RobotModel& m = plant_.dynamics().model();
  saturated_ = false;
  motor_on_ = cmd.motor_on;
  for (int i = 0; i < m.n; ++i) {
    double t = cmd.motor_on && std::isfinite(cmd.tau(i)) ? cmd.tau(i) : 0.0;
    const double lim = m.drive[i].torque_max();  // G Kt i_max
    joint_saturated_[i] = std::abs(t) > lim;
    if (joint_saturated_[i]) {
      t = std::copysign(lim, t);
      saturated_ = true;
    }
    tau_(i) = t;
  }
  if (delay_ > 0) tau_ = delayed(tau_);  // plant.delay_cycles
  for (int i = 0; i < m.n; ++i) {
    const double t = tau_(i);
    const double gkt = m.drive[i].gear_ratio * m.drive[i].torque_constant;
    double c = t / gkt;                                             // the amplifiers' current, i = tau / (G Kt)
    if (noise_ > 0.0 && cmd.motor_on) c += noise_ * normal_(rng_);  // the current that flows (plant.current_noise_A)
    current_(i) = c;
    tau_(i) = noise_ > 0.0 ? gkt * c : t;
  }
  return step(cmd.motor_on);
}

DriveResult SimDrive::write_current(const VectorJ& current, bool motor_on) noexcept {
  if (!active_) return DriveResult::kNotActive;
  const RobotModel& m = plant_.dynamics().model();
  saturated_ = false;
  motor_on_ = motor_on;
  for (int i = 0; i < m.n; ++i) {
    double c = motor_on && std::isfinite(current(i)) ? current(i) : 0.0;
    const double lim = m.drive[i].current_max;
    joint_saturated_[i] = std::abs(c) > lim;
    if (joint_saturated_[i]) {
      c = std::copysign(lim, c);
      saturated_ = true;
    }
    current_(i) = c;
  }
  if (delay_ > 0) current_ = delayed(current_);  // plant.delay_cycles: the current commanded delay_ periods ago
  for (int i = 0; i < m.n; ++i) {
    double c = current_(i);
    if (noise_ > 0.0 && motor_on) c += noise_ * normal_(rng_);  // the current that flows
    current_(i) = c;
    tau_(i) = m.drive[i].gear_ratio * m.drive[i].torque_constant * c;  // tau = G Kt i
  }
  return step(motor_on);
}

void SimDrive::set_delay(int cycles) {
  if (cycles < 0 || cycles > kMaxDriveDelay)
    throw ConfigError("SimDrive: delay must be in 0.." + std::to_string(kMaxDriveDelay) + " periods");
  delay_ = cycles;
  ring_fill_ = 0;
}

VectorJ SimDrive::delayed(const VectorJ& t) noexcept {
  // A ring of delay_ + 1 entries: the newest is written at the head, and the
  // entry after it is the one written delay_ periods before. Filled with the
  // first command once the motors are on, so the delay never applies a torque
  // that was not commanded.
  const int len = delay_ + 1;
  if (ring_fill_ == 0) {
    for (int k = 0; k < len; ++k) ring_[k] = t;
    ring_fill_ = len;
    ring_head_ = 0;
  }
  ring_[ring_head_] = t;
  ring_head_ = (ring_head_ + 1) % len;
  return ring_[ring_head_];
}

DriveResult SimDrive::step(bool motor_on) noexcept {
  if (!motor_on) {
    ring_fill_ = 0;  // the delay line starts afresh when the motors come on again
    // Motor power off: the brakes hold every joint where it is (RC7M behaviour).
    plant_.brake();
    return plant_.faulted() ? DriveResult::kLinkDown : DriveResult::kOk;
  }
  return plant_.step(tau_, dt_) ? DriveResult::kOk : DriveResult::kLinkDown;
}

}  // namespace densort
