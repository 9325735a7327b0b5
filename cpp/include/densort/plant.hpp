// densort/plant.hpp — the simulated VP6242: the "true" robot of a scenario.
//
// Its own model (Dynamics with payload and smooth Coulomb friction), state
// (q, qd) and an explicit 4th-order Runge–Kutta integrator with `substeps`
// steps per control period (the dissertation's semi-implicit Euler step (2.3)
// is the floor; RK4 at 0.25 ms keeps the stiff smooth-Coulomb term stable).
// The torque is held constant over the period (zero-order hold, as a 1 kHz
// current command is). RT-safe after construction.
//
// Hard stops at the joint limits [q_min, q_max] of the model (the drive
// file's position limits). Contact model: rigid, perfectly inelastic
// (restitution 0), frictionless unilateral joint stops, docs/model.md:
//  - impact: a joint that reaches its stop at the end of a sub-step is put
//    on it, and an impulse p on the stopped joints S removes their velocity
//    into the stop, qd+ = qd- + M^-1 S p with (M^-1)_SS p = -qd-_S, so the
//    coupled joints' velocities change as the true inertia says;
//  - resting contact: while a joint is on its stop and the free acceleration
//    qdd_f = M^-1 (tau - N) (2.2) points into it, the stop supplies the torque
//    lambda_S that holds it there, qdd = qdd_f + M^-1 S lambda with
//    qdd_S = 0 (Gauss's principle of least constraint), lambda pushing away
//    from the stop only (an active set, re-solved until every lambda does);
//  - release: the stop pulls never, so a torque away from it frees the joint.
// No reported state lies beyond a stop. Costs nothing while no joint touches one.
#pragma once

#include "densort/dynamics.hpp"
#include "densort/types.hpp"

namespace densort {

class Plant {
 public:
  Plant(RobotModel true_model, const RigidBody& payload, int substeps = 4);

  int dof() const noexcept { return dyn_.dof(); }
  /// Set the state; a position beyond a stop is put on the stop. RT-safe.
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
  /// Acceleration at the start of the last step [rad/s^2] (stop torques included).
  const VectorJ& qdd() const noexcept { return qdd_; }
  bool faulted() const noexcept { return faulted_; }
  Dynamics& dynamics() noexcept { return dyn_; }
  const Dynamics& dynamics() const noexcept { return dyn_; }
  /// The stops [rad] (the model's joint limits).
  const VectorJ& stop_min() const noexcept { return lo_; }
  const VectorJ& stop_max() const noexcept { return hi_; }
  /// Number of impacts on a stop since reset() (a joint arriving at one).
  long stop_impacts() const noexcept { return impacts_; }
  /// Joints resting on a stop at the end of the last step (bit i = joint i+1).
  unsigned on_stop() const noexcept { return on_stop_; }

 private:
  /// qdd = M^-1 (tau - N) with the resting-contact torques of the stops. False if not finite.
  bool acceleration(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, VectorJ& qdd) noexcept;
  /// Minv_ = M(q)^-1. False if M is not positive definite.
  bool inverse_mass(const VectorJ& q) noexcept;
  /// Put joints beyond a stop on it and apply the inelastic impact impulse.
  void impact() noexcept;
  /// Joints i in `mask` (bit i) get z_i = 0 through M^-1 S x: solves
  /// (M^-1)_SS x = -z_S and adds M^-1 S x to z; leaves x in x_.
  void constrain(unsigned mask, VectorJ& z) noexcept;
  /// +1 if joint i is on/over its upper stop, -1 lower, 0 free.
  int side(const VectorJ& q, int i) const noexcept {
    if (q(i) >= hi_(i)) return 1;
    if (q(i) <= lo_(i)) return -1;
    return 0;
  }

  Dynamics dyn_;
  int substeps_;
  VectorJ q_, qd_, qdd_;
  VectorJ k1q_, k1v_, k2q_, k2v_, k3q_, k3v_, k4q_, k4v_, tq_, tv_;
  VectorJ lo_, hi_, x_, rhs_, free_;
  MatrixJ M_, L_, Minv_, Mss_, Lss_;
  long impacts_ = 0;
  unsigned on_stop_ = 0;
  bool faulted_ = false;
};

}  // namespace densort
