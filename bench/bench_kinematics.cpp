// Benchmark (not a test): inverse kinematics and FK + Jacobian of the VP6242,
// with KDL 1.5.1's ChainIkSolverPos_LMA and FK/Jacobian solvers timed in the
// same run as the references (docs/benchmarks.md, "Kinematics"). Poses: FK of
// random joint vectors within the limits. Medians of per-call times.
// Usage: densort_bench_kinematics [data_dir] [poses] [poses for the numerical solvers, 300]
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "densort/closed_form_ik.hpp"
#include "densort/numerical_ik.hpp"

using namespace densort;
using Clock = std::chrono::steady_clock;

namespace {
volatile double g_sink = 0;

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

bool solves(const Kinematics& kin, const VectorJ& q, const Transform& T) {
  const Transform F = kin.forward(q);
  return (F.p - T.p).norm() <= 1e-10 && rotation_error(T.R, F.R).norm() <= 1e-10;
}

bool solves_loosely(const Kinematics& kin, const VectorJ& q, const Transform& T) {
  const Transform F = kin.forward(q);
  return (F.p - T.p).norm() <= 1e-5 && rotation_error(T.R, F.R).norm() <= 1e-3;
}

KDL::Frame to_kdl(const Transform& T) {
  KDL::Frame F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F.M(r, c) = T.R(r, c);
  F.p = KDL::Vector(T.p.x(), T.p.y(), T.p.z());
  return F;
}

struct Row {
  double ok = 0, median_us = 0, mean_tries = 0;
};

/// KDL LMA from random seeds until the pose is solved (at most `tries`).
Row kdl_lma(const Kinematics& kin, const std::vector<Transform>& poses, int n, int tries, std::mt19937& g) {
  // KDL's defaults (eps 1e-5, rotation weighted 0.01): held to 1e-10 it rarely converges (12 % of 50
  // poses after 200 restarts, measured), so its solutions are accepted at 1e-5 m and 1e-3 rad here
  KDL::ChainIkSolverPos_LMA lma(kin.model().chain);
  const VectorJ lo = kin.model().q_min(), hi = kin.model().q_max();
  std::vector<double> t;
  Row row;
  KDL::JntArray seed(6), out(6);
  VectorJ q(6);
  for (int k = 0; k < n; ++k) {
    const KDL::Frame F = to_kdl(poses[k]);
    const auto t0 = Clock::now();
    int tr = 0;
    bool ok = false;
    while (!ok && tr < tries) {
      ++tr;
      for (int i = 0; i < 6; ++i) seed(i) = std::uniform_real_distribution<double>(lo(i), hi(i))(g);
      lma.CartToJnt(seed, F, out);   // its return code aside: the residual is checked below
      for (int i = 0; i < 6; ++i) {  // KDL knows no limits: the 2 pi equivalent inside them, if any
        q(i) = out(i) + 2 * M_PI * std::round((0.5 * (lo(i) + hi(i)) - out(i)) / (2 * M_PI));
        if (q(i) > hi(i)) q(i) -= 2 * M_PI;
        if (q(i) < lo(i)) q(i) += 2 * M_PI;
      }
      ok = solves_loosely(kin, q, poses[k]) && (q - lo).minCoeff() >= 0 && (hi - q).minCoeff() >= 0;
    }
    t.push_back(seconds(t0, Clock::now()));
    row.ok += ok, row.mean_tries += tr;
  }
  row.ok /= n, row.mean_tries /= n, row.median_us = 1e6 * median(t);
  return row;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : DENSORT_DATA_DIR;
  const int N = argc > 2 ? std::atoi(argv[2]) : 100000, N_slow = std::min(N, argc > 3 ? std::atoi(argv[3]) : 300);
  const Kinematics kin(load_robot(data + "/vp6242.urdf", data + "/vp6242_drive.yaml"));
  const ClosedFormIk cf(kin);
  NumericalIkOptions nopt;
  nopt.time_budget = 0;  // restarts until solved (at most 200): success counted, not cut by the clock
  NumericalIk num(kin, nopt);
  std::mt19937 g(1);
  const VectorJ lo = kin.model().q_min(), hi = kin.model().q_max();
  std::vector<VectorJ> Q(N, VectorJ(6));
  std::vector<Transform> poses(N);
  for (int k = 0; k < N; ++k) {
    for (int i = 0; i < 6; ++i) Q[k](i) = std::uniform_real_distribution<double>(lo(i), hi(i))(g);
    poses[k] = kin.forward(Q[k]);
  }
  // closed form, all branches, every pose
  IkSolutions all;
  std::vector<double> t_all, t_one;
  int ok_all = 0, ok_one = 0;
  for (int k = 0; k < N; ++k) {
    const auto t0 = Clock::now();
    cf.solve_all(poses[k], Q[(k + 1) % N], all);
    const auto t1 = Clock::now();
    const IkResult r = cf.solve(poses[k], Q[(k + 1) % N]);
    const auto t2 = Clock::now();
    t_all.push_back(seconds(t0, t1)), t_one.push_back(seconds(t1, t2));
    bool found = false;
    for (int s = 0; s < all.count && !found; ++s) found = solves(kin, all.q[s], poses[k]);
    ok_all += found, ok_one += r.ok() && solves(kin, r.q, poses[k]);
  }
  // numerical, from a random seed, on the first N_slow poses
  std::vector<double> t_num;
  int ok_num = 0;
  double tries_num = 0;
  for (int k = 0; k < N_slow; ++k) {
    const auto t0 = Clock::now();
    const IkResult r = num.solve(poses[k], Q[(k + 7) % N]);
    t_num.push_back(seconds(t0, Clock::now()));
    ok_num += r.ok() && solves(kin, r.q, poses[k]), tries_num += r.restarts + 1;
  }
  const Row lma1 = kdl_lma(kin, poses, N_slow, 1, g), lma = kdl_lma(kin, poses, N_slow, 200, g);
  // FK + Jacobian per call
  KDL::ChainFkSolverPos_recursive kfk(kin.model().chain);
  KDL::ChainJntToJacSolver kjac(kin.model().chain);
  KDL::JntArray kq(6);
  KDL::Frame kF;
  KDL::Jacobian kJ(6);
  Jacobian J;
  JointFrames f;
  std::vector<double> t_fkj, t_kfkj;
  for (int rep = 0; rep < 41; ++rep) {
    auto t0 = Clock::now();
    for (int k = 0; k < 2000; ++k) kin.frames(Q[k], f), kin.jacobian(f, J), g_sink += J(0, 0) + f.tool.p.x();
    auto t1 = Clock::now();
    for (int k = 0; k < 2000; ++k) {
      for (int i = 0; i < 6; ++i) kq(i) = Q[k](i);
      kfk.JntToCart(kq, kF), kjac.JntToJac(kq, kJ), g_sink += kJ(0, 0) + kF.p.x();
    }
    auto t2 = Clock::now();
    t_fkj.push_back(seconds(t0, t1) / 2000), t_kfkj.push_back(seconds(t1, t2) / 2000);
  }
  std::printf("densort kinematics benchmark, VP6242, %d random reachable poses (FK of q within the limits)\n", N);
  std::printf("%-46s %10s %12s %10s\n", "solver", "solved", "median us", "tries");
  std::printf("%-46s %9.4f%% %12.2f %10s\n", "densort closed form, all branches (solve_all)", 100.0 * ok_all / N,
              1e6 * median(t_all), "-");
  std::printf("%-46s %9.4f%% %12.2f %10s\n", "densort closed form, nearest the seed (solve)", 100.0 * ok_one / N,
              1e6 * median(t_one), "-");
  std::printf("%-46s %9.2f%% %12.2f %10.2f\n", "densort numerical (LM, restarts), random seed", 100.0 * ok_num / N_slow,
              1e6 * median(t_num), tries_num / N_slow);
  std::printf("%-46s %9.2f%% %12.2f %10.2f\n", "KDL LMA, one try (at 1e-5 m, 1e-3 rad)", 100.0 * lma1.ok,
              lma1.median_us, lma1.mean_tries);
  std::printf("%-46s %9.2f%% %12.2f %10.2f\n", "KDL LMA, restarts to 100% (1e-5 m, 1e-3 rad)", 100.0 * lma.ok,
              lma.median_us, lma.mean_tries);
  std::printf("(numerical and KDL on the first %d poses)\n", N_slow);
  std::printf("FK + Jacobian per call: densort %.0f ns, KDL (ChainFkSolverPos + ChainJntToJacSolver) %.0f ns (%.2fx)\n",
              1e9 * median(t_fkj), 1e9 * median(t_kfkj), median(t_fkj) / median(t_kfkj));
  const double ratio = lma.median_us / (1e6 * median(t_all));
  std::printf(
      "targets: closed form success >= 99.99%%: %s; median <= 5 us: %s; >= 20x KDL LMA with restarts: %s (%.0fx)\n",
      100.0 * ok_all / N >= 99.99 ? "met" : "NOT met", 1e6 * median(t_all) <= 5 ? "met" : "NOT met",
      ratio >= 20 ? "met" : "NOT met", ratio);
  return 0;
}
