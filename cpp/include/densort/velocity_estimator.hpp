// densort/velocity_estimator.hpp — joint velocity from quantised encoder positions.
//
// The RC7M reports positions only, so qd is estimated, as on the real robot, by
// a filtered finite difference (backward difference + first-order low-pass):
//   order 1:  v_k = (q_k - q_{k-1}) / dt                      (lag dt/2)
//   order 2:  v_k = (3 q_k - 4 q_{k-1} + q_{k-2}) / (2 dt)      (no lag to O(dt^2))
//   qd_k = qd_{k-1} + a (v_k - qd_{k-1}),   a = dt / (dt + 1 / (2 pi f_c))
// f_c is the -3 dB cutoff [Hz]; the low-pass adds a group delay of about
// 1/(2 pi f_c) (1.6 ms at 100 Hz). f_c <= 0 disables the low-pass. A velocity
// lag L biases CT + PID by about Kv qdd L in acceleration, so the lag matters
// more than the noise here: the encoders' quantum (4e-7 rad on joint 1) gives
// raw steps of only 4e-4 rad/s at 1 kHz.
#pragma once

#include "densort/types.hpp"

namespace densort {

class VelocityEstimator {
 public:
  VelocityEstimator(int n, double cutoff_hz, int order = 2);
  /// Start from position q at rest. RT-safe.
  void reset(const VectorJ& q) noexcept;
  /// One sample q_k taken dt seconds after the previous one; returns qd_k. RT-safe.
  const VectorJ& update(const VectorJ& q, double dt) noexcept;
  const VectorJ& qd() const noexcept { return qd_; }
  double cutoff_hz() const noexcept { return cutoff_hz_; }
  int order() const noexcept { return order_; }

 private:
  double cutoff_hz_;
  int order_;
  VectorJ q_prev_, q_prev2_, qd_;
  int samples_ = 0;
};

}  // namespace densort
