// Benchmark (not a test): median per-call cost of densort's dynamics for the
// 6-joint VP6242, with KDL's ChainIdSolver_RNE timed in the same run as the
// denominator. Release build. Usage: densort_bench_dynamics [data_dir]
#include <kdl/chaindynparam.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "densort/dynamics.hpp"

using namespace densort;
using Clock = std::chrono::steady_clock;

namespace {
volatile double g_sink = 0;

template <class F>
double median_ns(F&& f, int reps = 41, int calls = 2000) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    for (int k = 0; k < calls; ++k) f(k);
    const auto t1 = Clock::now();
    t.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
  }
  std::nth_element(t.begin(), t.begin() + reps / 2, t.end());
  return t[reps / 2];
}
}  // namespace

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : DENSORT_DATA_DIR;
  const RobotModel model = load_robot(data + "/vp6242.urdf", data + "/vp6242_drive.yaml");
  Dynamics d(model);
  const int n = 6;
  std::mt19937 g(1);
  std::uniform_real_distribution<double> u(-1, 1);
  constexpr int kStates = 64;
  std::vector<VectorJ> Q(kStates), QD(kStates), QDD(kStates);
  std::vector<KDL::JntArray> kq(kStates, KDL::JntArray(n)), kqd(kStates, KDL::JntArray(n)),
      kqdd(kStates, KDL::JntArray(n));
  for (int s = 0; s < kStates; ++s) {
    Q[s] = VectorJ(n);
    QD[s] = VectorJ(n);
    QDD[s] = VectorJ(n);
    for (int i = 0; i < n; ++i) {
      Q[s](i) = kq[s](i) = 0.5 * (model.drive[i].q_min + model.drive[i].q_max) + u(g);
      QD[s](i) = kqd[s](i) = u(g);
      QDD[s](i) = kqdd[s](i) = 3 * u(g);
    }
  }
  VectorJ out(n);
  MatrixJ M(n, n);
  KDL::ChainIdSolver_RNE kdl_id(model.chain, KDL::Vector(0, 0, -9.81));
  KDL::ChainDynParam kdl_dp(model.chain, KDL::Vector(0, 0, -9.81));
  KDL::Wrenches f_ext(model.chain.getNrOfSegments(), KDL::Wrench::Zero());
  KDL::JntArray kout(n);
  KDL::JntSpaceInertiaMatrix kM(n);

  const double kdl_rne = median_ns([&](int k) {
    kdl_id.CartToJnt(kq[k % kStates], kqd[k % kStates], kqdd[k % kStates], f_ext, kout);
    g_sink += kout(0);
  });
  const double kdl_mass = median_ns([&](int k) {
    kdl_dp.JntToMass(kq[k % kStates], kM);
    g_sink += kM(0, 0);
  });
  const double id = median_ns([&](int k) {
    d.inverse_dynamics(Q[k % kStates], QD[k % kStates], QDD[k % kStates], out);
    g_sink += out(0);
  });
  const double mm = median_ns([&](int k) {
    d.mass_matrix(Q[k % kStates], M);
    g_sink += M(0, 0);
  });
  const double gr = median_ns([&](int k) {
    d.gravity(Q[k % kStates], out);
    g_sink += out(0);
  });
  const double fd = median_ns([&](int k) {
    d.forward_dynamics(Q[k % kStates], QD[k % kStates], QDD[k % kStates], out);
    g_sink += out(0);
  });

  std::printf("densort dynamics benchmark, VP6242 (6 joints), median of 41 x 2000 calls, ns/call\n");
  std::printf("%-34s %9s %12s\n", "call", "ns", "vs KDL RNE");
  auto row = [&](const char* name, double ns) { std::printf("%-34s %9.1f %11.2fx\n", name, ns, ns / kdl_rne); };
  row("KDL ChainIdSolver_RNE (reference)", kdl_rne);
  row("KDL ChainDynParam::JntToMass", kdl_mass);
  row("densort inverse_dynamics", id);
  row("densort mass_matrix", mm);
  row("densort gravity", gr);
  row("densort forward_dynamics", fd);
  std::printf("targets: inverse_dynamics <= 1.3x KDL RNE: %s; forward_dynamics <= 4000 ns: %s\n",
              id <= 1.3 * kdl_rne ? "met" : "NOT met", fd <= 4000 ? "met" : "NOT met");
  return 0;
}
