// densort/closed_form_ik.hpp — the closed-form inverse kinematics of a
// six-axis arm with a spherical wrist (Pieper 1968; Siciliano, Sciavicco,
// Villani & Oriolo: Siciliano 2009 §2.12), every constant derived from the model (spherical_arm.hpp).
//
// Decoupling. The wrist centre c depends on q1..q3 only: from the target tool
// pose T, ^0T_6 = T (^6T_tool)^-1 and c = ^0T_6 c_6.
//   q1 (shoulder): in frame F1, c = RotZ(q1) (x', d_off, z) with
//       x' = +-sqrt(c_x^2 + c_y^2 - d_off^2)   (+ front, - back),
//       q1 = atan2(c_y, c_x) - atan2(d_off, x').
//   q2, q3 (elbow): in the plane of axes 2-3 (points as zeta = z + i x, a
//       rotation about axis 2 by q is a product with e^{iq}), with u = B - A,
//       v = C - B at q = 0 and P = (x', z):
//       |P - A|^2 = L2^2 + L3^2 + 2 L2 L3 cos(arg u - arg v - s3 q3)
//       gives s3 q3 = arg u - arg v -+ acos(D) (elbow up / down), and
//       q2 = arg(P - A) - arg(u + e^{i s3 q3} v).
//   q4, q5, q6 (wrist): M = R_J4^T R_03^T R_06 = RotZ(q4) R_J5 RotZ(q5) R_J6 RotZ(q6)
//       gives cos q5 = sigma M_zz, sin q5 = +-|(M_xz, M_yz)| (no-flip / flip),
//       q4 = atan2(sigma s5 M_yz, sigma s5 M_xz) - psi_h, and q6 from the rest.
// At a wrist singularity (sin q5 = 0) only q4 + q6 is defined: q4 is the
// seed's. On axis 1 (shoulder singular, c_x = c_y = 0) q1 is the seed's.
//
// Each base solution (up to 8) is checked by forward kinematics (residual
// <= 1e-10 m and rad), then every joint angle's equivalents q + 2 pi k within
// the joint limits are taken: solve() picks, per joint, the one nearest the
// seed and, over the branches, the solution nearest the seed (Euclidean, rad);
// solve_all() lists every combination. Every method is RT-safe (noexcept,
// allocation-free); construction allocates and throws ConfigError if the model
// has not the geometry.
#pragma once

#include "densort/ik.hpp"
#include "densort/kinematics.hpp"
#include "densort/pose.hpp"
#include "densort/spherical_arm.hpp"

namespace densort {

class ClosedFormIk {
 public:
  /// Copies the kinematics (model and tool); throws ConfigError if the model
  /// has not the geometry (spherical_arm.hpp says which condition fails).
  explicit ClosedFormIk(const Kinematics& kin);

  const Kinematics& kinematics() const noexcept { return kin_; }
  const SphericalArm& geometry() const noexcept { return arm_; }

  /// The solution nearest the seed [rad]. RT-safe.
  IkResult solve(const Transform& target, const VectorJ& seed, const IkOptions& opt = {}) const noexcept;
  /// The same for a pose given as position and quaternion (refused if not unit within 1e-6). RT-safe.
  IkResult solve(const Pose& target, const VectorJ& seed, const IkOptions& opt = {}) const noexcept;
  /// Every solution within the joint limits (and options), 2 pi equivalents
  /// included; `seed` fixes the free joint at a singularity. RT-safe.
  void solve_all(const Transform& target, const VectorJ& seed, IkSolutions& out,
                 const IkOptions& opt = {}) const noexcept;

  /// The branch bits (ik.hpp) of a configuration q. RT-safe.
  int branch_of(const VectorJ& q) const noexcept;
  /// The distances to the singularities at q (spherical_arm.hpp). RT-safe.
  SingularityDistances distances(const VectorJ& q) const noexcept;

  /// One solution before the joint limits: angles wrapped to (-pi, pi].
  struct Base {
    VectorJ q;
    int branch = 0;
  };
  static constexpr int kMaxBase = 8;
  /// The base solutions of a checked target (residual verified); returns their
  /// number, 0 with `*why` (kUnreachable or kSingular) and `*detail` if none. RT-safe.
  int base_solutions(const Transform& target, const VectorJ& seed, Base (&out)[kMaxBase], IkStatus* why,
                     double* detail) const noexcept;

 private:
  int wrist_solutions(const VectorJ& q123, int branch, const Matrix3& R06, double seed_q4, Base* out) const noexcept;
  bool residual_ok(const VectorJ& q, const Transform& target) const noexcept;

  Kinematics kin_;
  SphericalArm arm_;
  Transform tool_inv_;  // (^6T_tool)^-1
  VectorJ lo_, hi_;
};

}  // namespace densort
