// Benchmark (not a test): closed-loop simulation speed, thesis scenario,
// plant + CT + PID + VS at 1 kHz, lock-step, in C++. Reports simulated seconds
// per wall second (median of 7 runs of 25 s) for the plant integrators
// (plant.hpp), and each one's peak tracking errors on the dissertation's 2 s
// moves against the reference integrator (RK4, 2 sub-steps), in the same run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "densort/simulation.hpp"

using namespace densort;

namespace {
struct Result {
  double median, lo, hi;
  std::vector<double> peak;  // per joint, deg
};

/// The dissertation's 10 s moves (§7.1-7.2: start at 4 s, hold 20 s, back, hold 9 s): peak |e| per joint [deg].
std::vector<double> peaks_10s(Scenario s, int substeps, Integrator integ, const VsGains& vs) {
  s.substeps = substeps;
  s.integrator = integ;
  VectorJ q0(6);
  q0 << 0, 0, M_PI / 2, 0, 0, 0;
  const VectorJ q1 = q0 + VectorJ::Constant(6, M_PI / 4);
  Simulation sim(s, ControllerKind::kCtPidVs, PidGains::thesis(6), vs);
  sim.reset(q0, q0);
  const SimulationLog L = sim.run({{4.0, q1, 10.0}, {34.0, q0, 10.0}}, 53.0);
  std::vector<double> p(6, 0.0);
  for (int i = 0; i < L.steps; ++i)
    for (int j = 0; j < 6; ++j) p[j] = std::max(p[j], std::abs(L.status[i].e[j]) * 180.0 / M_PI);
  return p;
}

Result measure(Scenario s, int substeps, Integrator integ, const VsGains& vs) {
  s.substeps = substeps;
  s.integrator = integ;
  VectorJ q0(6);
  q0 << 0, 0, M_PI / 2, 0, 0, 0;
  const VectorJ q1 = q0 + VectorJ::Constant(6, M_PI / 4);
  std::vector<double> rate;
  Result r;
  for (int k = 0; k < 7; ++k) {
    Simulation sim(s, ControllerKind::kCtPidVs, PidGains::thesis(6), vs);
    sim.reset(q0, q0);
    const auto t0 = std::chrono::steady_clock::now();
    const SimulationLog L = sim.run({{4.0, q1, 2.0}, {14.0, q0, 2.0}}, 25.0);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rate.push_back(25.0 / wall);
    if (L.faulted) std::printf("fault!\n");
    if (k == 0) {
      r.peak.assign(6, 0.0);
      for (int i = 0; i < L.steps; ++i)
        for (int j = 0; j < 6; ++j) r.peak[j] = std::max(r.peak[j], std::abs(L.status[i].e[j]) * 180.0 / M_PI);
    }
  }
  std::sort(rate.begin(), rate.end());
  r.median = rate[3];
  r.lo = rate.front();
  r.hi = rate.back();
  return r;
}
}  // namespace

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : DENSORT_DATA_DIR;
  const Scenario s = load_scenario(data + "/scenarios/thesis.yaml");
  VsGains vs = VsGains::thesis();
  vs.boundary_layer = 0.2;  // the experiments' delta (docs/experiments.md); 1e-13 chatters at round-off level
  const Result ref = measure(s, 2, Integrator::kRk4, vs);
  const std::vector<double> ref10 = peaks_10s(s, 2, Integrator::kRk4, vs);
  std::printf("C++ Simulation::run, thesis scenario, CT+PID+VS (delta 0.2), 25 s simulated, median of 7:\n");
  std::printf("  %-36s %6.0fx real time (min %.0fx, max %.0fx); peak |e| [deg]:", "RK4, 2 sub-steps (reference)",
              ref.median, ref.lo, ref.hi);
  for (double p : ref.peak) std::printf(" %.4f", p);
  std::printf("\n");
  struct Variant {
    const char* name;
    int substeps;
    Integrator integ;
  };
  for (const Variant v : {Variant{"RK4, 1 sub-step", 1, Integrator::kRk4},
                          Variant{"RK4 frozen inertia, 2 sub-steps", 2, Integrator::kRk4FrozenInertia},
                          Variant{"RK4 frozen inertia, 1 sub-step", 1, Integrator::kRk4FrozenInertia},
                          Variant{"RK4 frozen rigid body, 2 sub-steps", 2, Integrator::kRk4FrozenRigidBody},
                          Variant{"RK4 frozen rigid body, 1 sub-step", 1, Integrator::kRk4FrozenRigidBody}}) {
    const Result r = measure(s, v.substeps, v.integ, vs);
    const std::vector<double> p10 = peaks_10s(s, v.substeps, v.integ, vs);
    double worst = 0.0;
    for (int j = 0; j < 6; ++j) {
      worst = std::max(worst, std::abs(r.peak[j] - ref.peak[j]) / ref.peak[j]);
      worst = std::max(worst, std::abs(p10[j] - ref10[j]) / ref10[j]);
    }
    std::printf(
        "  %-36s %6.0fx real time (min %.0fx, max %.0fx), %.2fx the reference; largest peak change (2 s and 10 s "
        "moves) %.3f %%"
        " (target <= 1 %%: %s)\n",
        v.name, r.median, r.lo, r.hi, r.median / ref.median, 100.0 * worst, worst <= 0.01 ? "met" : "NOT met");
  }
  return 0;
}
