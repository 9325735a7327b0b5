#include "densort/trajectory.hpp"

#include <cmath>

namespace densort {

const char* to_string(TargetError e) noexcept {
  switch (e) {
    case TargetError::kNone: return "accepted";
    case TargetError::kWrongSize: return "target has the wrong number of joints";
    case TargetError::kNotFinite: return "target is not finite";
    case TargetError::kOutOfLimits: return "target outside the joint limits";
    case TargetError::kBadDuration: return "move duration must be in (0, 3600] s";
  }
  return "unknown";
}

QuinticTrajectory::QuinticTrajectory(const VectorJ& q_min, const VectorJ& q_max)
    : q_min_(q_min), q_max_(q_max), c_(q_min.size(), 6) {
  reset(0.5 * (q_min + q_max));
}

void QuinticTrajectory::reset(const VectorJ& q) noexcept {
  q_ = q;
  qd_ = VectorJ::Zero(q.size());
  qdd_ = VectorJ::Zero(q.size());
  target_ = q;
  c_.setZero();
  c_.col(0) = q;
  t_ = T_ = 0.0;
  moving_ = false;
}

TargetError QuinticTrajectory::set_target(const VectorJ& qf, double T) noexcept {
  if (qf.size() != q_.size()) return TargetError::kWrongSize;
  if (!qf.allFinite()) return TargetError::kNotFinite;
  for (int i = 0; i < qf.size(); ++i)
    if (qf(i) < q_min_(i) || qf(i) > q_max_(i)) return TargetError::kOutOfLimits;
  if (!(std::isfinite(T) && T > 0.0 && T <= 3600.0)) return TargetError::kBadDuration;
  if (!moving_ && qf == target_) return TargetError::kNone;
  // General quintic (2.16) from the current reference (q_, qd_, qdd_) to (qf, 0, 0).
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  for (int i = 0; i < qf.size(); ++i) {
    const double h = qf(i) - q_(i), v0 = qd_(i), a0 = qdd_(i);
    c_(i, 0) = q_(i);
    c_(i, 1) = v0;
    c_(i, 2) = 0.5 * a0;
    c_(i, 3) = (20.0 * h - 12.0 * v0 * T - 3.0 * a0 * T2) / (2.0 * T3);
    c_(i, 4) = (-30.0 * h + 16.0 * v0 * T + 3.0 * a0 * T2) / (2.0 * T4);
    c_(i, 5) = (12.0 * h - 6.0 * v0 * T - a0 * T2) / (2.0 * T5);
  }
  target_ = qf;
  t_ = 0.0;
  T_ = T;
  moving_ = true;
  return TargetError::kNone;
}

TargetError QuinticTrajectory::set_target_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0,
                                               const VectorJ& qf, double T) noexcept {
  if (q0.size() != q_.size() || qd0.size() != q_.size() || qdd0.size() != q_.size()) return TargetError::kWrongSize;
  if (!q0.allFinite() || !qd0.allFinite() || !qdd0.allFinite()) return TargetError::kNotFinite;
  const VectorJ q = q_, qd = qd_, qdd = qdd_;
  const bool moving = moving_;
  q_ = q0;
  qd_ = qd0;
  qdd_ = qdd0;
  moving_ = true;  // a move from a moving state, even to the current target
  const TargetError e = set_target(qf, T);
  if (e != TargetError::kNone) {
    q_ = q;
    qd_ = qd;
    qdd_ = qdd;
    moving_ = moving;
  }
  return e;
}

void QuinticTrajectory::evaluate() noexcept {
  const double t = t_, t2 = t * t, t3 = t2 * t, t4 = t3 * t, t5 = t4 * t;
  for (int i = 0; i < q_.size(); ++i) {
    q_(i) = c_(i, 0) + c_(i, 1) * t + c_(i, 2) * t2 + c_(i, 3) * t3 + c_(i, 4) * t4 + c_(i, 5) * t5;
    qd_(i) = c_(i, 1) + 2 * c_(i, 2) * t + 3 * c_(i, 3) * t2 + 4 * c_(i, 4) * t3 + 5 * c_(i, 5) * t4;
    qdd_(i) = 2 * c_(i, 2) + 6 * c_(i, 3) * t + 12 * c_(i, 4) * t2 + 20 * c_(i, 5) * t3;
  }
}

void QuinticTrajectory::step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept {
  // Sample at the current time in the move, then advance the clock: the first
  // cycle after set_target() returns the move's start state, so the reference
  // of cycle k is q_d(t_k), aligned with the measurement of cycle k.
  if (moving_) {
    if (t_ >= T_ - 1e-9) {  // end of the move (1 ns tolerance for the summed dt): hold the target exactly
      t_ = T_;
      moving_ = false;
      q_ = target_;
      qd_.setZero();
      qdd_.setZero();
    } else {
      evaluate();
      t_ += dt;
    }
  }
  q = q_;
  qd = qd_;
  qdd = qdd_;
}

}  // namespace densort
