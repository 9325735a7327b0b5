// densort/plant.hpp — the simulated VP6242: the "true" robot of a scenario.
//
// Its own model (Dynamics with payload and smooth Coulomb friction), state
// (q, qd) and an explicit 4th-order Runge–Kutta integrator with `substeps`
// steps per control period (the dissertation's semi-implicit Euler step (2.3)
// is the floor; RK4 at 0.25 ms keeps the stiff smooth-Coulomb term stable).
// The torque is held constant over the period (zero-order hold, as a 1 kHz
// current command is). RT-safe after construction.
#pragma once

#include "densort/dynamics.hpp"
#include "densort/types.hpp"

namespace densort {

class Plant {
 public:
  Plant(RobotModel true_model, const RigidBody& payload, int substeps = 4);

  int dof() const noexcept { return dyn_.dof(); }
  /// Set the state. RT-safe.
  void reset(const VectorJ& q, const VectorJ& qd) noexcept;
  /// Integrate over dt with joint torque tau held. Returns false, and latches
  /// faulted(), if the state would become non-finite (the state is kept at its
  /// last finite value). RT-safe.
  bool step(const VectorJ& tau, double dt) noexcept;
  /// Brakes engaged: the joints stop where they are (velocity zero). RT-safe.
  void brake() noexcept {
    qd_.setZero();
    qdd_.setZero();
  }

  const VectorJ& q() const noexcept { return q_; }
  const VectorJ& qd() const noexcept { return qd_; }
  /// Acceleration at the start of the last step [rad/s^2].
  const VectorJ& qdd() const noexcept { return qdd_; }
  bool faulted() const noexcept { return faulted_; }
  Dynamics& dynamics() noexcept { return dyn_; }

 private:
  Dynamics dyn_;
  int substeps_;
  VectorJ q_, qd_, qdd_;
  VectorJ k1q_, k1v_, k2q_, k2v_, k3q_, k3v_, k4q_, k4v_, tq_, tv_;
  bool faulted_ = false;
};

}  // namespace densort
