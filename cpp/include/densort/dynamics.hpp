// densort/dynamics.hpp — rigid-body dynamics of a RobotModel (dissertation §2.1-2.2).
//
//   Inverse (2.1):  tau = M(q) qdd + V(q,qd) qd + F(qd) + G(q) = M(q) qdd + N(q,qd)
//   Forward (2.2):  qdd = M(q)^-1 (tau - N(q,qd))
//
// M includes the reflected rotor inertia Jm G^2 on its diagonal (a diagonal
// approximation: the rotors' gyroscopic coupling is neglected, as in Corke's
// toolbox). F(qd) = b qd + tau_c s(qd) is the drive friction (joint_drive.hpp).
//
// Algorithms: inverse dynamics by the recursive Newton–Euler method in Craig's
// form (dissertation eqs. 2.4–2.12; Craig 2005 §6.5), gravity entering as a base
// acceleration vd_0 = -g; the mass matrix by the composite-rigid-body algorithm
// (Featherstone 2008, §6.2); forward dynamics by M's Cholesky factor.
//
// Model apart from workspace: Dynamics owns a copy of the (immutable) model and
// every buffer it needs. Construction allocates; every method marked
// "RT-safe" is noexcept, allocates nothing and may run in the 1 kHz loop.
// Inputs must have size dof(); the methods do not re-check sizes.
#pragma once

#include <Eigen/Cholesky>
#include <array>

#include "densort/rigid_body.hpp"
#include "densort/robot_model.hpp"
#include "densort/types.hpp"

namespace densort {

class Dynamics {
 public:
  explicit Dynamics(RobotModel model);

  const RobotModel& model() const noexcept { return model_; }
  int dof() const noexcept { return model_.n; }

  /// tau = M qdd + N (2.1) [N m]. RT-safe.
  void inverse_dynamics(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& tau) noexcept;
  /// M(q) [kg m^2], symmetric positive definite, rotor inertia included. RT-safe.
  void mass_matrix(const VectorJ& q, MatrixJ& M) noexcept;
  /// V(q,qd) qd: Coriolis and centrifugal torques [N m]. RT-safe.
  void coriolis(const VectorJ& q, const VectorJ& qd, VectorJ& c) noexcept;
  /// G(q): gravity torques [N m]. RT-safe.
  void gravity(const VectorJ& q, VectorJ& g) noexcept;
  /// F(qd): drive friction torques [N m]. RT-safe.
  void friction(const VectorJ& qd, VectorJ& f) const noexcept;
  /// N(q,qd) = V qd + F + G [N m]. RT-safe.
  void nonlinear_effects(const VectorJ& q, const VectorJ& qd, VectorJ& N) noexcept;
  /// qdd = M^-1 (tau - N) (2.2). Returns false (qdd untouched) if M is not
  /// positive definite or the result is not finite. RT-safe.
  bool forward_dynamics(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept;
  /// Base -> flange transform. RT-safe.
  Transform forward_kinematics(const VectorJ& q) const noexcept;

  /// Rigid payload fixed to the flange, (m, c, I_c) in the flange frame.
  /// Merged into the last link by the parallel-axis theorem. RT-safe.
  void set_payload(const RigidBody& payload) noexcept;
  const RigidBody& payload() const noexcept { return payload_; }

 private:
  /// Newton–Euler with or without gravity and friction (tau = rne).
  void rne(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, bool with_gravity, bool with_friction, VectorJ& tau,
           bool rotations_ready = false) noexcept;
  void crba(MatrixJ& M) noexcept;  // uses R_ (set by rotations())
  void rotations(const VectorJ& q) noexcept;

  RobotModel model_;
  std::array<RigidBody, kMaxJoints> link_;   // effective links (payload merged into the last)
  std::array<Vector3, kMaxJoints> h_link_;   // m c of each effective link
  std::array<Matrix3, kMaxJoints> Io_link_;  // its inertia about the frame origin
  RigidBody payload_;
  // Workspace, preallocated.
  std::array<Matrix3, kMaxJoints> R_;  // ^{i-1}R_i
  std::array<Vector3, kMaxJoints> F_, N_;
  VectorJ zero_, work_, fric_;
  MatrixJ M_;
  Eigen::LLT<MatrixJ> llt_;
};

}  // namespace densort
