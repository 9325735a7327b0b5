#include "densort/cartesian_path.hpp"

#include <Eigen/LU>
#include <cmath>

#include "densort/error.hpp"

namespace densort {

namespace {

constexpr double kSlack = 1e-12;          // on the joint limits [rad]
constexpr double kMaxSampleStep = 0.35;   // a larger joint step between samples is a branch jump [rad]
constexpr double kBetweenSamples = 1.01;  // the duration's margin for what lies between samples

double sigma(double t) noexcept { return t * t * t * (10.0 + t * (-15.0 + 6.0 * t)); }
double sigma_d(double t) noexcept { return 30.0 * t * t * (1.0 - t) * (1.0 - t); }
double sigma_dd(double t) noexcept { return t * (60.0 + t * (-180.0 + 120.0 * t)); }

PathError from_ik(IkStatus s) noexcept {
  switch (s) {
    case IkStatus::kJointLimits: return PathError::kJointLimits;
    case IkStatus::kSingular: return PathError::kSingular;
    case IkStatus::kNotFinite: return PathError::kNotFinite;
    case IkStatus::kNotUnitQuaternion: return PathError::kNotUnitQuaternion;
    default: return PathError::kUnreachable;
  }
}

PathError from_target(TargetError e) noexcept {
  switch (e) {
    case TargetError::kNone: return PathError::kNone;
    case TargetError::kWrongSize: return PathError::kWrongSize;
    case TargetError::kNotFinite: return PathError::kNotFinite;
    case TargetError::kOutOfLimits: return PathError::kJointLimits;
    case TargetError::kBadDuration: return PathError::kBadDuration;
    case TargetError::kBeyondLimits: return PathError::kBeyondLimits;
  }
  return PathError::kBeyondLimits;
}

}  // namespace

const char* to_string(PathError e) noexcept {
  switch (e) {
    case PathError::kNone: return "accepted";
    case PathError::kWrongSize: return "start state has the wrong number of joints";
    case PathError::kNotFinite: return "start, target or duration not finite";
    case PathError::kNotUnitQuaternion: return "target quaternion (w, x, y, z) not unit within 1e-6";
    case PathError::kBadDuration: return "duration must be in (0, 3600] s";
    case PathError::kStartOutOfLimits: return "start state outside the joint limits";
    case PathError::kUnreachable: return "the path leaves the workspace";
    case PathError::kJointLimits: return "the path crosses a joint limit";
    case PathError::kSingular: return "the path passes too close to a singularity";
    case PathError::kBeyondLimits: return "no duration keeps the velocity and acceleration limits";
  }
  return "unknown";
}

CartesianPath::CartesianPath(const ClosedFormIk& ik, const PathOptions& opt)
    : ik_(ik), opt_(opt), lo_(ik.kinematics().model().q_min()), hi_(ik.kinematics().model().q_max()), joint_(lo_, hi_) {
  if (!(opt.limit_factor > 0 && opt.limit_factor <= 1)) throw ConfigError("limit_factor: must be in (0, 1]");
  if (!(opt.samples >= 16 && opt.samples <= 1000000)) throw ConfigError("samples: must be in [16, 1e6]");
  const SingularityDistances& m = opt.min_distance;
  if (!(m.wrist >= 0 && m.elbow >= 0 && m.shoulder >= 0 && std::isfinite(m.wrist + m.elbow + m.shoulder)))
    throw ConfigError("min_distance: wrist, elbow and shoulder must be finite and >= 0");
  const RobotModel& model = ik.kinematics().model();
  v_lim_ = opt.limit_factor * model.qd_max();
  a_lim_ = opt.limit_factor * model.qdd_max();
  joint_.set_motion_limits(model.qd_max(), model.qdd_max(), opt.limit_factor);
  reset(0.5 * (lo_ + hi_));
}

void CartesianPath::reset(const VectorJ& q) noexcept {
  q_ = q;
  qd_ = VectorJ::Zero(q.size());
  qdd_ = VectorJ::Zero(q.size());
  joint_.reset(q);
  kind_ = PathKind::kJoint;
  t_ = T_ = 0.0;
  moving_ = faulted_ = false;
}

Transform CartesianPath::line_pose(const Line& L, double s) const noexcept {
  return {L.R0 * rotation_exp(s * L.k_body), L.p0 + s * L.dp};
}

bool CartesianPath::line_q(const Line& L, double s, const VectorJ& q_prev, VectorJ& q, IkResult* why) const noexcept {
  IkOptions o;
  o.branch = branch_;
  const IkResult r = ik_.solve(line_pose(L, s), q_prev, o);
  if (why) *why = r;
  if (!r.ok()) return false;
  q = r.q;
  return true;
}

void CartesianPath::derivatives(const VectorJ& q, const Vector6& xd, const Vector6& xdd, VectorJ& qd,
                                VectorJ& qdd) const noexcept {
  const Kinematics& kin = ik_.kinematics();
  JointFrames f;
  kin.frames(q, f);
  Jacobian J;
  kin.jacobian(f, J);
  const Matrix6 J6 = J;
  const Eigen::PartialPivLU<Matrix6> lu(J6);
  qd = lu.solve(xd);
  qdd = lu.solve(xdd - kin.jdot_qdot(f, qd));
}

bool CartesianPath::check_sample(const VectorJ& q, double s, PathCheck& c) const noexcept {
  const SingularityDistances d = ik_.distances(q);
  const Singularity which = closest_below(d, opt_.min_distance);
  if (which == Singularity::kNone) return true;
  c.error = PathError::kSingular;
  c.s = s;
  c.singularity = which;
  c.detail = which == Singularity::kWrist ? d.wrist : (which == Singularity::kElbow ? d.elbow : d.shoulder);
  return false;
}

PathCheck CartesianPath::plan(const VectorJ& q_start, const Pose& target, double duration, PathKind kind) noexcept {
  PathCheck c;
  if (q_start.size() != 6) return c.error = PathError::kWrongSize, c;
  const PoseError pe = check_pose(target);
  if (!q_start.allFinite() || !std::isfinite(duration) || pe == PoseError::kNotFinite)
    return c.error = PathError::kNotFinite, c;
  if (pe != PoseError::kNone) return c.error = PathError::kNotUnitQuaternion, c;
  if (!(duration > 0 && duration <= 3600)) return c.error = PathError::kBadDuration, c;
  for (int i = 0; i < 6; ++i)
    if (!(q_start(i) >= lo_(i) - kSlack && q_start(i) <= hi_(i) + kSlack))
      return c.error = PathError::kStartOutOfLimits, c.joint = i, c;
  const Transform T1 = to_transform(target);
  return kind == PathKind::kLine ? plan_line(q_start, T1, duration) : plan_joint(q_start, T1, duration);
}

PathCheck CartesianPath::plan_joint(const VectorJ& q0, const Transform& target, double duration) noexcept {
  PathCheck c;
  IkOptions o;
  o.min_distance = opt_.min_distance;  // the target only: a joint path inverts nothing on its way
  const IkResult r = ik_.solve(target, q0, o);
  if (!r.ok()) {
    c.error = from_ik(r.status), c.s = 1.0, c.joint = r.joint, c.singularity = r.singularity, c.detail = r.detail;
    return c;
  }
  QuinticTrajectory trial = joint_;
  trial.reset(q0);
  c.error = from_target(trial.set_target(r.q, duration));
  if (!c.ok()) return c;
  c.duration = std::max(trial.duration(), duration);
  joint_ = trial;
  kind_ = PathKind::kJoint;
  branch_ = r.branch;
  q_ = q0, qd_.setZero(), qdd_.setZero();
  t_ = 0.0, T_ = c.duration;
  moving_ = true, faulted_ = false;
  return c;
}

PathCheck CartesianPath::plan_line(const VectorJ& q0, const Transform& target, double duration) noexcept {
  PathCheck c;
  const Transform T0 = ik_.kinematics().forward(q0);
  Line L;
  L.p0 = T0.p, L.dp = target.p - T0.p, L.R0 = T0.R;
  L.k_body = rotation_vector(T0.R.transpose() * target.R);  // the shortest rotation, theta <= pi
  L.x1 << L.dp, T0.R * L.k_body;
  const int saved_branch = branch_;
  branch_ = ik_.branch_of(q0);
  if (!check_sample(q0, 0.0, c)) return branch_ = saved_branch, c;
  const int N = opt_.samples;
  VectorJ q_prev = q0, q(6), d1(6), d2(6), d1_prev(6), d2_prev(6);
  derivatives(q0, L.x1, Vector6::Zero(), d1_prev, d2_prev);  // q', q'' at s = 0
  double T_req = 0.0, s_prev = 0.0;
  IkResult why;
  for (int k = 1; k <= N; ++k) {
    const double tau = double(k) / N, s = sigma(tau), sd = sigma_d(tau), sdd = sigma_dd(tau);
    if (!line_q(L, s, q_prev, q, &why)) {
      c.error = from_ik(why.status), c.s = s, c.joint = why.joint, c.singularity = why.singularity;
      c.detail = why.detail;
      return branch_ = saved_branch, c;
    }
    for (int i = 0; i < 6; ++i) {
      if (std::abs(q(i) - q_prev(i)) <= kMaxSampleStep) continue;
      // a jump by 2 pi: the continuous angle left the limits (the IK took the equivalent inside);
      // any other jump: the branch's solution swung through a singularity
      const bool wrapped = std::abs(std::remainder(q(i) - q_prev(i), 2 * M_PI)) <= kMaxSampleStep;
      c.error = wrapped ? PathError::kJointLimits : PathError::kSingular, c.s = s, c.joint = wrapped ? i : -1;
      return branch_ = saved_branch, c;
    }
    if (!check_sample(q, s, c)) return branch_ = saved_branch, c;
    // q' = J^-1 x', q'' = -J^-1 J̇(q, q') q' (x'' = 0): the rates of q per unit s
    derivatives(q, L.x1, Vector6::Zero(), d1, d2);
    const double ds = s - s_prev;
    for (int i = 0; i < 6; ++i) {
      // between samples q_i stays within the chord's range plus its bow, |q''| ds^2 / 8 (twice, for margin)
      const double bow = std::max(std::abs(d2(i)), std::abs(d2_prev(i))) * ds * ds / 4.0;
      if (std::min(q(i), q_prev(i)) - bow < lo_(i) - kSlack || std::max(q(i), q_prev(i)) + bow > hi_(i) + kSlack) {
        c.error = PathError::kJointLimits, c.s = s, c.joint = i;
        return branch_ = saved_branch, c;
      }
      T_req = std::max(T_req, std::abs(d1(i)) * sd / v_lim_(i));
      T_req = std::max(T_req, std::sqrt(std::abs(d1(i) * sdd + d2(i) * sd * sd) / a_lim_(i)));
    }
    q_prev = q, d1_prev = d1, d2_prev = d2, s_prev = s;
  }
  const double T = std::max(duration, kBetweenSamples * T_req);
  if (!(T <= 3600)) return c.error = PathError::kBeyondLimits, branch_ = saved_branch, c;
  c.duration = T;
  line_ = L;
  s_ref_ = 0.0;
  kind_ = PathKind::kLine;
  q_ = q0, qd_.setZero(), qdd_.setZero();
  t_ = 0.0, T_ = T;
  moving_ = true, faulted_ = false;
  return c;
}

void CartesianPath::step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept {
  if (kind_ == PathKind::kJoint) {
    joint_.step(dt, q, qd, qdd);
    moving_ = joint_.moving();
    q_ = q, qd_ = qd, qdd_ = qdd;
    return;
  }
  if (moving_ && !faulted_) {
    const bool end = t_ >= T_ - 1e-9;
    const double tau = end ? 1.0 : t_ / T_;
    VectorJ qn(6);
    s_ref_ = sigma(tau);
    if (line_q(line_, s_ref_, q_, qn, nullptr)) {
      q_ = qn;
      const double sd = end ? 0.0 : sigma_d(tau) / T_, sdd = end ? 0.0 : sigma_dd(tau) / (T_ * T_);
      derivatives(q_, sd * line_.x1, sdd * line_.x1, qd_, qdd_);
    } else {  // cannot happen on a planned path; hold rather than step
      faulted_ = true;
      qd_.setZero(), qdd_.setZero();
    }
    if (end) {
      moving_ = false, t_ = T_;
      qd_.setZero(), qdd_.setZero();
    } else {
      t_ += dt;
    }
  }
  q = q_, qd = qd_, qdd = qdd_;
}

Transform CartesianPath::reference_pose() const noexcept {
  if (kind_ == PathKind::kLine && !faulted_) return line_pose(line_, s_ref_);
  return ik_.kinematics().forward(q_);
}

}  // namespace densort
