#include "densort/kinematics.hpp"

#include <cmath>

#include "densort/error.hpp"
#include "densort/pose.hpp"

namespace densort {

namespace {

Transform from_kdl(const KDL::Frame& F) {
  Transform T;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) T.R(r, c) = F.M(r, c);
  T.p = Vector3(F.p.x(), F.p.y(), F.p.z());
  return T;
}

/// A rotation taking the z axis onto the unit vector a (Rodrigues), as the
/// model's loader builds a joint's frame (robot_model.cpp, model_from_chain).
Matrix3 rotation_z_to(const Vector3& a) {
  const Vector3 z(0, 0, 1);
  const Vector3 v = z.cross(a);
  const double c = z.dot(a);
  if (v.norm() < 1e-12) {
    Matrix3 R = Matrix3::Identity();
    if (c < 0) R(1, 1) = R(2, 2) = -1;  // a = -z: half turn about x
    return R;
  }
  const Matrix3 V = skew(v);
  return Matrix3::Identity() + V + V * V * (1.0 / (1.0 + c));
}

/// T <- T * J * RotZ(q): RotZ only mixes the first two columns of the rotation.
inline void chain_joint(Transform& T, const Transform& J, double q) noexcept {
  T = T * J;
  const double c = std::cos(q), s = std::sin(q);
  const Vector3 x = T.R.col(0), y = T.R.col(1);
  T.R.col(0) = c * x + s * y;
  T.R.col(1) = c * y - s * x;
}

}  // namespace

Kinematics::Kinematics(RobotModel model, const Transform& tool) : model_(std::move(model)) {
  model_.validate();
  set_tool(tool);
}

void Kinematics::set_tool(const Transform& tool, const std::string& field) {
  require_rigid(tool, field);
  tool_ = tool;
  flange_tool_ = model_.flange * tool_;
  reach_ = flange_tool_.p.norm();
  for (int i = 1; i < model_.n; ++i) reach_ += model_.joint_origin[i].p.norm();
  build_frames();
}

void Kinematics::build_frames() {
  frame_names_.assign(1, "base");
  frame_joint_.assign(1, -1);
  frame_offset_.assign(1, Transform());
  // each segment's tip in the joint frame it rides on, as model_from_chain reads
  // the chain: a joint is Q RotZ(q + offset) Q^-1 with Q on its axis, so the tip is
  // Q^-1 (frame to tip) from joint frame k; a fixed segment adds its pose
  Transform acc;
  int k = -1;
  for (unsigned s = 0; s < model_.chain.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = model_.chain.getSegment(s);
    const KDL::Joint& jnt = seg.getJoint();
    if (jnt.getType() == KDL::Joint::Fixed || k + 1 >= model_.n) {
      acc = acc * from_kdl(seg.pose(0.0));
    } else {
      const KDL::Vector a = jnt.JointAxis(), o = jnt.JointOrigin();
      Transform Q;
      Q.R = rotation_z_to(Vector3(a.x(), a.y(), a.z()).normalized());
      Q.p = Vector3(o.x(), o.y(), o.z());
      acc = Q.inverse() * from_kdl(seg.getFrameToTip());
      ++k;
    }
    frame_names_.push_back(seg.getName());
    frame_joint_.push_back(k);
    frame_offset_.push_back(acc);
  }
  frame_names_.push_back("tool");
  frame_joint_.push_back(model_.n - 1);
  frame_offset_.push_back(flange_tool_);
}

int Kinematics::frame_index(const std::string& name) const {
  for (std::size_t i = 0; i < frame_names_.size(); ++i)
    if (frame_names_[i] == name) return static_cast<int>(i);
  std::string known;
  for (const auto& n : frame_names_) known += (known.empty() ? "" : ", ") + n;
  throw ConfigError("frame: unknown frame '" + name + "' (known: " + known + ")");
}

Transform Kinematics::frame(const VectorJ& q, int index) const noexcept {
  Transform T;
  const int k = frame_joint_[index];
  for (int i = 0; i <= k; ++i) chain_joint(T, model_.joint_origin[i], q(i));
  return T * frame_offset_[index];
}

Transform Kinematics::flange(const VectorJ& q) const noexcept {
  Transform T;
  for (int i = 0; i < model_.n; ++i) chain_joint(T, model_.joint_origin[i], q(i));
  return T * model_.flange;
}

Transform Kinematics::forward(const VectorJ& q) const noexcept {
  Transform T;
  for (int i = 0; i < model_.n; ++i) chain_joint(T, model_.joint_origin[i], q(i));
  return T * flange_tool_;
}

void Kinematics::frames(const VectorJ& q, JointFrames& out) const noexcept {
  Transform T;
  for (int i = 0; i < model_.n; ++i) {
    chain_joint(T, model_.joint_origin[i], q(i));
    out.T[i] = T;
  }
  out.flange = T * model_.flange;
  out.tool = T * flange_tool_;
}

void Kinematics::jacobian(const JointFrames& f, Jacobian& J) const noexcept {
  J.resize(6, model_.n);
  const Vector3& p = f.tool.p;
  for (int i = 0; i < model_.n; ++i) {
    const Vector3 z = f.axis(i);
    J.block<3, 1>(0, i) = z.cross(p - f.origin(i));
    J.block<3, 1>(3, i) = z;
  }
}

void Kinematics::jacobian(const VectorJ& q, Jacobian& J) const noexcept {
  JointFrames f;
  frames(q, f);
  jacobian(f, J);
}

Vector6 Kinematics::jdot_qdot(const JointFrames& f, const VectorJ& qd) const noexcept {
  // Recursion at qdd = 0 (Siciliano et al. 2009, §7.5 in vector form): the joint
  // origins o_i ride on link i-1, z_i turns with it (dz_i/dt = w_{i-1} x z_i).
  Vector3 w = Vector3::Zero(), dw = Vector3::Zero();  // link angular velocity, acceleration
  Vector3 a_o = Vector3::Zero();                      // acceleration of o_i
  for (int i = 0; i < model_.n; ++i) {
    const Vector3 z = f.axis(i);
    dw += w.cross(z) * qd(i);
    w += z * qd(i);
    const Vector3 r = (i + 1 < model_.n ? f.origin(i + 1) : f.tool.p) - f.origin(i);
    a_o += dw.cross(r) + w.cross(w.cross(r));
  }
  Vector6 out;
  out << a_o, dw;
  return out;
}

Vector6 Kinematics::jdot_qdot(const VectorJ& q, const VectorJ& qd) const noexcept {
  JointFrames f;
  frames(q, f);
  return jdot_qdot(f, qd);
}

double Kinematics::manipulability(const Jacobian& J) noexcept {
  if (J.cols() == 6) return std::abs(Eigen::Matrix<double, 6, 6>(J).determinant());
  const MatrixJ JtJ = J.transpose() * J;
  return std::sqrt(std::max(0.0, JtJ.determinant()));
}

double Kinematics::manipulability(const VectorJ& q) const noexcept {
  Jacobian J;
  jacobian(q, J);
  return manipulability(J);
}

}  // namespace densort
