// The reference generator keeps the joint limits whatever setpoints arrive
// (docs/engine.md, "Motion limits"): property tests over random setpoint
// sequences, checked on every cycle, and the cases the issue measured.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "densort/robot_model.hpp"
#include "densort/trajectory.hpp"

using namespace densort;

namespace {

constexpr double kDeg = M_PI / 180.0;

RobotModel vp6242() {
  return load_robot(std::string(DENSORT_DATA_DIR) + "/vp6242.urdf",
                    std::string(DENSORT_DATA_DIR) + "/vp6242_drive.yaml");
}

struct Worst {
  double v = 0, a = 0, pos = -1e9;  // worst |qd|/bound, |qdd|/bound, distance outside the box [rad]
};

/// Step every cycle and track the worst ratio to the bounds; returns false on
/// the first violation (with a message).
bool check_cycle(const QuinticTrajectory& tr, const RobotModel& r, const VectorJ& q, const VectorJ& qd,
                 const VectorJ& qdd, Worst& w, std::string& why) {
  for (int i = 0; i < q.size(); ++i) {
    const double out = std::max(r.drive[i].q_min - q(i), q(i) - r.drive[i].q_max);
    w.pos = std::max(w.pos, out);
    w.v = std::max(w.v, std::abs(qd(i)) / tr.velocity_bound()(i));
    w.a = std::max(w.a, std::abs(qdd(i)) / tr.acceleration_bound()(i));
    if (!(q.allFinite() && qd.allFinite() && qdd.allFinite())) return why = "non-finite reference", false;
    if (out > 1e-11)
      return why = "joint " + std::to_string(i + 1) + " outside its limits by " + std::to_string(out), false;
    if (std::abs(qd(i)) > tr.velocity_bound()(i) * (1 + 1e-9))
      return why = "joint " + std::to_string(i + 1) + " velocity " + std::to_string(qd(i)), false;
    if (std::abs(qdd(i)) > tr.acceleration_bound()(i) * (1 + 1e-9))
      return why = "joint " + std::to_string(i + 1) + " acceleration " + std::to_string(qdd(i)), false;
  }
  return true;
}

}  // namespace

TEST(Trajectory, RandomSetpointSequencesKeepEveryLimitOnEveryCycle) {
  // 10 000 random sequences of 1..4 setpoints at random instants (often
  // mid-move), random targets (a third of them at or next to a limit) and
  // durations from 1e-300 s through 1 ms to 60 s. Every cycle is checked until
  // the last move ends (a sequence is stepped for at most 70 s).
  const RobotModel r = vp6242();
  const int n = r.n;
  std::mt19937_64 rng(20261215);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double durations[] = {1e-300, 5e-324, 1e-3, 0.02, 0.1, 0.3, 0.5, 1.0, 2.0, 10.0, 60.0};
  Worst w;
  long cycles = 0, scaled = 0, refused = 0;
  for (int seq = 0; seq < 10000; ++seq) {
    QuinticTrajectory tr(r.q_min(), r.q_max());
    tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kScale);
    VectorJ start(n);
    for (int i = 0; i < n; ++i) start(i) = r.drive[i].q_min + U(rng) * (r.drive[i].q_max - r.drive[i].q_min);
    tr.reset(start);
    const int count = 1 + static_cast<int>(U(rng) * 4);
    double t_next = 0.0, t = 0.0;
    VectorJ q(n), qd(n), qdd(n), target(n);
    std::string why;
    for (int k = 0; k < count; ++k) {
      for (int i = 0; i < n; ++i) {
        const double lo = r.drive[i].q_min, hi = r.drive[i].q_max, u = U(rng);
        target(i) = u < 0.15 ? lo : u < 0.3 ? hi : u < 0.35 ? hi - 1e-6 : lo + U(rng) * (hi - lo);
      }
      const double T = durations[static_cast<int>(U(rng) * (sizeof durations / sizeof durations[0]))];
      const TargetError e = tr.set_target(target, T);
      if (e == TargetError::kBeyondLimits) ++refused;
      else ASSERT_EQ(e, TargetError::kNone) << to_string(e);
      if (e == TargetError::kNone && tr.duration() > T) ++scaled;
      // the next setpoint: mid-move (usually) or after the end
      t_next = t + (U(rng) < 0.8 ? U(rng) * std::max(tr.duration(), 0.05) : tr.duration() + 0.1);
      for (; t < t_next && t < 70.0; t += 1e-3, ++cycles) {
        tr.step(1e-3, q, qd, qdd);
        ASSERT_TRUE(check_cycle(tr, r, q, qd, qdd, w, why)) << "sequence " << seq << " t " << t << ": " << why;
      }
    }
    for (; tr.moving() && t < 70.0; t += 1e-3, ++cycles) {
      tr.step(1e-3, q, qd, qdd);
      ASSERT_TRUE(check_cycle(tr, r, q, qd, qdd, w, why)) << "sequence " << seq << " t " << t << ": " << why;
    }
  }
  std::printf(
      "[ property ] 10000 sequences, %ld cycles, %ld moves time-scaled, %ld refused; worst |qd_ref| = %.3f, "
      "|qdd_ref| = %.3f of the planning bound (0.9 x the limits), largest excursion past a position limit %.2g rad "
      "(rounding)\n",
      cycles, scaled, refused, w.v, w.a, std::max(0.0, w.pos));
  EXPECT_LE(w.v, 1.0 + 1e-9);
  EXPECT_LE(w.a, 1.0 + 1e-9);
  EXPECT_GT(scaled, 100);  // the property is not vacuous: many moves needed scaling
}

