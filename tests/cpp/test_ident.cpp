// Identification: the regressor tau = Y pi against densort's inverse dynamics
// (random states, VP6242 URDF with payload and the dissertation's DH model), the
// parameter round trip, the excitation reference and its hand-over in the
// control cycle, all allocation-free where they run at 1 kHz.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <random>

#include "alloc_counter.hpp"
#include "densort/control_cycle.hpp"
#include "densort/dynamics.hpp"
#include "densort/excitation.hpp"
#include "densort/registry.hpp"
#include "densort/regressor.hpp"
#include "densort/scenario.hpp"

using namespace densort;

namespace {

const std::string kData = DENSORT_DATA_DIR;

VectorJ uniform(std::mt19937& g, int n, double lo, double hi) {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = std::uniform_real_distribution<double>(lo, hi)(g);
  return v;
}

RigidBody payload() {
  RigidBody p;
  p.m = 1.0;
  p.c = Vector3(0.01, -0.02, 0.02);
  p.I_c = Vector3(3.58e-4, 3.58e-4, 4.5e-4).asDiagonal();
  return p;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

/// max |Y pi - inverse_dynamics| over 1000 random states, relative to max |tau|.
void expect_regressor_matches(RobotModel model, const RigidBody& load, double smoothing) {
  for (int i = 0; i < model.n; ++i) model.drive[i].coulomb_smoothing = smoothing;
  Dynamics dyn(model);
  dyn.set_payload(load);
  Regressor reg(model);
  const ParameterVector pi = standard_parameters(model, load);
  std::mt19937 g(7);
  RegressorMatrix Y;
  VectorJ tau(model.n);
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const VectorJ q = uniform(g, model.n, -M_PI, M_PI), qd = uniform(g, model.n, -3, 3),
                  qdd = uniform(g, model.n, -20, 20);
    dyn.inverse_dynamics(q, qd, qdd, tau);
    reg.compute(q, qd, qdd, Y);
    worst = std::max(worst, (Y * pi - tau).cwiseAbs().maxCoeff() / std::max(1.0, tau.cwiseAbs().maxCoeff()));
  }
  EXPECT_LT(worst, 1e-10) << model.source;
}

}  // namespace

TEST(Regressor, EqualsInverseDynamicsOnTheVp6242WithPayload) {
  const RobotModel m = load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml");
  expect_regressor_matches(m, payload(), 0.02);   // smooth Coulomb (the plant's law)
  expect_regressor_matches(m, RigidBody{}, 0.0);  // sign()
}

TEST(Regressor, EqualsInverseDynamicsOnTheThesisDhModel) {
  expect_regressor_matches(load_robot(kData + "/vp6242_thesis_dh.yaml"), RigidBody{}, 0.0);
  expect_regressor_matches(load_robot(kData + "/vp6242_thesis_dh.yaml"), payload(), 0.05);
  expect_regressor_matches(load_robot(kData + "/planar2.yaml"), RigidBody{}, 0.0);
}

