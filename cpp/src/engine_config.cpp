// The engine config's table (densort/engine_config.hpp): one row per key, in
// the order the keys are read, each with its reader. Blocks (drive, gain_limits,
// excitation, schedule) read the rows under their prefix.
#include "densort/engine_config.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>

#include "densort/error.hpp"
#include "densort/excitation.hpp"
#include "densort/neural_model.hpp"
#include "densort/registry.hpp"
#include "yaml_util.hpp"

namespace densort {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr ConfigRange kNone{};

struct Reader;
/// A row: what the docs show, the numeric default (in the file's unit), and its reader.
struct Rule {
  ConfigKey key;
  double def;
  void (*read)(Reader&, const Rule&);
};

/// The mapping being read (the file, a block, a schedule entry), with the config it fills.
struct Reader {
  const std::string& path;
  EngineConfig& c;
  YAML::Node node;
  std::string prefix;       // "", "drive.", "schedule[3]."
  double period_given = 0;  // drive.period_ms as written: drive.controller's default depends on it

  static const char* leaf(const Rule& k) {
    const char* dot = std::strrchr(k.key.key, '.');
    return dot ? dot + 1 : k.key.key;
  }
  std::string field(const Rule& k) const { return prefix + leaf(k); }
  YAML::Node value(const Rule& k) const { return node[leaf(k)]; }
  [[noreturn]] void fail(const Rule& k, const std::string& msg, const YAML::Node* at = nullptr) const {
    const YAML::Node here = at ? *at : node;
    detail::yaml_fail(path, field(k), msg, &here);
  }
  bool required(const Rule& k) const { return *k.key.fallback == '\0'; }
  double number(const Rule& k, double def) const;
  double number(const Rule& k) const { return number(k, k.def); }
  std::string text(const Rule& k, const std::string& def) const {
    return detail::yaml_string(node, leaf(k), path, field(k), required(k), def);
  }
  std::string text(const Rule& k) const { return text(k, k.key.fallback); }
  bool boolean(const Rule& k, bool def) const;
  std::string file(const Rule& k) const {
    const std::string f = text(k, "");
    return f.empty() ? f : detail::resolve_path(f, path);
  }
};

double Reader::number(const Rule& k, double def) const {
  const double v = detail::yaml_double(node, leaf(k), path, field(k), required(k), def);
  if (value(k) && !k.key.range.contains(v)) {
    const YAML::Node at = value(k);
    fail(k, "must be " + k.key.range.text(k.key.unit), &at);
  }
  return v;
}

bool Reader::boolean(const Rule& k, bool def) const {
  const YAML::Node v = value(k);
  if (!v) return def;
  try {
    return v.as<bool>();
  } catch (const YAML::Exception&) {
    fail(k, "expected true or false", &v);
  }
}

std::string number_text(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", x);
  return b;
}

/// A rule, shortened: key, type, default (text and number), range, unit, choices, doc, reader.
Rule row(const char* key, const char* type, const char* fallback, double def, ConfigRange range, const char* unit,
         const char* choices, const char* doc, void (*read)(Reader&, const Rule&)) {
  return Rule{ConfigKey{key, type, fallback, range, unit, choices, doc}, def, read};
}
ConfigRange closed(double lo, double hi, const char* note = "") { return {lo, hi, false, false, false, false, note}; }
ConfigRange left_open(double lo, double hi, const char* note = "") { return {lo, hi, true, false, false, false, note}; }
ConfigRange open(double lo, double hi, const char* note = "") { return {lo, hi, true, true, false, false, note}; }
ConfigRange above(double lo, bool strict) { return {lo, INFINITY, strict, false, false, false, ""}; }
ConfigRange count(double lo, double hi, bool whole) { return {lo, hi, false, false, true, whole, ""}; }

const std::vector<Rule>& rules();

/// The rows under `block.` (or `block[].`), in table order.
std::vector<const Rule*> children(const char* block) {
  const std::string a = std::string(block) + ".", b = std::string(block) + "[].";
  std::vector<const Rule*> out;
  for (const Rule& r : rules()) {
    const std::string k = r.key.key;
    if (k.rfind(a, 0) == 0 || k.rfind(b, 0) == 0) out.push_back(&r);
  }
  return out;
}

void check_known(const YAML::Node& map, const std::vector<const Rule*>& rows, const std::string& path,
                 const std::string& prefix) {
  std::vector<std::string> known;
  for (const Rule* r : rows) known.push_back(Reader::leaf(*r));
  detail::yaml_known_keys(map, known, path, prefix);
}

/// A mapping block: its known keys, then its rows in order. False if absent.
bool read_block(Reader& r, const Rule& k) {
  const YAML::Node n = r.value(k);
  if (!n) return false;
  if (!n.IsMap()) r.fail(k, std::string("expected a mapping ") + k.key.choices, &n);
  const auto rows = children(k.key.key);
  check_known(n, rows, r.path, std::string(k.key.key) + ".");
  Reader sub{r.path, r.c, n, std::string(k.key.key) + "."};
  for (const Rule* c : rows) c->read(sub, *c);
  r.period_given = sub.period_given;
  return true;
}

void read_servo(Reader& r, const Rule& k, VectorJ& dst) {
  const auto v = detail::yaml_vector(r.node, Reader::leaf(k), r.path, r.field(k), 6, false);
  if (!v.empty()) dst = Eigen::Map<const Eigen::VectorXd>(v.data(), 6);
}

/// One angle per joint [deg] -> [rad], each inside the joint limits.
VectorJ joint_angles(const Reader& r, const Rule& k) {
  const RobotModel& robot = r.c.scenario.plant;
  const auto v = detail::yaml_vector(r.node, Reader::leaf(k), r.path, r.field(k), robot.n, r.required(k));
  VectorJ q(robot.n);
  for (int i = 0; i < robot.n; ++i) {
    q(i) = v[i] * kDeg;
    if (q(i) < robot.drive[i].q_min || q(i) > robot.drive[i].q_max)
      detail::yaml_fail(r.path, r.field(k) + "[" + std::to_string(i) + "]", "outside the joint limits", &r.node);
  }
  return q;
}

void read_start(Reader& r, const Rule& k) {
  const RobotModel& robot = r.c.scenario.plant;
  r.c.start_q = r.value(k) ? joint_angles(r, k) : VectorJ(0.5 * (robot.q_min() + robot.q_max()));
}

void read_following_error(Reader& r, const Rule& k) {
  const int n = r.c.scenario.plant.n;
  r.c.following_error = VectorJ::Constant(n, k.def * kDeg);
  const YAML::Node v = r.value(k);
  if (!v) return;
  if (v.IsScalar()) return r.c.following_error.setConstant(r.number(k) * kDeg), void();
  const auto deg = detail::yaml_vector(r.node, Reader::leaf(k), r.path, r.field(k), n);
  for (int i = 0; i < n; ++i) {
    if (!k.key.range.contains(deg[i])) r.fail(k, "must be " + k.key.range.text(k.key.unit), &v);
    r.c.following_error(i) = deg[i] * kDeg;
  }
}

/// The block, then its file must load and its reference stay inside the joint and velocity limits.
void read_excitation(Reader& r, const Rule& k) {
  if (!read_block(r, k)) return;
  const RobotModel& robot = r.c.scenario.plant;
  try {
    const ExcitationTrajectory e = ExcitationTrajectory::load(r.c.excitation, robot.n);
    const std::string bad = e.check_limits(robot.q_min(), robot.q_max(), robot.qd_max(), r.c.scenario.dt);
    if (!bad.empty()) throw ConfigError(r.c.excitation + ": " + bad);
  } catch (const std::invalid_argument& e) {
    const YAML::Node at = r.value(k);
    detail::yaml_fail(r.path, "excitation.file", e.what(), &at);
  }
}

void read_schedule(Reader& r, const Rule& k) {
  const YAML::Node list = r.value(k);
  if (!list) return;
  if (!list.IsSequence()) r.fail(k, std::string("expected a list of ") + "{t, q_deg, duration}", &list);
  const auto rows = children(k.key.key);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string at = "schedule[" + std::to_string(i) + "]";
    if (!list[i].IsMap()) detail::yaml_fail(r.path, at, "expected {t, q_deg, duration}", &list);
    check_known(list[i], rows, r.path, at + ".");
    Reader entry{r.path, r.c, list[i], at + "."};
    for (const Rule* c : rows) c->read(entry, *c);
  }
}

