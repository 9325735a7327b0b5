// Benchmark (not a test): closed-loop simulation speed, thesis scenario,
// plant (RK4, scenario sub-steps) + CT + PID + VS at 1 kHz, lock-step, in C++.
// Reports simulated seconds per wall second (median of 7 runs of 25 s).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "densort/simulation.hpp"

using namespace densort;

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : DENSORT_DATA_DIR;
  const Scenario s = load_scenario(data + "/scenarios/thesis.yaml");
  VectorJ q0(6);
  q0 << 0, 0, M_PI / 2, 0, 0, 0;
  const VectorJ q1 = q0 + VectorJ::Constant(6, M_PI / 4);
  std::vector<double> rate;
  for (int r = 0; r < 7; ++r) {
    Simulation sim(s, ControllerKind::kCtPidVs, PidGains::thesis(6), VsGains::thesis());
    sim.reset(q0, q0);
    const auto t0 = std::chrono::steady_clock::now();
    const SimulationLog L = sim.run({{4.0, q1, 2.0}, {14.0, q0, 2.0}}, 25.0);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rate.push_back(25.0 / wall);
    if (L.faulted) std::printf("fault!\n");
  }
  std::sort(rate.begin(), rate.end());
  std::printf("C++ Simulation::run, thesis scenario, CT+PID+VS, %d RK4 sub-steps, 25 s simulated: "
              "median %.0fx real time (min %.0fx, max %.0fx); target >= 100x: %s\n",
              s.substeps, rate[3], rate.front(), rate.back(), rate[3] >= 100 ? "met" : "NOT met");
  return 0;
}
