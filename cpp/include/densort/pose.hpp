// densort/pose.hpp — a pose in the task space: a rigid transform, its checks,
// and the unit quaternion (w, x, y, z) it travels as (docs/kinematics.md).
//
// A pose is a Transform (types.hpp): x_parent = R x_child + p, p in metres.
// On every interface an orientation is a unit quaternion in the order
// (w, x, y, z) (w the scalar part, Hamilton convention: Eigen's and
// Pinocchio's, not ROS's x, y, z, w). A quaternion that is not unit within
// 1e-6 is refused, never normalised silently; q and -q are the same rotation.
// Euler angles are for display only.
//
// Errors: the orientation error of R against a target R_t is the rotation
// vector log(R_t R^T) in the base frame [rad] (its norm is the angle between
// them); the position error is |p_t - p| [m].
#pragma once

#include <string>

#include "densort/types.hpp"

namespace densort {

/// Why a pose was refused (each a reason, none silently repaired).
enum class PoseError : int {
  kNone = 0,
  kNotFinite = 1,          ///< NaN or inf in the position or rotation
  kNotUnitQuaternion = 2,  ///< |q| differs from 1 by more than kUnitQuaternionTolerance
  kNotRigid = 3,           ///< R not orthonormal within kRigidTolerance, or det R != +1
};
const char* to_string(PoseError e) noexcept;

inline constexpr double kUnitQuaternionTolerance = 1e-6;  ///< | |q| - 1 | allowed
inline constexpr double kRigidTolerance = 1e-9;           ///< max |R^T R - I|, |det R - 1| allowed

/// A position [m] and a unit quaternion (w, x, y, z), as it travels on the interfaces.
struct Pose {
  Vector3 p = Vector3::Zero();
  double w = 1.0, x = 0.0, y = 0.0, z = 0.0;  ///< quaternion, scalar first
};

/// Is T a rigid transform: finite, R^T R = I and det R = +1 within kRigidTolerance?
PoseError check_rigid(const Transform& T) noexcept;
/// Throws ConfigError "<field>: ..." (error.hpp) if T is not rigid. Not RT (formats a message).
void require_rigid(const Transform& T, const std::string& field);

/// Checks the pose's numbers (finite, unit quaternion within 1e-6). RT-safe.
PoseError check_pose(const Pose& pose) noexcept;
/// The pose as a transform; the caller checked it (check_pose). RT-safe.
Transform to_transform(const Pose& pose) noexcept;
/// A rigid transform as a pose, w >= 0 (of q and -q, the one with w >= 0). RT-safe.
Pose to_pose(const Transform& T) noexcept;

/// log(R_t R^T) as a rotation vector in the base frame [rad]. RT-safe.
Vector3 rotation_error(const Matrix3& R_target, const Matrix3& R) noexcept;
/// The rotation vector of R itself (axis times angle in [0, pi]) [rad]. RT-safe.
Vector3 rotation_vector(const Matrix3& R) noexcept;
/// exp([w]x): the rotation by |w| about w / |w| (Rodrigues). RT-safe.
Matrix3 rotation_exp(const Vector3& w) noexcept;

}  // namespace densort
