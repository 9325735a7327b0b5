// The engine's assembly and its I/O side: construction, the drive's
// lifecycle, the submit_*() hand-offs the I/O thread calls. The RT cycle
// itself is engine_cycle.cpp.
#include "densort/engine.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "densort/drives/bcap_drive.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/error.hpp"
#include "densort/registry.hpp"

namespace densort {

namespace {

SupervisorLimits supervisor_limits(const EngineConfig& cfg) {
  const RobotModel& p = cfg.scenario.plant;
  return SupervisorLimits{
      p.q_min(),
      p.q_max(),
      p.qd_max(),
      cfg.position_margin,
      cfg.velocity_factor,
      cfg.following_error.size() == p.n ? cfg.following_error : VectorJ(VectorJ::Constant(p.n, 10.0 * M_PI / 180.0))};
}

}  // namespace

Engine::Engine(const EngineConfig& cfg, DriveStart start)
    : n_(cfg.scenario.plant.n),
      dt_(cfg.scenario.dt),
      cfg_(cfg),
      plant_(cfg.scenario.plant, cfg.scenario.payload, cfg.scenario.substeps, cfg.scenario.integrator),
      sup_(supervisor_limits(cfg)),
      st_(cfg.scenario.plant.n),
      cmd_(cfg.scenario.plant.n),
      q_min_(cfg.scenario.plant.q_min()),
      q_max_(cfg.scenario.plant.q_max()),
      target_buf_(cfg.scenario.plant.n),
      rt_pid_(cfg.pid),
      rt_vs_(cfg.vs),
      schedule_outcome_(cfg.schedule.size(), Reason::kNone),
      tau_per_amp_(cfg.scenario.plant.n) {
  check_controller_for_drive(cfg, cfg.source.empty() ? "engine config" : cfg.source);
  for (int i = 0; i < n_; ++i)
    tau_per_amp_(i) = cfg.scenario.plant.drive[i].gear_ratio * cfg.scenario.plant.drive[i].torque_constant;
  build_drive();
  build_laws();
  if (!cfg.excitation.empty()) {
    excitation_owned_ = std::make_unique<ExcitationTrajectory>(ExcitationTrajectory::load(cfg.excitation, n_));
    set_excitation(excitation_owned_.get(), cfg.excitation_start);
  }
  plant_.reset(cfg.start_q, VectorJ::Zero(n_));
  // the drive's lifecycle: configured above (no connection), activated now or by the caller
  if (start == DriveStart::kNow) activate_drive();
}

void Engine::build_drive() {
  const Scenario& s = cfg_.scenario;
  switch (cfg_.drive.kind) {
    case DriveKind::kSim: {
      auto sim = std::make_unique<SimDrive>(plant_, s.dt, s.quantise);
      sim->set_current_noise(s.current_noise, s.current_noise_seed);
      sim->set_delay(s.delay_cycles);
      sim->set_encoder_noise(s.encoder_noise, s.encoder_noise_seed);
      drive_ = std::move(sim);
      break;
    }
    case DriveKind::kStream: {
      StreamDriveConfig sc = cfg_.drive.stream;
      sc.torque_per_amp = tau_per_amp_;  // the drive turns torque into its wire's current, i = tau / (G Kt)
      drive_ = std::make_unique<StreamDrive>(sc, n_);
      break;
    }
    case DriveKind::kBcap: drive_ = std::make_unique<BcapDrive>(cfg_.drive.bcap, n_); break;
  }
}

void Engine::build_laws() {
  // One assembly: every registered law that claims this drive's command
  // interface (only the config's with `switchable` off), on the controller's
  // model (or the network, for a law that needs one and only when the config names one).
  const EngineConfig& cfg = cfg_;
  auto model = std::make_shared<RigidBodyInverseModel>(cfg.scenario.model);
  model->dynamics().set_payload(cfg.scenario.model_payload);
  std::shared_ptr<InverseModel> nn_view;
  if (!cfg.network.empty()) {
    nn_initial_ = NeuralInverseModel::load(cfg.network, n_);
    // Not owning (no-op deleter): the engine frees NN models itself, off the RT thread.
    nn_view = std::shared_ptr<InverseModel>(nn_initial_.get(), [](InverseModel*) {});
  }
  auto make = [&](const LawInfo& law) {
    auto c = law.make(LawArgs{law.needs_network ? nn_view : std::shared_ptr<InverseModel>(model), cfg.pid, cfg.vs,
                              cfg.point, cfg.force_gains});
    c->set_half_step_prediction(cfg.half_step_prediction);  // false: the textbook laws (3.1), (3.5)
    return c;
  };
  const LawInfo* first = find_law(cfg.controller);
  if (!first) throw ConfigError("engine config: unknown controller");
  if (first->needs_network && !nn_view) throw ConfigError(std::string(first->name) + " needs a network file");
  cycle_ = std::make_unique<ControlCycle>(cfg.scenario.plant, make(*first), dt_, cfg.scenario.velocity_cutoff_hz,
                                          cfg.scenario.velocity_order);
  cycle_->follow_drive_clock(drive_->clocked());
  cycle_->set_motion_limits(cfg.motion_limit_factor, cfg.setpoint_policy);
  if (!cfg.switchable) return;
  for (const LawInfo& law : laws())
    if (law.id != cfg.controller && law.claims == drive_->interface() && (!law.needs_network || nn_view))
      cycle_->add_controller(make(law));
}

void Engine::activate_drive() {
  if (activated_) throw StateError("Engine::activate_drive: the drive is already active");
  drive_->activate(cfg_.drive.kind == DriveKind::kStream ? cfg_.drive.stream.connect_timeout
                                                         : cfg_.drive.bcap.call_timeout * 20);
  drive_->read(st_);
  st_.fresh = true;
  // The sim plant starts at start_q; a remote robot is where it is.
  cycle_->reset(st_.q, cfg_.drive.kind == DriveKind::kSim ? cfg_.start_q : st_.q);
  activated_ = true;
}

void Engine::restart(const VectorJ& q_true, const VectorJ& q_ref) {
  if (cfg_.drive.kind != DriveKind::kSim) throw StateError("Engine::restart: only the simulated plant (drive sim)");
  if (q_true.size() != n_ || q_ref.size() != n_) throw ConfigError("reset: q_true and q_ref need one entry per joint");
  if (!q_true.allFinite() || !q_ref.allFinite()) throw ConfigError("reset: q_true and q_ref must be finite");
  plant_.reset(q_true, VectorJ::Zero(n_));
  if (!activated_) drive_->activate(0);
  drive_->read(st_);
  st_.fresh = true;
  cycle_->reset(st_.q, q_ref);
  sup_ = Supervisor(supervisor_limits(cfg_));
  have_last_target_ = false;
  activated_ = true;
}

void Engine::set_schedule(std::vector<Setpoint> schedule) {
  cfg_.schedule = std::move(schedule);
  schedule_outcome_.assign(cfg_.schedule.size(), Reason::kNone);
  next_sched_ = 0;
}

void Engine::set_excitation(ExcitationTrajectory* e, double start) noexcept {
  excitation_ = e;
  excitation_start_ = start;
  excitation_tried_ = excitation_refused_ = false;
}

Engine::~Engine() {
  InverseModel* m = nullptr;
  while (nn_retired_.pop(m))
    if (m != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(m);
  delete nn_pending_.exchange(nullptr);
  if (Controller* c = cycle_ ? cycle_->controller(ControllerKind::kNnVs) : nullptr)
    if (c->model() != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(c->model());
}

Reason Engine::submit_network(Requester who, const std::string& path) {
  InverseModel* old = nullptr;
  while (nn_retired_.pop(old))
    if (old != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(old);
  // no NN + VS law to swap into: the config named no network (docs/nn.md)
  if (!cycle_->has_controller(ControllerKind::kNnVs)) return refuse(Reason::kNoNetworkLaw), Reason::kNoNetworkLaw;
  std::unique_ptr<NeuralInverseModel> m;
  try {
    m = NeuralInverseModel::load(path, n_);  // a regular file of at most 16 MB (yaml_load_file)
  } catch (const std::exception&) {
    return refuse(Reason::kBadNetwork), Reason::kBadNetwork;
  }
  // Time it before it may run in the loop: the median of 200 evaluations on
  // states spread over the workspace must stay within the budget.
  {
    VectorJ q(n_), qd(n_), qdd(n_), tau(n_);
    std::vector<double> us;
    us.reserve(200);
    for (int k = 0; k < 200; ++k) {
      for (int i = 0; i < n_; ++i) {
        const double u = std::sin(0.37 * k + 1.3 * i);
        q(i) = q_min_(i) + 0.5 * (1 + u) * (q_max_(i) - q_min_(i));
        qd(i) = u;
        qdd(i) = 3 * std::cos(0.11 * k + i);
      }
      timespec a, b;
      clock_gettime(CLOCK_MONOTONIC, &a);
      m->tau(q, qd, qdd, tau);
      clock_gettime(CLOCK_MONOTONIC, &b);
      us.push_back((b.tv_sec - a.tv_sec) * 1e6 + (b.tv_nsec - a.tv_nsec) * 1e-3);
      if (!tau.allFinite()) return refuse(Reason::kBadNetwork), Reason::kBadNetwork;
    }
    std::nth_element(us.begin(), us.begin() + 100, us.end());
    if (us[100] > cfg_.network_budget_us) return refuse(Reason::kNetworkTooSlow), Reason::kNetworkTooSlow;
  }
  // Hand over: one pending model at a time; the RT thread takes it on its next
  // cycle (at most ~2 periods; 0.5 s bounds a stopped loop).
  for (int k = 0; k < 5000 && nn_pending_.load(std::memory_order_acquire); ++k) usleep(100);
  if (nn_pending_.load(std::memory_order_acquire)) return refuse(Reason::kNotAllowedNow), Reason::kNotAllowedNow;
  nn_pending_client_.store(who.client_id, std::memory_order_relaxed);
  nn_pending_seq_.store(who.seq, std::memory_order_relaxed);
  nn_pending_.store(m.release(), std::memory_order_release);
  accepted_.fetch_add(1);
  return Reason::kNone;
}

void Engine::refuse(Reason r) noexcept {
  last_refusal_.store(static_cast<std::int32_t>(r));
  refusals_.fetch_add(1);
}

Reason Engine::submit_setpoint(Requester who, const double* q, int n, double duration) noexcept {
  if (n != n_) return refuse(Reason::kWrongJointCount), Reason::kWrongJointCount;
  SetpointIn s{};
  s.who = who;
  for (int i = 0; i < n_; ++i) {
    if (!std::isfinite(q[i])) return refuse(Reason::kNotFinite), Reason::kNotFinite;
    if (q[i] < q_min_(i) || q[i] > q_max_(i)) return refuse(Reason::kOutOfLimits), Reason::kOutOfLimits;
    s.q[i] = q[i];
  }
  if (!std::isfinite(duration)) return refuse(Reason::kNotFinite), Reason::kNotFinite;
  if (!(duration > 0.0 && duration <= 3600.0)) return refuse(Reason::kBadDuration), Reason::kBadDuration;
  if (stop_requested_.load()) return refuse(Reason::kShuttingDown), Reason::kShuttingDown;
  s.duration = duration;
  if (!setpoints_.push(s)) return refuse(Reason::kQueueFull), Reason::kQueueFull;
  accepted_.fetch_add(1);
  return Reason::kNone;
}

Reason Engine::submit_gains(Requester who, const PidGains& pid, const VsGains& vs, bool force) {
  Controller* vs_law = cycle_->controller(ControllerKind::kCtPidVs);             // the law that checks both gain sets
  if (!vs_law) return refuse(Reason::kNotOnThisDrive), Reason::kNotOnThisDrive;  // position-only drive
  if (force && !cfg_.allow_force) return refuse(Reason::kForceNotPermitted), Reason::kForceNotPermitted;
  try {
    vs_law->check_gains(pid, vs, force, &cfg_.gain_limits);
  } catch (const std::invalid_argument&) {
    return refuse(Reason::kBadGains), Reason::kBadGains;
  }
  GainsIn g{};
  g.who = who;
  pack_gains(pid, vs, n_, g);
  if (!gains_.push(g)) return refuse(Reason::kQueueFull), Reason::kQueueFull;
  accepted_.fetch_add(1);
  return Reason::kNone;
}

Reason Engine::submit_command(Requester who, int command, int controller) noexcept {
  if (command < 1 || command > 5) return refuse(Reason::kUnknownCommand), Reason::kUnknownCommand;
  if (command == static_cast<int>(Command::kEstop)) {  // never queued: the stop path
    (void)request_estop();
    accepted_.fetch_add(1);
    return Reason::kNone;
  }
  if (command == static_cast<int>(Command::kSelectController)) {
    const LawInfo* law = find_law(static_cast<ControllerKind>(controller));
    if (!law) return refuse(Reason::kUnknownController), Reason::kUnknownController;
    // a torque law on a position-only drive (b-CAP), or position on a torque drive
    if (law->claims != drive_->interface()) return refuse(Reason::kNotOnThisDrive), Reason::kNotOnThisDrive;
    if (!cycle_->has_controller(static_cast<ControllerKind>(controller)))
      return refuse(Reason::kUnknownController), Reason::kUnknownController;
  }
  const CommandIn c{who, static_cast<std::int8_t>(command), static_cast<std::int8_t>(controller)};
  if (!commands_.push(c)) return refuse(Reason::kQueueFull), Reason::kQueueFull;
  accepted_.fetch_add(1);
  return Reason::kNone;
}

}  // namespace densort
