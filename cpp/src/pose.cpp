#include "densort/pose.hpp"

#include <cmath>
#include <sstream>

#include "densort/error.hpp"

namespace densort {

const char* to_string(PoseError e) noexcept {
  switch (e) {
    case PoseError::kNone: return "ok";
    case PoseError::kNotFinite: return "not finite";
    case PoseError::kNotUnitQuaternion: return "quaternion (w, x, y, z) not unit within 1e-6";
    case PoseError::kNotRigid: return "rotation not orthonormal with det +1 within 1e-9";
  }
  return "unknown";
}

PoseError check_rigid(const Transform& T) noexcept {
  if (!T.R.allFinite() || !T.p.allFinite()) return PoseError::kNotFinite;
  const double orth = (T.R.transpose() * T.R - Matrix3::Identity()).cwiseAbs().maxCoeff();
  if (!(orth <= kRigidTolerance) || !(std::abs(T.R.determinant() - 1.0) <= kRigidTolerance))
    return PoseError::kNotRigid;
  return PoseError::kNone;
}

void require_rigid(const Transform& T, const std::string& field) {
  const PoseError e = check_rigid(T);
  if (e == PoseError::kNone) return;
  std::ostringstream s;
  s.precision(3);
  s << field << ": not a rigid transform: ";
  if (e == PoseError::kNotFinite) {
    s << "NaN or inf in it";
  } else {
    s << "R must be a rotation (max |R^T R - I| = "
      << (T.R.transpose() * T.R - Matrix3::Identity()).cwiseAbs().maxCoeff() << ", det R = " << T.R.determinant()
      << "; allowed 1e-9 from I and +1)";
  }
  throw ConfigError(s.str());
}

PoseError check_pose(const Pose& pose) noexcept {
  if (!pose.p.allFinite() || !std::isfinite(pose.w) || !std::isfinite(pose.x) || !std::isfinite(pose.y) ||
      !std::isfinite(pose.z))
    return PoseError::kNotFinite;
  const double norm = std::sqrt(pose.w * pose.w + pose.x * pose.x + pose.y * pose.y + pose.z * pose.z);
  if (!(std::abs(norm - 1.0) <= kUnitQuaternionTolerance)) return PoseError::kNotUnitQuaternion;
  return PoseError::kNone;
}

Transform to_transform(const Pose& pose) noexcept {
  // normalised here only to remove the rounding of a quaternion already
  // accepted as unit within 1e-6 (check_pose): R is then orthonormal to 1e-16
  const Eigen::Quaterniond q = Eigen::Quaterniond(pose.w, pose.x, pose.y, pose.z).normalized();
  return {q.toRotationMatrix(), pose.p};
}

Pose to_pose(const Transform& T) noexcept {
  Eigen::Quaterniond q(T.R);
  if (q.w() < 0) q.coeffs() *= -1.0;
  Pose out;
  out.p = T.p;
  out.w = q.w();
  out.x = q.x();
  out.y = q.y();
  out.z = q.z();
  return out;
}

Vector3 rotation_vector(const Matrix3& R) noexcept {
  const Eigen::AngleAxisd aa(R);  // through a quaternion: accurate near 0 and near pi
  return aa.angle() * aa.axis();
}

Vector3 rotation_error(const Matrix3& R_target, const Matrix3& R) noexcept {
  return rotation_vector(R_target * R.transpose());
}

Matrix3 rotation_exp(const Vector3& w) noexcept {
  const double angle = w.norm();
  if (angle < 1e-300) return Matrix3::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

}  // namespace densort
