// densort/cartesian_path.hpp — a move of the tool to a target pose, planned and
// checked before any motion, then evaluated per cycle into joint references
// q, qd, qdd (docs/kinematics.md, "Cartesian moves").
//
// Kinds. `joint`: the closed-form IK at the target (the solution nearest the
// start), then the joint quintic of trajectory.hpp (dissertation §2.4), time-
// scaled by it. `line`: the tool origin on the straight line from its start
// position p0 to p1 and its orientation on the SLERP from R0 to R1 (the shortest
// rotation, angle theta <= pi about the fixed axis k), both on the quintic time
// law s(t) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T:
//   p(s) = p0 + s (p1 - p0),   R(s) = R0 exp(s theta [k]x)    (k in the start frame),
// so the tool's twist is s' [p1 - p0; theta R0 k] = s' x' with x' constant (x'' = 0).
//
// Joint references along a line. q(s) is the closed form with branch
// continuity: the branch of the start state, each joint's 2 pi equivalent nearest
// the previous cycle's. Then, with J the tool Jacobian (kinematics.hpp) at q,
//   qd  = J^-1 xd,                 xd  = s_dot x',
//   qdd = J^-1 (xdd - J̇q̇),         xdd = s_ddot x',
// i.e. the exact derivatives of q(s(t)) (analytic, not finite differences: the
// tests check them against central differences of q). Planning uses the same
// relations in the path parameter: q' = J^-1 x', q'' = -J^-1 J̇(q, q') q'.
//
// Time scaling (like trajectory.hpp, docs/engine.md "Motion limits"): qd = q' s_dot
// and qdd = q' s_ddot + q'' s_dot^2 with s_dot = sigma'(tau) / T, s_ddot = sigma''(tau) / T^2,
// so for each joint i and sample tau_k,
//   T >= |q'_i| sigma'(tau_k) / v_i,    T^2 >= |q'_i sigma''(tau_k) + q''_i sigma'(tau_k)^2| / a_i,
// v, a = factor x (qd_max, qdd_max). T is the requested duration or the least
// that keeps every bound at every sample, then 1 % longer for what lies
// between samples (512 by default).
//
// Checks before any motion, each with its reason (PathError): the start within
// the limits and away from singularities; at every sample the closed form
// reaches the pose (kUnreachable), within the joint limits with the curvature
// between samples included (kJointLimits), no closer to a singularity than
// `min_distance` (kSingular), without a branch jump (kSingular); the target's
// quaternion unit (kNotUnitQuaternion).
//
// A move starts from rest (the start state's qd = qdd = 0). plan() is noexcept
// and allocation-free but costs about one closed-form IK per sample (~0.5 ms
// at 512): plan off the 1 kHz loop. step() is RT-safe.
#pragma once

#include "densort/closed_form_ik.hpp"
#include "densort/pose.hpp"
#include "densort/trajectory.hpp"

