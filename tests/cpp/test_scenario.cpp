// Plant uncertainty of a scenario (docs/sweeps.md): the true robot's link
// masses and inertias and its friction scaled, a transport delay and encoder
// noise in the simulated drive. Each is checked against the unperturbed plant.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>

#include <vector>

#include "alloc_counter.hpp"
#include "densort/drive.hpp"
#include "densort/scenario.hpp"
#include "densort/simulation.hpp"

#include <utility>

using namespace densort;

namespace {

const std::string kData = DENSORT_DATA_DIR;

/// The thesis scenario with `extra` lines added to its plant section, as a file.
std::string scenario_with(const std::string& extra) {
  static int k = 0;
  const std::string path =
      "/tmp/densort_scenario_test_" + std::to_string(::getpid()) + "_" + std::to_string(k++) + ".yaml";
  std::ofstream f(path);
  f << "name: t\nplant:\n  robot: " << kData << "/vp6242.urdf\n  drive: " << kData << "/vp6242_drive.yaml\n"
    << "  substeps: 2\n"
    << extra << "model:\n  robot: " << kData << "/vp6242.urdf\n  drive: " << kData << "/vp6242_drive.yaml\n";
  return path;
}

Scenario load(const std::string& extra) {
  const std::string p = scenario_with(extra);
  Scenario s = load_scenario(p);
  std::remove(p.c_str());
  return s;
}

std::string refusal(const std::string& extra) {
  const std::string p = scenario_with(extra);
  try {
    load_scenario(p);
  } catch (const std::invalid_argument& e) {
    std::remove(p.c_str());
    return e.what();
  }
  std::remove(p.c_str());
  return "";
}

VectorJ start_pose() {
  VectorJ q(6);
  q << 0, 0, M_PI / 2, 0, 0, 0;
  return q;
}

}  // namespace

TEST(PlantUncertainty, MassAndFrictionScalesReachThePlantOnly) {
  const Scenario ref = load("");
  const Scenario s =
      load("  mass_scale: [1.3, 0.7, 1.0, 1.2, 0.8, 1.1]\n  friction_scale: [2, 0.5, 1, 1.5, 0.25, 3]\n");
  const double ms[6] = {1.3, 0.7, 1.0, 1.2, 0.8, 1.1}, fs[6] = {2, 0.5, 1, 1.5, 0.25, 3};
  for (int i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(s.plant.link[i].m, ms[i] * ref.plant.link[i].m) << i;
    EXPECT_NEAR((s.plant.link[i].I_c - ms[i] * ref.plant.link[i].I_c).norm(), 0.0, 1e-15) << i;
    EXPECT_EQ(s.plant.link[i].c, ref.plant.link[i].c) << i;  // the COM is unchanged
    EXPECT_DOUBLE_EQ(s.plant.drive[i].viscous_friction, fs[i] * ref.plant.drive[i].viscous_friction) << i;
    EXPECT_DOUBLE_EQ(s.plant.drive[i].coulomb_friction, fs[i] * ref.plant.drive[i].coulomb_friction) << i;
    EXPECT_DOUBLE_EQ(s.plant.drive[i].rotor_inertia, ref.plant.drive[i].rotor_inertia) << i;
    EXPECT_DOUBLE_EQ(s.model.link[i].m, ref.model.link[i].m) << i;  // the controller's model is not touched
    EXPECT_DOUBLE_EQ(s.model.drive[i].coulomb_friction, ref.model.drive[i].coulomb_friction) << i;
  }
  // the gravity torque of the scaled plant: joint 2 carries links 2..6, so it changes by their mix of factors
  Dynamics a(ref.plant), b(s.plant);
  const VectorJ z = VectorJ::Zero(6);
  VectorJ ga(6), gb(6);
  a.inverse_dynamics(start_pose(), z, z, ga);
  b.inverse_dynamics(start_pose(), z, z, gb);
  EXPECT_GT(std::abs(gb(1) - ga(1)), 1e-3 * std::abs(ga(1)));
}

