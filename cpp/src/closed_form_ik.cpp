#include "densort/closed_form_ik.hpp"

#include <cmath>
#include <complex>

namespace densort {

namespace {

using Complex = std::complex<double>;
constexpr double kPi = M_PI;
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kResidual = 1e-10;  // [m] and [rad]
constexpr double kSlack = 1e-12;     // on the joint limits and on |D| <= 1 [rad], [-]

double wrap(double a) noexcept {
  a = std::remainder(a, kTwoPi);  // [-pi, pi]
  return a <= -kPi ? a + kTwoPi : a;
}

/// q + 2 pi k nearest `seed` within [lo, hi]; false if none.
bool nearest_equivalent(double q, double seed, double lo, double hi, double* out) noexcept {
  const double kmin = std::ceil((lo - kSlack - q) / kTwoPi), kmax = std::floor((hi + kSlack - q) / kTwoPi);
  if (kmin > kmax) return false;
  *out = q + kTwoPi * std::min(kmax, std::max(kmin, std::round((seed - q) / kTwoPi)));
  return true;
}

/// How far q's nearest equivalent lies outside [lo, hi] [rad] (0 if one is inside).
double excursion(double q, double lo, double hi) noexcept {
  double best = INFINITY;
  for (int k = -3; k <= 3; ++k) {
    const double v = q + kTwoPi * k;
    best = std::min(best, v < lo ? lo - v : (v > hi ? v - hi : 0.0));
  }
  return best;
}

Matrix3 rot_z_right(const Matrix3& R, double q) noexcept { return R * rot_z(q); }

}  // namespace

ClosedFormIk::ClosedFormIk(const Kinematics& kin)
    : kin_(kin), arm_(SphericalArm::from(kin)), lo_(kin.model().q_min()), hi_(kin.model().q_max()) {
  tool_inv_ = (kin_.model().flange * kin_.tool()).inverse();
}

bool ClosedFormIk::residual_ok(const VectorJ& q, const Transform& target) const noexcept {
  const Transform T = kin_.forward(q);
  return (T.p - target.p).norm() <= kResidual && rotation_error(target.R, T.R).norm() <= kResidual;
}

int ClosedFormIk::wrist_solutions(const VectorJ& q123, int branch, const Matrix3& R06, double seed_q4,
                                  Base* out) const noexcept {
  const RobotModel& m = kin_.model();
  Matrix3 R03 = Matrix3::Identity();
  for (int i = 0; i < 3; ++i) R03 = rot_z_right(R03 * m.joint_origin[i].R, q123(i));
  const Matrix3 M = m.joint_origin[3].R.transpose() * R03.transpose() * R06;
  const double c5 = arm_.sigma * M(2, 2), sxy = std::hypot(M(0, 2), M(1, 2));
  const bool singular = sxy < 1e-14;  // axes 4 and 6 aligned: only q4 + q6 (or q4 - q6) is defined
  int count = 0;
  for (int flip = 0; flip < (singular ? 1 : 2); ++flip) {
    const double s5 = flip ? -sxy : sxy;
    const double q5 = std::atan2(s5, c5);
    const double k = arm_.sigma * (flip ? -1.0 : 1.0);
    const double q4 = singular ? seed_q4 : std::atan2(k * M(1, 2), k * M(0, 2)) - arm_.psi_h;
    const Matrix3 X = (rot_z_right(rot_z(q4) * m.joint_origin[4].R, q5) * m.joint_origin[5].R).transpose() * M;
    Base& b = out[count++];
    b.q = q123;
    b.q.conservativeResize(6);
    b.q(3) = wrap(q4);
    b.q(4) = wrap(q5);
    b.q(5) = wrap(std::atan2(X(1, 0), X(0, 0)));
    b.branch = branch | (flip ? ik_branch::kWristFlip : 0);
  }
  return count;
}

int ClosedFormIk::base_solutions(const Transform& target, const VectorJ& seed, Base (&out)[kMaxBase], IkStatus* why,
                                 double* detail) const noexcept {
  const Transform T06 = target * tool_inv_;
  const Vector3 w = arm_.R_f1.transpose() * (T06.apply(arm_.c6) - arm_.r1);  // wrist centre in F1
  const double r_xy = std::hypot(w.x(), w.y());
  const double rho2 = r_xy * r_xy - arm_.d_off * arm_.d_off;
  *why = IkStatus::kUnreachable;
  *detail = INFINITY;
  if (rho2 < -kSlack) {
    *detail = std::abs(arm_.d_off) - r_xy;  // the wrist centre inside the shoulder offset's cylinder
    return 0;
  }
  const double xp_abs = std::sqrt(std::max(0.0, rho2));
  const bool on_axis = r_xy < 1e-12;
  const Complex u(arm_.B[1] - arm_.A[1], arm_.B[0] - arm_.A[0]), v(arm_.C[1] - arm_.B[1], arm_.C[0] - arm_.B[0]);
  int count = 0;
  VectorJ q(3);
  for (int back = 0; back < (xp_abs == 0.0 ? 1 : 2); ++back) {
    const double xp = back ? -xp_abs : xp_abs;
    q(0) = on_axis ? seed(0) : std::atan2(w.y(), w.x()) - std::atan2(arm_.d_off, xp);
    const Complex P(w.z() - arm_.A[1], xp - arm_.A[0]);  // P - A as z + i x
    const double dist = std::abs(P);
    const double D = (dist * dist - arm_.L2 * arm_.L2 - arm_.L3 * arm_.L3) / (2 * arm_.L2 * arm_.L3);
    if (std::abs(D) > 1.0 + kSlack) {
      *detail = std::min(*detail, D > 0 ? dist - (arm_.L2 + arm_.L3) : std::abs(arm_.L2 - arm_.L3) - dist);
      continue;
    }
    const double gamma = std::acos(std::max(-1.0, std::min(1.0, D)));
    for (int e = 1; e >= -1; e -= 2) {
      const double phi = std::arg(u) - std::arg(v) - e * gamma;
      const Complex sum = u + std::polar(1.0, phi) * v;
      if (std::abs(sum) < 1e-12) {  // the wrist centre on axis 2: q2 undefined
        *why = IkStatus::kSingular;
        *detail = 0.0;
        continue;
      }
      q(1) = wrap(std::arg(P) - std::arg(sum));
      q(2) = wrap(arm_.s3 * phi);
      q(0) = wrap(q(0));
      // the elbow's side: cross_y(u, rotated v) has the sign of -e; up when it agrees with the shoulder's side
      const bool up = (back ? -1 : 1) * e < 0;
      const int branch = (back ? ik_branch::kShoulderBack : 0) | (up ? 0 : ik_branch::kElbowDown);
      count += wrist_solutions(q, branch, T06.R, seed(3), out + count);
      if (gamma == 0.0 || gamma == kPi) break;  // stretched or folded: one elbow solution
    }
  }
  int kept = 0;
  for (int i = 0; i < count; ++i)
    if (residual_ok(out[i].q, target)) out[kept++] = out[i];
  if (kept == 0 && count > 0) *why = IkStatus::kSingular, *detail = 0.0;  // numerically degenerate
  return kept;
}

namespace {

/// What became of the base solutions that did not make it.
struct Rejections {
  int branch_matches = 0;
  double limit_excursion = INFINITY;  // smallest, over base solutions, of the largest excursion [rad]
  int limit_joint = -1;
  double sing_ratio = INFINITY;  // smallest distance / threshold
  double sing_distance = 0.0;
  Singularity sing = Singularity::kNone;
};

double distance_of(const SingularityDistances& d, Singularity s) noexcept {
  return s == Singularity::kWrist ? d.wrist : (s == Singularity::kElbow ? d.elbow : d.shoulder);
}

}  // namespace

IkResult ClosedFormIk::solve(const Pose& target, const VectorJ& seed, const IkOptions& opt) const noexcept {
  const PoseError e = check_pose(target);
  if (e != PoseError::kNone) {
    IkResult r;
    r.q = seed;
    r.status = e == PoseError::kNotFinite ? IkStatus::kNotFinite : IkStatus::kNotUnitQuaternion;
    return r;
  }
  return solve(to_transform(target), seed, opt);
}

IkResult ClosedFormIk::solve(const Transform& target, const VectorJ& seed, const IkOptions& opt) const noexcept {
  IkResult r;
  r.q = seed;
  if (seed.size() != 6) return r.status = IkStatus::kWrongSize, r;
  const PoseError pe = check_rigid(target);
  if (!seed.allFinite() || pe == PoseError::kNotFinite) return r.status = IkStatus::kNotFinite, r;
  if (pe == PoseError::kNotRigid) return r.status = IkStatus::kNotRigid, r;
  Base base[kMaxBase];
  IkStatus why;
  double detail;
  const int count = base_solutions(target, seed, base, &why, &detail);
  if (count == 0) return r.status = why, r.detail = detail, r;
  Rejections rej;
  const SingularityDistances& m = opt.min_distance;
  const bool thresholds = m.wrist > 0 || m.elbow > 0 || m.shoulder > 0;
  double best = INFINITY;
  VectorJ q(6);
  for (int b = 0; b < count; ++b) {
    if (opt.branch >= 0 && base[b].branch != opt.branch) continue;
    ++rej.branch_matches;
    bool inside = true;
    double worst = 0.0;
    int worst_joint = -1;
    for (int i = 0; i < 6; ++i) {
      if (nearest_equivalent(base[b].q(i), seed(i), lo_(i), hi_(i), &q(i))) continue;
      inside = false;
      const double x = excursion(base[b].q(i), lo_(i), hi_(i));
      if (x > worst) worst = x, worst_joint = i;
    }
    if (!inside) {
      if (worst < rej.limit_excursion) rej.limit_excursion = worst, rej.limit_joint = worst_joint;
      continue;
    }
    const SingularityDistances d = thresholds ? distances(q) : SingularityDistances{};
    const Singularity s = thresholds ? closest_below(d, opt.min_distance) : Singularity::kNone;
    if (s != Singularity::kNone) {
      const double dist = distance_of(d, s), thr = distance_of(opt.min_distance, s);
      if (dist / thr < rej.sing_ratio) rej.sing_ratio = dist / thr, rej.sing_distance = dist, rej.sing = s;
      continue;
    }
    const double dist = (q - seed).norm();
    if (dist < best) best = dist, r.q = q, r.branch = base[b].branch;
  }
  if (best < INFINITY) {
    const Transform T = kin_.forward(r.q);
    r.position_error = (T.p - target.p).norm();
    r.rotation_error = rotation_error(target.R, T.R).norm();
    r.status = IkStatus::kOk;
  } else if (rej.sing != Singularity::kNone) {
    r.status = IkStatus::kSingular, r.singularity = rej.sing, r.detail = rej.sing_distance;
  } else if (rej.limit_joint >= 0) {
    r.status = IkStatus::kJointLimits, r.detail = rej.limit_excursion, r.joint = rej.limit_joint;
  } else {
    r.status = IkStatus::kUnreachable, r.detail = 0.0;  // no solution of the requested branch
  }
  return r;
}

void ClosedFormIk::solve_all(const Transform& target, const VectorJ& seed, IkSolutions& out,
                             const IkOptions& opt) const noexcept {
  out.count = 0;
  out.summary = IkResult();
  out.summary.q = seed;
  if (seed.size() != 6 || !seed.allFinite() || check_rigid(target) != PoseError::kNone) {
    out.summary = solve(target, seed, opt);  // says which input is bad
    return;
  }
  Base base[kMaxBase];
  IkStatus why;
  double detail;
  const int count = base_solutions(target, seed, base, &why, &detail);
  for (int b = 0; b < count; ++b) {
    if (opt.branch >= 0 && base[b].branch != opt.branch) continue;
    const SingularityDistances& m = opt.min_distance;
    if ((m.wrist > 0 || m.elbow > 0 || m.shoulder > 0) &&
        closest_below(distances(base[b].q), opt.min_distance) != Singularity::kNone)
      continue;
    // every combination of each joint's equivalents within its limits
    double first[6];
    int n_eq[6], total = 1;
    for (int i = 0; i < 6; ++i) {
      const double q = base[b].q(i);
      first[i] = q + kTwoPi * std::ceil((lo_(i) - kSlack - q) / kTwoPi);
      n_eq[i] = std::max(0, static_cast<int>(std::floor((hi_(i) + kSlack - first[i]) / kTwoPi)) + 1);
      total *= n_eq[i];
    }
    for (int c = 0; c < total && out.count < IkSolutions::kCapacity; ++c) {
      VectorJ q(6);
      for (int i = 0, rest = c; i < 6; rest /= n_eq[i], ++i) q(i) = first[i] + kTwoPi * (rest % n_eq[i]);
      bool duplicate = false;
      for (int k = 0; k < out.count && !duplicate; ++k) duplicate = (out.q[k] - q).cwiseAbs().maxCoeff() < 1e-9;
      if (duplicate) continue;
      out.q[out.count] = q;
      out.branch[out.count++] = base[b].branch;
    }
  }
  // none: the nearest-seed solve, with the same filters, says why
  if (out.count == 0) out.summary = solve(target, seed, opt);
  else out.summary.status = IkStatus::kOk;
}

int ClosedFormIk::branch_of(const VectorJ& q) const noexcept {
  JointFrames f;
  kin_.frames(q, f);
  return arm_.branch_of(f, q);
}

SingularityDistances ClosedFormIk::distances(const VectorJ& q) const noexcept {
  JointFrames f;
  kin_.frames(q, f);
  return arm_.distances(f);
}

}  // namespace densort