// ---------------------------------------------------------------- the table
// clang-format off
using R = Reader;
using K = Rule;

const Rule kRules[] = {
  row("scenario", "file", "", 0, kNone, "", "", "the plant and the controller's model, dt, noise (data/scenarios/*.yaml; docs/model.md)",
      [](R& r, const K& k) { r.c.scenario = load_scenario(r.file(k)); }),
  row("gains", "file", "the dissertation's", 0, kNone, "", "",
      "PID (3.5) and VS (§7.2) gains (data/gains/*.yaml); default Kp = Kv = 80, Ki = 4 and the §7.2 VS set",
      [](R& r, const K& k) {
        const int n = r.c.scenario.plant.n;
        const std::string f = r.file(k);
        if (!f.empty()) return load_gains_file(f, n, r.c.pid, r.c.vs, r.c.force_gains);
        r.c.pid = PidGains::thesis(n);
        r.c.vs = VsGains::thesis();
      }),
  row("gain_limits", "mapping", "", 0, kNone, "", "{kp_max, kv_max, ki_max, f_max, alpha_max}",
      "upper bounds on accepted gains, in the file and over LCM (beta: the joints' torque limits)",
      [](R& r, const K& k) {
        r.c.gain_limits.beta_max = r.c.scenario.plant.tau_max();
        read_block(r, k);
      }),
  row("gain_limits.kp_max", "number", "40000", 4e4, above(0, true), "1/s^2", "", "largest Kp",
      [](R& r, const K& k) { r.c.gain_limits.kp_max = r.number(k); }),
  row("gain_limits.kv_max", "number", "400", 400, above(0, true), "1/s", "", "largest Kv",
      [](R& r, const K& k) { r.c.gain_limits.kv_max = r.number(k); }),
  row("gain_limits.ki_max", "number", "2000000", 2e6, above(0, true), "1/s^3", "", "largest Ki",
      [](R& r, const K& k) { r.c.gain_limits.ki_max = r.number(k); }),
  row("gain_limits.f_max", "number", "1000", 1e3, above(0, true), "", "", "largest |F| entry (7.1)",
      [](R& r, const K& k) { r.c.gain_limits.f_max = r.number(k); }),
  row("gain_limits.alpha_max", "number", "500", 500, above(0, true), "", "",
      "largest alpha: N m per unit Y (torque injection) or 1/s (model injection)",
      [](R& r, const K& k) { r.c.gain_limits.alpha_max = r.number(k); }),
  row("gain_limits.beta_accel_max", "number", "10000", 1e4, above(0, true), "rad/s^2", "",
      "model injection: largest beta (an acceleration; torque injection's bound is the torque limit)",
      [](R& r, const K& k) { r.c.gain_limits.beta_accel_max = r.number(k); }),
  row("allow_force", "boolean", "false", 0, kNone, "", "",
      "accept gains that fail the Routh test (3.21) when they say force: true",
      [](R& r, const K& k) { r.c.allow_force = r.boolean(k, false); }),
  row("controller", "string", "ctpid", 0, kNone, "", "ct, ctpid, ctpid_vs, nn_vs, position, pd_gravity",
      "the law at start (densort/registry.hpp); switched at run time over LCM",
      [](R& r, const K& k) {
        const std::string s = r.text(k);
        const LawInfo* law = find_law(s);
        if (!law)
          throw ConfigError(r.path + ": field 'controller': unknown controller '" + s + "' (" + law_names() + ")");
        r.c.controller = law->id;
      }),
  row("network", "file", "none", 0, kNone, "", "", "weight file of NN + VS (law 4, §7.3; docs/nn.md); none: no law 4",
      [](R& r, const K& k) {
        r.c.network = r.file(k);
        if (r.c.network.empty()) return;
        try {
          (void)NeuralInverseModel::load(r.c.network, r.c.scenario.plant.n);
        } catch (const std::invalid_argument& e) {
          r.fail(k, e.what());
        }
      }),
  row("drive", "mapping", "sim", 0, kNone, "", "{type: sim|stream|bcap, ...}",
      "the robot: the simulated plant, the RC7M's current stream, or b-CAP slave mode (docs/rc7m.md)",
      [](R& r, const K& k) { read_block(r, k); }),
  row("drive.type", "string", "sim", 0, kNone, "", "sim, stream, bcap", "which drive",
      [](R& r, const K& k) {
        const std::string type = r.text(k);
        if (type == "sim") r.c.drive.kind = DriveKind::kSim;
        else if (type == "stream") r.c.drive.kind = DriveKind::kStream;
        else if (type == "bcap") r.c.drive.kind = DriveKind::kBcap;
        else r.fail(k, "expected sim, stream or bcap");
      }),
  row("drive.transport", "string", "udp", 0, kNone, "", "udp, tcp", "the link to the controller",
      [](R& r, const K& k) {
        try {
          r.c.drive.stream.transport = r.c.drive.bcap.transport = parse_transport(r.text(k));
        } catch (const std::invalid_argument& e) {
          r.fail(k, e.what());
        }
      }),
  row("drive.host", "string", "127.0.0.1", 0, kNone, "", "", "the controller's address",
      [](R& r, const K& k) { r.c.drive.stream.host = r.c.drive.bcap.host = r.text(k); }),
  row("drive.port", "integer", "5010 (bcap: 5007)", 5010, count(1, 65535, true), "", "", "the controller's port",
      [](R& r, const K& k) {
        const int p = static_cast<int>(r.number(k, r.c.drive.kind == DriveKind::kBcap ? 5007 : 5010));
        r.c.drive.stream.port = r.c.drive.bcap.port = p;
      }),
  row("drive.max_misses", "integer", "10", 10, count(1, 1000, false), "cycles", "",
      "DRIVE_LINK_LOST after this many cycles in a row without a fresh state",
      [](R& r, const K& k) { r.c.drive.stream.max_misses = r.c.drive.bcap.max_misses = static_cast<int>(r.number(k)); }),
  row("drive.connect_timeout_s", "number", "5", 5.0, left_open(0, 60), "s", "", "stream: the first state frame within this",
      [](R& r, const K& k) { r.c.drive.stream.connect_timeout = r.number(k); }),
  row("drive.mode", "string", "0x102", 0, kNone, "", "0x002, 0x102, 0x202", "b-CAP slave mode: joint, modes 0/1/2",
      [](R& r, const K& k) {
        const std::string mode = r.text(k);
        char* end = nullptr;
        const long m = std::strtol(mode.c_str(), &end, 0);
        if (!end || *end || (m != 0x002 && m != 0x102 && m != 0x202))
          r.fail(k, "slave mode must be 0x002, 0x102 or 0x202 (joint, modes 0/1/2)");
        r.c.drive.bcap.mode = static_cast<std::int32_t>(m);
      }),
  row("drive.period_ms", "number", "1 (rc8: 8)", 0, kNone, "ms", "1 (RC7M), 8 (RC8)", "b-CAP: the controller's slave cycle",
      [](R& r, const K& k) { r.period_given = r.number(k, 0.0); }),
  row("drive.controller", "string", "rc7m (period_ms 8: rc8)", 0, kNone, "", "rc7m, rc8",
      "b-CAP: the controller kind, its call sequence, provider, slave cycle and array formats (docs/rc7m.md)",
      [](R& r, const K& k) {
        try {
          r.c.drive.bcap.controller = parse_bcap_controller(r.text(k, r.period_given == 8.0 ? "rc8" : "rc7m"));
        } catch (const std::invalid_argument& e) {
          r.fail(k, e.what());
        }
        const bool rc8 = r.c.drive.bcap.controller == BcapController::kRc8;
        const double period = r.period_given == 0.0 ? (rc8 ? 8.0 : 1.0) : r.period_given;
        if (period != (rc8 ? 8.0 : 1.0))
          detail::yaml_fail(r.path, "drive.period_ms",
                            rc8 ? "the RC8's slave cycle is 8 ms"
                                : "the RC7M's slave cycle is 1 ms (RC8: 8, with controller: rc8)",
                            &r.node);
        r.c.drive.bcap.period_cycles = static_cast<int>(period);  // the engine runs at 1 ms
      }),
  row("drive.float32", "boolean", "true (rc8: false)", 0, kNone, "", "", "b-CAP: R4 arrays (the RC7M's) or R8",
      [](R& r, const K& k) {
        const bool rc8 = r.c.drive.bcap.controller == BcapController::kRc8;
        r.c.drive.bcap.float32 = r.boolean(k, !rc8);
        if (rc8 && r.c.drive.bcap.float32) r.fail(k, "the RC8 takes R8 arrays (float32: false)");
      }),
  row("drive.current_readback", "boolean", "true", 0, kNone, "", "", "b-CAP: read the motor currents back",
      [](R& r, const K& k) { r.c.drive.bcap.current_readback = r.boolean(k, true); }),
  row("drive.time_stamp", "boolean", "true", 0, kNone, "", "", "b-CAP RC8: use the controller's time stamp",
      [](R& r, const K& k) { r.c.drive.bcap.time_stamp = r.boolean(k, true); }),
  row("drive.current_scale", "number", "1", 1.0, open(0, 1e3), "A per unit", "", "b-CAP: the current readback's unit",
      [](R& r, const K& k) { r.c.drive.bcap.current_scale = r.number(k); }),
  row("drive.key_file", "file", "none", 0, kNone, "", "", "stream: the key of the RC7M side's frames",
      [](R& r, const K& k) { r.c.drive.stream.key_file = r.file(k); }),
  row("drive.write", "string", "position", 0, kNone, "", "position, velocity",
      "stream with its own servo: q_target, or Denso's velocity mode (dq per cycle)",
      [](R& r, const K& k) {
        const std::string w = r.text(k);
        if (w != "position" && w != "velocity")
          r.fail(k, "expected position (q_target) or velocity (Denso's velocity mode: dq per cycle)");
        r.c.drive.stream.velocity_mode = w == "velocity";
      }),
  row("drive.servo_kp", "list", "none", 0, kNone, "", "6 numbers", "stream: the RC7M side's servo P gains",
      [](R& r, const K& k) { read_servo(r, k, r.c.drive.stream.kp); }),
  row("drive.servo_ki", "list", "none", 0, kNone, "", "6 numbers", "stream: the RC7M side's servo I gains",
      [](R& r, const K& k) { read_servo(r, k, r.c.drive.stream.ki); }),
  row("drive.servo_kd", "list", "none", 0, kNone, "", "6 numbers", "stream: the RC7M side's servo D gains",
      [](R& r, const K& k) { read_servo(r, k, r.c.drive.stream.kd); }),
  row("model_point", "string", "actual", 0, kNone, "", "actual, desired",
      "where the model is evaluated: the measured state, or the reference (Fig. 3.7)",
      [](R& r, const K& k) {
        const std::string p = r.text(k);
        if (p != "actual" && p != "desired") r.fail(k, "expected 'actual' or 'desired'");
        r.c.point = p == "actual" ? ModelPoint::kActual : ModelPoint::kDesired;
      }),
  row("half_step_prediction", "boolean", "true", 0, kNone, "", "",
      "laws 1-4 evaluate the model half a period ahead; false: the textbook sampled laws (3.1), (3.5)",
      [](R& r, const K& k) { r.c.half_step_prediction = r.boolean(k, true); }),
  row("start_q_deg", "list", "the middle of the joint limits", 0, kNone, "deg", "one number per joint",
      "the simulated plant's initial pose (native joint angles)",
      [](R& r, const K& k) { read_start(r, k); }),
  row("blend_time", "number", "0.2", 0.2, closed(0, 10), "s", "", "bumpless controller / gains switch: the fade",
      [](R& r, const K& k) { r.c.blend_time = r.number(k); }),
  row("hold_time", "number", "0.5", 0.5, left_open(0, 10), "s", "", "HOLD: stop within this time",
      [](R& r, const K& k) { r.c.hold_time = r.number(k); }),
  row("position_margin_deg", "number", "2", 2.0, closed(0, 10), "deg", "",
      "supervisor: fault beyond the joint limits plus this",
      [](R& r, const K& k) { r.c.position_margin = r.number(k) * kDeg; }),
  row("following_error_deg", "number or list", "10", 10.0, left_open(0, 180, "on every joint"), "deg", "",
      "supervisor: fault 27 when |q - q_ref| exceeds this on a joint (one number, or one per joint)",
      [](R& r, const K& k) { read_following_error(r, k); }),
  row("setpoint_limits", "string", "scale", 0, kNone, "", "scale, refuse",
      "a move too fast for the velocity / acceleration limits: lengthen it, or refuse it",
      [](R& r, const K& k) {
        const std::string p = r.text(k);
        if (p != "scale" && p != "refuse")
          r.fail(k, "expected 'scale' (lengthen a move the limits do not allow) or 'refuse'");
        r.c.setpoint_policy = p == "scale" ? TimeScaling::kScale : TimeScaling::kRefuse;
      }),
  row("motion_limit_factor", "number", "0.9", 0.9, left_open(0, 1), "", "",
      "moves are planned to this fraction of the velocity and acceleration limits",
      [](R& r, const K& k) { r.c.motion_limit_factor = r.number(k); }),
  row("network_budget_us", "number", "100", 100.0, left_open(0, 500, "(the loop's period is 1000 us)"), "us", "",
      "a network must evaluate within this (median of its trial runs) to be swapped in",
      [](R& r, const K& k) { r.c.network_budget_us = r.number(k); }),
  row("lease_timeout_ms", "number", "500", 500.0, closed(50, 10000), "ms", "",
      "the command lease expires after this long without renewal (docs/engine.md)",
      [](R& r, const K& k) { r.c.lease_timeout = r.number(k) * 1e-3; }),
  row("excitation", "mapping", "none", 0, kNone, "", "{file, start_s}",
      "identification: an excitation played once (docs/identification.md)",
      [](R& r, const K& k) { read_excitation(r, k); }),
  row("excitation.file", "file", "", 0, kNone, "", "", "the excitation; its reference must stay inside the limits",
      [](R& r, const K& k) { r.c.excitation = r.file(k); }),
  row("excitation.start_s", "number", "0", 0.0, above(0, false), "s", "", "the engine time it starts at",
      [](R& r, const K& k) { r.c.excitation_start = r.number(k); }),
  row("schedule", "list", "none", 0, kNone, "", "[{t, q_deg, duration}, ...]",
      "setpoints at fixed engine times (deterministic runs)",
      [](R& r, const K& k) { read_schedule(r, k); }),
  row("schedule[].t", "number", "", 0, above(0, false), "s", "", "when (in time order)",
      [](R& r, const K& k) {
        const double t = r.number(k);
        if (!r.c.schedule.empty() && t < r.c.schedule.back().t) r.fail(k, "the schedule must be in time order");
        r.c.schedule.emplace_back().t = t;
      }),
  row("schedule[].q_deg", "list", "", 0, kNone, "deg", "one number per joint", "the target, inside the joint limits",
      [](R& r, const K& k) { r.c.schedule.back().q = joint_angles(r, k); }),
  row("schedule[].duration", "number", "", 0, left_open(0, 3600), "s", "", "the move's duration",
      [](R& r, const K& k) { r.c.schedule.back().duration = r.number(k); }),
};
// clang-format on

