#include "densort/numerical_ik.hpp"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>

#include "densort/error.hpp"
#include "densort/spherical_arm.hpp"

namespace densort {

namespace {

constexpr double kResidual = 1e-10;  // [m], [rad]: what a solution must meet
constexpr double kTwoPi = 2.0 * M_PI;

double now_s() noexcept {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Levenberg–Marquardt's constants, tuned on 2000 random VP6242 poses (bench/bench_kinematics.cpp)
constexpr double kRotationWeight = 0.3;  // [m/rad]: e = [e_p; 0.3 e_r], about the arm's reach over pi
constexpr double kMu0 = 1e-2, kMuDown = 0.3, kMuUp = 4.0;
constexpr int kStallWindow = 8;  // a try whose E falls less than 4x in 8 iterations is abandoned

Vector6 weighted_error(const Transform& target, const Transform& T) noexcept {
  Vector6 e;
  e << target.p - T.p, kRotationWeight * rotation_error(target.R, T.R);
  return e;
}

double excursion(double q, double lo, double hi) noexcept {
  double best = INFINITY;
  for (int k = -3; k <= 3; ++k) {
    const double v = q + kTwoPi * k;
    best = std::min(best, v < lo ? lo - v : (v > hi ? v - hi : 0.0));
  }
  return best;
}

}  // namespace

NumericalIk::NumericalIk(const Kinematics& kin, const NumericalIkOptions& opt)
    : kin_(kin), opt_(opt), lo_(kin.model().q_min()), hi_(kin.model().q_max()), rng_(opt.random_seed) {
  if (!(opt.max_iterations > 0)) throw ConfigError("max_iterations: must be > 0");
  if (!(opt.max_restarts >= 0)) throw ConfigError("max_restarts: must be >= 0");
  if (!(opt.tolerance > 0 && opt.tolerance <= kResidual)) throw ConfigError("tolerance: must be in (0, 1e-10]");
  if (!std::isfinite(opt.time_budget)) throw ConfigError("time_budget: must be finite");
  if (!(opt.min_manipulability >= 0)) throw ConfigError("min_manipulability: must be >= 0");
  has_branches_ = SphericalArm::has_geometry(kin_);
  if (has_branches_) arm_ = SphericalArm::from(kin_);
}

void NumericalIk::random_q(VectorJ& q) noexcept {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < q.size(); ++i) q(i) = lo_(i) + (hi_(i) - lo_(i)) * u(rng_);
}

bool NumericalIk::out_of_time(double t0) const noexcept {
  return opt_.time_budget > 0 && now_s() - t0 > opt_.time_budget;
}

bool NumericalIk::descend(const Transform& target, VectorJ& q, bool limits, int* iterations,
                          double* residual) const noexcept {
  const int n = kin_.dof();
  if (limits) q = q.cwiseMax(lo_).cwiseMin(hi_);
  JointFrames f;
  Jacobian J;
  kin_.frames(q, f);
  Vector6 e = weighted_error(target, f.tool);
  double E = 0.5 * e.squaredNorm(), mu = kMu0, E_check = E;
  Eigen::LDLT<MatrixJ> ldlt(n);
  VectorJ q_new(n);
  for (int it = 0; it < opt_.max_iterations; ++it) {
    ++*iterations;
    if (e.head<3>().norm() <= opt_.tolerance && e.tail<3>().norm() <= kRotationWeight * opt_.tolerance) break;
    if (it % kStallWindow == kStallWindow - 1) {  // not converging: a restart is cheaper
      if (E > 0.25 * E_check && E > 1e-8) break;
      E_check = E;
    }
    kin_.jacobian(f, J);
    J.bottomRows<3>() *= kRotationWeight;
    MatrixJ H = J.transpose() * J;
    H.diagonal().array() += mu;
    ldlt.compute(H);
    q_new = q + ldlt.solve(J.transpose() * e);
    if (limits) q_new = q_new.cwiseMax(lo_).cwiseMin(hi_);
    const Vector6 e_new = weighted_error(target, kin_.forward(q_new));
    const double E_new = 0.5 * e_new.squaredNorm();
    if (E_new < E) {
      q = q_new, e = e_new, E = E_new;
      mu = std::max(mu * kMuDown, 1e-12);
      kin_.frames(q, f);
    } else {
      mu *= kMuUp;
      if (mu > 1e6) break;  // no step lowers the error: a local minimum
    }
  }
  const double ep = e.head<3>().norm(), er = e.tail<3>().norm() / kRotationWeight;
  *residual = ep + er;
  return ep <= kResidual && er <= kResidual;
}

void NumericalIk::finish(const Transform& target, IkResult& r) const noexcept {
  JointFrames f;
  kin_.frames(r.q, f);
  r.position_error = (f.tool.p - target.p).norm();
  r.rotation_error = rotation_error(target.R, f.tool.R).norm();
  if (has_branches_) r.branch = arm_.branch_of(f, r.q);
}

IkResult NumericalIk::solve(const Pose& target, const VectorJ& seed) noexcept {
  const PoseError e = check_pose(target);
  if (e == PoseError::kNone) return solve(to_transform(target), seed);
  IkResult r;
  r.q = seed;
  r.status = e == PoseError::kNotFinite ? IkStatus::kNotFinite : IkStatus::kNotUnitQuaternion;
  return r;
}

IkResult NumericalIk::solve(const Transform& target, const VectorJ& seed) noexcept {
  const double t0 = now_s();
  IkResult r;
  r.q = seed;
  const int n = kin_.dof();
  if (seed.size() != n) return r.status = IkStatus::kWrongSize, r;
  const PoseError pe = check_rigid(target);
  if (!seed.allFinite() || pe == PoseError::kNotFinite) return r.status = IkStatus::kNotFinite, r;
  if (pe == PoseError::kNotRigid) return r.status = IkStatus::kNotRigid, r;
  const double excess = (target.p - kin_.model().joint_origin[0].p).norm() - kin_.reach();
  if (excess > 0) return r.status = IkStatus::kUnreachable, r.detail = excess, r;
  double best = INFINITY, residual = 0, best_manip = -1;
  VectorJ q(n);
  bool timed_out = false;
  for (int t = 0; t <= opt_.max_restarts; ++t) {  // within the limits
    if (t > 0 && (timed_out = out_of_time(t0))) break;
    r.restarts = t;
    t == 0 ? (void)(q = seed) : random_q(q);
    if (descend(target, q, true, &r.iterations, &residual)) {
      const double manip = kin_.manipulability(q);
      if (manip >= opt_.min_manipulability) return r.q = q, r.status = IkStatus::kOk, finish(target, r), r;
      best_manip = std::max(best_manip, manip);
      continue;
    }
    best = std::min(best, residual);
  }
  if (best_manip >= 0) return r.status = IkStatus::kSingular, r.detail = best_manip, r;
  // the diagnosis: does a solution exist outside the limits? (a bounded number of tries)
  const double t1 = now_s();
  double best_free = INFINITY;
  for (int t = 0; t < 16 && !(t > 0 && opt_.time_budget > 0 && now_s() - t1 > 0.25 * opt_.time_budget); ++t) {
    t == 0 ? (void)(q = seed) : random_q(q);
    if (!descend(target, q, false, &r.iterations, &residual)) {
      best_free = std::min(best_free, residual);
      continue;
    }
    double worst = 0;
    for (int i = 0; i < n; ++i) {
      const double x = excursion(q(i), lo_(i), hi_(i));
      if (x > worst) worst = x, r.joint = i;
    }
    if (worst > 0 && timed_out) return r.status = IkStatus::kNotConverged, r.detail = best, r;
    if (worst > 0) return r.status = IkStatus::kJointLimits, r.detail = worst, r;
    // every joint has a 2 pi equivalent inside its limits: that is a solution
    for (int i = 0; i < n; ++i)
      q(i) += kTwoPi * std::round((std::min(hi_(i), std::max(lo_(i), seed(i))) - q(i)) / kTwoPi);
    if (((q - lo_).minCoeff() >= -1e-12 && (hi_ - q).minCoeff() >= -1e-12) &&
        kin_.manipulability(q) >= opt_.min_manipulability)
      return r.q = q.cwiseMax(lo_).cwiseMin(hi_), r.status = IkStatus::kOk, finish(target, r), r;
  }
  r.status = timed_out ? IkStatus::kNotConverged : IkStatus::kUnreachable;
  r.detail = timed_out ? best : best_free;
  return r;
}

}  // namespace densort