TEST(Regressor, ColumnsAreThePartialDerivativesOfTorque) {
  // Y is linear in pi: perturbing one parameter by d changes tau by d * column.
  const RobotModel m = load_robot(kData + "/vp6242_thesis_dh.yaml");
  Regressor reg(m);
  const ParameterVector pi = standard_parameters(m);
  VectorJ q(6), qd(6), qdd(6);
  q << 0.1, -0.7, 1.2, 0.4, -0.9, 2.0;
  qd << 0.5, -1.0, 0.3, 2.0, -0.4, 1.1;
  qdd << 3, -2, 1, 5, -4, 2;
  RegressorMatrix Y;
  reg.compute(q, qd, qdd, Y);
  VectorJ t0(6), t1(6);
  Dynamics(m).inverse_dynamics(q, qd, qdd, t0);
  // raise link 4's mass by 0.5 kg at its COM: m, h and I_o move together
  ParameterVector p1 = pi;
  const RigidBody& L = m.link[3];
  const double dm = 0.5;
  const Matrix3 C = skew(L.c);
  const Matrix3 dI = dm * C * C.transpose();
  const int o = 3 * kJointParameters;
  p1(o) += dm;
  p1.segment<3>(o + 1) += dm * L.c;
  p1(o + 4) += dI(0, 0);
  p1(o + 5) += dI(0, 1);
  p1(o + 6) += dI(1, 1);
  p1(o + 7) += dI(0, 2);
  p1(o + 8) += dI(1, 2);
  p1(o + 9) += dI(2, 2);
  RobotModel m1 = m;
  m1.link[3].m += dm;
  Dynamics(m1).inverse_dynamics(q, qd, qdd, t1);
  EXPECT_LT((Y * p1 - t1).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_GT((t1 - t0).norm(), 0.1);
}

TEST(Regressor, ParametersRoundTripThroughAModel) {
  const RobotModel m = load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml");
  const ParameterVector pi = standard_parameters(m, payload());
  const RobotModel back = model_with_parameters(m, pi);
  EXPECT_LT((standard_parameters(back) - pi).cwiseAbs().maxCoeff(), 1e-14);
  Dynamics a(m), b(back);
  a.set_payload(payload());
  std::mt19937 g(3);
  VectorJ ta(6), tb(6);
  for (int k = 0; k < 100; ++k) {
    const VectorJ q = uniform(g, 6, -3, 3), qd = uniform(g, 6, -2, 2), qdd = uniform(g, 6, -9, 9);
    a.inverse_dynamics(q, qd, qdd, ta);
    b.inverse_dynamics(q, qd, qdd, tb);
    EXPECT_LT((ta - tb).cwiseAbs().maxCoeff(), 1e-11);
  }
}

TEST(Regressor, NonPhysicalParametersAreRefusedNamingTheLink) {
  const RobotModel m = load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml");
  ParameterVector pi = standard_parameters(m);
  ParameterVector bad = pi;
  bad(2 * kJointParameters + 9) = -1.0;  // link 3's Izz < 0
  EXPECT_NE(error_of([&] { model_with_parameters(m, bad); }).find("link 3"), std::string::npos);
  bad = pi;
  bad(4 * kJointParameters + 12) = -0.1;  // joint 5 Coulomb < 0
  EXPECT_NE(error_of([&] { model_with_parameters(m, bad); }).find("joint 5"), std::string::npos);
  bad = pi;
  bad(0) = std::nan("");
  EXPECT_NE(error_of([&] { model_with_parameters(m, bad); }).find("not finite"), std::string::npos);
  EXPECT_NE(error_of([&] { model_with_parameters(m, pi.head(12)); }).find("expected 78"), std::string::npos);
}

TEST(RealTime, RegressorAllocatesNothing) {
  Regressor reg(load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml"));
  VectorJ q = VectorJ::Constant(6, 0.3), qd = VectorJ::Constant(6, 0.1), qdd = VectorJ::Constant(6, 0.2);
  RegressorMatrix Y;
  test::AllocationCounter c;
  for (int k = 0; k < 100; ++k) reg.compute(q, qd, qdd, Y);
  EXPECT_EQ(c.count(), 0);
}

// ---------------------------------------------------------------- excitation
namespace {

/// Two harmonics per joint, at rest at t = 0: a_1 = -a_2, b_1 = -2 b_2.
ExcitationTrajectory two_harmonics(const VectorJ& q0, double f = 0.2, int periods = 2) {
  const int n = static_cast<int>(q0.size());
  ExcitationTrajectory::Coefficients a(n, 2), b(n, 2);
  for (int i = 0; i < n; ++i) {
    a(i, 1) = 0.1 * (i + 1);
    a(i, 0) = -a(i, 1);
    b(i, 1) = 0.05 * (i % 3 + 1);
    b(i, 0) = -2 * b(i, 1);
  }
  return ExcitationTrajectory(q0, a, b, f, periods);
}

}  // namespace

TEST(Excitation, StartsAndEndsAtRestAndIsConsistent) {
  VectorJ q0(6);
  q0 << 0, 0.2, 1.5, 0, 0.3, 0;
  const ExcitationTrajectory e = two_harmonics(q0);
  VectorJ q(6), qd(6), qdd(6), q2(6), qd2(6), qdd2(6);
  for (double t : {0.0, e.period(), e.duration()}) {
    e.evaluate(t, q, qd, qdd);
    EXPECT_LT((q - e.start()).cwiseAbs().maxCoeff(), 1e-12) << t;
    EXPECT_LT(qd.cwiseAbs().maxCoeff(), 1e-12) << t;
    EXPECT_LT(qdd.cwiseAbs().maxCoeff(), 1e-12) << t;
  }
  // qd and qdd are the derivatives of q (central differences, h = 1e-5 s)
  const double h = 1e-5;
  for (double t : {0.3, 1.7, 4.2}) {
    e.evaluate(t + h, q, qd, qdd);
    e.evaluate(t - h, q2, qd2, qdd2);
    VectorJ qdn = (q - q2) / (2 * h), qddn = (qd - qd2) / (2 * h);
    e.evaluate(t, q, qd, qdd);
    EXPECT_LT((qdn - qd).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LT((qddn - qdd).cwiseAbs().maxCoeff(), 1e-7);
  }
  // not at rest: refused, naming the joint
  ExcitationTrajectory::Coefficients a = ExcitationTrajectory::Coefficients::Zero(6, 2), b = a;
  a(2, 0) = 0.1;
  EXPECT_NE(error_of([&] { ExcitationTrajectory(q0, a, b, 0.2, 1); }).find("joint 3 does not start at rest"),
            std::string::npos);
}

TEST(Excitation, FileLoadsAndBadFilesAreRefusedNamingTheField) {
  const std::string dir = ::testing::TempDir();
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + name) << text;
    return dir + name;
  };
  const std::string good = write("exc.json",
                                 R"({"format": "densort-excitation", "version": 1, "frequency_hz": 0.25, "periods": 3,
          "q0": [0, 0, 1.5, 0, 0, 0],
          "a": [[-0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]],
          "b": [[-0.2, 0.1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]})");
  const ExcitationTrajectory e = ExcitationTrajectory::load(good, 6);
  EXPECT_DOUBLE_EQ(e.duration(), 12.0);
  EXPECT_NE(error_of([&] { ExcitationTrajectory::load(good, 2); }).find("'q0'"), std::string::npos);
  const std::string rows = write(
      "exc_rows.json",
      R"({"format": "densort-excitation", "version": 1, "frequency_hz": 0.25, "periods": 3, "q0": [0, 0, 1.5, 0, 0, 0],
          "a": [[-0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0]], "b": [[-0.2, 0.1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]})");
  EXPECT_NE(error_of([&] { ExcitationTrajectory::load(rows, 6); }).find("'a'"), std::string::npos);
  const std::string nan = write(
      "exc_nan.json",
      R"({"format": "densort-excitation", "version": 1, "frequency_hz": 0.25, "periods": 3, "q0": [0, 0, 1.5, 0, 0, 0],
          "a": [[-0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]], "b": [[-0.2, ".nan"], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]})");
  EXPECT_NE(error_of([&] { ExcitationTrajectory::load(nan, 6); }).find("b[0][1]"), std::string::npos);
  const std::string fmt = write("exc_fmt.json", R"({"format": "densort-nn", "version": 1})");
  EXPECT_NE(error_of([&] { ExcitationTrajectory::load(fmt, 6); }).find("'format'"), std::string::npos);
  EXPECT_NE(error_of([&] { ExcitationTrajectory::load(dir + "missing.json", 6); }).find("cannot open"),
            std::string::npos);
  // limits: joint 1 swings +-0.127 rad about 0; a tighter limit is named
  VectorJ lo = VectorJ::Constant(6, -3), hi = VectorJ::Constant(6, 3), vmax = VectorJ::Constant(6, 10);
  EXPECT_EQ(e.check_limits(lo, hi, vmax, 1e-3), "");
  lo(0) = -0.05;
  EXPECT_NE(e.check_limits(lo, hi, vmax, 1e-3).find("joint 1 leaves its position limits"), std::string::npos);
  lo(0) = -3;
  vmax(0) = 0.05;
  EXPECT_NE(e.check_limits(lo, hi, vmax, 1e-3).find("joint 1 exceeds its velocity limit"), std::string::npos);
}

