// The 1 kHz path allocates nothing: ControlCycle (estimator, trajectory,
// controller, limits) and SimDrive (plant, RK4) under the counting allocator.
#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "densort/control_cycle.hpp"
#include "densort/scenario.hpp"

using namespace densort;

TEST(RealTime, ControlCycleAndSimDriveAllocateNothing) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  for (ControllerKind kind : {ControllerKind::kComputedTorque, ControllerKind::kCtPid, ControllerKind::kCtPidVs}) {
    Plant plant(s.plant, s.payload, s.substeps);
    SimDrive drive(plant, s.dt, true);
    auto model = std::make_shared<RigidBodyInverseModel>(s.model);
    ControlCycle cycle(s.plant, std::make_unique<Controller>(kind, model, PidGains::thesis(6), VsGains::thesis()), s.dt,
                       s.velocity_cutoff_hz, s.velocity_order);
    VectorJ q0(6);
    q0 << 0, 0, M_PI / 2, 0, 0, 0;
    plant.reset(q0, VectorJ::Zero(6));
    DriveState st(6);
    DriveCommand cmd(6);
    drive.read(st);
    cycle.reset(st.q, q0);
    VectorJ q1 = q0 + VectorJ::Constant(6, M_PI / 4);
    test::AllocationCounter c;
    for (int k = 0; k < 2000; ++k) {
      if (k == 100) ASSERT_EQ(cycle.set_target(q1, 1.0), TargetError::kNone);
      if (k == 600) ASSERT_EQ(cycle.set_target(q0, 1.0), TargetError::kNone);  // mid-move retarget
      drive.read(st);
      cycle.step(st, cmd);
      ASSERT_TRUE(drive.write(cmd));
    }
    EXPECT_EQ(c.count(), 0) << to_string(kind);
    EXPECT_FALSE(cycle.record().fault);
  }
}

TEST(Safety, NonFiniteMeasurementGivesFaultAndZeroCurrent) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  ControlCycle cycle(s.plant, std::make_unique<Controller>(ControllerKind::kCtPid, model, PidGains::thesis(6), VsGains::thesis()),
                     s.dt, s.velocity_cutoff_hz);
  VectorJ q0 = VectorJ::Constant(6, 0.5);
  cycle.reset(q0, q0);
  DriveState st(6);
  DriveCommand cmd(6);
  st.q = q0;
  st.q(2) = std::nan("");
  cycle.step(st, cmd);
  EXPECT_TRUE(cycle.record().fault);
  EXPECT_FALSE(cmd.motor_on);
  EXPECT_TRUE(cmd.current.isZero());
}

TEST(Safety, PlantGoingNonFiniteFaultsAndKeepsItsLastFiniteState) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  Plant plant(s.plant, s.payload, s.substeps);
  VectorJ q0 = VectorJ::Constant(6, 0.5);
  q0(2) = 1.5;
  plant.reset(q0, VectorJ::Zero(6));
  ASSERT_TRUE(plant.step(VectorJ::Zero(6), 1e-3));
  const VectorJ q_before = plant.q();
  // A torque so large the integration overflows to inf within the step.
  EXPECT_FALSE(plant.step(VectorJ::Constant(6, 1e306), 1e-3));
  EXPECT_TRUE(plant.faulted());
  EXPECT_TRUE(plant.q().allFinite());
  EXPECT_EQ(plant.q(), q_before);
  // Latched: later steps refuse too, and the SimDrive reports the fault in its status.
  EXPECT_FALSE(plant.step(VectorJ::Zero(6), 1e-3));
  SimDrive drive(plant, 1e-3, true);
  DriveState st(6);
  drive.read(st);
  EXPECT_TRUE(st.status & kStatusFault);
  EXPECT_TRUE(st.q.allFinite());
  // NaN torque is refused the same way.
  Plant p2(s.plant, s.payload, s.substeps);
  p2.reset(q0, VectorJ::Zero(6));
  EXPECT_FALSE(p2.step(VectorJ::Constant(6, std::nan("")), 1e-3));
  EXPECT_TRUE(p2.faulted());
}
