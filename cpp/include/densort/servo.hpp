// densort/servo.hpp — streaming targets: joint angles or tool poses arriving at
// 10-125 Hz, with jitter and dropouts, followed at the control rate by a
// jerk-, acceleration- and velocity-limited reference that never steps
// (docs/kinematics.md, "Streaming targets").
//
// Reference. From the last two targets, the stream's velocity u (their
// difference over their arrival interval h, clamped to [4 dt, timeout]); the
// reference dead-reckons from the last target x_k, arrived at t_k, tau = t - t_k:
//   r = x_k + u g(tau) + c (1 - tau / h)^+,
//   g = tau for tau <= h (one interval), then h + T_e (1 - exp(-(tau - h) / T_e)),
// so through a dropout the reference goes on at the stream's speed, decaying
// with the time constant T_e (`extrapolation`); c = r(t_k^-) - x_k is the
// mismatch at the arrival, faded out over one interval (the reference is
// continuous: a new or jumping target never steps it). No target for `timeout`
// s: the servo is holding, the reference stops where it is (at most u (h + T_e)
// past the last target), and the output comes to rest on it; the next target
// starts afresh (u = 0).
//
// Tracking, per joint (state x, v, a; bounds V, A, J = factor x qd_max, factor
// x qdd_max, jerk_max), every dt:
//   v* = clip(r' + sign(e) min(k_p |e|, v_b(|e|)), +-V),   e = r - x,
//   a* = clip(sign(dv) min(k_v |dv|, sqrt(2 (0.8 J) |dv|)), +-A),  dv = v* - (v + a|a| / (2J)),
//   j  = clip((a* - a) / dt, +-J),
// v_b(d) = the speed a stop at 0.8 A and J covers in d; k_p = k_v / 4 (the
// linearised loop critically damped); v + a|a| / (2J) is the velocity reached
// once a is brought to zero at full jerk, so the velocity loop stops accelerating
// in time. Then two guards on the state the step
// would reach (exact integration of the constant jerk):
//   velocity: |v + a|a| / (2J)| <= V, the speed reached once a is brought to
//             zero at full jerk; if not, j = -sign(a) min(J, |a| / dt);
//   position: the time-optimal stop under (A, J) ends within the joint limits;
//             if not, j = that stop's jerk.
// Guarantees, on every cycle, by construction: |j| <= J, |a| <= A, |v| <= V
// (to J dt^2 / 8, 1e-4 rad/s at J = 1000 rad/s^3 and 1 kHz), q and qd the
// integrals of a bounded jerk (C^2: no step in q, qd or qdd, whatever the
// targets do); positions within the joint limits to the stop's discretisation
// (J dt^3, 1e-6 rad), measured by the tests. Joints are not synchronised: a
// large jump is not a straight line in joint space. Not guaranteed: tracking
// the target within a given error (the lag is measured, docs/kinematics.md).
//
// A PoseServo takes tool poses: the closed-form IK at arrival, nearest the last
// joint target, on the branch of the state at reset (never switching branch
// mid-stream), refused with its IkStatus if unreachable, out of limits or
// closer to a singularity than allowed (the previous target then stands).
// Every method after construction is RT-safe (noexcept, allocation-free).
#pragma once

#include "densort/closed_form_ik.hpp"
#include "densort/pose.hpp"
#include "densort/robot_model.hpp"

namespace densort {

struct ServoOptions {
  double dt = 1e-3;            ///< output period [s]
  double limit_factor = 0.9;   ///< fraction of qd_max and qdd_max used
  double jerk_time = 0.05;     ///< jerk bound J = qdd_max / jerk_time unless jerk_max is given [s]
  VectorJ jerk_max;            ///< [rad/s^3], one per joint; empty: from jerk_time
  double timeout = 0.3;        ///< no target for this long: holding [s]
  double extrapolation = 0.1;  ///< T_e: the dead reckoning's decay after one interval [s] (0: none)
  double gain = 40.0;          ///< k_v [1/s] (k_p = k_v / 4)
  /// PoseServo: poses closer to a singularity than this are refused (wrist rad, elbow m, shoulder m)
  SingularityDistances min_distance{0.05, 0.01, 0.01};
};

/// Why a target was refused.
enum class ServoError : int { kNone = 0, kWrongSize = 1, kNotFinite = 2, kOutOfLimits = 3 };
const char* to_string(ServoError e) noexcept;

class JointServo {
 public:
  /// Limits from the model; throws ConfigError on bad options. Allocates.
  JointServo(const RobotModel& model, const ServoOptions& opt = {});

  /// At rest at q, no target (holding). RT-safe.
  void reset(const VectorJ& q) noexcept;
  /// A target arriving now (between two step()s) [rad]; refused if the wrong
  /// size, not finite or outside the joint limits (nothing changes). RT-safe.
  ServoError push(const VectorJ& q_target) noexcept;
  /// The reference of this cycle, then advance by dt. RT-safe.
  void step(VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept;

  bool holding() const noexcept { return holding_; }
  /// Time since the last accepted target [s].
  double since_target() const noexcept { return since_; }
  const VectorJ& target() const noexcept { return target_; }
  /// The reference the output tracks (the segment's point now) [rad].
  const VectorJ& reference() const noexcept { return r_; }
  const VectorJ& q() const noexcept { return x_; }
  const VectorJ& qd() const noexcept { return v_; }
  const VectorJ& qdd() const noexcept { return a_; }
  const VectorJ& velocity_bound() const noexcept { return V_; }
  const VectorJ& acceleration_bound() const noexcept { return A_; }
  const VectorJ& jerk_bound() const noexcept { return J_; }
  const ServoOptions& options() const noexcept { return opt_; }

 private:
  double track(int i, double r, double rd) const noexcept;  // the jerk of joint i this cycle
  void reference(double tau) noexcept;                      // r_, rd_ at tau after the last target
  double stop_position(int i, double x, double v, double a) const noexcept;
  double stop_jerk(int i, double v, double a) const noexcept;

  ServoOptions opt_;
  VectorJ lo_, hi_, V_, A_, J_;
  VectorJ x_, v_, a_;                 // the output state
  VectorJ target_, u_, c0_, r_, rd_;  // the last target, the stream's velocity, the mismatch, r, r'
  double h_ = 0;                      // the last interval [s]
  double since_ = 0;                  // since the last target [s]
  bool holding_ = true;
};

class PoseServo {
 public:
  PoseServo(const ClosedFormIk& ik, const ServoOptions& opt = {});
  /// At rest at q; the stream's branch is q's. RT-safe.
  void reset(const VectorJ& q) noexcept;
  /// A tool pose arriving now. RT-safe.
  IkStatus push(const Pose& target) noexcept;
  IkStatus push(const Transform& target) noexcept;
  void step(VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept { joint_.step(q, qd, qdd); }
  const JointServo& joint() const noexcept { return joint_; }
  int branch() const noexcept { return branch_; }

 private:
  ClosedFormIk ik_;
  JointServo joint_;
  IkOptions ik_opt_;
  int branch_ = 0;
};

}  // namespace densort
