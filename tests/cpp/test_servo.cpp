// Tests of the streaming servo (servo.hpp): every limit and no step under a
// 30 Hz stream with jitter and 100 ms dropouts, the lag, the decay to a hold,
// jumps and targets at the limits, bad targets, a stream of tool poses, and the
// real-time property of push and step.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "alloc_counter.hpp"
#include "densort/servo.hpp"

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

VectorJ home() {
  VectorJ q(6);
  q << 0.2, 0.3, 1.4, 0.3, 0.9, 0.2;
  return q;
}

double pose_distance(const Transform& a, const Transform& b) {
  return (a.p - b.p).norm() + rotation_error(a.R, b.R).norm();
}

}  // namespace

namespace {

/// A smooth joint signal inside the limits (rad).
VectorJ signal(double t) {
  VectorJ s = home();
  for (int i = 0; i < 6; ++i) s(i) += 0.3 * std::sin((0.8 + 0.3 * i) * t + i);
  return s;
}

struct ServoRun {
  double worst_v = 0, worst_a = 0, worst_j = 0, worst_step = 0;  // ratios to the full limits
  bool inside = true;
  double rms = 0, lag = 0;
  int targets = 0, dropouts = 0;
};

/// 20 s of a 30 Hz stream (+-5 ms jitter, random 100 ms dropouts) of signal().
ServoRun stream(JointServo& servo, unsigned seed) {
  const RobotModel m = vp6242();
  const VectorJ vmax = m.qd_max(), amax = m.qdd_max(), J = servo.jerk_bound();
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> jitter(-0.005, 0.005), u(0, 1);
  const double dt = 1e-3;
  servo.reset(signal(0));
  ServoRun out;
  VectorJ q(6), qd(6), qdd(6), q_prev = signal(0), a_prev = VectorJ::Zero(6);
  std::vector<VectorJ> trace;
  double next = 0, dropout_until = -1;
  bool delivered = true;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * dt;
    if (t >= next) {  // a dropout starts with probability 0.1 at a target delivered after the last one
      if (t >= dropout_until && delivered && u(g) < 0.1) dropout_until = t + 0.1, ++out.dropouts;
      delivered = t >= dropout_until;
      if (delivered) servo.push(signal(t)), ++out.targets;
      next += 1.0 / 30 + jitter(g);
    }
    servo.step(q, qd, qdd);
    out.worst_v = std::max(out.worst_v, qd.cwiseAbs().cwiseQuotient(vmax).maxCoeff());
    out.worst_a = std::max(out.worst_a, qdd.cwiseAbs().cwiseQuotient(amax).maxCoeff());
    out.worst_j = std::max(out.worst_j, ((qdd - a_prev) / dt).cwiseAbs().cwiseQuotient(J).maxCoeff());
    out.worst_step = std::max(out.worst_step, ((q - q_prev) / dt).cwiseAbs().cwiseQuotient(vmax).maxCoeff());
    out.inside &= (q - m.q_min()).minCoeff() >= -1e-9 && (m.q_max() - q).minCoeff() >= -1e-9;
    q_prev = q, a_prev = qdd;
    trace.push_back(q);
  }
  // the lag: the delay that best explains the output as the signal delayed (RMS over the last 18 s)
  double best = INFINITY;
  for (int d = 0; d <= 300; ++d) {
    double sum = 0;
    for (int k = 2000; k < 20000; ++k) sum += (trace[k] - signal((k - d) * dt)).squaredNorm();
    if (sum < best) best = sum, out.lag = d * dt;
  }
  out.rms = std::sqrt(best / (18000 * 6));
  return out;
}

}  // namespace

