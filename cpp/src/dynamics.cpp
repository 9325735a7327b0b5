#include "densort/dynamics.hpp"

#include <cmath>

namespace densort {

Dynamics::Dynamics(RobotModel model) : model_(std::move(model)), llt_(model_.n) {
  model_.validate();
  const int n = model_.n;
  zero_ = VectorJ::Zero(n);
  work_ = VectorJ::Zero(n);
  fric_ = VectorJ::Zero(n);
  M_ = MatrixJ::Zero(n, n);
  set_payload(RigidBody{});
}

void Dynamics::set_payload(const RigidBody& payload) noexcept {
  payload_ = payload;
  const int n = model_.n;
  for (int i = 0; i < n; ++i) link_[i] = model_.link[i];
  if (payload.m > 0.0) link_[n - 1] = RigidBody::combine(link_[n - 1], payload.transformed(model_.flange));
  for (int i = 0; i < n; ++i) I6_[i] = link_[i].spatial();
}

void Dynamics::rne(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, bool with_gravity, bool with_friction,
                   VectorJ& tau) noexcept {
  const int n = model_.n;
  const Vector3 z(0, 0, 1);
  // Outward recursion, eqs. 2.4–2.9 (Craig 6.45–6.50). Frame i quantities:
  Vector3 w = Vector3::Zero();                                    // angular velocity of link i-1
  Vector3 wd = Vector3::Zero();                                   // its angular acceleration
  Vector3 vd = with_gravity ? Vector3(-model_.gravity) : Vector3::Zero();  // linear acc. of its origin
  for (int i = 0; i < n; ++i) {
    const Transform& O = model_.joint_origin[i];
    R_[i] = O.R * rot_z(q(i));  // ^{i-1}R_i
    const Matrix3 Rt = R_[i].transpose();
    const Vector3& p = O.p;     // ^{i-1}P_i
    const Vector3 vd_i = Rt * (wd.cross(p) + w.cross(w.cross(p)) + vd);   // (2.6)
    const Vector3 w_in = Rt * w;
    const Vector3 w_i = w_in + qd(i) * z;                                  // (2.4)
    const Vector3 wd_i = Rt * wd + w_in.cross(qd(i) * z) + qdd(i) * z;     // (2.5)
    const RigidBody& L = link_[i];
    const Vector3 vdc = wd_i.cross(L.c) + w_i.cross(w_i.cross(L.c)) + vd_i;  // (2.7)
    F_[i] = L.m * vdc;                                                     // (2.8)
    N_[i] = L.I_c * wd_i + w_i.cross(L.I_c * w_i);                         // (2.9)
    w = w_i;
    wd = wd_i;
    vd = vd_i;
  }
  // Inward recursion, eqs. 2.10–2.12 (Craig 6.51–6.53).
  Vector3 f = Vector3::Zero(), nm = Vector3::Zero();  // force/moment link i+1 exerts... on link i
  for (int i = n - 1; i >= 0; --i) {
    Vector3 f_i = F_[i], n_i = N_[i] + link_[i].c.cross(F_[i]);
    if (i + 1 < n) {
      const Vector3 Rf = R_[i + 1] * f;
      f_i += Rf;                                                            // (2.10)
      n_i += R_[i + 1] * nm + model_.joint_origin[i + 1].p.cross(Rf);      // (2.11)
    }
    tau(i) = n_i.z();                                                       // (2.12)
    f = f_i;
    nm = n_i;
  }
  for (int i = 0; i < n; ++i) tau(i) += model_.drive[i].reflected_inertia() * qdd(i);
  if (with_friction) {
    friction(qd, fric_);
    tau += fric_;
  }
}

void Dynamics::inverse_dynamics(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& tau) noexcept {
  rne(q, qd, qdd, true, true, tau);
}

void Dynamics::coriolis(const VectorJ& q, const VectorJ& qd, VectorJ& c) noexcept {
  rne(q, qd, zero_, false, false, c);
}

void Dynamics::gravity(const VectorJ& q, VectorJ& g) noexcept { rne(q, zero_, zero_, true, false, g); }

void Dynamics::friction(const VectorJ& qd, VectorJ& f) const noexcept {
  const int n = model_.n;
  for (int i = 0; i < n; ++i) {
    const JointDrive& d = model_.drive[i];
    const double s = d.coulomb_smoothing > 0.0 ? std::tanh(qd(i) / d.coulomb_smoothing)
                                               : static_cast<double>((qd(i) > 0.0) - (qd(i) < 0.0));
    f(i) = d.viscous_friction * qd(i) + d.coulomb_friction * s;
  }
}

void Dynamics::nonlinear_effects(const VectorJ& q, const VectorJ& qd, VectorJ& N) noexcept {
  rne(q, qd, zero_, true, true, N);
}

void Dynamics::mass_matrix(const VectorJ& q, MatrixJ& M) noexcept {
  // Composite-rigid-body algorithm (Featherstone 2008, Table 6.2) in the link
  // frames, motion subspace S_i = [z; 0] (joint i rotates about its own z).
  const int n = model_.n;
  for (int i = 0; i < n; ++i) {
    R_[i] = model_.joint_origin[i].R * rot_z(q(i));
    Ic_[i] = I6_[i];
  }
  // ^iX_{i-1} = [[E, 0], [-E [r]x, E]], E = ^iR_{i-1}, r = ^{i-1}P_i.
  auto X = [&](int i) {
    Matrix6 Xi = Matrix6::Zero();
    const Matrix3 E = R_[i].transpose();
    Xi.topLeftCorner<3, 3>() = E;
    Xi.bottomRightCorner<3, 3>() = E;
    Xi.bottomLeftCorner<3, 3>() = -E * skew(model_.joint_origin[i].p);
    return Xi;
  };
  for (int i = n - 1; i > 0; --i) {
    const Matrix6 Xi = X(i);
    Ic_[i - 1].noalias() += Xi.transpose() * Ic_[i] * Xi;
  }
  for (int i = 0; i < n; ++i) {
    Vector6 Fv = Ic_[i].col(2);  // Ic_i S_i
    M(i, i) = Fv(2) + model_.drive[i].reflected_inertia();
    for (int j = i; j > 0; --j) {
      Fv = X(j).transpose() * Fv;  // ^jX_{j-1}^T F
      M(i, j - 1) = M(j - 1, i) = Fv(2);
    }
  }
}

bool Dynamics::forward_dynamics(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept {
  mass_matrix(q, M_);
  nonlinear_effects(q, qd, work_);
  llt_.compute(M_);
  if (llt_.info() != Eigen::Success) return false;
  work_ = tau - work_;
  llt_.solveInPlace(work_);
  if (!work_.allFinite()) return false;
  qdd = work_;
  return true;
}

Transform Dynamics::forward_kinematics(const VectorJ& q) const noexcept {
  Transform T;
  for (int i = 0; i < model_.n; ++i) {
    Transform Ji = model_.joint_origin[i];
    Ji.R = Ji.R * rot_z(q(i));
    T = T * Ji;
  }
  return T * model_.flange;
}

}  // namespace densort
