// Tests of the Cartesian path generator (cartesian_path.hpp): the line and its
// orientation in the reference, the joint references' derivatives, every limit
// on every cycle of 1000 random line moves, each refusal, and the real-time
// property of planning and of every cycle.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "alloc_counter.hpp"
#include "densort/cartesian_path.hpp"

using namespace densort;

namespace {

const std::string kData = DENSORT_DATA_DIR;

RobotModel vp6242() { return load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml"); }

Transform a_tool() {
  Transform T;
  T.R = Eigen::AngleAxisd(0.3, Vector3(0, 1, 0)).toRotationMatrix();
  T.p = Vector3(0.0, 0.0, 0.1);
  return T;
}

VectorJ random_in(std::mt19937& g, const VectorJ& lo, const VectorJ& hi) {
  VectorJ v(lo.size());
  for (int i = 0; i < lo.size(); ++i) v(i) = std::uniform_real_distribution<double>(lo(i), hi(i))(g);
  return v;
}

VectorJ home() {
  VectorJ q(6);
  q << 0.2, 0.3, 1.4, 0.3, 0.9, 0.2;
  return q;
}

double pose_distance(const Transform& a, const Transform& b) {
  return (a.p - b.p).norm() + rotation_error(a.R, b.R).norm();
}

struct PathRun {
  int cycles = 0;
  double max_line_error = 0;        // |FK(q) - the line's pose| [m + rad]
  double worst_v = 0, worst_a = 0;  // max |qd_i| / qd_max_i, |qdd_i| / qdd_max_i
  bool inside = true;               // every q within the limits
  VectorJ last;
};

/// Steps a planned path to its end, checking every cycle.
PathRun run(CartesianPath& path, double dt = 1e-3) {
  const RobotModel& m = path.ik().kinematics().model();
  const VectorJ lo = m.q_min(), hi = m.q_max(), vmax = m.qd_max(), amax = m.qdd_max();
  PathRun r;
  VectorJ q(6), qd(6), qdd(6);
  while (path.moving() && r.cycles < 10000000) {
    path.step(dt, q, qd, qdd);
    ++r.cycles;
    r.max_line_error =
        std::max(r.max_line_error, pose_distance(path.ik().kinematics().forward(q), path.reference_pose()));
    r.worst_v = std::max(r.worst_v, qd.cwiseAbs().cwiseQuotient(vmax).maxCoeff());
    r.worst_a = std::max(r.worst_a, qdd.cwiseAbs().cwiseQuotient(amax).maxCoeff());
    r.inside &= (q - lo).minCoeff() >= -1e-12 && (hi - q).minCoeff() >= -1e-12;
  }
  r.last = q;
  return r;
}

}  // namespace

// ---------------------------------------------------------------- line
TEST(CartesianPath, LineIsStraightAndTheOrientationSlerps) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  CartesianPath path(ik);
  const VectorJ q0 = home();
  const Transform T0 = ik.kinematics().forward(q0);
  Transform T1 = T0;
  T1.p += Vector3(0.08, -0.12, 0.05);
  T1.R = Eigen::AngleAxisd(0.6, Vector3(0.3, -1, 0.2).normalized()).toRotationMatrix() * T0.R;
  const PathCheck c = path.plan(q0, to_pose(T1), 0.5, PathKind::kLine);
  ASSERT_TRUE(c.ok()) << to_string(c.error);
  EXPECT_GE(c.duration, 0.5);
  VectorJ q(6), qd(6), qdd(6);
  const Vector3 dir = (T1.p - T0.p).normalized();
  const Eigen::Quaterniond Q0(T0.R), Q1(T1.R);
  double dev = 0, orient = 0, s_prev = -1;
  while (path.moving()) {
    path.step(1e-3, q, qd, qdd);
    const Transform T = ik.kinematics().forward(q);
    const Vector3 d = T.p - T0.p;
    dev = std::max(dev, (d - d.dot(dir) * dir).norm());  // off the line [m]
    const double s = d.dot(dir) / (T1.p - T0.p).norm();  // the tool's own progress along it
    EXPECT_GE(s, s_prev - 1e-12);                        // monotone: the quintic time law from rest
    s_prev = s;
    // the orientation is Eigen's SLERP at the same fraction of the way
    const Matrix3 R_slerp = Q0.slerp(std::min(1.0, std::max(0.0, s)), Q1).toRotationMatrix();
    orient = std::max(orient, rotation_error(R_slerp, T.R).norm());
  }
  EXPECT_LE(dev, 1e-12);
  EXPECT_LE(orient, 1e-9);
  EXPECT_LE(pose_distance(ik.kinematics().forward(q), T1), 1e-10);  // ends at the target
  EXPECT_TRUE(qd.isZero(0.0) && qdd.isZero(0.0));
  std::printf("line move: peak deviation %.2e m, orientation error %.2e rad\n", dev, orient);
}

