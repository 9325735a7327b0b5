// densort/simulation.hpp — the experiments' and sweeps' runs (the
// dissertation's §3.2 and §7, docs/experiments.md, batch runs from Python):
// the engine itself (densort/engine.hpp: the same sequencer, supervisor and
// status record as densort-engine) on the simulated plant (SimDrive), paced by
// a virtual clock (densort/pacer.hpp): lock-step and deterministic, no wall
// clock involved.
//
// Its log is the engine's status record, one sample per cycle, each field with
// the meaning it has in status_t (q is measured, qd estimated), and beside it
// what only a simulation knows: the plant's true state under its own names
// (q_true, qd_true, qdd_true), the torque that acted, and the model's error.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "densort/engine.hpp"
#include "densort/pacer.hpp"

namespace densort {

/// The supervisor's limits in a run (the engine's defaults; docs/engine.md,
/// "Supervisor"). A run that is meant to diverge (the open-loop computed
/// torque of §3.2) opens them, and says so where it does.
struct SimulationLimits {
  double position_margin = 2.0 * M_PI / 180.0;   ///< fault beyond the joint limits plus this [rad]
  double velocity_factor = 1.2;                  ///< fault above this multiple of qd_max
  double following_error = 10.0 * M_PI / 180.0;  ///< fault when |q - q_ref| exceeds this on a joint [rad]
};

/// One run: row-major logs, one row of n values per cycle (k = 0..steps-1).
struct SimulationLog {
  int n = 0, steps = 0;
  std::vector<double> t;             ///< [s] from the run's start
  std::vector<StatusSample> status;  ///< the engine's status record, one per cycle (densort/status.hpp)
  // what no robot reports: the true plant, at the start of each period
  std::vector<double> q_true, qd_true;  ///< [rad], [rad/s]
  std::vector<double> qdd_true;         ///< [rad/s^2] over the period's start (RK4 stage 1)
  std::vector<double> tau_applied;      ///< the torque that acted over the period (after the drive's clamp) [N m]
  std::vector<double> tau_model;        ///< the controller's model torque
  std::vector<double> tau_error;        ///< tau_applied - tau_hat of the same motion (§7.2) [N m]
  std::vector<double> eps;              ///< the PID's integral state
  std::vector<unsigned char> on_stop;   ///< joints on a hard stop after the cycle's step (bit i = joint i+1)
  std::vector<std::string> rejected;    ///< the run's refused setpoints and excitation, in order, with the reason
  bool faulted = false;                 ///< the supervisor latched FAULT or ESTOP
  int fault_step = -1;                  ///< the first cycle it was latched in
};

class Simulation {
 public:
  /// `network`: weight file of the learned f_hat, required for ControllerKind::kNnVs.
  Simulation(const Scenario& scenario, ControllerKind kind, const PidGains& pid, const VsGains& vs,
             ModelPoint point = ModelPoint::kActual, bool force_gains = false, const std::string& network = "",
             const SimulationLimits& limits = {});

  /// True initial state q_true (at rest) and the reference's initial hold
  /// q_ref; the supervisor starts HOLDING. Needed before the first run().
  void reset(const VectorJ& q_true, const VectorJ& q_ref);
  /// Run `duration` seconds; setpoints apply at the first cycle with t >= s.t
  /// (the engine's schedule). Throws StateError before reset().
  SimulationLog run(const std::vector<Setpoint>& setpoints, double duration);
  /// Identification: play `e` from time `start` [s] of the next run() (the
  /// engine's `excitation:` config field); null clears it. Not owned.
  void set_excitation(ExcitationTrajectory* e, double start) noexcept {
    excitation_ = e;
    excitation_start_ = start;
  }

  Engine& engine() noexcept { return *engine_; }
  Plant& plant() noexcept { return engine_->plant(); }
  ControlCycle& cycle() noexcept { return engine_->cycle(); }

 private:
  void start_log(SimulationLog& L, int steps) const;
  void record_step(SimulationLog& L, int k, const VectorJ& q0, const VectorJ& qd0);
  void collect_refusals(SimulationLog& L, std::size_t& seen, bool& excitation_seen) const;

  std::unique_ptr<Engine> engine_;
  SimDrive* drive_;
  VirtualPacer pacer_;
  RigidBodyInverseModel model_check_;  // the controller's model, for tau - tau_hat
  VectorJ tau_hat_;
  ExcitationTrajectory* excitation_ = nullptr;
  double excitation_start_ = 0.0;
};

}  // namespace densort
