// Load the VP6242's URDF, compute a torque, run ten engine cycles in-process (docs/engine.md).
#include <densort/dynamics.hpp>
#include <densort/engine.hpp>
#include <densort/version.hpp>

#include <cstdio>
#include <string>

int main() {
  const std::string data = DENSORT_DATA_DIR;  // densort_DATA_DIR: the shipped robot and engine files
  densort::Dynamics robot(densort::load_robot(data + "/vp6242.urdf", data + "/vp6242_drive.yaml"));
  densort::VectorJ q = densort::VectorJ::Zero(6), zero = densort::VectorJ::Zero(6), tau(6);
  q(2) = 1.5707963267948966;                   // J3 at 90 deg: the arm's start pose
  robot.inverse_dynamics(q, zero, zero, tau);  // tau = G(q) [N m] at rest, dissertation (2.1)
  densort::Engine engine(densort::load_engine_config(data + "/engine/thesis.yaml"));
  for (int k = 0; k < 10; ++k) engine.step(k * engine.dt(), 1000 * k);  // ten 1 ms cycles, simulated arm
  densort::StatusSample s{};
  int samples = 0;
  while (engine.pop_status(s)) ++samples;
  std::printf("densort %s\nG(q) [N m]: %.6f %.6f %.6f %.6f %.6f %.6f\n", densort::kVersion, tau(0), tau(1), tau(2),
              tau(3), tau(4), tau(5));
  std::printf("cycles %lld samples %d state %d tau_cmd[1] %.6f\n", static_cast<long long>(engine.cycles()), samples,
              static_cast<int>(engine.state()), s.tau_cmd[1]);
  return engine.cycles() == 10 ? 0 : 1;
}