TEST(CartesianPath, JointReferencesAreTheDerivativesOfQ) {
  // qd = J^-1 xd and qdd = J^-1 (xdd - J̇q̇): against central differences of q(t) at dt = 0.1 ms
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  CartesianPath path(ik);
  const VectorJ q0 = home();
  Transform T1 = ik.kinematics().forward(q0);
  T1.p += Vector3(-0.1, 0.15, -0.05);
  T1.R = Eigen::AngleAxisd(-0.5, Vector3::UnitZ()).toRotationMatrix() * T1.R;
  ASSERT_TRUE(path.plan(q0, to_pose(T1), 0.4, PathKind::kLine).ok());
  const double dt = 1e-4;
  std::vector<VectorJ> Q, QD, QDD;
  VectorJ q(6), qd(6), qdd(6);
  while (path.moving()) {
    path.step(dt, q, qd, qdd);
    Q.push_back(q), QD.push_back(qd), QDD.push_back(qdd);
  }
  double e1 = 0, e2 = 0, peak_v = 0, peak_a = 0;
  for (std::size_t k = 1; k + 1 < Q.size(); ++k) {
    e1 = std::max(e1, ((Q[k + 1] - Q[k - 1]) / (2 * dt) - QD[k]).cwiseAbs().maxCoeff());
    e2 = std::max(e2, ((Q[k + 1] - 2 * Q[k] + Q[k - 1]) / (dt * dt) - QDD[k]).cwiseAbs().maxCoeff());
    peak_v = std::max(peak_v, QD[k].cwiseAbs().maxCoeff());
    peak_a = std::max(peak_a, QDD[k].cwiseAbs().maxCoeff());
  }
  EXPECT_GT(peak_v, 0.1);
  EXPECT_GT(peak_a, 1.0);
  EXPECT_LE(e1, 1e-5 * peak_v);
  EXPECT_LE(e2, 1e-3 * peak_a);
}

