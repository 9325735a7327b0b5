#include "densort/plant.hpp"
#include "densort/error.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace densort {

namespace {
// Small dense Cholesky A = L L^T (lower, in place in L), written out so that the
// stop's solves allocate nothing whatever Eigen's expression templates would do.
bool cholesky(const MatrixJ& A, MatrixJ& L) noexcept {
  const int n = static_cast<int>(A.rows());
  L = A;
  for (int j = 0; j < n; ++j) {
    double d = L(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    L(j, j) = d;
    for (int i = j + 1; i < n; ++i) {
      double v = L(i, j);
      for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
      L(i, j) = v / d;
    }
    for (int i = 0; i < j; ++i) L(i, j) = 0.0;
  }
  return true;
}

// Solves L L^T x = b in place.
void cholesky_solve(const MatrixJ& L, VectorJ& b) noexcept {
  const int n = static_cast<int>(L.rows());
  for (int i = 0; i < n; ++i) {
    double v = b(i);
    for (int k = 0; k < i; ++k) v -= L(i, k) * b(k);
    b(i) = v / L(i, i);
  }
  for (int i = n - 1; i >= 0; --i) {
    double v = b(i);
    for (int k = i + 1; k < n; ++k) v -= L(k, i) * b(k);
    b(i) = v / L(i, i);
  }
}
}  // namespace

Plant::Plant(RobotModel true_model, const RigidBody& payload, int substeps, Integrator integrator)
    : dyn_(std::move(true_model)), substeps_(substeps), integrator_(integrator) {
  if (substeps < 1 || substeps > 1000) throw ConfigError("plant: substeps must be in 1..1000");
  payload.validate("plant payload");
  dyn_.set_payload(payload);
  const int n = dyn_.dof();
  for (VectorJ* v : {&q_, &qd_, &qdd_, &k1q_, &k1v_, &k2q_, &k2v_, &k3q_, &k3v_, &k4q_, &k4v_, &tq_, &tv_, &x_, &rhs_,
                     &free_, &N_, &Nrb_, &F_})
    *v = VectorJ::Zero(n);
  lo_ = dyn_.model().q_min();
  hi_ = dyn_.model().q_max();
  for (int i = 0; i < n; ++i)
    if (!(lo_(i) < hi_(i))) throw ConfigError("plant: joint " + std::to_string(i + 1) + " needs q_min < q_max");
  for (MatrixJ* m : {&M_, &L_, &Minv_, &Mss_, &Lss_, &Mf_, &Lf_}) *m = MatrixJ::Zero(n, n);
}

void Plant::reset(const VectorJ& q, const VectorJ& qd) noexcept {
  q_ = q.cwiseMax(lo_).cwiseMin(hi_);
  qd_ = qd;
  qdd_.setZero();
  faulted_ = false;
  impacts_ = 0;
  on_stop_ = 0;
  if (q_.allFinite()) impact();
}

void Plant::constrain(unsigned mask, VectorJ& z) noexcept {
  // M^-1 from the Cholesky factor of M (at the q that mass_matrix was last given)
  const int n = dof();
  int k = 0;
  int idx[kMaxJoints];
  for (int i = 0; i < n; ++i)
    if (mask & (1u << i)) idx[k++] = i;
  Mss_.resize(k, k);
  x_.resize(k);
  for (int a = 0; a < k; ++a) {
    x_(a) = -z(idx[a]);
    for (int b = 0; b < k; ++b) Mss_(a, b) = Minv_(idx[a], idx[b]);
  }
  // (M^-1)_SS is a principal block of a positive definite matrix: Cholesky
  if (!cholesky(Mss_, Lss_)) {
    x_.setZero();
    return;
  }
  cholesky_solve(Lss_, x_);
  for (int a = 0; a < k; ++a)
    for (int i = 0; i < n; ++i) z(i) += Minv_(i, idx[a]) * x_(a);
  for (int a = 0; a < k; ++a) z(idx[a]) = 0.0;  // exactly, not to round-off
}

bool Plant::inverse_mass(const VectorJ& q) noexcept {
  const int n = dof();
  dyn_.mass_matrix(q, M_);
  if (!cholesky(M_, L_)) return false;
  for (int j = 0; j < n; ++j) {
    rhs_.setZero(n);
    rhs_(j) = 1.0;
    cholesky_solve(L_, rhs_);
    for (int i = 0; i < n; ++i) Minv_(i, j) = rhs_(i);
  }
  return true;
}

bool Plant::acceleration(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept {
  if (!dyn_.forward_dynamics(q, qd, tau, qdd)) return false;
  const int n = dof();
  unsigned touching = 0;
  for (int i = 0; i < n; ++i)
    if (side(q, i) != 0) touching |= 1u << i;
  if (!touching) return true;
  // Resting contact: the active set S starts with the joints whose free
  // acceleration points into their stop; lambda_i must push away from it.
  unsigned S = 0;
  for (int i = 0; i < n; ++i)
    if ((touching & (1u << i)) && side(q, i) * qdd(i) > 0.0) S |= 1u << i;
  if (!S) return true;
  if (!inverse_mass(q)) return false;
  free_ = qdd;
  for (int iter = 0; iter <= n; ++iter) {
    qdd = free_;
    constrain(S, qdd);
    unsigned drop = 0;
    int a = 0;
    for (int i = 0; i < n; ++i) {
      if (!(S & (1u << i))) continue;
      if (side(q, i) * x_(a) > 0.0) drop |= 1u << i;  // the stop would pull: release
      ++a;
    }
    // joints outside S but on a stop that the constrained motion drives into it join S
    unsigned add = 0;
    for (int i = 0; i < n; ++i)
      if ((touching & ~S & (1u << i)) && side(q, i) * qdd(i) > 1e-12) add |= 1u << i;
    if (!drop && !add) break;
    S = (S & ~drop) | add;
    if (!S) {
      qdd = free_;
      break;
    }
  }
  return qdd.allFinite();
}

bool Plant::acceleration_frozen(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept {
  const int n = dof();
  for (int i = 0; i < n; ++i)
    if (side(q, i) != 0) return acceleration(q, qd, tau, qdd);  // resting contact needs M at this stage
  if (frozen_rb_) {
    dyn_.friction(qd, F_);  // F(qd) at the stage; V qd + G frozen at the sub-step's start
    rhs_ = tau - Nrb_ - F_;
  } else {
    dyn_.nonlinear_effects(q, qd, N_);  // N(q, qd) = V qd + F + G (2.1)
    rhs_ = tau - N_;
  }
  cholesky_solve(Lf_, rhs_);  // M(q0) qdd = tau - N, M factored at the sub-step's start
  if (!rhs_.allFinite()) return false;
  qdd = rhs_;
  return true;
}

void Plant::impact() noexcept {
  const int n = dof();
  unsigned moving_in = 0;
  on_stop_ = 0;
  for (int i = 0; i < n; ++i) {
    const int s = side(q_, i);
    if (s == 0) continue;
    q_(i) = s > 0 ? hi_(i) : lo_(i);  // on the stop, never beyond it
    on_stop_ |= 1u << i;
    if (s * qd_(i) > 0.0) moving_in |= 1u << i;
  }
  if (!moving_in) return;
  if (!inverse_mass(q_)) {  // cannot happen for a valid model; stop the joints plainly
    for (int i = 0; i < n; ++i)
      if (moving_in & (1u << i)) qd_(i) = 0.0;
    return;
  }
  for (int i = 0; i < n; ++i)
    if (moving_in & (1u << i)) ++impacts_;
  // Inelastic impulse on the set S: qd_S -> 0. A joint whose impulse would pull
  // it onto the stop leaves S; a joint on a stop that the impulse drives into it joins.
  unsigned S = moving_in;
  free_ = qd_;
  for (int iter = 0; iter <= n; ++iter) {
    qd_ = free_;
    constrain(S, qd_);
    unsigned drop = 0, add = 0;
    int a = 0;
    for (int i = 0; i < n; ++i) {
      if (!(S & (1u << i))) continue;
      if (side(q_, i) * x_(a) > 0.0) drop |= 1u << i;
      ++a;
    }
    for (int i = 0; i < n; ++i)
      if ((on_stop_ & ~S & (1u << i)) && side(q_, i) * qd_(i) > 0.0) add |= 1u << i;
    if (!drop && !add) break;
    S = (S & ~drop) | add;
    if (!S) {
      qd_ = free_;
      break;
    }
  }
  for (int i = 0; i < n; ++i)  // round-off: nothing moves into a stop after the impact
    if ((on_stop_ & (1u << i)) && side(q_, i) * qd_(i) > 0.0) qd_(i) = 0.0;
}

bool Plant::step(const VectorJ& tau, double dt) noexcept {
  if (faulted_) return false;
  if (!tau.allFinite()) {
    faulted_ = true;
    return false;
  }
  const double h = dt / substeps_;
  for (int s = 0; s < substeps_; ++s) {
    // RK4 on x = (q, qd), xdot = (qd, fd(q, qd, tau)) with the stops' resting-contact torques.
    frozen_ = frozen_rb_ = false;
    if (integrator_ != Integrator::kRk4) {
      dyn_.mass_matrix(q_, Mf_);
      frozen_ = cholesky(Mf_, Lf_);  // not positive definite: the full path, which reports it
      if (frozen_ && integrator_ == Integrator::kRk4FrozenRigidBody) {
        dyn_.nonlinear_effects(q_, qd_, Nrb_);
        dyn_.friction(qd_, F_);
        Nrb_ -= F_;  // V(q0, qd0) qd0 + G(q0)
        frozen_rb_ = true;
      }
    }
    bool ok = stage(q_, qd_, tau, k1v_);
    k1q_ = qd_;
    if (s == 0 && ok) qdd_ = k1v_;
    tq_ = q_ + 0.5 * h * k1q_;
    tv_ = qd_ + 0.5 * h * k1v_;
    ok = ok && stage(tq_, tv_, tau, k2v_);
    k2q_ = tv_;
    tq_ = q_ + 0.5 * h * k2q_;
    tv_ = qd_ + 0.5 * h * k2v_;
    ok = ok && stage(tq_, tv_, tau, k3v_);
    k3q_ = tv_;
    tq_ = q_ + h * k3q_;
    tv_ = qd_ + h * k3v_;
    ok = ok && stage(tq_, tv_, tau, k4v_);
    k4q_ = tv_;
    if (!ok) {
      faulted_ = true;
      return false;
    }
    tq_ = q_ + (h / 6.0) * (k1q_ + 2.0 * k2q_ + 2.0 * k3q_ + k4q_);
    tv_ = qd_ + (h / 6.0) * (k1v_ + 2.0 * k2v_ + 2.0 * k3v_ + k4v_);
    if (!tq_.allFinite() || !tv_.allFinite()) {
      faulted_ = true;
      return false;
    }
    q_ = tq_;
    qd_ = tv_;
    impact();
  }
  return true;
}

}  // namespace densort
