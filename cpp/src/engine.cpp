#include "densort/engine.hpp"
#include "densort/registry.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "yaml_util.hpp"

namespace densort {

namespace {

constexpr double kDeg = M_PI / 180.0;

Reason to_reason(TargetError e) noexcept {
  switch (e) {
    case TargetError::kNone: return Reason::kNone;
    case TargetError::kWrongSize: return Reason::kWrongJointCount;
    case TargetError::kNotFinite: return Reason::kNotFinite;
    case TargetError::kOutOfLimits: return Reason::kOutOfLimits;
    case TargetError::kBadDuration: return Reason::kBadDuration;
    case TargetError::kBeyondLimits: return Reason::kBeyondMotionLimits;
  }
  return Reason::kNotFinite;
}

ControllerKind parse_kind(const std::string& s, const std::string& where) {
  if (const LawInfo* law = find_law(s)) return law->id;
  throw std::invalid_argument(where + ": field 'controller': unknown controller '" + s + "' (" + law_names() + ")");
}

void parse_drive_node(const YAML::Node& root, const std::string& path, DriveConfig& d) {
  using namespace detail;
  const YAML::Node n = root["drive"];
  if (!n) return;
  if (!n.IsMap()) yaml_fail(path, "drive", "expected a mapping {type: sim|stream|bcap, ...}", &n);
  yaml_known_keys(n,
                  {"type", "transport", "host", "port", "max_misses", "connect_timeout_s", "mode", "float32",
                   "period_ms", "servo_kp", "servo_ki", "servo_kd", "controller", "current_readback", "time_stamp",
                   "current_scale", "key_file", "write"},
                  path, "drive.");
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
  // the controller kind: its call sequence, provider, slave cycle and array formats (docs/rc7m.md)
  const double period_given = yaml_double(n, "period_ms", path, "drive.period_ms", false, 0.0);
  const std::string ctrl =
      yaml_string(n, "controller", path, "drive.controller", false, period_given == 8.0 ? "rc8" : "rc7m");
  try {
    d.bcap.controller = parse_bcap_controller(ctrl);
  } catch (const std::invalid_argument& e) {
    yaml_fail(path, "drive.controller", e.what(), &n);
  }
  const bool rc8 = d.bcap.controller == BcapController::kRc8;
  const double period = period_given == 0.0 ? (rc8 ? 8.0 : 1.0) : period_given;
  if (period != (rc8 ? 8.0 : 1.0))
    yaml_fail(path, "drive.period_ms",
              rc8 ? "the RC8's slave cycle is 8 ms" : "the RC7M's slave cycle is 1 ms (RC8: 8, with controller: rc8)",
              &n);
  d.bcap.period_cycles = static_cast<int>(period);  // the engine runs at 1 ms
  d.bcap.float32 = n["float32"] ? n["float32"].as<bool>() : !rc8;
  if (rc8 && d.bcap.float32) yaml_fail(path, "drive.float32", "the RC8 takes R8 arrays (float32: false)", &n);
  d.bcap.current_readback = n["current_readback"] ? n["current_readback"].as<bool>() : true;
  d.bcap.time_stamp = n["time_stamp"] ? n["time_stamp"].as<bool>() : true;
  d.bcap.current_scale = yaml_double(n, "current_scale", path, "drive.current_scale", false, 1.0);
  if (!(d.bcap.current_scale > 0 && d.bcap.current_scale < 1e3))
    yaml_fail(path, "drive.current_scale", "must be in (0, 1000) A per unit", &n);
  d.stream.key_file = yaml_string(n, "key_file", path, "drive.key_file", false, "");
  if (!d.stream.key_file.empty()) d.stream.key_file = detail::resolve_path(d.stream.key_file, path);
  const std::string write = yaml_string(n, "write", path, "drive.write", false, "position");
  if (write != "position" && write != "velocity")
    yaml_fail(path, "drive.write", "expected position (q_target) or velocity (Denso's velocity mode: dq per cycle)",
              &n);
  d.stream.velocity_mode = write == "velocity";
  for (auto [key, dst] : {std::pair<const char*, VectorJ*>{"servo_kp", &d.stream.kp},
                          {"servo_ki", &d.stream.ki},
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
    throw std::invalid_argument(
        "drive '" + url +
        "': expected sim, stream+udp://HOST:PORT, stream+tcp://..., bcap+udp://... or bcap+tcp://...");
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
  const LawInfo* law = find_law(c.controller);
  const bool position_law = law && law->claims == CommandInterface::kJointPosition;
  if (position_drive && !position_law)
    throw std::invalid_argument(where +
                                ": field 'controller': the b-CAP slave-mode drive streams positions only; "
                                "torque controllers are refused on it (use controller: position)");
  if (!position_drive && position_law)
    throw std::invalid_argument(where + ": field 'controller': '" + std::string(law->name) +
                                "' needs a position drive (drive: {type: bcap})");
}

EngineConfig load_engine_config(const std::string& path) {
  using namespace detail;
  const YAML::Node root = yaml_load_file(path);
  if (!root.IsMap()) yaml_fail(path, "(top level)", "expected a mapping");
  yaml_known_keys(root,
                  {"scenario",
                   "gains",
                   "controller",
                   "model_point",
                   "start_q_deg",
                   "blend_time",
                   "hold_time",
                   "position_margin_deg",
                   "following_error_deg",
                   "setpoint_limits",
                   "motion_limit_factor",
                   "allow_force",
                   "gain_limits",
                   "network",
                   "network_budget_us",
                   "lease_timeout_ms",
                   "schedule",
                   "drive",
                   "excitation",
                   "half_step_prediction"},
                  path);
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
  // gain bounds (before the gains file is checked against them at the end)
  c.gain_limits.beta_max = c.scenario.plant.tau_max();
  if (const YAML::Node gl = root["gain_limits"]) {
    if (!gl.IsMap())
      yaml_fail(path, "gain_limits", "expected a mapping {kp_max, kv_max, ki_max, f_max, alpha_max}", &gl);
    yaml_known_keys(gl, {"kp_max", "kv_max", "ki_max", "f_max", "alpha_max", "beta_accel_max"}, path, "gain_limits.");
    for (auto [key, dst] : {std::pair<const char*, double*>{"kp_max", &c.gain_limits.kp_max},
                            {"kv_max", &c.gain_limits.kv_max},
                            {"ki_max", &c.gain_limits.ki_max},
                            {"f_max", &c.gain_limits.f_max},
                            {"alpha_max", &c.gain_limits.alpha_max},
                            {"beta_accel_max", &c.gain_limits.beta_accel_max}}) {
      *dst = yaml_double(gl, key, path, std::string("gain_limits.") + key, false, *dst);
      if (!(*dst > 0.0)) yaml_fail(path, std::string("gain_limits.") + key, "must be > 0", &gl);
    }
  }
  if (const YAML::Node af = root["allow_force"]) {
    try {
      c.allow_force = af.as<bool>();
    } catch (const YAML::Exception&) {
      yaml_fail(path, "allow_force", "expected true or false", &af);
    }
  }
  try {
    c.pid.validate(n, c.force_gains, &c.gain_limits);
    c.vs.validate(n, &c.gain_limits);
  } catch (const std::invalid_argument& e) {
    yaml_fail(path, "gains", e.what(), &root);
  }
  if (c.force_gains && !c.allow_force)
    yaml_fail(path, "gains", "the gains file sets force: true, and this config does not allow force (allow_force)",
              &root);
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
  if (const LawInfo* law = find_law(c.controller); law && law->needs_network && c.network.empty())
    yaml_fail(path, "controller", std::string(law->name) + " needs a 'network:' weight file", &root);
  const std::string point = yaml_string(root, "model_point", path, "model_point", false, "actual");
  if (point != "actual" && point != "desired") yaml_fail(path, "model_point", "expected 'actual' or 'desired'", &root);
  c.point = point == "actual" ? ModelPoint::kActual : ModelPoint::kDesired;
  // half_step_prediction: false runs the textbook sampled laws (3.1), (3.5) (Controller::set_half_step_prediction)
  if (const YAML::Node hs = root["half_step_prediction"]) {
    try {
      c.half_step_prediction = hs.as<bool>();
    } catch (const YAML::Exception&) {
      yaml_fail(path, "half_step_prediction", "expected true or false", &hs);
    }
  }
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
  if (!(c.position_margin >= 0 && c.position_margin <= 10.0 * kDeg))
    yaml_fail(path, "position_margin_deg", "must be in [0, 10] deg", &root);
  c.following_error = VectorJ::Constant(n, 10.0 * kDeg);
  if (const YAML::Node fe = root["following_error_deg"]) {
    if (fe.IsScalar()) {
      c.following_error.setConstant(yaml_double(root, "following_error_deg", path, "following_error_deg") * kDeg);
    } else {
      const auto v = yaml_vector(root, "following_error_deg", path, "following_error_deg", n);
      for (int i = 0; i < n; ++i) c.following_error(i) = v[i] * kDeg;
    }
    for (int i = 0; i < n; ++i)
      if (!(c.following_error(i) > 0.0 && c.following_error(i) <= 180.0 * kDeg))
        yaml_fail(path, "following_error_deg", "must be in (0, 180] deg on every joint", &root);
  }
  const std::string policy = yaml_string(root, "setpoint_limits", path, "setpoint_limits", false, "scale");
  if (policy != "scale" && policy != "refuse")
    yaml_fail(path, "setpoint_limits", "expected 'scale' (lengthen a move the limits do not allow) or 'refuse'", &root);
  c.setpoint_policy = policy == "scale" ? TimeScaling::kScale : TimeScaling::kRefuse;
  c.motion_limit_factor = yaml_double(root, "motion_limit_factor", path, "motion_limit_factor", false, 0.9);
  if (!(c.motion_limit_factor > 0.0 && c.motion_limit_factor <= 1.0))
    yaml_fail(path, "motion_limit_factor", "must be in (0, 1]", &root);
  c.network_budget_us = yaml_double(root, "network_budget_us", path, "network_budget_us", false, 100.0);
  if (!(c.network_budget_us > 0.0 && c.network_budget_us <= 500.0))
    yaml_fail(path, "network_budget_us", "must be in (0, 500] us (the loop's period is 1000 us)", &root);
  c.lease_timeout = yaml_double(root, "lease_timeout_ms", path, "lease_timeout_ms", false, 500.0) * 1e-3;
  if (!(c.lease_timeout >= 0.05 && c.lease_timeout <= 10.0))
    yaml_fail(path, "lease_timeout_ms", "must be in [50, 10000] ms", &root);
  parse_excitation_node(root, path, c);
  if (const YAML::Node sch = root["schedule"]) {
    if (!sch.IsSequence()) yaml_fail(path, "schedule", "expected a list of {t, q_deg, duration}", &sch);
    for (std::size_t k = 0; k < sch.size(); ++k) {
      const std::string f = "schedule[" + std::to_string(k) + "].";
      if (!sch[k].IsMap())
        yaml_fail(path, "schedule[" + std::to_string(k) + "]", "expected {t, q_deg, duration}", &sch);
      yaml_known_keys(sch[k], {"t", "q_deg", "duration"}, path, f);
      Setpoint sp;
      sp.t = yaml_double(sch[k], "t", path, f + "t");
      if (!(sp.t >= 0.0)) yaml_fail(path, f + "t", "must be >= 0 s", &sch);
      if (k > 0 && sp.t < c.schedule.back().t) yaml_fail(path, f + "t", "the schedule must be in time order", &sch);
      const auto q = yaml_vector(sch[k], "q_deg", path, f + "q_deg", n);
      sp.q = VectorJ(n);
      for (int i = 0; i < n; ++i) {
        sp.q(i) = q[i] * kDeg;
        if (sp.q(i) < c.scenario.plant.drive[i].q_min || sp.q(i) > c.scenario.plant.drive[i].q_max)
          yaml_fail(path, f + "q_deg[" + std::to_string(i) + "]", "outside the joint limits", &sch);
      }
      sp.duration = yaml_double(sch[k], "duration", path, f + "duration");
      if (!(sp.duration > 0.0 && sp.duration <= 3600.0))
        yaml_fail(path, f + "duration", "must be in (0, 3600] s", &sch);
      c.schedule.push_back(sp);
    }
  }
  return c;
}

Engine::Engine(const EngineConfig& cfg, DriveStart start)
    : n_(cfg.scenario.plant.n),
      dt_(cfg.scenario.dt),
      cfg_(cfg),
      plant_(cfg.scenario.plant, cfg.scenario.payload, cfg.scenario.substeps, cfg.scenario.integrator),

      sup_(SupervisorLimits{cfg.scenario.plant.q_min(), cfg.scenario.plant.q_max(), cfg.scenario.plant.qd_max(),
                            cfg.position_margin, 1.2,
                            cfg.following_error.size() == cfg.scenario.plant.n
                                ? cfg.following_error
                                : VectorJ(VectorJ::Constant(cfg.scenario.plant.n, 10.0 * M_PI / 180.0))}),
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
      sim->set_delay(cfg.scenario.delay_cycles);
      sim->set_encoder_noise(cfg.scenario.encoder_noise, cfg.scenario.encoder_noise_seed);
      drive_ = std::move(sim);
      break;
    }
    case DriveKind::kStream: {
      StreamDriveConfig sc = cfg.drive.stream;
      sc.torque_per_amp = VectorJ(n_);  // the drive turns torque into its wire's current, i = tau / (G Kt)
      for (int i = 0; i < n_; ++i)
        sc.torque_per_amp(i) = cfg.scenario.plant.drive[i].gear_ratio * cfg.scenario.plant.drive[i].torque_constant;
      drive_ = std::make_unique<StreamDrive>(sc, n_);
      break;
    }
    case DriveKind::kBcap: drive_ = std::make_unique<BcapDrive>(cfg.drive.bcap, n_); break;
  }
  // One assembly: every registered law that claims this drive's command
  // interface, on the controller's model (or the network, for a law that
  // needs one and only when the config names one).
  auto model = std::make_shared<RigidBodyInverseModel>(cfg.scenario.model);
  model->dynamics().set_payload(cfg.scenario.model_payload);
  std::shared_ptr<InverseModel> nn_view;
  if (!cfg.network.empty()) {
    nn_initial_ = NeuralInverseModel::load(cfg.network, n_);
    // Not owning (no-op deleter): the engine frees NN models itself, off the RT thread.
    nn_view = std::shared_ptr<InverseModel>(nn_initial_.get(), [](InverseModel*) {});
  }
  const CommandInterface drive_interface = drive_->interface();
  auto make = [&](const LawInfo& law) {
    auto c = law.make(LawArgs{law.needs_network ? nn_view : std::shared_ptr<InverseModel>(model), cfg.pid, cfg.vs,
                              cfg.point, cfg.force_gains});
    c->set_half_step_prediction(cfg.half_step_prediction);  // false: the textbook laws (3.1), (3.5)
    return c;
  };
  const LawInfo* first = find_law(cfg.controller);
  if (!first) throw std::invalid_argument("engine config: unknown controller");
  cycle_ = std::make_unique<ControlCycle>(cfg.scenario.plant, make(*first), dt_, cfg.scenario.velocity_cutoff_hz,
                                          cfg.scenario.velocity_order);
  cycle_->follow_drive_clock(drive_->clocked());
  cycle_->set_motion_limits(cfg.motion_limit_factor, cfg.setpoint_policy);
  for (const LawInfo& law : laws())
    if (law.id != cfg.controller && law.claims == drive_interface && (!law.needs_network || nn_view))
      cycle_->add_controller(make(law));
  if (!cfg.excitation.empty())
    excitation_ = std::make_unique<ExcitationTrajectory>(ExcitationTrajectory::load(cfg.excitation, n_));
  plant_.reset(cfg.start_q, VectorJ::Zero(n_));
  // the drive's lifecycle: configured above (no connection), activated now or by the caller
  if (start == DriveStart::kNow) activate_drive();
}

void Engine::activate_drive() {
  if (activated_) throw std::logic_error("Engine::activate_drive: the drive is already active");
  drive_->activate(cfg_.drive.kind == DriveKind::kStream ? cfg_.drive.stream.connect_timeout
                                                         : cfg_.drive.bcap.call_timeout * 20);
  drive_->read(st_);
  st_.fresh = true;
  // The sim plant starts at start_q; a remote robot is where it is.
  cycle_->reset(st_.q, cfg_.drive.kind == DriveKind::kSim ? cfg_.start_q : st_.q);
  activated_ = true;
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

void Engine::reply(const Requester& who, RequestKind kind, Reason r, int command, double duration) noexcept {
  if (r != Reason::kNone) refuse(r);
  if (who.client_id == 0) return;  // internal (schedule, lease expiry): nobody to answer
  ReplyEvent e;
  e.who = who;
  e.request = static_cast<std::int8_t>(kind);
  e.command = static_cast<std::int8_t>(command);
  e.result = static_cast<std::int32_t>(r);
  e.state = static_cast<std::int8_t>(sup_.state());
  e.duration = duration;
  e.cycle = cycles_.load(std::memory_order_relaxed);
  if (!replies_.push(e)) replies_dropped_.fetch_add(1, std::memory_order_relaxed);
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

void Engine::pause_with_hold() noexcept {
  (void)cycle_->hold(cfg_.hold_time);  // false: no stop keeps the limits, the move ends at its (valid) target
  sup_.pause();
}

void Engine::apply_command(const CommandIn& c) noexcept {
  last_cmd_seq_ = c.who.seq;
  Reason r = Reason::kNone;
  switch (static_cast<Command>(c.command)) {
    case Command::kSelectController:
      if (!cycle_->request_switch(static_cast<ControllerKind>(c.controller), cfg_.blend_time))
        r = Reason::kUnknownController;
      break;
    case Command::kHold:
      if (sup_.latched()) r = Reason::kNotAllowedNow;
      else pause_with_hold();
      break;
    case Command::kResume:
      if (sup_.state() != SupervisorState::kPaused) {
        r = Reason::kNotAllowedNow;
        break;
      }
      if (have_last_target_) {
        for (int i = 0; i < n_; ++i) target_buf_(i) = last_target_.q[i];
        (void)cycle_->set_target(target_buf_, last_target_.duration);
      }
      sup_.resume(cycle_->trajectory().moving());
      break;
    case Command::kReset:
      if (sup_.final()) {
        r = Reason::kShuttingDown;
        break;
      }
      if (!sup_.latched()) {
        r = Reason::kNotAllowedNow;
        break;
      }
      drive_->recover();
      drive_->read(st_);
      cycle_->reprime(st_.q);
      have_last_target_ = false;
      (void)sup_.reset();
      break;
    default: r = Reason::kUnknownCommand;
  }
  reply(c.who, RequestKind::kCommand, r, c.command);
}

void Engine::step(double t, std::int64_t utime) noexcept {
  if (!activated_) return;  // no drive to read or command yet
  // 1. hand-off: a new network (pointer swap), commands (FIFO), stops
  //    (counters, never queued), the lease, the newest gains and setpoint.
  if (NeuralInverseModel* nm = nn_pending_.load(std::memory_order_acquire)) {
    const Requester who{nn_pending_client_.load(std::memory_order_relaxed),
                        nn_pending_seq_.load(std::memory_order_relaxed)};
    Controller* nc = cycle_->controller(ControllerKind::kNnVs);
    InverseModel* old = nc->swap_model(nm);
    (void)nn_retired_.push(old);  // cannot be full: one swap per load, and every load drains it first
    nn_pending_.store(nullptr, std::memory_order_release);
    last_net_seq_ = who.seq;
    reply(who, RequestKind::kNetwork, Reason::kNone);
  }
  CommandIn c;
  while (commands_.pop(c)) apply_command(c);
  // the stop path, after the queued commands: a stop wins over a RESET or
  // RESUME that arrived in the same period
  if (const std::uint64_t g = hold_gen_.load(std::memory_order_acquire);
      g != hold_done_.load(std::memory_order_relaxed)) {
    if (!sup_.latched() && sup_.state() != SupervisorState::kPaused) pause_with_hold();
    hold_done_.store(g, std::memory_order_release);
  }
  if (const std::uint64_t g = estop_gen_.load(std::memory_order_acquire);
      g != estop_done_.load(std::memory_order_relaxed)) {
    sup_.estop();
    estop_done_.store(g, std::memory_order_release);
  }
  if (stop_requested_.load(std::memory_order_relaxed) && !stopping_) {
    stopping_ = true;
    sup_.shutdown();  // final: no RESET from here on
  }
  // the command lease: past its deadline without renewal, HOLD (once per lease)
  if (const std::int64_t d = lease_deadline_ns_.load(std::memory_order_acquire); d != 0 && d != lease_expired_at_) {
    timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (static_cast<std::int64_t>(now.tv_sec) * 1000000000LL + now.tv_nsec > d) {
      lease_expired_at_ = d;
      lease_expiries_.fetch_add(1, std::memory_order_relaxed);
      if (!sup_.latched() && sup_.state() != SupervisorState::kPaused) pause_with_hold();
    }
  }
  GainsIn g;
  bool have_gains = false;
  while (gains_.pop(g)) {
    if (have_gains) reply(rt_gains_who_, RequestKind::kGains, Reason::kSuperseded);
    rt_gains_who_ = g.who;
    have_gains = true;
    unpack_gains(g, n_, rt_pid_, rt_vs_);
  }
  if (have_gains) {
    for (const LawInfo& law : laws()) {  // every other law takes the gains at once; the active one cross-fades
      Controller* ck = law.needs_network ? nullptr : cycle_->controller(law.id);
      if (ck && ck != &cycle_->controller()) ck->set_gains_unchecked(rt_pid_, rt_vs_);
    }
    cycle_->request_gains(rt_pid_, rt_vs_, cfg_.blend_time);
    last_gains_seq_ = rt_gains_who_.seq;
    reply(rt_gains_who_, RequestKind::kGains, Reason::kNone);
  }
  while (next_sched_ < cfg_.schedule.size() && cfg_.schedule[next_sched_].t <= t + 1e-12) {
    const Setpoint& sp = cfg_.schedule[next_sched_++];
    if (!sup_.accepts_setpoints()) {
      refuse(Reason::kNotAllowedNow);  // counted and reported, never dropped silently
      continue;
    }
    const TargetError e = cycle_->set_target(sp.q, sp.duration);
    if (e == TargetError::kNone) {
      for (int i = 0; i < n_; ++i) last_target_.q[i] = sp.q(i);
      last_target_.duration = sp.duration;
      have_last_target_ = true;
    } else {
      refuse(to_reason(e));
    }
  }
  // identification: the config's excitation, tried once at its time (refused unless the reference rests at its start)
  if (excitation_ && !excitation_tried_ && t >= cfg_.excitation_start - 1e-12 && sup_.accepts_setpoints()) {
    excitation_tried_ = true;
    if (!cycle_->start_excitation(*excitation_)) refuse(Reason::kNotAllowedNow);
  }
  SetpointIn s;
  bool have_sp = false;
  while (setpoints_.pop(s)) {
    if (have_sp) reply(rt_sp_.who, RequestKind::kSetpoint, Reason::kSuperseded);
    rt_sp_ = s;
    have_sp = true;
  }
  if (have_sp) {
    if (!sup_.accepts_setpoints()) {
      reply(rt_sp_.who, RequestKind::kSetpoint, sup_.final() ? Reason::kShuttingDown : Reason::kNotAllowedNow);
    } else {
      for (int i = 0; i < n_; ++i) target_buf_(i) = rt_sp_.q[i];
      const TargetError e = cycle_->set_target(target_buf_, rt_sp_.duration);
      if (e == TargetError::kNone) {
        last_sp_seq_ = rt_sp_.who.seq;
        last_target_ = rt_sp_;
        have_last_target_ = true;
      }
      reply(rt_sp_.who, RequestKind::kSetpoint, to_reason(e), 0, cycle_->trajectory().duration());
    }
  }
  // 2. drive.read -> supervisor -> control cycle -> drive.write
  const bool got = drive_->read(st_) == DriveResult::kOk;
  cycle_->step(st_, cmd_);
  const CycleRecord& r = cycle_->record();
  if (!got) sup_.trip(Reason::kDriveLinkLost);
  if (r.fault) sup_.trip(Reason::kNonFiniteState);  // a non-finite state or torque is the loop's, not the drive's
  sup_.check(r.q, r.qd, r.q_d, r.tau_cmd, (st_.status & kStatusFault) != 0);
  if (sup_.latched()) {
    // Motors off, brakes on: no move is in progress, and the reference stays
    // where the arm is (RESET re-primes there).
    cmd_.motor_on = false;
    cmd_.tau.setZero();
    cycle_->end_excitation();
    cycle_->trajectory().reset(r.q);
  }
  const bool moving = cycle_->trajectory().moving() || cycle_->exciting();  // an excitation is a move too
  sup_.set_tracking(moving);
  if (drive_->write(cmd_) != DriveResult::kOk) sup_.trip(Reason::kDriveLinkLost);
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
  out.lease_holder = lease_holder_.load(std::memory_order_relaxed);
  out.lease_left_ms = 0.0;
  if (const std::int64_t d = lease_deadline_ns_.load(std::memory_order_relaxed); d != 0 && out.lease_holder != 0) {
    timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    out.lease_left_ms =
        std::max(0.0, (d - (static_cast<std::int64_t>(now.tv_sec) * 1000000000LL + now.tv_nsec)) * 1e-6);
  }
  out.move_duration = cycle_->trajectory().duration();
  // the read side: measured currents, their torques tau = G Kt i (Table 6.1), per-joint words
  out.current_measured = st_.current_measured;
  const RobotModel& m = cfg_.scenario.plant;
  for (int i = 0; i < kMaxJoints; ++i) {
    const bool j = i < n_ && st_.current_measured;
    out.current_meas[i] = j ? st_.current(i) : 0.0;
    out.tau_meas[i] = j ? m.drive[i].gear_ratio * m.drive[i].torque_constant * st_.current(i) : 0.0;
    out.joint_status[i] = i < n_ ? static_cast<std::int32_t>(st_.joint_status[i]) : 0;
    out.joint_error[i] = i < n_ ? static_cast<std::int32_t>(st_.joint_error[i]) : 0;
  }
  out.drive_slave_misses = static_cast<std::int64_t>(ds.slave_misses);
  out.drive_foreign = static_cast<std::int64_t>(ds.foreign);
  out.drive_stamp_us = st_.stamp_us;
  if (!status_.push(out)) dropped_.fetch_add(1, std::memory_order_relaxed);
  state_atomic_.store(static_cast<std::int8_t>(sup_.state()), std::memory_order_relaxed);
  cycles_.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace densort
