// densort/robot_model.hpp — the kinematic and dynamic parameters of a serial arm.
//
// A RobotModel is data only (Pinocchio's Model): it is validated and built once
// and never changes in the 1 kHz loop. The workspace that computes with it is
// densort::Dynamics (dynamics.hpp).
//
// Frames (Craig 2005, §3.4): frame i is fixed to link i, its origin on joint
// axis i and its z axis along that axis, so joint i is a rotation about the
// local z:      ^{i-1}T_i(q_i) = joint_origin[i] * RotZ(q_i).
// Frame 0 is the base. Whatever the source (URDF or standard DH), loading
// brings the model into this single form, so one Newton–Euler recursion
// (eqs. 2.4–2.12) serves every robot. The flange frame is fixed to link n.
//
// The model keeps the KDL::Chain it was built from, by value, for the
// cross-checks and benchmarks against KDL's own solvers.
#pragma once

#include <array>
#include <kdl/chain.hpp>
#include <string>
#include <vector>

#include "densort/joint_drive.hpp"
#include "densort/rigid_body.hpp"
#include "densort/types.hpp"

namespace densort {

struct RobotModel {
  std::string name;
  std::string source;                              ///< file the model came from
  int n = 0;                                       ///< number of actuated (revolute) joints
  std::array<Transform, kMaxJoints> joint_origin;  ///< ^{i-1}T_i at q_i = 0
  std::array<RigidBody, kMaxJoints> link;          ///< link i in frame i
  Transform flange;                                ///< ^nT_flange
  Vector3 gravity = Vector3(0, 0, -9.81);          ///< gravity in the base frame [m/s^2]
  std::array<JointDrive, kMaxJoints> drive;        ///< drive train of joint i
  KDL::Chain chain;                                ///< the KDL chain it was built from

  VectorJ q_min() const;
  VectorJ q_max() const;
  VectorJ qd_max() const;
  VectorJ qdd_max() const;  ///< reference acceleration limits [rad/s^2]
  /// Joint torque limits G Kt i_max [N m].
  VectorJ tau_max() const;
  std::vector<std::string> joint_names() const;

  /// Check every parameter; throws std::invalid_argument naming `source`.
  void validate() const;

  /// The same robot with link i's mass and inertia scaled by mass_scale[i]
  /// (COM unchanged) — the model error of the uncertainty scenarios (dissertation §7, docs/experiments.md).
  RobotModel scaled(const VectorJ& mass_scale) const;
};

/// Build the model from a KDL chain (revolute and fixed joints). Fixed
/// segments are merged into the link before them; those before the first
/// joint belong to the (immobile) base. `drives` must have one entry per joint.
RobotModel model_from_chain(const KDL::Chain& chain, const std::vector<JointDrive>& drives, const Vector3& gravity,
                            const std::string& name, const std::string& source);

/// The model's own KDL chain, rebuilt from its data (the inverse of
/// model_from_chain): a fixed base segment to joint_origin[0], then per joint
/// a RotZ segment to the next joint's origin (the flange after the last) with
/// link i's inertia. What an unpickled model carries in `chain`.
KDL::Chain chain_of(const RobotModel& model);

/// Read a URDF (urdfdom) and take the chain from `base_link` to `tip_link`.
KDL::Chain chain_from_urdf(const std::string& urdf_path, const std::string& base_link, const std::string& tip_link);

/// Load a robot: `robot_file` is a URDF (.urdf) or a standard-DH table (.yaml,
/// see data/planar2.yaml). `drive_file` may be empty when the DH file carries
/// its own `joints:` drive list. Errors name the file and the field.
RobotModel load_robot(const std::string& robot_file, const std::string& drive_file = "",
                      const std::string& base_link = "base_link", const std::string& tip_link = "flange");

}  // namespace densort
