// densort/numerical_ik.hpp — a general inverse kinematics for any chain and
// tool: Levenberg–Marquardt on the pose error, within the joint limits, with
// random restarts inside an iteration and time budget (docs/kinematics.md).
//
// Error e = [p_t - p; w log(R_t R^T)] (m; rad weighted by w = 0.3 m/rad, about
// the arm's reach over pi; pose.hpp), Levenberg–Marquardt's step (Marquardt
// 1963) with the rows of J weighted alike,
//   dq = (J^T J + mu I)^-1 J^T e,
// mu adapted (x4 on a rejected step, x0.3 on an accepted one), q projected onto
// the joint limits after every step. A try whose error falls less than 4x in 8
// iterations is abandoned (a restart is cheaper than a stall at a limit). The
// first try starts at the seed, the restarts at uniform random q within the
// limits (a seeded std::mt19937: reproducible).
//
// Success: position and orientation errors both <= 1e-10 (the options'
// tolerance, 1e-12 by default, is where the iteration stops). Failure:
//   kUnreachable   the target is farther from joint 1 than the chain's reach,
//                  or no try converges even without the joint limits (detail:
//                  the excess over the reach [m], or the best residual [m + rad]);
//   kJointLimits   every restart ran, a try without the limits converges, and no
//                  2 pi equivalent of it is inside them (detail: its largest excursion [rad]);
//   kSingular      only solutions with manipulability < min_manipulability (detail: the best's);
//   kNotConverged  the time budget ran out first (detail: best residual [m + rad]).
// It is the fallback of the closed form (closed_form_ik.hpp) and serves arms
// without a spherical wrist. solve() is noexcept and allocation-free; its time
// is bounded by the budget (not by a real-time deadline: run it off the 1 kHz loop
// for a cold start, or give it a seed near the answer and a small budget).
#pragma once

#include <random>

#include "densort/ik.hpp"
#include "densort/kinematics.hpp"
#include "densort/pose.hpp"
#include "densort/spherical_arm.hpp"

namespace densort {

struct NumericalIkOptions {
  int max_iterations = 100;       ///< per try
  int max_restarts = 200;         ///< random restarts after the seed's try
  double time_budget = 5e-3;      ///< [s] wall clock for one solve (<= 0: no time limit)
  double tolerance = 1e-12;       ///< stop when both errors are below this [m], [rad]
  double min_manipulability = 0;  ///< solutions below are refused (kSingular)
  unsigned random_seed = 1;       ///< the restarts' generator
};

class NumericalIk {
 public:
  /// Copies the kinematics; throws ConfigError on bad options. Allocates.
  explicit NumericalIk(const Kinematics& kin, const NumericalIkOptions& opt = {});

  const Kinematics& kinematics() const noexcept { return kin_; }
  const NumericalIkOptions& options() const noexcept { return opt_; }

  /// The pose's joint angles, starting from the seed [rad]. Noexcept, allocation-free.
  IkResult solve(const Transform& target, const VectorJ& seed) noexcept;
  IkResult solve(const Pose& target, const VectorJ& seed) noexcept;

 private:
  /// One LM descent from q; returns whether it converged (q then the solution).
  bool descend(const Transform& target, VectorJ& q, bool limits, int* iterations, double* residual) const noexcept;
  void random_q(VectorJ& q) noexcept;
  /// Did the solve run out of time?
  bool out_of_time(double t0) const noexcept;
  void finish(const Transform& target, IkResult& r) const noexcept;

  Kinematics kin_;
  NumericalIkOptions opt_;
  VectorJ lo_, hi_;
  std::mt19937 rng_;
  bool has_branches_ = false;  // the model has the closed form's geometry: label branches
  SphericalArm arm_;
};

}  // namespace densort