const std::vector<Rule>& rules() {
  static const std::vector<Rule> all(std::begin(kRules), std::end(kRules));
  return all;
}

}  // namespace

bool ConfigRange::contains(double v) const noexcept {
  if (!any()) return true;
  if (whole && v != std::floor(v)) return false;
  return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
}

std::string ConfigRange::text(const char* unit) const {
  if (!any()) return "";
  std::string s;
  if (dots) s = number_text(lo) + ".." + number_text(hi);
  else if (std::isinf(hi)) s = std::string(lo_open ? "> " : ">= ") + number_text(lo);
  else
    s = std::string("in ") + (lo_open ? "(" : "[") + number_text(lo) + ", " + number_text(hi) + (hi_open ? ")" : "]");
  if (unit && *unit) s += std::string(" ") + unit;
  if (note && *note) s += std::string(" ") + note;
  return s;
}

namespace {

/// What no single key decides: the gains against their limits and allow_force,
/// the controller against the drive and the network.
void check_across_keys(const std::string& path, const YAML::Node& root, EngineConfig& c) {
  try {
    c.pid.validate(c.scenario.plant.n, c.force_gains, &c.gain_limits);
    c.vs.validate(c.scenario.plant.n, &c.gain_limits);
  } catch (const std::invalid_argument& e) {
    detail::yaml_fail(path, "gains", e.what(), &root);
  }
  if (c.force_gains && !c.allow_force)
    detail::yaml_fail(path, "gains",
                      "the gains file sets force: true, and this config does not allow force (allow_force)", &root);
  try {
    check_controller_for_drive(c, path);
  } catch (const std::invalid_argument& e) {
    detail::yaml_fail(path, "controller", e.what(), &root);
  }
  if (const LawInfo* law = find_law(c.controller); law && law->needs_network && c.network.empty())
    detail::yaml_fail(path, "controller", std::string(law->name) + " needs a 'network:' weight file", &root);
}

/// A Markdown table cell: "-" when empty, and '|' escaped.
std::string cell(const std::string& s) {
  if (s.empty()) return "-";
  std::string out;
  for (char ch : s) out += ch == '|' ? std::string("\\|") : std::string(1, ch);
  return out;
}

}  // namespace

