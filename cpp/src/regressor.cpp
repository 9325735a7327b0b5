#include "densort/regressor.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

namespace {

/// Columns of I w in the order (Ixx, Ixy, Iyy, Ixz, Iyz, Izz):
///   I w = [Ixx wx + Ixy wy + Ixz wz;  Ixy wx + Iyy wy + Iyz wz;  Ixz wx + Iyz wy + Izz wz].
Eigen::Matrix<double, 3, 6> inertia_columns(const Vector3& w) {
  Eigen::Matrix<double, 3, 6> L;
  L << w.x(), w.y(), 0, w.z(), 0, 0, 0, w.x(), w.y(), 0, w.z(), 0, 0, 0, 0, w.x(), w.y(), w.z();
  return L;
}

}  // namespace

Regressor::Regressor(const RobotModel& model, double coulomb_smoothing) : n_(model.n), gravity_(model.gravity) {
  model.validate();
  for (int i = 0; i < n_; ++i) {
    origin_[i] = model.joint_origin[i];
    smoothing_[i] = coulomb_smoothing >= 0.0 ? coulomb_smoothing : model.drive[i].coulomb_smoothing;
    if (!std::isfinite(smoothing_[i])) throw ConfigError("Regressor: coulomb_smoothing must be finite");
  }
}

std::vector<std::string> Regressor::names() const {
  static const char* base[kJointParameters] = {"m",   "hx",  "hy",  "hz", "Ixx", "Ixy", "Iyy",
                                               "Ixz", "Iyz", "Izz", "Ia", "fv",  "fc"};
  std::vector<std::string> out;
  for (int i = 0; i < n_; ++i)
    for (const char* b : base) out.push_back(std::string(b) + "_" + std::to_string(i + 1));
  return out;
}

void Regressor::compute(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, RegressorMatrix& Y) noexcept {
  const int n = n_;
  Y.setZero(n, kJointParameters * n);
  const Vector3 z(0, 0, 1);
  // Outward recursion, eqs. 2.4–2.6 (Craig 6.45–6.47), gravity as the base acceleration.
  Vector3 w = Vector3::Zero(), wd = Vector3::Zero(), vd = -gravity_;
  for (int i = 0; i < n; ++i) {
    R_[i] = origin_[i].R * rot_z(q(i));
    const Matrix3 Rt = R_[i].transpose();
    const Vector3& p = origin_[i].p;
    const Vector3 vd_i = Rt * (wd.cross(p) + w.cross(w.cross(p)) + vd);  // (2.6)
    const Vector3 w_in = Rt * w;
    w_[i] = w_in + qd(i) * z;                               // (2.4)
    wd_[i] = Rt * wd + w_in.cross(qd(i) * z) + qdd(i) * z;  // (2.5)
    vd_[i] = vd_i;
    w = w_[i];
    wd = wd_[i];
    vd = vd_i;
  }
  // Link i's wrench about its frame origin, column by column (n: moment, f: force):
  //   m:   f = vd,                      n = 0
  //   h_k: f = wd x e_k + w x (w x e_k), n = e_k x vd
  //   I:   f = 0,                       n = L(wd) + w x L(w)
  // then carried inward to frame j (2.10)–(2.11): f <- R f, n <- R n + p x (R f);
  // tau_j is the z moment (2.12).
  Eigen::Matrix<double, 3, kLinkParameters> Bn, Bf;
  for (int i = 0; i < n; ++i) {
    const Vector3& wi = w_[i];
    const Vector3& wdi = wd_[i];
    const Vector3& vdi = vd_[i];
    Bn.setZero();
    Bf.setZero();
    Bf.col(0) = vdi;
    for (int k = 0; k < 3; ++k) {
      const Vector3 e = Vector3::Unit(k);
      Bf.col(1 + k) = wdi.cross(e) + wi.cross(wi.cross(e));
      Bn.col(1 + k) = e.cross(vdi);
    }
    const Eigen::Matrix<double, 3, 6> Lw = inertia_columns(wi);
    Bn.rightCols<6>() = inertia_columns(wdi);
    for (int k = 0; k < 6; ++k) Bn.col(4 + k) += wi.cross(Lw.col(k));
    const int col = kJointParameters * i;
    Y.block(i, col, 1, kLinkParameters) = Bn.row(2);
    for (int j = i - 1; j >= 0; --j) {
      const Matrix3& R = R_[j + 1];
      const Vector3& p = origin_[j + 1].p;
      Bf = R * Bf;
      Bn = R * Bn;
      for (int k = 0; k < kLinkParameters; ++k) Bn.col(k) += p.cross(Vector3(Bf.col(k)));
      Y.block(j, col, 1, kLinkParameters) = Bn.row(2);
    }
    // Drive train of joint i: Jm G^2 qdd + fv qd + fc s(qd) (joint_drive.hpp).
    const double v = smoothing_[i];
    Y(i, col + 10) = qdd(i);
    Y(i, col + 11) = qd(i);
    Y(i, col + 12) = v > 0.0 ? std::tanh(qd(i) / v) : static_cast<double>((qd(i) > 0.0) - (qd(i) < 0.0));
  }
}

