// densort/scenario.hpp — an uncertainty scenario (SPEC §7): the "true" plant
// and the controller's model of it, read from YAML
// (python/densort/data/scenarios/*.yaml documents every field).
#pragma once

#include <string>

#include "densort/robot_model.hpp"
#include "densort/rigid_body.hpp"

namespace densort {

struct Scenario {
  std::string name, source, description;
  RobotModel plant;            ///< the true robot (friction smoothing set)
  RigidBody payload;           ///< on the true robot's flange
  RobotModel model;            ///< what the controller believes
  RigidBody model_payload;     ///< the payload the controller believes in
  int substeps = 4;            ///< RK4 steps per control period
  bool quantise = true;        ///< quantise encoder readings (Table 6.1)
  double velocity_cutoff_hz = 100.0;
  int velocity_order = 2;      ///< finite-difference order (1 or 2)
  double dt = 1e-3;            ///< control period [s]
  double current_noise = 0.0;  ///< plant: std of white noise on each motor current [A] (drive.hpp)
  unsigned current_noise_seed = 1;
};

/// Read a scenario; relative robot/drive paths resolve against the scenario's
/// folder, then its parent (the data folder). Errors name the file and field.
Scenario load_scenario(const std::string& path);

}  // namespace densort
