#include "densort/velocity_estimator.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

VelocityEstimator::VelocityEstimator(int n, double cutoff_hz, int order)
    : cutoff_hz_(cutoff_hz), order_(order), q_prev_(VectorJ::Zero(n)), q_prev2_(VectorJ::Zero(n)), qd_(VectorJ::Zero(n)) {
  if (!std::isfinite(cutoff_hz)) throw std::invalid_argument("velocity estimator: cutoff_hz must be finite");
  if (order != 1 && order != 2) throw std::invalid_argument("velocity estimator: order must be 1 or 2");
}

void VelocityEstimator::reset(const VectorJ& q) noexcept {
  q_prev_ = q;
  q_prev2_ = q;
  qd_.setZero();
  samples_ = 1;
}

const VectorJ& VelocityEstimator::update(const VectorJ& q, double dt) noexcept {
  if (samples_ == 0 || !(dt > 0.0)) {
    reset(q);
    return qd_;
  }
  const double a = cutoff_hz_ > 0.0 ? dt / (dt + 1.0 / (2.0 * M_PI * cutoff_hz_)) : 1.0;
  const bool second = order_ == 2 && samples_ >= 2;
  for (int i = 0; i < q.size(); ++i) {
    const double v = second ? (3.0 * q(i) - 4.0 * q_prev_(i) + q_prev2_(i)) / (2.0 * dt) : (q(i) - q_prev_(i)) / dt;
    qd_(i) += a * (v - qd_(i));
  }
  q_prev2_ = q_prev_;
  q_prev_ = q;
  if (samples_ < 2) ++samples_;
  return qd_;
}

}  // namespace densort