ParameterVector standard_parameters(const RobotModel& model, const RigidBody& payload) {
  model.validate();
  payload.validate("payload");
  const int n = model.n;
  ParameterVector pi = ParameterVector::Zero(kJointParameters * n);
  for (int i = 0; i < n; ++i) {
    RigidBody L = model.link[i];
    if (i == n - 1 && payload.m > 0.0) L = RigidBody::combine(L, payload.transformed(model.flange));
    const Matrix3 C = skew(L.c);
    const Matrix3 Io = L.I_c + L.m * C * C.transpose();
    const Vector3 h = L.m * L.c;
    const JointDrive& d = model.drive[i];
    pi.segment<kJointParameters>(kJointParameters * i) << L.m, h.x(), h.y(), h.z(), Io(0, 0), Io(0, 1), Io(1, 1),
        Io(0, 2), Io(1, 2), Io(2, 2), d.reflected_inertia(), d.viscous_friction, d.coulomb_friction;
  }
  return pi;
}

RobotModel model_with_parameters(const RobotModel& model, const ParameterVector& pi, double coulomb_smoothing) {
  const int n = model.n;
  if (pi.size() != kJointParameters * n)
    throw ConfigError("model_with_parameters: expected " + std::to_string(kJointParameters * n) + " parameters, got " +
                      std::to_string(pi.size()));
  if (!pi.allFinite()) throw ConfigError("model_with_parameters: a parameter is not finite");
  RobotModel out = model;
  for (int i = 0; i < n; ++i) {
    const auto p = pi.segment<kJointParameters>(kJointParameters * i);
    const std::string what = "link " + std::to_string(i + 1);
    const double m = p(0);
    const Vector3 h(p(1), p(2), p(3));
    if (!(m > 0.0) && h.norm() > 0.0)
      throw ConfigError(what + ": mass " + std::to_string(m) + " kg with a nonzero first moment");
    Matrix3 Io;
    Io << p(4), p(5), p(7), p(5), p(6), p(8), p(7), p(8), p(9);
    RigidBody L;
    L.m = m;
    L.c = m > 0.0 ? Vector3(h / m) : Vector3::Zero();
    const Matrix3 C = skew(L.c);
    L.I_c = Io - L.m * C * C.transpose();
    L.validate(what);
    out.link[i] = L;
    JointDrive& d = out.drive[i];
    if (p(10) < 0.0 || p(11) < 0.0 || p(12) < 0.0)
      throw ConfigError("joint " + std::to_string(i + 1) + ": rotor inertia and friction must be >= 0 (got Ia " +
                        std::to_string(p(10)) + ", fv " + std::to_string(p(11)) + ", fc " + std::to_string(p(12)) +
                        ")");
    d.rotor_inertia = p(10) / (d.gear_ratio * d.gear_ratio);
    d.viscous_friction = p(11);
    d.coulomb_friction = p(12);
    if (coulomb_smoothing >= 0.0) d.coulomb_smoothing = coulomb_smoothing;
  }
  out.validate();
  return out;
}

}  // namespace densort