EngineConfig load_engine_config(const std::string& path) {
  const YAML::Node root = detail::yaml_load_file(path);
  if (!root.IsMap()) detail::yaml_fail(path, "(top level)", "expected a mapping");
  std::vector<const Rule*> top;
  for (const Rule& r : rules())
    if (!std::strpbrk(r.key.key, ".[")) top.push_back(&r);
  check_known(root, top, path, "");
  EngineConfig c;
  c.source = path;
  Reader reader{path, c, root, ""};
  for (const Rule* r : top) r->read(reader, *r);
  check_across_keys(path, root, c);
  return c;
}

void parse_drive_url(const std::string& url, DriveConfig& d) {
  if (url == "sim") {
    d.kind = DriveKind::kSim;
    return;
  }
  const auto sep = url.find("://");
  const auto plus = url.find('+');
  const auto colon = url.rfind(':');
  if (sep == std::string::npos || plus == std::string::npos || plus > sep || colon <= sep + 3)
    throw ConfigError("drive '" + url +
                      "': expected sim, stream+udp://HOST:PORT, stream+tcp://..., bcap+udp://... or bcap+tcp://...");
  const std::string kind = url.substr(0, plus), tr = url.substr(plus + 1, sep - plus - 1);
  const std::string host = url.substr(sep + 3, colon - sep - 3), port_s = url.substr(colon + 1);
  if (kind == "stream") d.kind = DriveKind::kStream;
  else if (kind == "bcap") d.kind = DriveKind::kBcap;
  else throw ConfigError("drive '" + url + "': kind must be stream or bcap");
  d.stream.transport = d.bcap.transport = parse_transport(tr);
  char* end = nullptr;
  const long port = std::strtol(port_s.c_str(), &end, 10);
  if (port_s.empty() || !end || *end || port < 1 || port > 65535)
    throw ConfigError("drive '" + url + "': port must be 1..65535");
  d.stream.host = d.bcap.host = host;
  d.stream.port = d.bcap.port = static_cast<int>(port);
}