namespace densort {

enum class PathKind : int { kJoint = 0, kLine = 1 };

/// Why a path was refused. Stable numbers.
enum class PathError : int {
  kNone = 0,
  kWrongSize = 1,          ///< the start has not 6 joints
  kNotFinite = 2,          ///< NaN or inf in the start, the target or the duration
  kNotUnitQuaternion = 3,  ///< the target's quaternion is not unit within 1e-6
  kBadDuration = 4,        ///< duration not in (0, 3600] s
  kStartOutOfLimits = 5,   ///< the start state is outside the joint limits
  kUnreachable = 6,        ///< the path leaves the workspace
  kJointLimits = 7,        ///< the path crosses a joint limit
  kSingular = 8,           ///< the path passes closer to a singularity than allowed
  kBeyondLimits = 9,       ///< no duration <= 3600 s keeps the velocity and acceleration limits
};
const char* to_string(PathError e) noexcept;

struct PathOptions {
  double limit_factor = 0.9;  ///< plan to this fraction of qd_max and qdd_max (motion_limit_factor)
  /// refuse a line passing closer than this: wrist [rad], elbow [m], shoulder [m]
  SingularityDistances min_distance{0.05, 0.01, 0.01};
  int samples = 512;  ///< samples of the planning pass (>= 16)
};

/// The outcome of plan(): the reason, where along the path (s in [0, 1]), which joint or singularity.
struct PathCheck {
  PathError error = PathError::kNone;
  double s = 0.0;                                ///< path parameter where the check failed
  int joint = -1;                                ///< kJointLimits: the joint (0-based)
  Singularity singularity = Singularity::kNone;  ///< kSingular: which
  double detail = 0.0;                           ///< kSingular: the distance; kUnreachable: out of reach [m]
  double duration = 0.0;                         ///< the planned duration [s] (>= the requested)
  bool ok() const noexcept { return error == PathError::kNone; }
};

class CartesianPath {
 public:
  /// Limits from the model (qd_max, qdd_max, positions); throws ConfigError on bad options. Allocates.
  explicit CartesianPath(const ClosedFormIk& ik, const PathOptions& opt = {});

  /// Plan a move from rest at q_start to the target tool pose in `duration` (s,
  /// lengthened if the limits need it). On a refusal nothing changes (a move in
  /// progress goes on). Noexcept, allocation-free; not for the 1 kHz loop (see above).
  PathCheck plan(const VectorJ& q_start, const Pose& target, double duration, PathKind kind) noexcept;
  /// Hold at q (rad), at rest. RT-safe.
  void reset(const VectorJ& q) noexcept;

  /// The reference at the current time, then advance the clock by dt (s). RT-safe.
  void step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept;
  /// The tool's reference pose of the last step() (line: on the line; joint: FK of q). RT-safe.
  Transform reference_pose() const noexcept;

  bool moving() const noexcept { return moving_; }
  double duration() const noexcept { return T_; }
  double time_in_move() const noexcept { return t_; }
  PathKind kind() const noexcept { return kind_; }
  int branch() const noexcept { return branch_; }
  /// Whether a per-cycle IK failed (cannot happen on a planned path; the reference then holds).
  bool faulted() const noexcept { return faulted_; }
  const ClosedFormIk& ik() const noexcept { return ik_; }
  const VectorJ& velocity_bound() const noexcept { return v_lim_; }
  const VectorJ& acceleration_bound() const noexcept { return a_lim_; }

 private:
  struct Line {
    Vector3 p0, dp;  // start, p1 - p0 [m]
    Matrix3 R0;      // start orientation
    Vector3 k_body;  // theta k, in the start frame [rad]
    Vector6 x1;      // x' = [dp; theta R0 k] (constant)
  };
  Transform line_pose(const Line& L, double s) const noexcept;
  /// q at s on the line with branch continuity from q_prev; false if the IK fails.
  bool line_q(const Line& L, double s, const VectorJ& q_prev, VectorJ& q, IkResult* why) const noexcept;
  PathCheck plan_line(const VectorJ& q0, const Transform& target, double duration) noexcept;
  PathCheck plan_joint(const VectorJ& q0, const Transform& target, double duration) noexcept;
  bool check_sample(const VectorJ& q, double s, PathCheck& c) const noexcept;
  void derivatives(const VectorJ& q, const Vector6& xd, const Vector6& xdd, VectorJ& qd, VectorJ& qdd) const noexcept;

  ClosedFormIk ik_;
  PathOptions opt_;
  VectorJ lo_, hi_, v_lim_, a_lim_;
  QuinticTrajectory joint_;
  Line line_;
  PathKind kind_ = PathKind::kJoint;
  int branch_ = 0;
  double t_ = 0.0, T_ = 0.0, s_ref_ = 0.0;
  bool moving_ = false, faulted_ = false;
  VectorJ q_, qd_, qdd_;
};

}  // namespace densort
