// densort/types.hpp — fixed-capacity Eigen types used throughout densort.
//
// Every cyclic (1 kHz) computation works on these types. They are Eigen
// matrices with a *dynamic* size but a *fixed maximum* size (kMaxJoints), so
// they live on the stack or inside their owning object and never touch the
// heap: a 2-joint planar arm and the 6-joint VP6242 share one code path
// without allocation.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace densort {

/// Largest number of actuated joints a model may have.
inline constexpr int kMaxJoints = 6;

/// Joint-space vector (q [rad], qd [rad/s], qdd [rad/s^2], tau [N m], ...).
using VectorJ = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxJoints, 1>;
/// Joint-space square matrix (mass matrix M(q) [kg m^2], gains, ...).
using MatrixJ = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxJoints, kMaxJoints>;

using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

/// Rigid transform: orientation R and position p, x_parent = R x_child + p.
struct Transform {
  Matrix3 R = Matrix3::Identity();
  Vector3 p = Vector3::Zero();

  Transform operator*(const Transform& o) const { return {R * o.R, R * o.p + p}; }
  Transform inverse() const { return {R.transpose(), -R.transpose() * p}; }
  Vector3 apply(const Vector3& x) const { return R * x + p; }
};

/// Rotation about the local z axis by angle [rad].
inline Matrix3 rot_z(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  Matrix3 R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

/// Skew-symmetric matrix [v]x with [v]x w = v x w.
inline Matrix3 skew(const Vector3& v) {
  Matrix3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

}  // namespace densort
