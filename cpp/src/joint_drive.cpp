#include "densort/joint_drive.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "yaml_util.hpp"

namespace densort {

namespace {
constexpr double kDeg = M_PI / 180.0;
}

double JointDrive::encoder_quantum() const {
  return encoder_counts_per_deg > 0.0 ? kDeg / encoder_counts_per_deg : 0.0;
}

void JointDrive::validate(const std::string& what) const {
  auto positive = [&](double v, const char* field) {
    if (!(std::isfinite(v) && v > 0.0)) {
      std::ostringstream s;
      s << what << ": field '" << field << "' must be > 0 (got " << v << ")";
      throw ConfigError(s.str());
    }
  };
  auto non_negative = [&](double v, const char* field) {
    if (!(std::isfinite(v) && v >= 0.0)) {
      std::ostringstream s;
      s << what << ": field '" << field << "' must be >= 0 (got " << v << ")";
      throw ConfigError(s.str());
    }
  };
  positive(gear_ratio, "gear_ratio");
  positive(torque_constant, "torque_constant");
  non_negative(encoder_counts_per_deg, "encoder_counts_per_deg");
  non_negative(rotor_inertia, "rotor_inertia");
  non_negative(viscous_friction, "viscous_friction");
  non_negative(coulomb_friction, "coulomb_friction");
  non_negative(coulomb_smoothing, "coulomb_smoothing");
  positive(qd_max, "velocity_limit_deg_s");
  positive(qdd_max, "acceleration_limit_deg_s2");
  positive(current_max, "current_limit");
  if (!(std::isfinite(q_min) && std::isfinite(q_max) && q_min < q_max)) {
    std::ostringstream s;
    s << what << ": field 'position_limits_deg' must be [min, max] with min < max (got [" << q_min / kDeg << ", "
      << q_max / kDeg << "])";
    throw ConfigError(s.str());
  }
}

std::vector<JointDrive> parse_drive_node(const YAML::Node& root, const std::string& where, int expected_joints) {
  using namespace detail;
  const YAML::Node joints = root["joints"];
  if (!joints || !joints.IsSequence()) yaml_fail(where, "joints", "expected a list of joint drive entries", &root);
  if (expected_joints >= 0 && static_cast<int>(joints.size()) != expected_joints)
    yaml_fail(where, "joints",
              "the robot has " + std::to_string(expected_joints) + " joints but the drive file lists " +
                  std::to_string(joints.size()),
              &joints);
  std::vector<JointDrive> out;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const YAML::Node j = joints[i];
    const std::string f = "joints[" + std::to_string(i) + "].";
    if (!j.IsMap()) yaml_fail(where, "joints[" + std::to_string(i) + "]", "expected a mapping", &j);
    JointDrive d;
    d.name = yaml_string(j, "name", where, f + "name", false, "joint" + std::to_string(i + 1));
    d.gear_ratio = yaml_double(j, "gear_ratio", where, f + "gear_ratio");
    d.torque_constant = yaml_double(j, "torque_constant", where, f + "torque_constant");
    d.encoder_counts_per_deg = yaml_double(j, "encoder_counts_per_deg", where, f + "encoder_counts_per_deg", false, 0);
    d.rotor_inertia = yaml_double(j, "rotor_inertia", where, f + "rotor_inertia", false, 0);
    d.viscous_friction = yaml_double(j, "viscous_friction", where, f + "viscous_friction", false, 0);
    d.coulomb_friction = yaml_double(j, "coulomb_friction", where, f + "coulomb_friction", false, 0);
    d.coulomb_smoothing = yaml_double(j, "coulomb_smoothing", where, f + "coulomb_smoothing", false, 0);
    const auto lim = yaml_vector(j, "position_limits_deg", where, f + "position_limits_deg", 2);
    d.q_min = lim[0] * kDeg;
    d.q_max = lim[1] * kDeg;
    d.qd_max = yaml_double(j, "velocity_limit_deg_s", where, f + "velocity_limit_deg_s", false, 1e9) * kDeg;
    d.qdd_max = yaml_double(j, "acceleration_limit_deg_s2", where, f + "acceleration_limit_deg_s2", false, 1e9) * kDeg;
    d.current_max = yaml_double(j, "current_limit", where, f + "current_limit", false, 1e9);
    d.validate(where + ": joints[" + std::to_string(i) + "] (" + d.name + ")");
    out.push_back(d);
  }
  return out;
}

std::vector<JointDrive> load_drive_file(const std::string& path, int expected_joints) {
  const YAML::Node root = detail::yaml_load_file(path);
  if (!root.IsMap()) detail::yaml_fail(path, "(top level)", "expected a mapping with a 'joints' list");
  return parse_drive_node(root, path, expected_joints);
}

}  // namespace densort
