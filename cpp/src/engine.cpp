#include "densort/engine.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

#include "yaml_util.hpp"

namespace densort {

namespace {

constexpr double kDeg = M_PI / 180.0;

ControllerKind parse_kind(const std::string& s, const std::string& where) {
  if (s == "ct") return ControllerKind::kComputedTorque;
  if (s == "ctpid") return ControllerKind::kCtPid;
  if (s == "ctpid_vs") return ControllerKind::kCtPidVs;
  if (s == "nn_vs") return ControllerKind::kNnVs;
  if (s == "position") return ControllerKind::kPosition;
  throw std::invalid_argument(where + ": field 'controller': unknown controller '" + s +
                              "' (ct, ctpid, ctpid_vs, nn_vs, position)");
}

void parse_drive_node(const YAML::Node& root, const std::string& path, DriveConfig& d) {
  using namespace detail;
  const YAML::Node n = root["drive"];
  if (!n) return;
  if (!n.IsMap()) yaml_fail(path, "drive", "expected a mapping {type: sim|stream|bcap, ...}", &n);
  const std::string type = yaml_string(n, "type", path, "drive.type", false, "sim");
  if (type == "sim") d.kind = DriveKind::kSim;
  else if (type == "stream") d.kind = DriveKind::kStream;
  else if (type == "bcap") d.kind = DriveKind::kBcap;
  else yaml_fail(path, "drive.type", "expected sim, stream or bcap", &n);
  const std::string tr = yaml_string(n, "transport", path, "drive.transport", false, "udp");
  try {
    d.stream.transport = d.bcap.transport = parse_transport(tr);
  } catch (const std::invalid_argument& e) {
    yaml_fail(path, "drive.transport", e.what(), &n);
  }
  const std::string host = yaml_string(n, "host", path, "drive.host", false, "127.0.0.1");
  d.stream.host = d.bcap.host = host;
  const double port = yaml_double(n, "port", path, "drive.port", false, d.kind == DriveKind::kBcap ? 5007 : 5010);
  if (!(port >= 1 && port <= 65535 && port == std::floor(port))) yaml_fail(path, "drive.port", "must be 1..65535", &n);
  d.stream.port = d.bcap.port = static_cast<int>(port);
  const double misses = yaml_double(n, "max_misses", path, "drive.max_misses", false, 10);
  if (!(misses >= 1 && misses <= 1000)) yaml_fail(path, "drive.max_misses", "must be 1..1000 cycles", &n);
  d.stream.max_misses = d.bcap.max_misses = static_cast<int>(misses);
  d.stream.connect_timeout = yaml_double(n, "connect_timeout_s", path, "drive.connect_timeout_s", false, 5.0);
  if (!(d.stream.connect_timeout > 0 && d.stream.connect_timeout <= 60))
    yaml_fail(path, "drive.connect_timeout_s", "must be in (0, 60] s", &n);
  const std::string mode = yaml_string(n, "mode", path, "drive.mode", false, "0x102");
  char* end = nullptr;
  const long m = std::strtol(mode.c_str(), &end, 0);
  if (!end || *end || (m != 0x002 && m != 0x102 && m != 0x202))
    yaml_fail(path, "drive.mode", "slave mode must be 0x002, 0x102 or 0x202 (joint, modes 0/1/2)", &n);
  d.bcap.mode = static_cast<std::int32_t>(m);
  d.bcap.float32 = n["float32"] ? n["float32"].as<bool>() : true;
  const double period = yaml_double(n, "period_ms", path, "drive.period_ms", false, 1.0);
  if (period != 1.0 && period != 8.0) yaml_fail(path, "drive.period_ms", "b-CAP slave cycle: 1 (RC7M) or 8 (RC8) ms", &n);
  d.bcap.period_cycles = static_cast<int>(period);  // the engine runs at 1 ms
  for (auto [key, dst] : {std::pair<const char*, VectorJ*>{"servo_kp", &d.stream.kp}, {"servo_ki", &d.stream.ki},
                          {"servo_kd", &d.stream.kd}}) {
    const auto v = yaml_vector(n, key, path, std::string("drive.") + key, 6, false);
    if (!v.empty()) *dst = Eigen::Map<const Eigen::VectorXd>(v.data(), 6);
  }
}

/// `excitation: {file: FILE, start_s: T}` (identification, docs/identification.md):
/// the file must load, and its reference must stay inside the joint and velocity limits.
void parse_excitation_node(const YAML::Node& root, const std::string& path, EngineConfig& c) {
  using namespace detail;
  const YAML::Node n = root["excitation"];
  if (!n) return;
  if (!n.IsMap()) yaml_fail(path, "excitation", "expected a mapping {file, start_s}", &n);
  c.excitation = resolve_path(yaml_string(n, "file", path, "excitation.file"), path);
  c.excitation_start = yaml_double(n, "start_s", path, "excitation.start_s", false, 0.0);
  if (!(c.excitation_start >= 0.0)) yaml_fail(path, "excitation.start_s", "must be >= 0 s", &n);
  const RobotModel& robot = c.scenario.plant;
  try {
    const ExcitationTrajectory e = ExcitationTrajectory::load(c.excitation, robot.n);
    const std::string bad = e.check_limits(robot.q_min(), robot.q_max(), robot.qd_max(), c.scenario.dt);
    if (!bad.empty()) throw std::invalid_argument(c.excitation + ": " + bad);
  } catch (const std::invalid_argument& e) {
    yaml_fail(path, "excitation.file", e.what(), &n);
  }
}

}  // namespace

void parse_drive_url(const std::string& url, DriveConfig& d) {
  if (url == "sim") {
    d.kind = DriveKind::kSim;
    return;
  }
  const auto sep = url.find("://");
  const auto plus = url.find('+');
  const auto colon = url.rfind(':');
  if (sep == std::string::npos || plus == std::string::npos || plus > sep || colon <= sep + 3)
    throw std::invalid_argument("drive '" + url + "': expected sim, stream+udp://HOST:PORT, stream+tcp://..., bcap+udp://... or bcap+tcp://...");
  const std::string kind = url.substr(0, plus), tr = url.substr(plus + 1, sep - plus - 1);
  const std::string host = url.substr(sep + 3, colon - sep - 3), port_s = url.substr(colon + 1);
  if (kind == "stream") d.kind = DriveKind::kStream;
  else if (kind == "bcap") d.kind = DriveKind::kBcap;
  else throw std::invalid_argument("drive '" + url + "': kind must be stream or bcap");
  d.stream.transport = d.bcap.transport = parse_transport(tr);
  char* end = nullptr;
  const long port = std::strtol(port_s.c_str(), &end, 10);
  if (port_s.empty() || !end || *end || port < 1 || port > 65535)
    throw std::invalid_argument("drive '" + url + "': port must be 1..65535");
  d.stream.host = d.bcap.host = host;
  d.stream.port = d.bcap.port = static_cast<int>(port);
}

void check_controller_for_drive(const EngineConfig& c, const std::string& where) {
  const bool position_drive = c.drive.kind == DriveKind::kBcap;
  if (position_drive && c.controller != ControllerKind::kPosition)
    throw std::invalid_argument(where + ": field 'controller': the b-CAP slave-mode drive streams positions only; "
                                "torque controllers are refused on it (use controller: position)");
  if (!position_drive && c.controller == ControllerKind::kPosition)
    throw std::invalid_argument(where + ": field 'controller': 'position' needs a position drive (drive: {type: bcap})");
}

EngineConfig load_engine_config(const std::string& path) {
  using namespace detail;
  const YAML::Node root = yaml_load_file(path);
  if (!root.IsMap()) yaml_fail(path, "(top level)", "expected a mapping");
  EngineConfig c;
  c.source = path;
  c.scenario = load_scenario(detail::resolve_path(yaml_string(root, "scenario", path, "scenario"), path));
  const int n = c.scenario.plant.n;
  const std::string gains = yaml_string(root, "gains", path, "gains", false, "");
  if (!gains.empty()) {
    load_gains_file(detail::resolve_path(gains, path), n, c.pid, c.vs, c.force_gains);
  } else {
    c.pid = PidGains::thesis(n);
    c.vs = VsGains::thesis();
  }
  c.controller = parse_kind(yaml_string(root, "controller", path, "controller", false, "ctpid"), path);
  const std::string net = yaml_string(root, "network", path, "network", false, "");
  if (!net.empty()) {
    c.network = detail::resolve_path(net, path);
    try {
      (void)NeuralInverseModel::load(c.network, n);
    } catch (const std::invalid_argument& e) {
      yaml_fail(path, "network", e.what(), &root);
    }
  }
  parse_drive_node(root, path, c.drive);
  try {
    check_controller_for_drive(c, path);
  } catch (const std::invalid_argument& e) {
    yaml_fail(path, "controller", e.what(), &root);
  }
  if (c.controller == ControllerKind::kNnVs && c.network.empty())
    yaml_fail(path, "controller", "nn_vs needs a 'network:' weight file", &root);
  const std::string point = yaml_string(root, "model_point", path, "model_point", false, "actual");
  if (point != "actual" && point != "desired") yaml_fail(path, "model_point", "expected 'actual' or 'desired'", &root);
  c.point = point == "actual" ? ModelPoint::kActual : ModelPoint::kDesired;
  c.start_q = VectorJ::Zero(n);
  const auto sq = yaml_vector(root, "start_q_deg", path, "start_q_deg", n, false);
  if (!sq.empty()) {
    for (int i = 0; i < n; ++i) c.start_q(i) = sq[i] * kDeg;
  } else {
    c.start_q = 0.5 * (c.scenario.plant.q_min() + c.scenario.plant.q_max());
  }
  for (int i = 0; i < n; ++i)
    if (c.start_q(i) < c.scenario.plant.drive[i].q_min || c.start_q(i) > c.scenario.plant.drive[i].q_max)
      yaml_fail(path, "start_q_deg[" + std::to_string(i) + "]", "outside the joint limits", &root);
  c.blend_time = yaml_double(root, "blend_time", path, "blend_time", false, 0.2);
  if (!(c.blend_time >= 0.0 && c.blend_time <= 10.0)) yaml_fail(path, "blend_time", "must be in [0, 10] s", &root);
  c.hold_time = yaml_double(root, "hold_time", path, "hold_time", false, 0.5);
  if (!(c.hold_time > 0.0 && c.hold_time <= 10.0)) yaml_fail(path, "hold_time", "must be in (0, 10] s", &root);
  c.position_margin = yaml_double(root, "position_margin_deg", path, "position_margin_deg", false, 2.0) * kDeg;
  if (!(c.position_margin >= 0)) yaml_fail(path, "position_margin_deg", "must be >= 0", &root);
  parse_excitation_node(root, path, c);
  if (const YAML::Node sch = root["schedule"]) {
    if (!sch.IsSequence()) yaml_fail(path, "schedule", "expected a list of {t, q_deg, duration}", &sch);
    for (std::size_t k = 0; k < sch.size(); ++k) {
      const std::string f = "schedule[" + std::to_string(k) + "].";
      Setpoint sp;
      sp.t = yaml_double(sch[k], "t", path, f + "t");
      const auto q = yaml_vector(sch[k], "q_deg", path, f + "q_deg", n);
      sp.q = VectorJ(n);
      for (int i = 0; i < n; ++i) sp.q(i) = q[i] * kDeg;
      sp.duration = yaml_double(sch[k], "duration", path, f + "duration");
      c.schedule.push_back(sp);
    }
  }
  return c;
}

Engine::Engine(const EngineConfig& cfg)
    : n_(cfg.scenario.plant.n),
      dt_(cfg.scenario.dt),
      cfg_(cfg),
      plant_(cfg.scenario.plant, cfg.scenario.payload, cfg.scenario.substeps),