TEST(PlantUncertainty, BadValuesAreRefusedByName) {
  EXPECT_NE(refusal("  delay_cycles: 1.5\n").find("plant.delay_cycles"), std::string::npos);
  EXPECT_NE(refusal("  delay_cycles: -1\n").find("plant.delay_cycles"), std::string::npos);
  EXPECT_NE(refusal("  delay_cycles: 17\n").find("plant.delay_cycles"), std::string::npos);
  EXPECT_NE(refusal("  mass_scale: [1, 1, 0, 1, 1, 1]\n").find("plant.mass_scale[2]"), std::string::npos);
  EXPECT_NE(refusal("  mass_scale: [1, 1]\n").find("plant.mass_scale"), std::string::npos);
  EXPECT_NE(refusal("  friction_scale: [1, 1, 1, 1, .nan, 1]\n").find("plant.friction_scale[4]"), std::string::npos);
  EXPECT_NE(refusal("  encoder_noise_counts: -0.1\n").find("plant.encoder_noise_counts"), std::string::npos);
  EXPECT_NE(refusal("  encoder_noise_seed: -3\n").find("plant.encoder_noise_seed"), std::string::npos);
  EXPECT_EQ(refusal("  delay_cycles: 16\n  encoder_noise_counts: 2\n"), "");
}

// The delayed plant follows exactly the undelayed plant driven by the same
// torques written `d` periods later (the first command fills the delay line).
TEST(SimDrive, DelayShiftsTheAppliedTorqueByWholePeriods) {
  const Scenario s = load("  delay_cycles: 3\n");
  ASSERT_EQ(s.delay_cycles, 3);
  const int d = s.delay_cycles, N = 400;
  Plant pa(s.plant, s.payload, s.substeps), pb(s.plant, s.payload, s.substeps);
  SimDrive late(pa, s.dt, false), now(pb, s.dt, false);
  late.set_delay(d);
  late.activate(0);
  now.activate(0);
  pa.reset(start_pose(), VectorJ::Zero(6));
  pb.reset(start_pose(), VectorJ::Zero(6));
  auto torque = [](int k) {
    VectorJ t(6);
    for (int i = 0; i < 6; ++i) t(i) = 5.0 * std::sin(0.05 * k + i) + (i == 1 ? 40.0 : 0.0);
    return t;
  };
  DriveCommand c(6);
  c.motor_on = true;
  for (int k = 0; k < N; ++k) {
    c.tau = torque(k);
    ASSERT_EQ(late.write(c), DriveResult::kOk);
    c.tau = torque(std::max(0, k - d));  // what the delayed drive must apply now
    ASSERT_EQ(now.write(c), DriveResult::kOk);
    ASSERT_EQ(late.tau_applied(), now.tau_applied()) << "period " << k;
    ASSERT_EQ(pa.q(), pb.q()) << "period " << k;
  }
  // a delay of zero is the drive as before
  EXPECT_THROW(late.set_delay(kMaxDriveDelay + 1), std::invalid_argument);
  EXPECT_THROW(late.set_delay(-1), std::invalid_argument);
}

// The reading error (noise, then the quantum) has the variance of both:
// sigma^2 + 1/12 counts^2; a seed repeats its sequence, another seed does not.
TEST(SimDrive, EncoderNoiseIsSeededAndOfItsStandardDeviation) {
  const Scenario s = load("  encoder_noise_counts: 2.5\n  encoder_noise_seed: 7\n");
  ASSERT_DOUBLE_EQ(s.encoder_noise, 2.5);
  Plant p(s.plant, s.payload, s.substeps);
  p.reset(start_pose() + VectorJ::Constant(6, 0.0123), VectorJ::Zero(6));
  auto readings = [&](unsigned seed, int n, std::vector<double>& out) {
    SimDrive d(p, s.dt, true);
    d.set_encoder_noise(s.encoder_noise, seed);
    d.activate(0);
    DriveState st(6);
    out.clear();
    for (int k = 0; k < n; ++k) {
      d.read(st);
      for (int i = 0; i < 6; ++i) out.push_back((st.q(i) - p.q()(i)) / s.plant.drive[i].encoder_quantum());
    }
  };
  std::vector<double> a, b, c;
  readings(7, 4000, a);
  readings(7, 4000, b);
  readings(8, 4000, c);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  double mean = 0, var = 0;
  for (double x : a) mean += x;
  mean /= a.size();
  for (double x : a) var += (x - mean) * (x - mean);
  var /= a.size() - 1;
  const double expected = 2.5 * 2.5 + 1.0 / 12.0;  // 6.33 counts^2
  // 24000 samples: the variance estimate's relative standard error is sqrt(2/24000) = 0.9 %
  EXPECT_NEAR(var / expected, 1.0, 0.05);
  EXPECT_NEAR(mean, 0.0, 0.1);
}