void check_controller_for_drive(const EngineConfig& c, const std::string& where) {
  const bool position_drive = c.drive.kind == DriveKind::kBcap;
  const LawInfo* law = find_law(c.controller);
  const bool position_law = law && law->claims == CommandInterface::kJointPosition;
  if (position_drive && !position_law)
    throw ConfigError(where +
                      ": field 'controller': the b-CAP slave-mode drive streams positions only; "
                      "torque controllers are refused on it (use controller: position)");
  if (!position_drive && position_law)
    throw ConfigError(where + ": field 'controller': '" + std::string(law->name) +
                      "' needs a position drive (drive: {type: bcap})");
}

const std::vector<ConfigKey>& engine_config_keys() {
  static const std::vector<ConfigKey> keys = [] {
    std::vector<ConfigKey> k;
    for (const Rule& r : rules()) k.push_back(r.key);
    return k;
  }();
  return keys;
}

std::string engine_config_help(bool markdown) {
  std::string s;
  if (markdown)
    s = "# Engine config reference\n\n"
        "<!-- Generated by `densort-engine --help-config=markdown` from the table in cpp/src/engine_config.cpp;\n"
        "     tests/python/test_engine_config.py checks that this page is current. -->\n\n"
        "The engine reads one YAML file (`densort-engine --config FILE`, `densort.Engine(config)`; examples in\n"
        "`python/densort/data/engine/`). Paths resolve against the file's folder, then its parent. An unknown\n"
        "key is refused, naming the closest known one; a value out of its range is refused, naming the file,\n"
        "line and key. Keys are read in this order.\n\n"
        "| key | type | default | range | unit | meaning |\n|---|---|---|---|---|---|\n";
  else s = "densort-engine config keys (YAML; docs/reference/engine-config.md), in the order they are read:\n\n";
  for (const ConfigKey& k : engine_config_keys()) {
    std::string range = k.range.any() ? k.range.text("") : std::string(k.choices);
    if (range.rfind("in ", 0) == 0) range = range.substr(3);
    const std::string def = *k.fallback ? k.fallback : "required";
    if (markdown)
      s += "| `" + std::string(k.key) + "` | " + k.type + " | " + cell(def) + " | " + cell(range) + " | " +
           cell(k.unit) + " | " + cell(k.doc) + " |\n";
    else
      s += "  " + std::string(k.key) + " (" + k.type + (*k.unit ? std::string(", ") + k.unit : "") + "; default " +
           def + (range.empty() ? "" : "; " + range) + ")\n      " + k.doc + "\n";
  }
  return s;
}

}  // namespace densort