TEST(CartesianPath, ThousandRandomLineMovesKeepEveryLimitOnEveryCycle) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  CartesianPath path(ik);
  const RobotModel& m = ik.kinematics().model();
  const VectorJ lo = m.q_min(), hi = m.q_max();
  std::mt19937 g(21);
  int accepted = 0, attempts = 0, refused[10] = {};
  double worst_v = 0, worst_a = 0, worst_line = 0, slowed = 0;
  long cycles = 0;
  while (accepted < 1000 && attempts < 20000) {
    ++attempts;
    const VectorJ q0 = random_in(g, lo + VectorJ::Constant(6, 0.05), hi - VectorJ::Constant(6, 0.05));
    const VectorJ q1 =
        (q0 + random_in(g, VectorJ::Constant(6, -0.6), VectorJ::Constant(6, 0.6))).cwiseMax(lo).cwiseMin(hi);
    const double T = std::uniform_real_distribution<double>(0.05, 1.5)(g);
    const PathCheck c = path.plan(q0, to_pose(ik.kinematics().forward(q1)), T, PathKind::kLine);
    if (!c.ok()) {
      ++refused[static_cast<int>(c.error)];
      continue;
    }
    ++accepted;
    slowed += c.duration > T;
    const PathRun r = run(path);
    cycles += r.cycles;
    ASSERT_TRUE(r.inside) << "move " << accepted;
    ASSERT_LE(r.worst_v, 1.0) << "move " << accepted;
    ASSERT_LE(r.worst_a, 1.0) << "move " << accepted;
    worst_v = std::max(worst_v, r.worst_v), worst_a = std::max(worst_a, r.worst_a);
    worst_line = std::max(worst_line, r.max_line_error);
    EXPECT_LE(pose_distance(ik.kinematics().forward(r.last), ik.kinematics().forward(q1)), 1e-9);
  }
  EXPECT_EQ(accepted, 1000);
  EXPECT_LE(worst_line, 1e-9);
  EXPECT_GT(slowed, 100);  // the time scaling was exercised
  std::printf(
      "1000 line moves (%d attempts, %ld cycles): peak |qd|/qd_max %.3f, |qdd|/qdd_max %.3f, line error %.1e; "
      "%g lengthened; refused: unreachable %d, joint limits %d, singular %d\n",
      attempts, cycles, worst_v, worst_a, worst_line, slowed, refused[6], refused[7], refused[8]);
}

// ---------------------------------------------------------------- joint kind
TEST(CartesianPath, JointMoveEndsAtTheTargetWithinTheLimits) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  CartesianPath path(ik);
  VectorJ q1(6);
  q1 << -0.8, -0.2, 1.9, -1.0, 0.5, 2.0;
  const Transform T1 = ik.kinematics().forward(q1);
  const PathCheck c = path.plan(home(), to_pose(T1), 0.2, PathKind::kJoint);  // too fast: lengthened
  ASSERT_TRUE(c.ok()) << to_string(c.error);
  EXPECT_GT(c.duration, 0.2);
  const PathRun r = run(path);
  EXPECT_TRUE(r.inside);
  EXPECT_LE(r.worst_v, 0.9 + 1e-9);
  EXPECT_LE(r.worst_a, 0.9 + 1e-9);
  EXPECT_LE(pose_distance(ik.kinematics().forward(r.last), T1), 1e-10);
}

