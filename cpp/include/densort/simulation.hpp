// densort/simulation.hpp — lock-step, deterministic closed-loop simulation at
// the control rate: SimDrive (plant) + ControlCycle, for the experiments of
// the dissertation's experiments (§3.2, §7) and for batch runs from Python. No wall clock is involved.
#pragma once

#include <memory>
#include <vector>

#include <string>
#include "densort/control_cycle.hpp"
#include "densort/scenario.hpp"

namespace densort {

/// A target handed to the trajectory generator at time t [s].
struct Setpoint {
  double t = 0.0;
  VectorJ q;              ///< target [rad]
  double duration = 2.0;  ///< move duration [s]
};

/// Row-major logs, one row of n values per cycle (k = 0..steps-1).
struct SimulationLog {
  int n = 0, steps = 0;
  std::vector<double> t;
  std::vector<double> q, qd, qdd, q_meas, qd_est, q_ref, qd_ref, qdd_ref;  // q, qd, qdd: the plant's true state
  std::vector<double> tau_cmd, tau_applied, tau_model, tau_error, e, eps, Y, current;
  std::vector<unsigned char> saturated, fault;
  std::vector<unsigned char> on_stop;  ///< joints on a hard stop after the cycle's step (bit i = joint i+1)
  std::vector<int> rejected;           ///< TargetError codes of refused setpoints, in order
  bool faulted = false;
  int fault_step = -1;
};

class Simulation {
 public:
  /// `network`: weight file of the learned f_hat, required for ControllerKind::kNnVs.
  Simulation(const Scenario& scenario, ControllerKind kind, const PidGains& pid, const VsGains& vs,
             ModelPoint point = ModelPoint::kActual, bool force_gains = false, const std::string& network = "");

  /// True initial state q_true (at rest) and the reference's initial hold q_ref.
  void reset(const VectorJ& q_true, const VectorJ& q_ref);
  /// Run `duration` seconds; setpoints apply at the first cycle with t >= s.t.
  SimulationLog run(const std::vector<Setpoint>& setpoints, double duration);
  /// Identification: play `e` from time `start` [s] of the next run() (the
  /// engine's `excitation:` config field); null clears it. Not owned.
  void set_excitation(ExcitationTrajectory* e, double start) noexcept {
    excitation_ = e;
    excitation_start_ = start;
  }

  Plant& plant() noexcept { return plant_; }
  ControlCycle& cycle() noexcept { return *cycle_; }

 private:
  double dt_;
  Plant plant_;
  SimDrive drive_;
  std::unique_ptr<ControlCycle> cycle_;
  RigidBodyInverseModel model_check_;  // the controller's model, for tau - tau_hat
  ExcitationTrajectory* excitation_ = nullptr;
  double excitation_start_ = 0.0;
};

}  // namespace densort
