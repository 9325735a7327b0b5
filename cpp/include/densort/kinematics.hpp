// densort/kinematics.hpp — forward kinematics, the geometric Jacobian and its
// derivative for a RobotModel and a tool (docs/kinematics.md).
//
// Frames. The base frame is the model's frame 0 (the URDF's base_link). Joint
// frame i is fixed to link i, its z axis along joint i's axis (robot_model.hpp):
//   ^0T_i(q) = joint_origin[0] RotZ(q_1) ... joint_origin[i-1] RotZ(q_i).
// The flange is fixed to link n (model.flange); the tool frame is a fixed rigid
// transform from the flange, ^0T_tool = ^0T_n ^nT_flange ^flangeT_tool. Every
// frame of the model file (the KDL chain's segments: the URDF's links, a DH
// table's link frames) is ^0T_k(q) times a constant, found at construction.
//
// The geometric Jacobian J(q) (6 x n) maps qd to the twist of the tool's
// origin in base-frame axes, rows [v; w] (Pinocchio's LOCAL_WORLD_ALIGNED):
//   column i = [z_i x (p_tool - o_i); z_i],
// z_i, o_i the axis and origin of joint i in the base frame
// (Siciliano 2009, eq. 3.30). J̇q̇ = d(J)/dt qd is the tool origin's acceleration
// [p̈; ẇ] when qdd = 0 (Pinocchio's classical acceleration of the frame),
// so that [p̈; ẇ] = J qdd + J̇q̇.
//
// Manipulability (Yoshikawa 1985): sqrt(det(J J^T)) for n = 6 (= |det J|),
// sqrt(det(J^T J)) for n < 6: the product of J's singular values, zero at a
// singularity. Its unit mixes m and rad (m^3 for the VP6242).
//
// Model apart from workspace: a Kinematics holds a copy of the model and the
// tool; construction allocates, every method marked RT-safe is noexcept and
// allocation-free. Inputs must have size dof(); the methods do not re-check.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "densort/robot_model.hpp"
#include "densort/types.hpp"

namespace densort {

/// 6 x n geometric Jacobian, rows [v; w], fixed capacity (no heap).
using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxJoints>;

/// Every joint's frame in the base frame at one q: ^0T_i, its axis z_i and origin o_i.
struct JointFrames {
  std::array<Transform, kMaxJoints> T;  ///< ^0T_i (after RotZ(q_i))
  Transform flange;                     ///< ^0T_flange
  Transform tool;                       ///< ^0T_tool
  Vector3 axis(int i) const { return T[i].R.col(2); }
  const Vector3& origin(int i) const { return T[i].p; }
};

class Kinematics {
 public:
  /// `tool` is ^flangeT_tool; a tool that is not rigid (R not orthonormal within
  /// 1e-9, det R != +1, NaN) throws ConfigError naming "tool". Allocates.
  explicit Kinematics(RobotModel model, const Transform& tool = Transform());

  const RobotModel& model() const noexcept { return model_; }
  int dof() const noexcept { return model_.n; }
  const Transform& tool() const noexcept { return tool_; }
  /// Replace the tool (validated as in the constructor; throws ConfigError naming `field`). Not RT.
  void set_tool(const Transform& tool, const std::string& field = "tool");

  /// ^0T_tool(q): the tool frame in the base frame. RT-safe.
  Transform forward(const VectorJ& q) const noexcept;
  /// ^0T_flange(q). RT-safe.
  Transform flange(const VectorJ& q) const noexcept;
  /// Every joint frame, the flange and the tool at q. RT-safe.
  void frames(const VectorJ& q, JointFrames& out) const noexcept;

  /// Names of the frames fk can give: "base", the model file's frames (URDF
  /// links such as "link3" or "flange"; DH link names), then "tool".
  const std::vector<std::string>& frame_names() const noexcept { return frame_names_; }
  /// Index of a named frame; throws ConfigError listing the names if unknown. Not RT.
  int frame_index(const std::string& name) const;
  /// ^0T_frame(q) for frame_names()[index]. RT-safe.
  Transform frame(const VectorJ& q, int index) const noexcept;

  /// The tool origin's geometric Jacobian, rows [v; w] in the base frame. RT-safe.
  void jacobian(const VectorJ& q, Jacobian& J) const noexcept;
  /// The same from frames already computed at q. RT-safe.
  void jacobian(const JointFrames& f, Jacobian& J) const noexcept;
  /// J̇(q, qd) qd = [p̈; ẇ] of the tool origin at qdd = 0, base frame [m/s^2; rad/s^2]. RT-safe.
  Vector6 jdot_qdot(const VectorJ& q, const VectorJ& qd) const noexcept;
  Vector6 jdot_qdot(const JointFrames& f, const VectorJ& qd) const noexcept;
  /// Yoshikawa's manipulability (see above). RT-safe.
  double manipulability(const VectorJ& q) const noexcept;
  static double manipulability(const Jacobian& J) noexcept;

  /// An upper bound of the tool origin's distance from joint 1's origin [m]:
  /// the sum of the fixed link lengths after it (a quick unreachability test).
  double reach() const noexcept { return reach_; }

 private:
  RobotModel model_;
  Transform tool_;
  Transform flange_tool_;  // ^nT_tool = flange * tool
  double reach_ = 0.0;
  // frame_names_[k] = ^0T_{joint_of_[k]} * frame_offset_[k]; joint -1 is the base
  std::vector<std::string> frame_names_;
  std::vector<int> frame_joint_;
  std::vector<Transform> frame_offset_;
  void build_frames();
};

}  // namespace densort