TEST(RealTime, SimDriveWithDelayAndEncoderNoiseAllocatesNothing) {
  const Scenario s = load("  delay_cycles: 2\n  encoder_noise_counts: 1\n  current_noise_A: 0.001\n");
  Plant p(s.plant, s.payload, s.substeps);
  SimDrive d(p, s.dt, true);
  d.set_delay(s.delay_cycles);
  d.set_encoder_noise(s.encoder_noise, s.encoder_noise_seed);
  d.set_current_noise(s.current_noise, s.current_noise_seed);
  d.activate(0);
  p.reset(start_pose(), VectorJ::Zero(6));
  DriveState st(6);
  DriveCommand c(6);
  c.tau = VectorJ::Constant(6, 1.0);
  VectorJ i = VectorJ::Constant(6, 0.01);
  test::AllocationCounter counter;
  for (int k = 0; k < 500; ++k) {
    c.motor_on = (k % 100) != 50;  // motors off once in a while: the delay line restarts
    d.read(st);
    d.write(c);
    d.write_current(i, c.motor_on);
  }
  EXPECT_EQ(counter.count(), 0);
}

// The RK4 variants that freeze part of the dynamics over a sub-step (plant.hpp)
// against the reference RK4 at two sub-steps, on the dissertation's 2 s moves
// (+45 deg on every joint and back) under CT + PID + VS: the peak tracking
// errors agree within 1 %, and the plant's state stays close all along.
class PlantIntegrator : public ::testing::TestWithParam<std::pair<Integrator, int>> {};

TEST_P(PlantIntegrator, KeepsThePeakErrorsOfRk4) {
  Scenario ref = load_scenario(kData + "/scenarios/thesis.yaml");
  Scenario fast = ref;
  fast.integrator = GetParam().first;
  fast.substeps = GetParam().second;
  ASSERT_EQ(ref.substeps, 2);
  VsGains vs = VsGains::thesis();
  vs.boundary_layer = 0.2;
  const VectorJ q0 = start_pose(), q1 = q0 + VectorJ::Constant(6, M_PI / 4);
  auto run = [&](const Scenario& s) {
    Simulation sim(s, ControllerKind::kCtPidVs, PidGains::thesis(6), vs);
    sim.reset(q0, q0);
    return sim.run({{1.0, q1, 2.0}, {5.0, q0, 2.0}}, 9.0);
  };
  const SimulationLog a = run(ref), b = run(fast);
  ASSERT_FALSE(a.faulted);
  ASSERT_FALSE(b.faulted);
  double qdiff = 0.0;
  for (int j = 0; j < 6; ++j) {
    double pa = 0, pb = 0;
    for (int i = 0; i < a.steps; ++i) {
      pa = std::max(pa, std::abs(a.status[i].e[j]));
      pb = std::max(pb, std::abs(b.status[i].e[j]));
      qdiff = std::max(qdiff, std::abs(a.q_true[i * 6 + j] - b.q_true[i * 6 + j]));
    }
    EXPECT_NEAR(pb / pa, 1.0, 0.01) << "joint " << j + 1 << ": " << pa << " vs " << pb << " rad";
  }
  // rad, along the whole run: measured 1.7e-3 (joint 5, the VS law's switching); RK4 at 4
  // sub-steps differs from RK4 at 2 by 0.9e-3 and RK4 at 1 sub-step by 1.8e-3 on this run
  EXPECT_LT(qdiff, 3e-3);
  // and it is a different integrator (not the reference by accident)
  EXPECT_GT(qdiff, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Variants, PlantIntegrator,
                         ::testing::Values(std::make_pair(Integrator::kRk4FrozenInertia, 2),
                                           std::make_pair(Integrator::kRk4FrozenRigidBody, 1)));

TEST(RealTime, FrozenDynamicsPlantsAllocateNothing) {
  const Scenario s = load_scenario(kData + "/scenarios/thesis.yaml");
  for (const Integrator integ : {Integrator::kRk4FrozenInertia, Integrator::kRk4FrozenRigidBody}) {
    Plant p(s.plant, s.payload, 1, integ);
    p.reset(start_pose(), VectorJ::Zero(6));
    const VectorJ tau = VectorJ::Constant(6, 3.0);
    test::AllocationCounter counter;
    for (int k = 0; k < 2000; ++k) ASSERT_TRUE(p.step(tau, 1e-3));  // drives joints onto their stops too
    EXPECT_EQ(counter.count(), 0);
    EXPECT_GT(p.stop_impacts(), 0);
  }
}
