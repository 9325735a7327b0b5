#include "densort/simulation.hpp"

#include <cmath>

#include "densort/error.hpp"
#include "densort/registry.hpp"

namespace densort {

namespace {

/// The engine's config for a run: the scenario on the simulated plant, one law (no switching), the supervisor's limits.
EngineConfig simulation_config(const Scenario& s, ControllerKind kind, const PidGains& pid, const VsGains& vs,
                               ModelPoint point, bool force, const std::string& network, const SimulationLimits& lim) {
  const LawInfo* law = find_law(kind);
  if (law && law->needs_network && network.empty())
    throw ConfigError(std::string("simulation: ") + law->name + " needs a network file");
  EngineConfig c;
  c.source = "simulation";
  c.scenario = s;
  c.pid = pid;
  c.vs = vs;
  c.force_gains = c.allow_force = force;
  c.controller = kind;
  c.point = point;
  c.network = network;
  c.start_q = 0.5 * (s.plant.q_min() + s.plant.q_max());  // until reset()
  c.position_margin = lim.position_margin;
  c.velocity_factor = lim.velocity_factor;
  c.following_error = VectorJ::Constant(s.plant.n, lim.following_error);
  c.switchable = false;
  return c;
}

}  // namespace

Simulation::Simulation(const Scenario& s, ControllerKind kind, const PidGains& pid, const VsGains& vs, ModelPoint point,
                       bool force_gains, const std::string& network, const SimulationLimits& limits)
    : engine_(std::make_unique<Engine>(simulation_config(s, kind, pid, vs, point, force_gains, network, limits),
                                       Engine::DriveStart::kDeferred)),
      drive_(static_cast<SimDrive*>(&engine_->drive())),
      pacer_(s.dt),
      model_check_(s.model),
      tau_hat_(s.plant.n) {
  model_check_.dynamics().set_payload(s.model_payload);
}

void Simulation::reset(const VectorJ& q_true, const VectorJ& q_ref) { engine_->restart(q_true, q_ref); }

void Simulation::start_log(SimulationLog& L, int steps) const {
  const int n = engine_->dof();
  L.n = n;
  L.steps = steps;
  for (auto* v : {&L.q_true, &L.qd_true, &L.qdd_true, &L.tau_applied, &L.tau_model, &L.tau_error, &L.eps})
    v->assign(static_cast<std::size_t>(steps) * n, 0.0);
  L.t.assign(steps, 0.0);
  L.status.assign(steps, StatusSample{});
  L.on_stop.assign(steps, 0);
}

void Simulation::record_step(SimulationLog& L, int k, const VectorJ& q0, const VectorJ& qd0) {
  const int n = L.n;
  auto put = [&](std::vector<double>& v, const VectorJ& x) {
    for (int i = 0; i < n; ++i) v[static_cast<std::size_t>(k) * n + i] = x(i);
  };
  const Plant& plant = engine_->plant();
  const CycleRecord& r = engine_->cycle().record();
  (void)engine_->pop_status(L.status[k]);  // the cycle's one sample (the ring stays empty)
  put(L.q_true, q0);
  put(L.qd_true, qd0);
  put(L.qdd_true, plant.qdd());  // acceleration over this period's start (RK4 stage 1)
  put(L.tau_applied, drive_->tau_applied());
  put(L.tau_model, r.ctrl.tau_model);
  put(L.eps, r.ctrl.eps);
  // Torque error tau - tau_hat (§7.2): the torque that produced the plant's
  // actual motion minus the controller model's torque for the same motion.
  model_check_.tau(q0, qd0, plant.qdd(), tau_hat_);
  put(L.tau_error, drive_->tau_applied() - tau_hat_);
  L.on_stop[k] = static_cast<unsigned char>(plant.on_stop());
  const auto state = static_cast<SupervisorState>(L.status[k].state);
  if (!L.faulted && (state == SupervisorState::kFault || state == SupervisorState::kEstop)) {
    L.faulted = true;
    L.fault_step = k;
  }
}

void Simulation::collect_refusals(SimulationLog& L, std::size_t& seen, bool& excitation_seen) const {
  for (; seen < engine_->schedule_taken(); ++seen)
    if (const Reason r = engine_->schedule_outcomes()[seen]; r != Reason::kNone)
      L.rejected.push_back(std::string("setpoint ") + std::to_string(seen) + " refused: " + to_string(r));
  if (!excitation_seen && engine_->excitation_refused()) {
    excitation_seen = true;
    L.rejected.push_back("excitation refused: the reference was not at rest at its start");
  }
}

SimulationLog Simulation::run(const std::vector<Setpoint>& setpoints, double duration) {
  if (!(std::isfinite(duration) && duration > 0)) throw ConfigError("run: duration must be > 0");
  if (!engine_->drive_active()) throw StateError("Simulation::run: reset() the plant first");
  for (const Setpoint& sp : setpoints)
    if (sp.q.size() != engine_->dof()) throw ConfigError("run: a setpoint needs one entry per joint");
  const int steps = static_cast<int>(std::llround(duration / engine_->dt()));
  SimulationLog L;
  start_log(L, steps);
  engine_->set_schedule(setpoints);
  engine_->set_excitation(excitation_, excitation_start_);
  pacer_.start();
  VectorJ q0, qd0;
  std::size_t seen = 0;
  bool excitation_seen = false;
  for (int k = 0; k < steps; ++k) {
    q0 = engine_->plant().q();
    qd0 = engine_->plant().qd();
    run_paced_cycle(*engine_, pacer_, k);
    L.t[k] = k * engine_->dt();
    record_step(L, k, q0, qd0);
    collect_refusals(L, seen, excitation_seen);
  }
  engine_->set_excitation(nullptr, 0.0);
  return L;
}

}  // namespace densort