TEST(Trajectory, TheMeasuredCasesAreTimeScaledOrRefused) {
  const RobotModel r = vp6242();
  QuinticTrajectory tr(r.q_min(), r.q_max());
  tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kScale);
  VectorJ q0(6);
  q0 << 0, 0, 90 * kDeg, 0, 0, 0;
  VectorJ q(6), qd(6), qdd(6);
  // J1 to +160 deg in 1 ms (or in 5e-324 s): scaled to what the limits allow
  for (double T : {1e-3, 5e-324}) {
    tr.reset(q0);
    VectorJ qf = q0;
    qf(0) = 160 * kDeg;
    ASSERT_EQ(tr.set_target(qf, T), TargetError::kNone);
    const double v = 0.9 * r.drive[0].qd_max, a = 0.9 * r.drive[0].qdd_max;
    const double T_min = std::max(1.875 * qf(0) / v, std::sqrt(10 / std::sqrt(3.0) * qf(0) / a));
    EXPECT_NEAR(tr.duration(), T_min, 1e-9);
  }
  // a 20 ms move of 45 deg: scaled, never 73.6 rad/s on the reference
  tr.reset(q0);
  VectorJ qf = q0.array() + 45 * kDeg;
  ASSERT_EQ(tr.set_target(qf, 0.02), TargetError::kNone);
  EXPECT_GT(tr.duration(), 0.4);
  double vmax = 0;
  while (tr.moving()) {
    tr.step(1e-3, q, qd, qdd);
    vmax = std::max(vmax, qd.cwiseAbs().maxCoeff());
  }
  EXPECT_LE(vmax, 0.9 * r.qd_max().minCoeff() + 1e-9);
  // the refuse policy refuses the same move with its reason, and keeps the reference
  tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kRefuse);
  tr.reset(q0);
  EXPECT_EQ(tr.set_target(qf, 0.02), TargetError::kBeyondLimits);
  EXPECT_FALSE(tr.moving());
  EXPECT_EQ(tr.set_target(qf, 2.0), TargetError::kNone);  // a feasible move is not refused
}