// ---------------------------------------------------------------- refusals
TEST(CartesianPath, EachRefusalHasItsReasonAndChangesNothing) {
  ClosedFormIk ik{Kinematics(vp6242())};
  CartesianPath path(ik);
  const VectorJ q0 = home();
  const Transform T0 = ik.kinematics().forward(q0);
  Transform T1 = T0;
  T1.p.z() -= 0.05;
  const Pose good = to_pose(T1);
  EXPECT_EQ(path.plan(VectorJ::Zero(5), good, 1, PathKind::kLine).error, PathError::kWrongSize);
  VectorJ nan = q0;
  nan(1) = NAN;
  EXPECT_EQ(path.plan(nan, good, 1, PathKind::kLine).error, PathError::kNotFinite);
  EXPECT_EQ(path.plan(q0, good, NAN, PathKind::kLine).error, PathError::kNotFinite);
  Pose bad = good;
  bad.w *= 1 + 1e-5, bad.x *= 1 + 1e-5, bad.y *= 1 + 1e-5, bad.z *= 1 + 1e-5;
  EXPECT_EQ(path.plan(q0, bad, 1, PathKind::kLine).error, PathError::kNotUnitQuaternion);
  EXPECT_EQ(path.plan(q0, good, 0.0, PathKind::kLine).error, PathError::kBadDuration);
  EXPECT_EQ(path.plan(q0, good, 4000, PathKind::kJoint).error, PathError::kBadDuration);
  VectorJ out = q0;
  out(2) = 0.1;  // J3's limit is 20 deg
  PathCheck c = path.plan(out, good, 1, PathKind::kLine);
  EXPECT_EQ(c.error, PathError::kStartOutOfLimits);
  EXPECT_EQ(c.joint, 2);
  // leaves the workspace: 1 m further out along x, partway
  Transform far = T0;
  far.p.x() += 1.0;
  c = path.plan(q0, to_pose(far), 1, PathKind::kLine);
  EXPECT_EQ(c.error, PathError::kUnreachable);
  EXPECT_GT(c.s, 0.05);
  EXPECT_LT(c.s, 1.0);
  EXPECT_EQ(path.plan(q0, to_pose(far), 1, PathKind::kJoint).error, PathError::kUnreachable);
  // crosses a joint limit: J6 at 344 deg turned 46 deg further about the tool axis (limit 360 deg)
  VectorJ q6 = q0;
  q6(5) = 6.0;
  Transform turned = ik.kinematics().forward(q6);
  turned.R = turned.R * Eigen::AngleAxisd(0.8, Vector3::UnitZ()).toRotationMatrix();
  c = path.plan(q6, to_pose(turned), 1, PathKind::kLine);
  EXPECT_EQ(c.error, PathError::kJointLimits);
  EXPECT_EQ(c.joint, 5);
  EXPECT_GT(c.s, 0.2);
  // passes the shoulder singularity: the wrist centre moved through axis 1
  VectorJ qa(6);
  qa << 0.0, 0.35, 1.2, 0.0, 0.8, 0.0;
  const Transform Ta = ik.kinematics().forward(qa);
  Transform Tb = Ta;
  Tb.p.x() -= 0.5;
  c = path.plan(qa, to_pose(Tb), 1, PathKind::kLine);
  EXPECT_EQ(c.error, PathError::kSingular);
  EXPECT_EQ(c.singularity, Singularity::kShoulder);
  EXPECT_LT(c.detail, 0.01);
  // passes the wrist singularity: q5 from 0.3 to -0.3, the rest unchanged
  VectorJ qw = q0, qw1 = q0;
  qw(4) = 0.3, qw1(4) = -0.3;
  c = path.plan(qw, to_pose(ik.kinematics().forward(qw1)), 1, PathKind::kLine);
  EXPECT_EQ(c.error, PathError::kSingular);
  EXPECT_EQ(c.singularity, Singularity::kWrist);
  EXPECT_LT(c.detail, 0.05);
  // no duration keeps a 1e-5 rad/s limit
  RobotModel slow = vp6242();
  for (int i = 0; i < 6; ++i) slow.drive[i].qd_max = 1e-5;
  CartesianPath slow_path(ClosedFormIk{Kinematics(slow)});
  EXPECT_EQ(slow_path.plan(q0, good, 1, PathKind::kLine).error, PathError::kBeyondLimits);
  // a refusal leaves a move in progress going
  ASSERT_TRUE(path.plan(q0, good, 1, PathKind::kLine).ok());
  VectorJ q(6), qd(6), qdd(6);
  for (int k = 0; k < 300; ++k) path.step(1e-3, q, qd, qdd);
  EXPECT_EQ(path.plan(q, to_pose(far), 1, PathKind::kLine).error, PathError::kUnreachable);
  EXPECT_TRUE(path.moving());
  const PathRun r = run(path);
  EXPECT_LE(pose_distance(ik.kinematics().forward(r.last), T1), 1e-10);
}

// ---------------------------------------------------------------- real time
TEST(RealTime, PathPlanAndStepAllocateNothing) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  CartesianPath path(ik);
  Transform T1 = ik.kinematics().forward(home());
  T1.p += Vector3(0.05, 0.02, -0.03);
  VectorJ q(6), qd(6), qdd(6);
  double sink = 0;
  test::AllocationCounter c;
  for (PathKind kind : {PathKind::kLine, PathKind::kJoint}) {
    const PathCheck pc = path.plan(home(), to_pose(T1), 0.3, kind);
    sink += pc.duration;
    while (path.moving()) path.step(1e-3, q, qd, qdd), sink += q(0) + path.reference_pose().p.x();
  }
  EXPECT_EQ(c.count(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}
