#include "arm.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace densort::emu {

Arm::Arm(const EngineConfig& cfg)
    : n_(cfg.scenario.plant.n),
      dt_(cfg.scenario.dt),
      model_(cfg.scenario.plant),
      plant_(cfg.scenario.plant, cfg.scenario.payload, cfg.scenario.substeps),
      sim_(plant_, dt_, cfg.scenario.quantise),
      st_(n_),
      qd_max_(cfg.scenario.plant.qd_max()),
      q_min_(cfg.scenario.plant.q_min()),
      q_max_(cfg.scenario.plant.q_max()),
      acc_(VectorJ::Zero(n_)),
      tau_(VectorJ::Zero(n_)) {
  plant_.reset(cfg.start_q, VectorJ::Zero(n_));
  // the scenario's plant, as the engine's in-process drive has it: the current that flows
  // differs from the servo's by its white noise, and the encoders read with theirs
  sim_.set_current_noise(cfg.scenario.current_noise, cfg.scenario.current_noise_seed);
  sim_.set_encoder_noise(cfg.scenario.encoder_noise, cfg.scenario.encoder_noise_seed);
  sim_.activate(0);
  sim_.read(st_);
}

void Arm::apply(const VectorJ& current, bool motor_on) noexcept {
  sim_.write_current(current, motor_on);
  sim_.read(st_);
}

void Arm::servo_current(const VectorJ& q_t, const VectorJ& qd_t, const VectorJ& qdd_t, bool hold,
                        VectorJ& current) noexcept {
  const double w = 2 * M_PI * 20.0;
  if (hold) acc_ = w * w * (q_t - plant_.q()) - 2 * w * plant_.qd();
  else acc_ = qdd_t + w * w * (q_t - plant_.q()) + 2 * w * (qd_t - plant_.qd());
  plant_.dynamics().inverse_dynamics(plant_.q(), plant_.qd(), acc_, tau_);
  for (int i = 0; i < n_; ++i) current(i) = tau_(i) / (model_.drive[i].gear_ratio * model_.drive[i].torque_constant);
}

void Arm::angles_deg(double* out) const noexcept {
  for (int i = 0; i < 8; ++i) out[i] = 0.0;
  for (int i = 0; i < n_; ++i) out[i] = st_.q(i) / kDeg;
}

void Arm::pose_p(double* out) const noexcept {
  const Transform T = plant_.dynamics().forward_kinematics(st_.q);
  const Matrix3& R = T.R;
  const double ry = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  const double rx = std::atan2(R(2, 1), R(2, 2)), rz = std::atan2(R(1, 0), R(0, 0));
  const double v[7] = {T.p(0) * 1e3, T.p(1) * 1e3, T.p(2) * 1e3, rx / kDeg, ry / kDeg, rz / kDeg, 0.0};
  std::memcpy(out, v, sizeof v);
}

void Arm::pose_t(double* out) const noexcept {
  const Transform T = plant_.dynamics().forward_kinematics(st_.q);
  const double v[10] = {T.p(0) * 1e3, T.p(1) * 1e3, T.p(2) * 1e3, T.R(0, 1), T.R(1, 1),
                        T.R(2, 1),    T.R(0, 2),    T.R(1, 2),    T.R(2, 2), 0.0};
  std::memcpy(out, v, sizeof v);
}

}  // namespace densort::emu
