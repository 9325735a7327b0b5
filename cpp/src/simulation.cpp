#include "densort/simulation.hpp"
#include "densort/registry.hpp"

#include "densort/neural_model.hpp"

#include <cmath>
#include <stdexcept>

namespace densort {

namespace {
/// The law of the registry, on the scenario's model (or a network, for a law that needs one).
std::unique_ptr<Controller> build_law(const Scenario& s, ControllerKind kind, const PidGains& pid, const VsGains& vs,
                                      ModelPoint point, bool force, const std::string& network) {
  const LawInfo* law = find_law(kind);
  if (law && law->needs_network) {
    if (network.empty()) throw std::invalid_argument(std::string("simulation: ") + law->name + " needs a network file");
    std::shared_ptr<InverseModel> nn = NeuralInverseModel::load(network, s.plant.n);
    return make_controller(kind, LawArgs{nn, pid, vs, point, force});
  }
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  model->dynamics().set_payload(s.model_payload);
  return make_controller(kind, LawArgs{model, pid, vs, point, force});
}
}  // namespace

Simulation::Simulation(const Scenario& s, ControllerKind kind, const PidGains& pid, const VsGains& vs, ModelPoint point,
                       bool force_gains, const std::string& network)
    : dt_(s.dt),
      plant_(s.plant, s.payload, s.substeps, s.integrator),
      drive_(plant_, s.dt, s.quantise),
      cycle_(std::make_unique<ControlCycle>(s.plant, build_law(s, kind, pid, vs, point, force_gains, network), s.dt,
                                            s.velocity_cutoff_hz, s.velocity_order)),
      model_check_(s.model) {
  model_check_.dynamics().set_payload(s.model_payload);
  drive_.activate(0);
  drive_.set_current_noise(s.current_noise, s.current_noise_seed);
  drive_.set_delay(s.delay_cycles);
  drive_.set_encoder_noise(s.encoder_noise, s.encoder_noise_seed);
}

void Simulation::reset(const VectorJ& q_true, const VectorJ& q_ref) {
  const int n = plant_.dof();
  if (q_true.size() != n || q_ref.size() != n)
    throw std::invalid_argument("reset: q_true and q_ref need one entry per joint");
  if (!q_true.allFinite() || !q_ref.allFinite()) throw std::invalid_argument("reset: q_true and q_ref must be finite");
  plant_.reset(q_true, VectorJ::Zero(n));
  DriveState st(n);
  drive_.read(st);
  cycle_->reset(st.q, q_ref);
}

SimulationLog Simulation::run(const std::vector<Setpoint>& setpoints, double duration) {
  if (!(std::isfinite(duration) && duration > 0)) throw std::invalid_argument("run: duration must be > 0");
  const int n = plant_.dof();
  const int steps = static_cast<int>(std::llround(duration / dt_));
  SimulationLog L;
  L.n = n;
  L.steps = steps;
  for (auto* v : {&L.q, &L.qd, &L.qdd, &L.q_meas, &L.qd_est, &L.q_ref, &L.qd_ref, &L.qdd_ref, &L.tau_cmd,
                  &L.tau_applied, &L.tau_model, &L.tau_error, &L.e, &L.eps, &L.Y, &L.current})
    v->assign(static_cast<std::size_t>(steps) * n, 0.0);
  L.t.assign(steps, 0.0);
  L.saturated.assign(steps, 0);
  L.on_stop.assign(steps, 0);
  L.fault.assign(steps, 0);
  DriveState st(n);
  DriveCommand cmd(n);
  VectorJ q0(n), qd0(n), tau_hat(n);
  std::size_t next = 0;
  bool excitation_tried = excitation_ == nullptr;
  auto put = [&](std::vector<double>& v, int k, const VectorJ& x) {
    for (int i = 0; i < n; ++i) v[static_cast<std::size_t>(k) * n + i] = x(i);
  };
  for (int k = 0; k < steps; ++k) {
    const double t = k * dt_;
    while (next < setpoints.size() && setpoints[next].t <= t + 1e-12) {
      const TargetError e = cycle_->set_target(setpoints[next].q, setpoints[next].duration);
      if (e != TargetError::kNone) L.rejected.push_back(static_cast<int>(e));
      ++next;
    }
    if (!excitation_tried && t >= excitation_start_ - 1e-12) {  // as the engine does (engine.cpp)
      excitation_tried = true;
      if (!cycle_->start_excitation(*excitation_)) L.rejected.push_back(-1);
    }
    q0 = plant_.q();
    qd0 = plant_.qd();
    drive_.read(st);
    cycle_->step(st, cmd);
    const bool ok = drive_.write(cmd) == DriveResult::kOk;
    const CycleRecord& r = cycle_->record();
    L.t[k] = t;
    put(L.q, k, q0);
    put(L.qd, k, qd0);
    put(L.qdd, k, plant_.qdd());  // acceleration over this period's start (RK4 stage 1)
    put(L.q_meas, k, r.q);
    put(L.qd_est, k, r.qd);
    put(L.q_ref, k, r.q_d);
    put(L.qd_ref, k, r.qd_d);
    put(L.qdd_ref, k, r.qdd_d);
    put(L.tau_cmd, k, r.tau_cmd);
    put(L.tau_applied, k, drive_.tau_applied());
    put(L.tau_model, k, r.ctrl.tau_model);
    put(L.e, k, r.ctrl.e);
    put(L.eps, k, r.ctrl.eps);
    put(L.Y, k, r.ctrl.Y);
    put(L.current, k, r.current_cmd);
    // Torque error tau - tau_hat (§7.2): the torque that produced the plant's
    // actual motion minus the controller model's torque for the same motion.
    model_check_.tau(q0, qd0, plant_.qdd(), tau_hat);
    put(L.tau_error, k, drive_.tau_applied() - tau_hat);
    L.saturated[k] = r.saturated;
    L.on_stop[k] = static_cast<unsigned char>(plant_.on_stop());
    L.fault[k] = r.fault || !ok;
    if (!ok) {
      L.faulted = true;
      L.fault_step = k;
      L.steps = k + 1;
      break;
    }
  }
  if (L.faulted) {
    const std::size_t m = static_cast<std::size_t>(L.steps);
    for (auto* v : {&L.q, &L.qd, &L.qdd, &L.q_meas, &L.qd_est, &L.q_ref, &L.qd_ref, &L.qdd_ref, &L.tau_cmd,
                    &L.tau_applied, &L.tau_model, &L.tau_error, &L.e, &L.eps, &L.Y, &L.current})
      v->resize(m * n);
    L.t.resize(m);
    L.saturated.resize(m);
    L.on_stop.resize(m);
    L.fault.resize(m);
  }
  return L;
}

}  // namespace densort