TEST(Trajectory, ARetargetWithALongDurationStaysInsideTheLimits) {
  // The measured case: a valid setpoint, then mid-move a second valid one with
  // a 60 s duration. The general quintic from (p0, v0, a0) over 60 s put the
  // reference 1013 deg past J1's limit.
  const RobotModel r = vp6242();
  QuinticTrajectory tr(r.q_min(), r.q_max());
  tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kScale);
  VectorJ q0(6), q1(6), q2(6), q(6), qd(6), qdd(6);
  q0 << 0, 0, 90 * kDeg, 0, 0, 0;
  q1 << 150 * kDeg, 0, 90 * kDeg, 0, 0, 0;
  q2 << 155 * kDeg, 0, 90 * kDeg, 0, 0, 0;
  tr.reset(q0);
  ASSERT_EQ(tr.set_target(q1, 1.5), TargetError::kNone);
  for (int k = 0; k < 700; ++k) tr.step(1e-3, q, qd, qdd);  // near peak velocity
  ASSERT_GT(qd(0), 1.0);
  ASSERT_EQ(tr.set_target(q2, 60.0), TargetError::kNone);
  double qmax = -1e9;
  while (tr.moving()) {
    tr.step(1e-3, q, qd, qdd);
    qmax = std::max(qmax, q(0));
  }
  EXPECT_LE(qmax, r.drive[0].q_max + 1e-9);
  EXPECT_NEAR(q(0), q2(0), 1e-12);
}

TEST(Trajectory, RetargetIsC2AndAResentTargetChangesNothing) {
  const RobotModel r = vp6242();
  QuinticTrajectory tr(r.q_min(), r.q_max());
  tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kScale);
  VectorJ q0(6), q1(6), q2(6), q(6), qd(6), qdd(6), pq(6), pqd(6), pqdd(6);
  q0 << 0, 0, 90 * kDeg, 0, 0, 0;
  q1 = q0.array() + 45 * kDeg;
  q2 = q0.array() - 30 * kDeg;
  tr.reset(q0);
  ASSERT_EQ(tr.set_target(q1, 2.0), TargetError::kNone);
  for (int k = 0; k < 1000; ++k) tr.step(1e-3, pq, pqd, pqdd);
  // App. B: the same target re-sent mid-move changes nothing (the move still ends at 2.0 s)
  ASSERT_EQ(tr.set_target(q1, 2.0), TargetError::kNone);
  EXPECT_NEAR(tr.time_in_move(), 1.0, 1e-9);
  EXPECT_NEAR(tr.duration(), 2.0, 1e-12);
  // a changed target restarts C²: no step in q, qd or qdd beyond one period's change
  ASSERT_EQ(tr.set_target(q2, 2.0), TargetError::kNone);
  tr.step(1e-3, q, qd, qdd);
  EXPECT_LE((q - pq).cwiseAbs().maxCoeff(), 2e-3 * pqd.cwiseAbs().maxCoeff() + 1e-9);
  EXPECT_LE((qd - pqd).cwiseAbs().maxCoeff(), 2e-3 * 10.0);
  EXPECT_LE((qdd - pqdd).cwiseAbs().maxCoeff(), 1e-9 + 2e-3 * 200.0);
  while (tr.moving()) tr.step(1e-3, q, qd, qdd);
  EXPECT_NEAR((q - q2).cwiseAbs().maxCoeff(), 0.0, 1e-12);
}

TEST(Trajectory, AStopIsNaturalAndKeepsTheLimits) {
  const RobotModel r = vp6242();
  QuinticTrajectory tr(r.q_min(), r.q_max());
  tr.set_motion_limits(r.qd_max(), r.qdd_max(), 0.9, TimeScaling::kScale);
  VectorJ q0(6), q1(6), q(6), qd(6), qdd(6);
  q0 << 0, 0, 90 * kDeg, 0, 0, 0;
  q1 = q0.array() + 45 * kDeg;
  tr.reset(q0);
  ASSERT_EQ(tr.set_target(q1, 1.0), TargetError::kNone);
  for (int k = 0; k < 400; ++k) tr.step(1e-3, q, qd, qdd);
  const VectorJ v_at_stop = qd;
  ASSERT_TRUE(tr.stop(0.5));
  VectorJ prev = q;
  bool monotone = true;
  while (tr.moving()) {
    tr.step(1e-3, q, qd, qdd);
    for (int i = 0; i < 6; ++i) monotone &= (q(i) - prev(i)) * v_at_stop(i) >= -1e-12;  // never backs up
    prev = q;
    EXPECT_LE(qdd.cwiseAbs().maxCoeff(), tr.acceleration_bound().maxCoeff());
  }
  EXPECT_TRUE(monotone);
  EXPECT_TRUE(qd.isZero(0.0));
  EXPECT_LT(tr.duration(), 0.5 + 1e-9);
}