      sup_(SupervisorLimits{cfg.scenario.plant.q_min(), cfg.scenario.plant.q_max(), cfg.scenario.plant.qd_max(),
                            cfg.position_margin, 1.2}),
      st_(cfg.scenario.plant.n),
      cmd_(cfg.scenario.plant.n),
      q_min_(cfg.scenario.plant.q_min()),
      q_max_(cfg.scenario.plant.q_max()),
      target_buf_(cfg.scenario.plant.n),
      rt_pid_(cfg.pid),
      rt_vs_(cfg.vs) {
  check_controller_for_drive(cfg, cfg.source.empty() ? "engine config" : cfg.source);
  switch (cfg.drive.kind) {
    case DriveKind::kSim: {
      auto sim = std::make_unique<SimDrive>(plant_, cfg.scenario.dt, cfg.scenario.quantise);
      sim->set_current_noise(cfg.scenario.current_noise, cfg.scenario.current_noise_seed);
      drive_ = std::move(sim);
      break;
    }
    case DriveKind::kStream: drive_ = std::make_unique<StreamDrive>(cfg.drive.stream, n_); break;
    case DriveKind::kBcap: drive_ = std::make_unique<BcapDrive>(cfg.drive.bcap, n_); break;
  }
  auto model = std::make_shared<RigidBodyInverseModel>(cfg.scenario.model);
  model->dynamics().set_payload(cfg.scenario.model_payload);
  auto make = [&](ControllerKind k) {
    auto c = std::make_unique<Controller>(k, model, cfg.pid, cfg.vs, cfg.point, cfg.force_gains);
    return c;
  };
  std::unique_ptr<Controller> nn_ctrl;
  if (!cfg.network.empty()) {
    nn_initial_ = NeuralInverseModel::load(cfg.network, n_);
    // Not owning (no-op deleter): the engine frees NN models itself, off the RT thread.
    std::shared_ptr<InverseModel> view(nn_initial_.get(), [](InverseModel*) {});
    nn_ctrl = std::make_unique<Controller>(ControllerKind::kNnVs, view, cfg.pid, cfg.vs, cfg.point, cfg.force_gains);
  }
  cycle_ = std::make_unique<ControlCycle>(cfg.scenario.plant,
                                          cfg.controller == ControllerKind::kNnVs ? std::move(nn_ctrl) : make(cfg.controller),
                                          dt_, cfg.scenario.velocity_cutoff_hz, cfg.scenario.velocity_order);
  cycle_->follow_drive_clock(drive_->clocked());
  if (drive_->accepts_torque()) {
    for (ControllerKind k : {ControllerKind::kComputedTorque, ControllerKind::kCtPid, ControllerKind::kCtPidVs})
      if (k != cfg.controller) cycle_->add_controller(make(k));
    if (nn_ctrl) cycle_->add_controller(std::move(nn_ctrl));
  }
  if (!cfg.excitation.empty())
    excitation_ = std::make_unique<ExcitationTrajectory>(ExcitationTrajectory::load(cfg.excitation, n_));
  plant_.reset(cfg.start_q, VectorJ::Zero(n_));
  drive_->read(st_);
  st_.fresh = true;
  // The sim plant starts at start_q; a remote robot is where it is.
  cycle_->reset(st_.q, cfg.drive.kind == DriveKind::kSim ? cfg.start_q : st_.q);
}

Engine::~Engine() {
  InverseModel* m = nullptr;
  while (nn_retired_.pop(m))
    if (m != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(m);
  delete nn_pending_.exchange(nullptr);
  if (Controller* c = cycle_ ? cycle_->controller(ControllerKind::kNnVs) : nullptr)
    if (c->model() != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(c->model());
}

Reason Engine::submit_network(std::int64_t seq, const std::string& path) {
  InverseModel* old = nullptr;
  while (nn_retired_.pop(old))
    if (old != nn_initial_.get()) delete static_cast<NeuralInverseModel*>(old);
  if (!cycle_->has_controller(ControllerKind::kNnVs)) {
    refuse(Reason::kBadNetwork);
    return Reason::kBadNetwork;
  }
  std::unique_ptr<NeuralInverseModel> m;
  try {
    m = NeuralInverseModel::load(path, n_);
  } catch (const std::exception&) {
    refuse(Reason::kBadNetwork);
    return Reason::kBadNetwork;
  }
  nn_pending_seq_.store(seq);
  delete nn_pending_.exchange(m.release());  // an unapplied older one is superseded
  accepted_.fetch_add(1);
  return Reason::kNone;
}

void Engine::refuse(Reason r) noexcept {
  last_refusal_.store(static_cast<std::int32_t>(r));
  refusals_.fetch_add(1);
}

Reason Engine::submit_setpoint(std::int64_t seq, const double* q, int n, double duration) noexcept {
  if (n != n_) return refuse(Reason::kWrongJointCount), Reason::kWrongJointCount;
  SetpointIn s{};
  s.seq = seq;
  for (int i = 0; i < n_; ++i) {
    if (!std::isfinite(q[i])) return refuse(Reason::kNotFinite), Reason::kNotFinite;
    if (q[i] < q_min_(i) || q[i] > q_max_(i)) return refuse(Reason::kOutOfLimits), Reason::kOutOfLimits;
    s.q[i] = q[i];
  }
  if (!std::isfinite(duration)) return refuse(Reason::kNotFinite), Reason::kNotFinite;
  if (!(duration > 0.0 && duration <= 3600.0)) return refuse(Reason::kBadDuration), Reason::kBadDuration;
  s.duration = duration;
  setpoint_mb_.write(s);
  accepted_.fetch_add(1);
  return Reason::kNone;
}

Reason Engine::submit_gains(std::int64_t seq, const PidGains& pid, const VsGains& vs, bool force) {
  Controller* vs_law = cycle_->controller(ControllerKind::kCtPidVs);
  if (!vs_law) {  // position-only drive: no torque law to take gains
    refuse(Reason::kNotOnThisDrive);
    return Reason::kNotOnThisDrive;
  }
  try {
    vs_law->check_gains(pid, vs, force);
  } catch (const std::invalid_argument&) {
    refuse(Reason::kBadGains);
    return Reason::kBadGains;
  }
  GainsIn g{};
  g.seq = seq;
  for (int i = 0; i < n_; ++i) {
    g.kp[i] = pid.kp(i);
    g.kv[i] = pid.kv(i);
    g.ki[i] = pid.ki(i);
    g.f_eps[i] = vs.f_eps(i);
    g.f_e[i] = vs.f_e(i);
    g.f_ed[i] = vs.f_ed(i);
    g.alpha[i] = vs.alpha(i);
    g.beta[i] = vs.beta(i);
  }
  g.boundary_layer = vs.boundary_layer;
  gains_mb_.write(g);
  accepted_.fetch_add(1);
  return Reason::kNone;
}

Reason Engine::submit_command(std::int64_t seq, int command, int controller) noexcept {
  if (command < 1 || command > 5) return refuse(Reason::kUnknownCommand), Reason::kUnknownCommand;
  if (command == 1) {
    if (controller < 1 || controller > kControllerKinds) return refuse(Reason::kUnknownController), Reason::kUnknownController;
    // a torque law on a position-only drive (b-CAP), or position on a torque drive
    if ((controller == static_cast<int>(ControllerKind::kPosition)) == drive_->accepts_torque())
      return refuse(Reason::kNotOnThisDrive), Reason::kNotOnThisDrive;
    if (!cycle_->has_controller(static_cast<ControllerKind>(controller)))
      return refuse(Reason::kUnknownController), Reason::kUnknownController;
  }
  const CommandIn c{seq, static_cast<std::int8_t>(command), static_cast<std::int8_t>(controller)};
  if (!commands_.push(c)) return refuse(Reason::kQueueFull), Reason::kQueueFull;
  accepted_.fetch_add(1);
  return Reason::kNone;
}

void Engine::apply_command(const CommandIn& c) noexcept {
  last_cmd_seq_ = c.seq;
  switch (c.command) {
    case 1:  // SELECT_CONTROLLER
      if (!cycle_->request_switch(static_cast<ControllerKind>(c.controller), cfg_.blend_time)) refuse(Reason::kUnknownController);
      break;
    case 2:  // HOLD
      if (sup_.latched()) {
        refuse(Reason::kNotAllowedNow);
        break;
      }
      cycle_->hold(cfg_.hold_time);
      sup_.pause();
      break;
    case 3:  // RESUME
      if (sup_.state() != SupervisorState::kPaused) {
        refuse(Reason::kNotAllowedNow);
        break;
      }
      if (have_last_target_) {
        for (int i = 0; i < n_; ++i) target_buf_(i) = last_target_.q[i];
        (void)cycle_->set_target(target_buf_, last_target_.duration);
      }
      sup_.resume(cycle_->trajectory().moving());
      break;
    case 4:  // ESTOP
      sup_.estop();
      break;
    case 5:  // RESET
      if (!sup_.latched()) break;
      drive_->recover();
      drive_->read(st_);
      cycle_->reprime(st_.q);
      have_last_target_ = false;
      sup_.reset();
      break;
    default:
      refuse(Reason::kUnknownCommand);
  }
}

void Engine::step(double t, std::int64_t utime) noexcept {
  // 1. hand-off: a new network (pointer swap), commands (FIFO), the newest gains and setpoint.
  if (NeuralInverseModel* nm = nn_pending_.exchange(nullptr)) {
    Controller* nc = cycle_->controller(ControllerKind::kNnVs);
    InverseModel* old = nc->swap_model(nm);
    (void)nn_retired_.push(old);  // cannot be full: one swap per load, and every load drains it first
    last_net_seq_ = nn_pending_seq_.load();
  }
  CommandIn c;
  while (commands_.pop(c)) apply_command(c);
  if (stop_requested_.load(std::memory_order_relaxed) && !stopping_) {
    stopping_ = true;
    sup_.trip(Reason::kSignal);
  }
  GainsIn g;
  if (gains_mb_.read(g)) {
    unpack_gains(g, n_, rt_pid_, rt_vs_);
    for (ControllerKind k : {ControllerKind::kComputedTorque, ControllerKind::kCtPid, ControllerKind::kCtPidVs}) {
      Controller* ck = cycle_->controller(k);
      if (ck && ck != &cycle_->controller()) ck->set_gains_unchecked(rt_pid_, rt_vs_);
    }
    cycle_->request_gains(rt_pid_, rt_vs_, cfg_.blend_time);
    last_gains_seq_ = g.seq;
  }
  while (next_sched_ < cfg_.schedule.size() && cfg_.schedule[next_sched_].t <= t + 1e-12) {
    const Setpoint& sp = cfg_.schedule[next_sched_++];
    if (sup_.accepts_setpoints() && cycle_->set_target(sp.q, sp.duration) == TargetError::kNone) {
      for (int i = 0; i < n_; ++i) last_target_.q[i] = sp.q(i);
      last_target_.duration = sp.duration;
      have_last_target_ = true;
    }
  }
  // identification: the config's excitation, tried once at its time (refused unless the reference rests at its start)
  if (excitation_ && !excitation_tried_ && t >= cfg_.excitation_start - 1e-12 && sup_.accepts_setpoints()) {
    excitation_tried_ = true;
    if (!cycle_->start_excitation(*excitation_)) refuse(Reason::kNotAllowedNow);
  }
  SetpointIn s;
  if (setpoint_mb_.read(s)) {
    if (!sup_.accepts_setpoints()) {
      refuse(Reason::kNotAllowedNow);
    } else {
      for (int i = 0; i < n_; ++i) target_buf_(i) = s.q[i];
      const TargetError e = cycle_->set_target(target_buf_, s.duration);
      if (e == TargetError::kNone) {
        last_sp_seq_ = s.seq;
        last_target_ = s;
        have_last_target_ = true;
      } else {
        refuse(e == TargetError::kOutOfLimits ? Reason::kOutOfLimits
                                              : e == TargetError::kBadDuration ? Reason::kBadDuration : Reason::kNotFinite);
      }
    }
  }
  // 2. drive.read -> supervisor -> control cycle -> drive.write
  const bool got = drive_->read(st_);
  cycle_->step(st_, cmd_);
  const CycleRecord& r = cycle_->record();
  if (!got) sup_.trip(Reason::kDriveLinkLost);
  sup_.check(r.q, r.qd, r.tau_cmd, (st_.status & kStatusFault) != 0 || r.fault);
  const bool moving = cycle_->trajectory().moving() || cycle_->exciting();  // an excitation is a move too
  sup_.set_tracking(moving);
  if (!sup_.motor_on()) {
    cmd_.motor_on = false;
    cmd_.current.setZero();
  }
  if (!drive_->write(cmd_)) sup_.trip(Reason::kDriveLinkLost);
  // 3. status sample for the I/O thread
  StatusSample out;
  out.utime = utime;
  out.cycle = cycles_.load(std::memory_order_relaxed);
  for (int i = 0; i < n_; ++i) {
    out.q[i] = r.q(i);
    out.qd[i] = r.qd(i);
    out.q_ref[i] = r.q_d(i);
    out.qd_ref[i] = r.qd_d(i);
    out.qdd_ref[i] = r.qdd_d(i);
    out.target[i] = cycle_->trajectory().target()(i);
    out.tau_cmd[i] = sup_.motor_on() ? r.tau_cmd(i) : 0.0;
    out.current_cmd[i] = sup_.motor_on() ? r.current_cmd(i) : 0.0;
    out.e[i] = r.ctrl.e(i);
    out.Y[i] = r.ctrl.Y(i);
  }
  for (int i = n_; i < kMaxJoints; ++i)
    out.q[i] = out.qd[i] = out.q_ref[i] = out.qd_ref[i] = out.qdd_ref[i] = out.target[i] = out.tau_cmd[i] =
        out.current_cmd[i] = out.e[i] = out.Y[i] = 0.0;
  out.controller = static_cast<std::int8_t>(cycle_->controller().kind());
  out.state = static_cast<std::int8_t>(sup_.state());
  out.fault_code = static_cast<std::int32_t>(sup_.fault());
  out.last_setpoint_seq = last_sp_seq_;
  out.last_command_seq = last_cmd_seq_;
  out.last_gains_seq = last_gains_seq_;
  out.last_network_seq = last_net_seq_;
  out.moving = moving;
  out.saturated = r.saturated;
  out.blending = r.blending;
  out.compute_us = compute_us_;
  out.wake_us = wake_us_;
  const DriveStats ds = drive_->stats();
  out.drive = static_cast<std::int8_t>(drive_->kind());
  out.drive_fresh = st_.fresh;
  out.drive_misses = ds.consecutive_misses;
  out.drive_rtt_us = ds.rtt_us;
  out.drive_missed = static_cast<std::int64_t>(ds.missed);
  out.drive_lost = static_cast<std::int64_t>(ds.lost);
  out.drive_received = static_cast<std::int64_t>(ds.received);
  out.drive_rejected = static_cast<std::int64_t>(ds.rejected);
  out.drive_resends = static_cast<std::int64_t>(ds.resends);
  out.drive_error = st_.error;
  if (!status_.push(out)) dropped_.fetch_add(1, std::memory_order_relaxed);
  state_atomic_.store(static_cast<std::int8_t>(sup_.state()), std::memory_order_relaxed);
  cycles_.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace densort
