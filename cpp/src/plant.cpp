#include "densort/plant.hpp"

#include <stdexcept>

namespace densort {

Plant::Plant(RobotModel true_model, const RigidBody& payload, int substeps)
    : dyn_(std::move(true_model)), substeps_(substeps) {
  if (substeps < 1 || substeps > 1000) throw std::invalid_argument("plant: substeps must be in 1..1000");
  payload.validate("plant payload");
  dyn_.set_payload(payload);
  const int n = dyn_.dof();
  for (VectorJ* v : {&q_, &qd_, &qdd_, &k1q_, &k1v_, &k2q_, &k2v_, &k3q_, &k3v_, &k4q_, &k4v_, &tq_, &tv_})
    *v = VectorJ::Zero(n);
}

void Plant::reset(const VectorJ& q, const VectorJ& qd) noexcept {
  q_ = q;
  qd_ = qd;
  qdd_.setZero();
  faulted_ = false;
}

bool Plant::step(const VectorJ& tau, double dt) noexcept {
  if (faulted_) return false;
  if (!tau.allFinite()) {
    faulted_ = true;
    return false;
  }
  const double h = dt / substeps_;
  for (int s = 0; s < substeps_; ++s) {
    // RK4 on x = (q, qd), xdot = (qd, fd(q, qd, tau)).
    bool ok = dyn_.forward_dynamics(q_, qd_, tau, k1v_);
    k1q_ = qd_;
    if (s == 0 && ok) qdd_ = k1v_;
    tq_ = q_ + 0.5 * h * k1q_;
    tv_ = qd_ + 0.5 * h * k1v_;
    ok = ok && dyn_.forward_dynamics(tq_, tv_, tau, k2v_);
    k2q_ = tv_;
    tq_ = q_ + 0.5 * h * k2q_;
    tv_ = qd_ + 0.5 * h * k2v_;
    ok = ok && dyn_.forward_dynamics(tq_, tv_, tau, k3v_);
    k3q_ = tv_;
    tq_ = q_ + h * k3q_;
    tv_ = qd_ + h * k3v_;
    ok = ok && dyn_.forward_dynamics(tq_, tv_, tau, k4v_);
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
  }
  return true;
}

}  // namespace densort
