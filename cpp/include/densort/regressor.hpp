// densort/regressor.hpp — the inverse dynamics linear in the parameters:
//
//   tau = Y(q, qd, qdd) pi                                   (Khalil & Dombre 2002, §9.3)
//
// pi stacks, joint by joint, the 13 *standard parameters* of joint i and link i:
//
//   pi_i = [ m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz,  Ia, fv, fc ]
//
//   m             link mass [kg]
//   h = m c       first moment of mass in frame i [kg m]
//   I_o           inertia tensor about frame i's ORIGIN, frame-i axes [kg m^2]
//                 (I_o = I_c + m [c]x [c]x^T, the parallel-axis theorem, Craig eq. 6.25)
//   Ia = Jm G^2   reflected rotor inertia [kg m^2] (column qdd_i)
//   fv            viscous friction [N m s/rad]       (column qd_i)
//   fc            Coulomb friction [N m]            (column s(qd_i), joint_drive.hpp)
//
// The ten inertial parameters are in Pinocchio's order (Inertia::toDynamicParameters),
// so the two regressors can be compared column by column.
//
// Y comes from densort's own Newton–Euler recursion (dissertation eqs. 2.4–2.12,
// dynamics.hpp), with the link's inertial parameters factored out of (2.8)–(2.9)
// written about frame i's origin:
//
//   f_i = m vd_i + wd_i x h + w_i x (w_i x h)                     (2.7)–(2.8)
//   n_i = I_o wd_i + w_i x (I_o w_i) + h x vd_i                   (2.9) + c x F
//
// Each is linear in pi_i; the ten columns of link i's wrench are carried inward by
// the same transforms as (2.10)–(2.11), and tau_j is their z moment (2.12).
//
// Model apart from workspace: construction allocates; compute() is RT-safe
// (noexcept, allocation-free). The base (identifiable) parameters are found
// from stacked regressors by QR in python/densort/ident.py (Gautier 1990).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "densort/robot_model.hpp"
#include "densort/types.hpp"

namespace densort {

/// Parameters per joint: 10 inertial + rotor inertia + viscous + Coulomb.
inline constexpr int kLinkParameters = 10;
inline constexpr int kJointParameters = 13;
inline constexpr int kMaxParameters = kJointParameters * kMaxJoints;

/// n x 13n regressor; fixed capacity, so it lives on the stack.
using RegressorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxJoints, kMaxParameters>;
/// 13n standard-parameter vector.
using ParameterVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxParameters, 1>;

class Regressor {
 public:
  /// The kinematics (joint origins, gravity) and the Coulomb law's smoothing
  /// come from `model`; its inertial values are not used. `coulomb_smoothing`
  /// < 0 takes each joint's value from the model's drives (0 = sign()).
  explicit Regressor(const RobotModel& model, double coulomb_smoothing = -1.0);

  int dof() const noexcept { return n_; }
  int parameters() const noexcept { return kJointParameters * n_; }
  /// The Coulomb column's tanh velocity scale of joint i [rad/s] (0 = sign()).
  double coulomb_smoothing(int i) const noexcept { return smoothing_[i]; }

  /// Y(q, qd, qdd), n x 13n, so that Y pi = inverse_dynamics(q, qd, qdd). RT-safe.
  void compute(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, RegressorMatrix& Y) noexcept;

  /// Parameter names, "m_1", "hx_1", ..., "fc_6" (1-based joints).
  std::vector<std::string> names() const;

 private:
  int n_;
  std::array<Transform, kMaxJoints> origin_;
  Vector3 gravity_;
  std::array<double, kMaxJoints> smoothing_{};
  std::array<Matrix3, kMaxJoints> R_;  // ^{i-1}R_i
  std::array<Vector3, kMaxJoints> w_, wd_, vd_;
};

/// The standard parameters of a model (payload merged into the last link, as
/// Dynamics::set_payload does; drives give Jm G^2, b and tau_c).
ParameterVector standard_parameters(const RobotModel& model, const RigidBody& payload = RigidBody{});

/// A copy of `model` with the inertial and drive parameters of `pi` (rotor
/// inertia Jm = Ia / G^2). Throws std::invalid_argument naming the link or
/// joint if a parameter is not physical (mass <= 0 with a nonzero first moment,
/// inertia not a rigid body's, negative friction or rotor inertia).
/// `coulomb_smoothing` >= 0 sets every drive's Coulomb tanh scale (the law the
/// parameters were identified with); < 0 keeps the model's.
RobotModel model_with_parameters(const RobotModel& model, const ParameterVector& pi, double coulomb_smoothing = -1.0);

}  // namespace densort
