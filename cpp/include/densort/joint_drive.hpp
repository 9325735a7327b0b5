// densort/joint_drive.hpp — drive-train parameters of one joint (dissertation Table 6.1; docs/model.md).
//
// Joint torque from motor current:  tau = G * Kt * i      (Table 6.1)
// Reflected rotor inertia on the diagonal of M:  Jm * G^2
// Friction (joint side):  F(qd) = b qd + tau_c s(qd),
//   s(qd) = sign(qd) if coulomb_smoothing == 0, else tanh(qd / coulomb_smoothing).
// Encoder resolution: encoder_counts_per_deg counts per joint degree.
// Limits are the controller's native ranges, stored in radians.
#pragma once

#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace densort {

struct JointDrive {
  std::string name = "joint";
  double gear_ratio = 1.0;              ///< G, motor turns per joint turn [-]
  double torque_constant = 1.0;         ///< Kt, motor side [N m / A]
  double encoder_counts_per_deg = 0.0;  ///< joint-side resolution [count/deg]; 0 = ideal encoder
  double rotor_inertia = 0.0;           ///< Jm, motor side [kg m^2]
  double viscous_friction = 0.0;        ///< b, joint side [N m s / rad]
  double coulomb_friction = 0.0;        ///< tau_c, joint side [N m]
  double coulomb_smoothing = 0.0;       ///< velocity scale of tanh(qd / v) [rad/s]; 0 = sign()
  double q_min = -3.14159265358979;     ///< [rad]
  double q_max = 3.14159265358979;      ///< [rad]
  double qd_max = 1e9;                  ///< |qd| limit [rad/s]
  double qdd_max = 1e9;                 ///< |qdd| limit of the reference [rad/s^2] (acceleration_limit_deg_s2)
  double current_max = 1e9;             ///< |i| limit [A]

  /// Joint torque that the current limit allows: G * Kt * i_max [N m].
  double torque_max() const { return gear_ratio * torque_constant * current_max; }
  /// Reflected rotor inertia Jm G^2 [kg m^2].
  double reflected_inertia() const { return rotor_inertia * gear_ratio * gear_ratio; }
  /// Encoder quantum [rad]; 0 for an ideal encoder.
  double encoder_quantum() const;

  /// Throws std::invalid_argument naming `what` on a non-physical value.
  void validate(const std::string& what) const;
};

/// Load the drive file (YAML, see python/densort/data/vp6242_drive.yaml).
/// `expected_joints` < 0 accepts any count. Errors name the file and the field.
std::vector<JointDrive> load_drive_file(const std::string& path, int expected_joints = -1);

/// Parse a `joints:` list from an already-open YAML node; `where` prefixes errors.
std::vector<JointDrive> parse_drive_node(const YAML::Node& node, const std::string& where, int expected_joints = -1);

}  // namespace densort