TEST(Servo, ThirtyHertzWithDropoutsKeepsEveryLimitAndNeverSteps) {
  JointServo servo(vp6242());
  for (unsigned seed : {1u, 2u, 3u}) {
    const ServoRun r = stream(servo, seed);
    EXPECT_GT(r.dropouts, 10);
    EXPECT_LE(r.worst_v, 0.9 + 1e-4);  // planned to 0.9 of the limits
    EXPECT_LE(r.worst_a, 0.9 + 1e-9);
    EXPECT_LE(r.worst_j, 1.0 + 1e-9);
    EXPECT_LE(r.worst_step, 0.9 + 1e-3);  // |dq| <= V dt + a dt^2: no step
    EXPECT_TRUE(r.inside);
    EXPECT_LT(r.lag, 0.06);  // measured 12 ms (seed 1): dead reckoning through the dropouts
    EXPECT_LT(r.rms, 0.03);  // measured 0.014 rad: the dropouts at a reversal of the signal
    std::printf(
        "servo 30 Hz, %d targets, %d dropouts of 100 ms: lag %.0f ms, RMS error after the lag %.2e rad; "
        "peak |qd|/qd_max %.3f, |qdd|/qdd_max %.3f, |jerk|/J %.3f\n",
        r.targets, r.dropouts, 1e3 * r.lag, r.rms, r.worst_v, r.worst_a, r.worst_j);
  }
}