TEST(Excitation, PlaysInTheControlCycleAndHandsOverC2) {
  const Scenario s = load_scenario(kData + "/scenarios/thesis.yaml");
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  ControlCycle cycle(s.plant,
                     make_controller(ControllerKind::kCtPid, LawArgs{model, PidGains::thesis(6), VsGains::thesis()}),
                     s.dt, s.velocity_cutoff_hz, s.velocity_order);
  Plant plant(s.plant, s.payload, s.substeps);
  SimDrive drive(plant, s.dt, true);
  drive.activate(0);
  VectorJ q0(6);
  q0 << 0, 0, M_PI / 2, 0, 0, 0;
  ExcitationTrajectory e = two_harmonics(q0, 0.5, 2);  // 4 s
  q0 = e.start();                                      // q(0) = offset - sum_l b_l / (w_f l)
  VectorJ elsewhere = q0;
  elsewhere(0) = 0.1;
  plant.reset(q0, VectorJ::Zero(6));
  DriveState st(6);
  DriveCommand cmd(6);
  drive.read(st);
  cycle.reset(st.q, elsewhere);
  EXPECT_FALSE(cycle.start_excitation(e)) << "the reference rests elsewhere: a start would be a step";
  cycle.reset(st.q, q0);
  ASSERT_TRUE(cycle.start_excitation(e));
  EXPECT_FALSE(cycle.start_excitation(e)) << "already playing";
  VectorJ q(6), qd(6), qdd(6);
  double worst = 0.0;
  {
    test::AllocationCounter c;
    for (int k = 0; k < 4100; ++k) {
      drive.read(st);
      cycle.step(st, cmd);
      ASSERT_EQ(drive.write(cmd), DriveResult::kOk);
      e.evaluate(k * s.dt, q, qd, qdd);
      worst = std::max(worst, (cycle.record().q_d - q).cwiseAbs().maxCoeff());
      if (k == 3000) EXPECT_TRUE(cycle.exciting());
    }
    EXPECT_EQ(c.count(), 0);
  }
  EXPECT_LT(worst, 1e-12) << "the reference of cycle k is the excitation at k dt";
  EXPECT_FALSE(cycle.exciting());
  EXPECT_LT((cycle.trajectory().q() - q0).cwiseAbs().maxCoeff(), 1e-12) << "then the quintic holds the start";
  EXPECT_FALSE(cycle.trajectory().moving());

  // HOLD mid-excitation: the natural stop starts from the excitation's reference state (C^2 hand-over)
  ASSERT_TRUE(cycle.start_excitation(e));
  for (int k = 0; k < 700; ++k) {
    drive.read(st);
    cycle.step(st, cmd);
    drive.write(cmd);
  }
  const VectorJ q_last = cycle.record().q_d, qd_last = cycle.record().qd_d, qdd_last = cycle.record().qdd_d;
  ASSERT_GT(qd_last.cwiseAbs().maxCoeff(), 0.05);
  ASSERT_TRUE(cycle.hold(0.5));
  EXPECT_FALSE(cycle.exciting());
  drive.read(st);
  cycle.step(st, cmd);
  EXPECT_LT((cycle.record().q_d - q_last).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((cycle.record().qd_d - qd_last).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((cycle.record().qdd_d - qdd_last).cwiseAbs().maxCoeff(), 1e-9);
  for (int k = 0; k < 600; ++k) {
    drive.read(st);
    cycle.step(st, cmd);
    drive.write(cmd);
  }
  EXPECT_FALSE(cycle.trajectory().moving());
  EXPECT_EQ(cycle.record().qd_d.cwiseAbs().maxCoeff(), 0.0) << "at rest";
  // the natural stop over tb (here the requested 0.5 s, the limits allowing):
  // q_f = q + v0 tb / 2 + a0 tb^2 / 12 (QuinticTrajectory::stop)
  const double tb = 0.5;
  const VectorJ q_f = q_last + 0.5 * tb * qd_last + tb * tb / 12.0 * qdd_last;
  EXPECT_LT((cycle.record().q_d - q_f).cwiseAbs().maxCoeff(), 1e-9) << "it stops where the natural stop from HOLD ends";
  EXPECT_FALSE(cycle.record().fault);
}
