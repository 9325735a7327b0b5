// densort/trajectory.hpp — quintic point-to-point reference generator
// (dissertation §2.4 and App. B), kept within the joints' position, velocity
// and acceleration limits (docs/engine.md, "Motion limits").
//
// From rest, a move from p0 to qf in T seconds is the quintic of §2.4,
// s = tau/T, h = qf - p0:
//   q = p0 + h (10 s^3 - 15 s^4 + 6 s^5),   max |qd| = (15/8) |h| / T,
//   max |qdd| = (10/sqrt(3)) |h| / T^2.
// App. B's behaviour: a new target starts a move; after the move the generator
// holds the target; a target equal to the current one (re-sent) changes
// nothing. Unlike App. B (which restarts from the previous *target* and so
// jumps), a target arriving mid-move restarts from the current reference
// (p0, v0, a0) and stays C². The restart is the sum of a quintic from rest
// p0 -> qf - D over T and, per joint, a "natural stop" of the motion in
// progress over T_b (the quartic of eq. 2.16's family from (0, v0, a0) to
// (D, 0, 0), D = v0 T_b / 2 + a0 T_b^2 / 12):
//   d(tau) = v0 tau + a0 tau^2 / 2 - (v0 / T_b^2 + 2 a0 / (3 T_b)) tau^3
//            + (v0 / (2 T_b^3) + a0 / (4 T_b^2)) tau^4,      0 <= tau <= T_b,
// monotone in each of its two parts, with max |d'| <= |v0| + (4/27) |a0| T_b,
// max |d''| <= 1.5 |v0| / T_b + |a0|. A general quintic from (p0, v0, a0) over
// a long T overshoots by about v0 T (it drove the reference 1013 deg past a
// limit with T = 60 s); this sum's overshoot is bounded by T_b, whatever T.
//
// Limits: every move is planned with these bounds (triangle inequality, so
// they hold at every instant, not only at samples) against the position
// limits and `factor` times the velocity and acceleration limits. Policy
// kScale (the default) lengthens T to the shortest duration >= the requested
// one that keeps every limit; kRefuse refuses a move that needs it. A move no
// duration can make feasible (a retarget at speed near a position limit) is
// refused, and the move in progress (feasible by construction) goes on.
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
  kBeyondLimits = 5,  ///< the move would exceed the velocity or acceleration limits (refuse policy, or infeasible)
};
const char* to_string(TargetError e) noexcept;

/// What set_target does with a move too fast for the limits.
enum class TimeScaling : int { kScale = 0, kRefuse = 1 };

class QuinticTrajectory {
 public:
  /// n joints with position limits [q_min, q_max] (rad), no velocity or
  /// acceleration limits until set_motion_limits(). Allocates.
  QuinticTrajectory(const VectorJ& q_min, const VectorJ& q_max);

  /// Velocity [rad/s] and acceleration [rad/s^2] limits; moves are planned to
  /// `factor` (0, 1] of them. Not RT (configure time).
  void set_motion_limits(const VectorJ& qd_max, const VectorJ& qdd_max, double factor = 0.9,
                         TimeScaling policy = TimeScaling::kScale);

  /// Hold at q (rad), zero velocity and acceleration. RT-safe.
  void reset(const VectorJ& q) noexcept;

  /// Start a move to qf (rad) lasting T (s) from the current reference state
  /// (time-scaled per the policy: duration() tells the duration planned).
  /// Refused, with the reference unchanged, if qf has the wrong size, is not
  /// finite or is outside the limits, T is not in (0, 3600], or the limits
  /// cannot be kept (kBeyondLimits). A target equal to the current one starts
  /// nothing (App. B). RT-safe.
  TargetError set_target(const VectorJ& qf, double T) noexcept;
  /// The same move, but from the reference state (q0, qd0, qdd0) instead of
  /// the generator's own: how another reference source (an identification
  /// excitation, excitation.hpp) hands over C^2. Refused: nothing changes. RT-safe.
  TargetError set_target_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0, const VectorJ& qf,
                              double T) noexcept;

  /// Stop the motion in progress: a natural stop over about T (s), longer if
  /// the acceleration limit needs it. Returns false (and changes nothing: the
  /// move in progress goes on to its target) if no stop keeps the limits. RT-safe.
  bool stop(double T) noexcept;
  /// stop() from the state (q0, qd0, qdd0) rather than the trajectory's own
  /// (another reference, e.g. an excitation, was playing); false and nothing
  /// changed if no stop keeps the limits.
  bool stop_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0, double T) noexcept;

  /// Return the reference at the current time, then advance the clock by dt (s). RT-safe.
  void step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept;

  bool moving() const noexcept { return moving_; }
  const VectorJ& target() const noexcept { return target_; }
  const VectorJ& q() const noexcept { return q_; }
  const VectorJ& qd() const noexcept { return qd_; }
  const VectorJ& qdd() const noexcept { return qdd_; }
  /// Time into the current move (s).
  double time_in_move() const noexcept { return t_; }
  /// Duration of the current (or last) move as planned [s] (>= the requested one).
  double duration() const noexcept { return t_end_; }
  /// The bounds moves are planned against (factor x the limits) [rad/s], [rad/s^2].
  const VectorJ& velocity_bound() const noexcept { return v_lim_; }
  const VectorJ& acceleration_bound() const noexcept { return a_lim_; }
  TimeScaling policy() const noexcept { return policy_; }

 private:
  /// Does joint i keep its limits with a quintic from rest covering h [rad]
  /// over T [s] plus the natural stop over tb [s] (0: none)? (bounds that hold
  /// at every instant)
  bool blend_fits(int i, double h, double tb, double T) const noexcept;
  /// The shortest such T (bisection; the bounds fall with T); inf if none.
  double min_duration(int i, double h, double tb) const noexcept;
  /// Does the general quintic (2.16) from the reference to (qf, 0, 0) over T
  /// keep every limit? (its extrema exactly)
  bool general_fits(const VectorJ& qf, double T) const noexcept;
  /// Start the general quintic (2.16) from the reference to (qf, 0, 0) over T.
  void start_general(const VectorJ& qf, double T) noexcept;
  /// Per joint, the natural-stop time tb that allows the shortest duration of a
  /// quintic from rest plus that stop; the longest such duration in T_need.
  /// False if some joint has none that keeps the limits.
  bool plan_blends(const VectorJ& qf, double T, VectorJ& tb, double& T_need) const noexcept;
  /// Start the quintic from rest over T plus each joint's natural stop over tb.
  void start_blended(const VectorJ& qf, double T, const VectorJ& tb) noexcept;
  void evaluate() noexcept;
  VectorJ q_min_, q_max_, v_lim_, a_lim_;
  TimeScaling policy_ = TimeScaling::kScale;
  VectorJ q_, qd_, qdd_, target_;
  VectorJ p0_, v0_, a0_, tb_, d_end_;                             // restart state and per-joint natural-stop blend
  Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kMaxJoints, 6> c_;  // main quintic coefficients c0..c5
  double t_ = 0.0, T_ = 0.0, t_end_ = 0.0;
  bool moving_ = false;
};

}  // namespace densort
