// densort/inverse_model.hpp — the controller's estimate of the inverse dynamics,
//   tau_hat = f_hat(q, qd, qdd) = M_hat(q) qdd + N_hat(q, qd).
//
// Control laws 1–3 use the rigid-body model (RigidBodyInverseModel); law 4
// (§5.1, §7.3) replaces it by a learned network implementing the same
// interface. Implementations are RT-safe: noexcept, no allocation.
#pragma once

#include "densort/dynamics.hpp"
#include "densort/types.hpp"

namespace densort {

class InverseModel {
 public:
  virtual ~InverseModel() = default;
  virtual int dof() const noexcept = 0;
  /// tau_hat [N m] for the state (q, qd) and acceleration qdd. RT-safe.
  virtual void tau(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& out) noexcept = 0;
};

/// f_hat from a rigid-body model: one recursive Newton–Euler call, since
/// M_hat u + N_hat = rne_hat(q, qd, u) (2.1).
class RigidBodyInverseModel final : public InverseModel {
 public:
  explicit RigidBodyInverseModel(RobotModel model) : dyn_(std::move(model)) {}
  int dof() const noexcept override { return dyn_.dof(); }
  void tau(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& out) noexcept override {
    dyn_.inverse_dynamics(q, qd, qdd, out);
  }
  Dynamics& dynamics() noexcept { return dyn_; }

 private:
  Dynamics dyn_;
};

}  // namespace densort
