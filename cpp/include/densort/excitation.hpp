// densort/excitation.hpp — a periodic, band-limited excitation reference for
// identification (Swevers, Ganseman, Tükel, De Schutter & Van Brussel 1997):
// a finite Fourier series per joint, fundamental w_f = 2 pi f_f,
//
//   q_i(t)   = q0_i + sum_{l=1..L} [ a_il / (w_f l) sin(w_f l t) - b_il / (w_f l) cos(w_f l t) ]
//   qd_i(t)  =        sum_l [ a_il cos(w_f l t) + b_il sin(w_f l t) ]
//   qdd_i(t) =        sum_l w_f l [ -a_il sin(w_f l t) + b_il cos(w_f l t) ]
//
// The coefficients are designed (python/densort/ident.py) so that each period
// starts and ends at rest at the start pose: sum_l a_il = 0 (qd = 0),
// sum_l l b_il = 0 (qdd = 0) at t = k T, T = 1 / f_f; the reference is then C^2
// where it joins the hold before and after. It plays `periods` periods and then
// holds the start pose.
//
// Same contract as QuinticTrajectory::step: return the reference at the current
// time, then advance the clock by dt. RT-safe after construction / load.
//
// File (JSON or YAML, written by `densort ident excite`):
//   {format: densort-excitation, version: 1, frequency_hz, periods,
//    q0: [n] rad, a: [n][L] rad/s, b: [n][L] rad/s, (optional) robot, limits ...}
#pragma once

#include <string>

#include "densort/types.hpp"

namespace densort {

class ExcitationTrajectory {
 public:
  static constexpr int kMaxHarmonics = 32;
  using Coefficients = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxJoints, kMaxHarmonics>;

  /// n x L coefficients a, b [rad/s], offsets q0 [rad], fundamental [Hz],
  /// number of periods. Throws std::invalid_argument on a bad value, or if a
  /// period does not start at rest (|qd(0)| or |qdd(0)| above 1e-9).
  ExcitationTrajectory(const VectorJ& q0, const Coefficients& a, const Coefficients& b, double frequency_hz,
                       int periods);
  /// Read an excitation file; `dof` joints expected. Errors name the file and field.
  static ExcitationTrajectory load(const std::string& path, int dof);

  int dof() const noexcept { return static_cast<int>(q0_.size()); }
  double period() const noexcept { return 1.0 / f_; }
  double duration() const noexcept { return periods_ / f_; }
  int periods() const noexcept { return periods_; }
  /// The pose every period starts and ends at, at rest [rad].
  const VectorJ& start() const noexcept { return start_; }

  /// "" if the reference, sampled every dt over one period, stays within
  /// [q_min, q_max] and |qd| <= qd_max; else which joint leaves them, where and by how much.
  std::string check_limits(const VectorJ& q_min, const VectorJ& q_max, const VectorJ& qd_max, double dt) const;

  /// The reference at time t [s] into the excitation (0 <= t; clamped to the end). RT-safe.
  void evaluate(double t, VectorJ& q, VectorJ& qd, VectorJ& qdd) const noexcept;

  /// Rewind to t = 0 and start playing. RT-safe.
  void start_playing() noexcept {
    t_ = 0.0;
    moving_ = true;
  }
  /// Stop where it is (the caller continues from the last reference). RT-safe.
  void abort() noexcept { moving_ = false; }
  /// Return the reference at the current time, then advance by dt [s]; after
  /// the last period it holds start(). RT-safe.
  void step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept;
  bool moving() const noexcept { return moving_; }
  double time() const noexcept { return t_; }

 private:
  VectorJ q0_, start_;
  Coefficients a_, b_;
  double f_;
  int periods_;
  double t_ = 0.0;
  bool moving_ = false;
};

}  // namespace densort