TEST(Servo, DecaysToAHoldWhenTargetsStop) {
  for (const double te : {0.1, 0.0}) {  // with dead reckoning (the default) and without
    ServoOptions o;
    o.extrapolation = te;
    JointServo servo(vp6242(), o);
    servo.reset(home());
    VectorJ q(6), qd(6), qdd(6);
    for (int k = 0; k < 1000; ++k) {  // 30 Hz, the last target at k = 990
      if (k % 33 == 0) servo.push(signal(k * 1e-3));
      servo.step(q, qd, qdd);
    }
    const VectorJ last = servo.target();
    EXPECT_FALSE(servo.holding());
    int cycles = 0;
    while (!servo.holding()) servo.step(q, qd, qdd), ++cycles;
    EXPECT_NEAR(cycles * 1e-3, o.timeout - 0.010, 1.5e-3);  // the timeout after the last target
    const VectorJ hold = servo.reference();
    for (int k = 0; k < 2000; ++k) servo.step(q, qd, qdd);
    EXPECT_EQ(servo.reference(), hold);  // the reference stopped
    EXPECT_LE((q - hold).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LE(qd.cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LE(qdd.cwiseAbs().maxCoeff(), 1e-9);
    // at most u (h + T_e) past the last target, u <= 0.69 rad/s (signal()'s fastest joint), h = 33 ms
    EXPECT_LE((hold - last).cwiseAbs().maxCoeff(), 0.69 * (0.033 + te) + 1e-12) << te;
    if (te == 0.0) EXPECT_LE((hold - last).cwiseAbs().maxCoeff(), 0.69 * 0.033);
  }
}

TEST(Servo, JumpsAndTargetsAtTheLimitsStayWithinThem) {
  const RobotModel m = vp6242();
  JointServo servo(m);
  servo.reset(home());
  VectorJ q(6), qd(6), qdd(6), a_prev = VectorJ::Zero(6);
  double worst_v = 0, worst_a = 0, worst_j = 0, over = 0;
  for (int k = 0; k < 12000; ++k) {
    if (k % 3000 == 0) servo.push(k % 6000 == 0 ? m.q_max() : m.q_min());  // full-range jumps, to the limits
    servo.step(q, qd, qdd);
    worst_v = std::max(worst_v, qd.cwiseAbs().cwiseQuotient(m.qd_max()).maxCoeff());
    worst_a = std::max(worst_a, qdd.cwiseAbs().cwiseQuotient(m.qdd_max()).maxCoeff());
    worst_j = std::max(worst_j, ((qdd - a_prev) / 1e-3).cwiseAbs().cwiseQuotient(servo.jerk_bound()).maxCoeff());
    over = std::max({over, (q - m.q_max()).maxCoeff(), (m.q_min() - q).maxCoeff()});
    a_prev = qdd;
  }
  EXPECT_LE(worst_v, 0.9 + 1e-4);
  EXPECT_LE(worst_a, 0.9 + 1e-9);
  EXPECT_LE(worst_j, 1.0 + 1e-9);
  EXPECT_LE(over, 1e-6);
  EXPECT_GT(worst_v, 0.85);                                // the jumps did drive it to the velocity bound
  EXPECT_LE((q - m.q_min()).cwiseAbs().maxCoeff(), 1e-6);  // and it got there
  std::printf("servo jumps: peak |qd|/qd_max %.4f, |qdd|/qdd_max %.4f, |jerk|/J %.4f, past a limit %.1e rad\n", worst_v,
              worst_a, worst_j, over);
}

TEST(Servo, BadTargetsAreRefusedAndChangeNothing) {
  JointServo servo(vp6242());
  servo.reset(home());
  VectorJ nan = home();
  nan(0) = NAN;
  EXPECT_EQ(servo.push(nan), ServoError::kNotFinite);
  EXPECT_EQ(servo.push(VectorJ::Zero(4)), ServoError::kWrongSize);
  VectorJ out = home();
  out(2) = 0.0;
  EXPECT_EQ(servo.push(out), ServoError::kOutOfLimits);
  EXPECT_TRUE(servo.holding());
  EXPECT_EQ(servo.target(), home());
  ServoOptions bad;
  bad.gain = 1e4;
  EXPECT_THROW(JointServo(vp6242(), bad), std::invalid_argument);
}

TEST(Servo, PoseStreamFollowsTheToolAndRefusesUnreachablePoses) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  PoseServo servo(ik);
  servo.reset(signal(0));
  VectorJ q(6), qd(6), qdd(6);
  for (int k = 0; k < 3000; ++k) {
    if (k % 25 == 0) EXPECT_EQ(servo.push(ik.kinematics().forward(signal(k * 1e-3))), IkStatus::kOk);  // 40 Hz
    servo.step(q, qd, qdd);
    EXPECT_LE(qd.cwiseAbs().cwiseQuotient(ik.kinematics().model().qd_max()).maxCoeff(), 0.9 + 1e-4);
  }
  Transform far;
  far.p = Vector3(3, 0, 0);
  EXPECT_EQ(servo.push(far), IkStatus::kUnreachable);
  Pose not_unit = to_pose(ik.kinematics().forward(q));
  not_unit.w += 1e-3;
  EXPECT_EQ(servo.push(not_unit), IkStatus::kNotUnitQuaternion);
  const Transform last = ik.kinematics().forward(servo.joint().target());
  for (int k = 0; k < 25; ++k) servo.step(q, qd, qdd);
  EXPECT_EQ(servo.push(last), IkStatus::kOk);  // the same pose again: the stream at rest (u = 0)
  for (int k = 0; k < 2000; ++k) servo.step(q, qd, qdd);
  EXPECT_LE(pose_distance(ik.kinematics().forward(q), last), 1e-9);
  EXPECT_LE(pose_distance(last, ik.kinematics().forward(signal(2.975))), 1e-9);
}

// ---------------------------------------------------------------- real time
TEST(RealTime, ServoPushAndStepAllocateNothing) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  JointServo servo(vp6242());
  PoseServo pose_servo(ik);
  servo.reset(home());
  pose_servo.reset(home());
  VectorJ q(6), qd(6), qdd(6);
  double sink = 0;
  test::AllocationCounter c;
  for (int k = 0; k < 1000; ++k) {
    if (k % 30 == 0) servo.push(signal(k * 1e-3)), pose_servo.push(ik.kinematics().forward(signal(k * 1e-3)));
    servo.step(q, qd, qdd);
    pose_servo.step(q, qd, qdd);
    sink += q(1);
  }
  EXPECT_EQ(c.count(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}
