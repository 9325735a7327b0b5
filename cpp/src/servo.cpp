#include "densort/servo.hpp"

#include <cmath>

#include "densort/error.hpp"

namespace densort {

namespace {

constexpr double kBrake = 0.8;  // the fraction of A and J the tracking loops plan their stops with

double clip(double x, double lo, double hi) noexcept { return std::min(hi, std::max(lo, x)); }
double sgn(double x) noexcept { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

/// The speed from which a stop at acceleration A and jerk J (from a = 0) covers d:
/// d = v^2 / (2A) + v A / (2J)  (an upper bound of the jerk-limited stop's distance).
double braking_speed(double d, double A, double J) noexcept {
  const double h = A / (2.0 * J);
  return A * (std::sqrt(h * h + 2.0 * d / A) - h);
}

struct State {
  double x, v, a;
};
/// Constant jerk j over t: exact.
State advance(const State& s, double j, double t) noexcept {
  return {s.x + t * (s.v + t * (s.a / 2.0 + t * j / 6.0)), s.v + t * (s.a + t * j / 2.0), s.a + j * t};
}

}  // namespace

const char* to_string(ServoError e) noexcept {
  switch (e) {
    case ServoError::kNone: return "accepted";
    case ServoError::kWrongSize: return "target has the wrong number of joints";
    case ServoError::kNotFinite: return "target is not finite";
    case ServoError::kOutOfLimits: return "target outside the joint limits";
  }
  return "unknown";
}

JointServo::JointServo(const RobotModel& model, const ServoOptions& opt)
    : opt_(opt), lo_(model.q_min()), hi_(model.q_max()) {
  const int n = model.n;
  if (!(opt.dt > 0 && opt.dt <= 0.1)) throw ConfigError("dt: must be in (0, 0.1] s");
  if (!(opt.limit_factor > 0 && opt.limit_factor <= 1)) throw ConfigError("limit_factor: must be in (0, 1]");
  if (!(opt.timeout >= 4 * opt.dt && opt.timeout <= 10)) throw ConfigError("timeout: must be in [4 dt, 10] s");
  if (!(opt.extrapolation >= 0 && opt.extrapolation <= opt.timeout))
    throw ConfigError("extrapolation: must be in [0, timeout] s");
  if (!(opt.gain > 0 && opt.gain * opt.dt <= 0.5)) throw ConfigError("gain: must be in (0, 0.5 / dt] 1/s");
  V_ = opt.limit_factor * model.qd_max();
  A_ = opt.limit_factor * model.qdd_max();
  if (opt.jerk_max.size() == 0) {
    if (!(opt.jerk_time > 0 && opt.jerk_time <= 10)) throw ConfigError("jerk_time: must be in (0, 10] s");
    J_ = model.qdd_max() / opt.jerk_time;
  } else {
    if (opt.jerk_max.size() != n) throw ConfigError("jerk_max: expected one bound per joint");
    for (int i = 0; i < n; ++i)
      if (!(opt.jerk_max(i) > 0 && std::isfinite(opt.jerk_max(i))))
        throw ConfigError("jerk_max[" + std::to_string(i) + "]: must be finite and > 0 rad/s^3");
    J_ = opt.jerk_max;
  }
  for (int i = 0; i < n; ++i)
    if (!(V_(i) > 0 && A_(i) > 0 && std::isfinite(V_(i) + A_(i))))
      throw ConfigError(model.source + ": joint " + std::to_string(i + 1) + ": the servo needs finite qd_max, qdd_max");
  reset(0.5 * (lo_ + hi_));
}

void JointServo::reset(const VectorJ& q) noexcept {
  x_ = q, target_ = q, r_ = q, c0_ = VectorJ::Zero(q.size());
  v_ = a_ = rd_ = u_ = VectorJ::Zero(q.size());
  h_ = opt_.timeout;
  since_ = opt_.timeout;
  holding_ = true;
}

ServoError JointServo::push(const VectorJ& q) noexcept {
  if (q.size() != x_.size()) return ServoError::kWrongSize;
  if (!q.allFinite()) return ServoError::kNotFinite;
  for (int i = 0; i < q.size(); ++i)
    if (!(q(i) >= lo_(i) && q(i) <= hi_(i))) return ServoError::kOutOfLimits;
  // the stream's velocity from the last two targets (none after a hold), within the bound
  const double interval = clip(since_, 4.0 * opt_.dt, opt_.timeout);
  for (int i = 0; i < q.size(); ++i) u_(i) = holding_ ? 0.0 : clip((q(i) - target_(i)) / interval, -V_(i), V_(i));
  h_ = interval;
  c0_ = r_ - q;  // the reference's mismatch, blended out over the interval: it never jumps
  target_ = q;
  since_ = 0.0;
  holding_ = false;
  return ServoError::kNone;
}

void JointServo::reference(double tau) noexcept {
  // dead reckoning: at the stream's velocity for one interval, then decaying with
  // the extrapolation time constant; the mismatch at arrival fades out linearly
  const double te = opt_.extrapolation;
  double g = tau, gd = 1.0;
  if (tau > h_) {
    const double e = te > 0 ? std::exp(-(tau - h_) / te) : 0.0;
    g = h_ + te * (1.0 - e), gd = e;
  }
  const double blend = std::max(0.0, 1.0 - tau / h_), blend_d = tau < h_ ? -1.0 / h_ : 0.0;
  for (int i = 0; i < r_.size(); ++i) {
    r_(i) = target_(i) + u_(i) * g + c0_(i) * blend;
    rd_(i) = u_(i) * gd + c0_(i) * blend_d;
    if (r_(i) > hi_(i) || r_(i) < lo_(i)) r_(i) = clip(r_(i), lo_(i), hi_(i)), rd_(i) = 0.0;
  }
}

double JointServo::track(int i, double r, double rd) const noexcept {
  const double x = x_(i), v = v_(i), a = a_(i), V = V_(i), A = A_(i), J = J_(i), dt = opt_.dt;
  const double kv = opt_.gain, kp = kv / 4.0;
  const double e = r - x;
  // the velocity once the acceleration is brought to zero at full jerk: what the velocity loop steers
  const double vp = v + a * std::abs(a) / (2.0 * J);
  double vs = rd + sgn(e) * std::min(kp * std::abs(e), braking_speed(std::abs(e), kBrake * A, J));
  // never aim faster than a stop before either limit allows
  vs = clip(vs, -braking_speed(std::max(0.0, x - lo_(i)), kBrake * A, J),
            braking_speed(std::max(0.0, hi_(i) - x), kBrake * A, J));
  vs = clip(vs, -V, V);
  const double dv = vs - vp;
  const double as = clip(sgn(dv) * std::min(kv * std::abs(dv), std::sqrt(2.0 * kBrake * J * std::abs(dv))), -A, A);
  return clip((as - a) / dt, -J, J);
}

double JointServo::stop_position(int i, double x, double v, double a) const noexcept {
  // the time-optimal stop under (A, J): jerk -J to -a_p, hold -a_p, jerk +J to rest
  const double A = A_(i), J = J_(i);
  const double d = v + a * std::abs(a) / (2.0 * J) >= 0 ? 1.0 : -1.0;  // the direction the stop brakes against
  v *= d, a *= d;
  double ap = std::sqrt(std::max(0.0, J * v + a * a / 2.0)), t2 = 0.0;
  if (ap > A) ap = A, t2 = std::max(0.0, (v + a * a / (2.0 * J) - A * A / J) / A);
  State s{0.0, v, a};
  s = advance(s, -J, std::max(0.0, (a + ap) / J));
  s = advance(s, 0.0, t2);
  s = advance(s, J, ap / J);
  return x + d * s.x;
}

double JointServo::stop_jerk(int i, double v, double a) const noexcept {
  const double A = A_(i), J = J_(i), dt = opt_.dt;
  if (std::abs(v) <= J * dt * dt && std::abs(a) <= J * dt) return clip(-a / dt, -J, J);  // at rest
  const double d = v + a * std::abs(a) / (2.0 * J) >= 0 ? 1.0 : -1.0;
  v *= d, a *= d;
  double j = a > -A ? std::max(-J, (-A - a) / dt) : 0.0;  // towards the full deceleration
  const State s = advance({0.0, v, a}, j, dt);
  if (s.v - s.a * std::abs(s.a) / (2.0 * J) < 0 && s.a < 0) j = J;  // past the release point: release
  return d * j;
}

void JointServo::step(VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept {
  const double dt = opt_.dt;
  since_ += dt;
  if (!holding_) {
    reference(since_);
    if (since_ >= opt_.timeout) holding_ = true, rd_.setZero();  // the reference stops where it is
  }
  for (int i = 0; i < x_.size(); ++i) {
    const double J = J_(i), A = A_(i), V = V_(i);
    const State now{x_(i), v_(i), a_(i)};
    double j = track(i, r_(i), rd_(i));
    State next = advance(now, j, dt);
    if (std::abs(next.v + next.a * std::abs(next.a) / (2.0 * J)) > V) {  // velocity guard
      j = clip(-now.a / dt, -J, J);
      next = advance(now, j, dt);
    }
    const double stop_now = stop_position(i, now.x, now.v, now.a), stop = stop_position(i, next.x, next.v, next.a);
    if ((stop > hi_(i) && stop > stop_now) || (stop < lo_(i) && stop < stop_now)) j = stop_jerk(i, now.v, now.a);
    j = clip(j, std::max(-J, (-A - now.a) / dt), std::min(J, (A - now.a) / dt));  // |a| <= A after the step
    next = advance(now, j, dt);
    x_(i) = next.x, v_(i) = next.v, a_(i) = next.a;
  }
  q = x_, qd = v_, qdd = a_;
}

PoseServo::PoseServo(const ClosedFormIk& ik, const ServoOptions& opt) : ik_(ik), joint_(ik.kinematics().model(), opt) {
  ik_opt_.min_distance = opt.min_distance;
  reset(joint_.q());
}

void PoseServo::reset(const VectorJ& q) noexcept {
  joint_.reset(q);
  branch_ = ik_.branch_of(q);
  ik_opt_.branch = branch_;
}

IkStatus PoseServo::push(const Pose& target) noexcept {
  const PoseError e = check_pose(target);
  if (e == PoseError::kNotFinite) return IkStatus::kNotFinite;
  if (e != PoseError::kNone) return IkStatus::kNotUnitQuaternion;
  return push(to_transform(target));
}

IkStatus PoseServo::push(const Transform& target) noexcept {
  const IkResult r = ik_.solve(target, joint_.target(), ik_opt_);
  if (!r.ok()) return r.status;
  return joint_.push(r.q) == ServoError::kNone ? IkStatus::kOk : IkStatus::kJointLimits;
}

}  // namespace densort
