// densort/scenario.hpp — an uncertainty scenario (dissertation §7, docs/experiments.md): the "true" plant
// and the controller's model of it, read from YAML
// (python/densort/data/scenarios/*.yaml documents every field).
#pragma once

#include <string>

#include "densort/plant.hpp"
#include "densort/rigid_body.hpp"
#include "densort/robot_model.hpp"

namespace densort {

struct Scenario {
  std::string name, source, description;
  RobotModel plant;                          ///< the true robot (friction smoothing set)
  RigidBody payload;                         ///< on the true robot's flange
  RobotModel model;                          ///< what the controller believes
  RigidBody model_payload;                   ///< the payload the controller believes in
  int substeps = 4;                          ///< RK4 steps per control period
  Integrator integrator = Integrator::kRk4;  ///< plant.integrator: rk4 | rk4_frozen_inertia (plant.hpp)
  bool quantise = true;                      ///< quantise encoder readings (Table 6.1)
  double velocity_cutoff_hz = 100.0;
  int velocity_order = 2;      ///< finite-difference order (1 or 2)
  double dt = 1e-3;            ///< control period [s]
  double current_noise = 0.0;  ///< plant: std of white noise on each motor current [A] (drive.hpp)
  unsigned current_noise_seed = 1;
  // Plant uncertainty of a robustness sweep (docs/sweeps.md). The true robot's
  // link masses and inertias (plant.mass_scale) and its joints' friction
  // (plant.friction_scale) are scaled when the scenario is read, so `plant`
  // already holds them; these two act in the simulated drive (SimDrive):
  int delay_cycles = 0;        ///< the torque commanded in period k acts in period k + delay_cycles
  double encoder_noise = 0.0;  ///< std of white noise on each encoder reading, before quantisation [counts]
  unsigned encoder_noise_seed = 1;
};

/// Read a scenario; relative robot/drive paths resolve against the scenario's
/// folder, then its parent (the data folder). Errors name the file and field.
Scenario load_scenario(const std::string& path);

}  // namespace densort
