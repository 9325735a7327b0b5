#include "densort/velocity_estimator.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

VelocityEstimator::VelocityEstimator(int n, double cutoff_hz, int order)
    : cutoff_hz_(cutoff_hz),
      order_(order),
      q_prev_(VectorJ::Zero(n)),
      q_prev2_(VectorJ::Zero(n)),
      qd_(VectorJ::Zero(n)) {
  if (!std::isfinite(cutoff_hz)) throw ConfigError("velocity estimator: cutoff_hz must be finite");
  if (order != 1 && order != 2) throw ConfigError("velocity estimator: order must be 1 or 2");
}

void VelocityEstimator::reset(const VectorJ& q) noexcept {
  q_prev_ = q;
  q_prev2_ = q;
  qd_.setZero();
  h_prev_ = 0.0;
  samples_ = 1;
}

const VectorJ& VelocityEstimator::update(const VectorJ& q, double dt) noexcept {
  if (samples_ == 0 || !(dt > 0.0)) {
    reset(q);
    return qd_;
  }
  // exact discretisation of the first-order low-pass over this step (header)
  const double a = cutoff_hz_ > 0.0 ? -std::expm1(-2.0 * M_PI * cutoff_hz_ * dt) : 1.0;
  const bool second = order_ == 2 && samples_ >= 2;
  // three-point backward weights for steps h_k = dt, h_{k-1} = h_prev_ (header)
  const double h1 = dt, h0 = h_prev_;
  const double w0 = second ? (2.0 * h1 + h0) / (h1 * (h1 + h0)) : 1.0 / h1;
  const double w1 = second ? (h1 + h0) / (h1 * h0) : 1.0 / h1;
  const double w2 = second ? h1 / (h0 * (h1 + h0)) : 0.0;
  for (int i = 0; i < q.size(); ++i) {
    const double v = w0 * q(i) - w1 * q_prev_(i) + w2 * q_prev2_(i);
    qd_(i) += a * (v - qd_(i));
  }
  q_prev2_ = q_prev_;
  q_prev_ = q;
  h_prev_ = dt;
  if (samples_ < 2) ++samples_;
  return qd_;
}

}  // namespace densort
