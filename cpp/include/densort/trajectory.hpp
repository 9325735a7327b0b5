// densort/trajectory.hpp — quintic point-to-point reference generator (SPEC §3,
// dissertation §2.4 and App. B).
//
// A move from (p0, v0, a0) to (qf, 0, 0) in T seconds is the general quintic
// (eq. 2.16), tau = time since the move started:
//   q(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 + c4 tau^4 + c5 tau^5,
//   c0 = p0, c1 = v0, c2 = a0/2, h = qf - p0,
//   c3 = (20 h - 12 v0 T - 3 a0 T^2) / (2 T^3)
//   c4 = (-30 h + 16 v0 T + 3 a0 T^2) / (2 T^4)
//   c5 = (12 h - 6 v0 T - a0 T^2) / (2 T^5)
// From rest (v0 = a0 = 0) this is q0 + h (10 s^3 - 15 s^4 + 6 s^5), s = tau/T.
// App. B's behaviour: a new target starts a move of the set duration; after the
// move the generator holds the target. Unlike App. B (which restarts from the
// previous *target* and so jumps), a target arriving mid-move restarts from the
// current reference position, velocity and acceleration: the reference stays C².
#pragma once

#include "densort/types.hpp"

namespace densort {

/// Why a target was refused.
enum class TargetError : int {
  kNone = 0,
  kWrongSize = 1,
  kNotFinite = 2,
  kOutOfLimits = 3,
  kBadDuration = 4,
};
const char* to_string(TargetError e) noexcept;

class QuinticTrajectory {
 public:
  /// n joints with position limits [q_min, q_max] (rad). Allocates.
  QuinticTrajectory(const VectorJ& q_min, const VectorJ& q_max);

  /// Hold at q (rad), zero velocity and acceleration. RT-safe.
  void reset(const VectorJ& q) noexcept;

  /// Start a move to qf (rad) lasting T (s) from the current reference state.
  /// Refused (reference unchanged) if qf has the wrong size, is not finite or
  /// is outside the limits, or T is not in (0, 3600]. A target equal to the
  /// current one while holding starts nothing. RT-safe.
  TargetError set_target(const VectorJ& qf, double T) noexcept;
  /// The same move, but from the reference state (q0, qd0, qdd0) instead of
  /// the generator's own: how another reference source (an identification
  /// excitation, excitation.hpp) hands over C^2. Refused: nothing changes. RT-safe.
  TargetError set_target_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0, const VectorJ& qf,
                              double T) noexcept;

  /// Return the reference at the current time, then advance the clock by dt (s). RT-safe.
  void step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept;

  bool moving() const noexcept { return moving_; }
  const VectorJ& target() const noexcept { return target_; }
  const VectorJ& q() const noexcept { return q_; }
  const VectorJ& qd() const noexcept { return qd_; }
  const VectorJ& qdd() const noexcept { return qdd_; }
  /// Time into the current move (s).
  double time_in_move() const noexcept { return t_; }

 private:
  void evaluate() noexcept;
  VectorJ q_min_, q_max_;
  VectorJ q_, qd_, qdd_, target_;
  Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kMaxJoints, 6> c_;  // per-joint coefficients c0..c5
  double t_ = 0.0, T_ = 0.0;
  bool moving_ = false;
};

}  // namespace densort
