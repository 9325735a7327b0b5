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
  for (int i = 0; i < n; ++i) {
    const Matrix3 C = skew(link_[i].c);
    h_link_[i] = link_[i].m * link_[i].c;
    Io_link_[i] = link_[i].I_c + link_[i].m * C * C.transpose();  // parallel-axis theorem
  }
}

void Dynamics::rne(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, bool with_gravity, bool with_friction,
                   VectorJ& tau, bool rotations_ready) noexcept {
  const int n = model_.n;
  if (!rotations_ready) rotations(q);
  const Vector3 z(0, 0, 1);
  // Outward recursion, eqs. 2.4–2.9 (Craig 6.45–6.50). Frame i quantities:
  Vector3 w = Vector3::Zero();                                             // angular velocity of link i-1
  Vector3 wd = Vector3::Zero();                                            // its angular acceleration
  Vector3 vd = with_gravity ? Vector3(-model_.gravity) : Vector3::Zero();  // linear acc. of its origin
  for (int i = 0; i < n; ++i) {
    const Transform& O = model_.joint_origin[i];
    const Matrix3 Rt = R_[i].transpose();                                // R_[i] = ^{i-1}R_i
    const Vector3& p = O.p;                                              // ^{i-1}P_i
    const Vector3 vd_i = Rt * (wd.cross(p) + w.cross(w.cross(p)) + vd);  // (2.6)
    const Vector3 w_in = Rt * w;
    const Vector3 w_i = w_in + qd(i) * z;                               // (2.4)
    const Vector3 wd_i = Rt * wd + w_in.cross(qd(i) * z) + qdd(i) * z;  // (2.5)
    const RigidBody& L = link_[i];
    const Vector3 vdc = wd_i.cross(L.c) + w_i.cross(w_i.cross(L.c)) + vd_i;  // (2.7)
    F_[i] = L.m * vdc;                                                       // (2.8)
    N_[i] = L.I_c * wd_i + w_i.cross(L.I_c * w_i);                           // (2.9)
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
      f_i += Rf;                                                       // (2.10)
      n_i += R_[i + 1] * nm + model_.joint_origin[i + 1].p.cross(Rf);  // (2.11)
    }
    tau(i) = n_i.z();  // (2.12)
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

void Dynamics::rotations(const VectorJ& q) noexcept {
  for (int i = 0; i < model_.n; ++i) R_[i] = model_.joint_origin[i].R * rot_z(q(i));  // ^{i-1}R_i
}

void Dynamics::mass_matrix(const VectorJ& q, MatrixJ& M) noexcept {
  rotations(q);
  crba(M);
}

void Dynamics::crba(MatrixJ& M) noexcept {
  // Composite-rigid-body algorithm (Featherstone 2008, Table 6.2) in the link
  // frames, written with 3-vectors. Joint i's motion subspace is S_i = [z; 0].
  // Composite body i, about frame i's origin: mass m, first moment h = m c,
  // rotational inertia I_o (parallel-axis form).
  const int n = model_.n;
  std::array<double, kMaxJoints> mc;
  std::array<Vector3, kMaxJoints> hc;
  std::array<Matrix3, kMaxJoints> Ioc;
  for (int i = 0; i < n; ++i) {
    mc[i] = link_[i].m;
    hc[i] = h_link_[i];
    Ioc[i] = Io_link_[i];
  }
  // Accumulate children into parents: body expressed in frame i-1 via R = ^{i-1}R_i, p = ^{i-1}P_i.
  for (int i = n - 1; i > 0; --i) {
    const Matrix3& R = R_[i];
    const Vector3& p = model_.joint_origin[i].p;
    const double m = mc[i];
    const Vector3 h = R * hc[i];                   // m c rotated
    const Matrix3 I = R * Ioc[i] * R.transpose();  // about frame i's origin, parent axes
    // Shift the reference point by p (I about o' = I_o - [p]x[h]x - [h]x[p]x + m [p]x [p]x^T ...):
    const Matrix3 P = skew(p), H = skew(h);
    mc[i - 1] += m;
    hc[i - 1] += h + m * p;
    Ioc[i - 1] += I - P * H - H * P - m * P * P;
  }
  const Vector3 z(0, 0, 1);
  for (int i = 0; i < n; ++i) {
    // F = Ic_i S_i: moment n = I_o z, force f = z x h (about frame i's origin).
    Vector3 nm = Ioc[i] * z;
    Vector3 f = z.cross(hc[i]);
    M(i, i) = nm.z() + model_.drive[i].reflected_inertia();
    for (int j = i; j > 0; --j) {  // carry the wrench to frame j-1
      const Vector3 Rf = R_[j] * f;
      nm = R_[j] * nm + model_.joint_origin[j].p.cross(Rf);
      f = Rf;
      M(i, j - 1) = M(j - 1, i) = nm.z();
    }
  }
}

bool Dynamics::forward_dynamics(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept {
  rotations(q);
  crba(M_);
  rne(q, qd, zero_, true, true, work_, true);  // N(q, qd)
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
