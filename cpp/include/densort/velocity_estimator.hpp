// densort/velocity_estimator.hpp — joint velocity from quantised encoder positions.
//
// The RC7M reports positions only, so qd is estimated, as on the real robot, by
// a filtered finite difference (backward difference + first-order low-pass):
//   order 1:  v_k = (q_k - q_{k-1}) / h_k                      (lag h/2)
//   order 2:  v_k = (3 q_k - 4 q_{k-1} + q_{k-2}) / (2 h)       (no lag to O(h^2))
//   qd_k = qd_{k-1} + a (v_k - qd_{k-1}),   a = 1 - exp(-h_k / tau),  tau = 1 / (2 pi f_c)
// h_k is the time between samples k-1 and k: one period normally, several
// after lost frames or refused (E_BUF_FULL) cycles, so a late sample is not
// read as a velocity spike. With unequal steps h_k, h_{k-1} order 2 is the
// three-point backward difference of the interpolating parabola,
//   v_k = (2h_k + h_{k-1}) / (h_k (h_k + h_{k-1})) q_k - (h_k + h_{k-1}) / (h_k h_{k-1}) q_{k-1}
//         + h_k / (h_{k-1} (h_k + h_{k-1})) q_{k-2},
// which is the formula above when h_k = h_{k-1} = h (exact on quadratics).
// The low-pass is the exact (zero-order-hold) discretisation of
// tau qd' + qd = v: its pole z = exp(-h / tau) is the image of s = -2 pi f_c
// for any step h_k, so f_c is the filter's true corner frequency [Hz]
// (docs/model.md). (The backward-Euler gain h / (h + tau) used before put the
// pole at 77.6 Hz for a nominal 100 Hz at 1 kHz.) The low-pass adds a group
// delay of about 1/(2 pi f_c) (1.6 ms at 100 Hz). f_c <= 0 disables it. A velocity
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
  /// One sample q_k taken dt = h_k seconds after the previous one; returns qd_k. RT-safe.
  const VectorJ& update(const VectorJ& q, double dt) noexcept;
  const VectorJ& qd() const noexcept { return qd_; }
  double cutoff_hz() const noexcept { return cutoff_hz_; }
  int order() const noexcept { return order_; }

 private:
  double cutoff_hz_;
  int order_;
  VectorJ q_prev_, q_prev2_, qd_;
  double h_prev_ = 0.0;  ///< h_{k-1} [s]
  int samples_ = 0;
};

}  // namespace densort
