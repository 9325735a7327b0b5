// Benchmark (not a test): C++ inference time per cycle of the shipped default
// network (data/nn/default.json, rigid-body head), the plain MLP (mlp.json) and
// the dissertation's nets, and the default's ratio to one inverse_dynamics call,
// in the same run. Median of 41 x 2000 calls.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include "densort/dynamics.hpp"
#include "densort/neural_model.hpp"

using namespace densort;
using Clock = std::chrono::steady_clock;
volatile double g_sink = 0;

template <class F>
double median_ns(F&& f) {
  std::vector<double> t;
  for (int r = 0; r < 41; ++r) {
    const auto t0 = Clock::now();
    for (int k = 0; k < 2000; ++k) f(k);
    t.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / 2000);
  }
  std::nth_element(t.begin(), t.begin() + 20, t.end());
  return t[20];
}

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : DENSORT_DATA_DIR;
  auto nn = NeuralInverseModel::load(data + "/nn/default.json", 6);
  auto th = NeuralInverseModel::load(data + "/nn/thesis.json", 6);
  auto mlp = NeuralInverseModel::load(data + "/nn/mlp.json", 6);
  Dynamics dyn(load_robot(data + "/vp6242.urdf", data + "/vp6242_drive.yaml"));
  std::mt19937 g(2);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<VectorJ> Q(64, VectorJ(6)), QD(64, VectorJ(6)), QDD(64, VectorJ(6));
  for (int s = 0; s < 64; ++s)
    for (int i = 0; i < 6; ++i) {
      Q[s](i) = u(g) + (i == 2 ? 1.5 : 0.0);
      QD[s](i) = u(g);
      QDD[s](i) = 3 * u(g);
    }
  VectorJ out(6);
  const double t_nn = median_ns([&](int k) {
    nn->tau(Q[k % 64], QD[k % 64], QDD[k % 64], out);
    g_sink += out(0);
  });
  const double t_th = median_ns([&](int k) {
    th->tau(Q[k % 64], QD[k % 64], QDD[k % 64], out);
    g_sink += out(0);
  });
  const double t_mlp = median_ns([&](int k) {
    mlp->tau(Q[k % 64], QD[k % 64], QDD[k % 64], out);
    g_sink += out(0);
  });
  const double t_id = median_ns([&](int k) {
    dyn.inverse_dynamics(Q[k % 64], QD[k % 64], QDD[k % 64], out);
    g_sink += out(0);
  });
  std::printf("NN inference per cycle, median of 41 x 2000 calls:\n");
  std::printf(
      "  default network (%zu parameters): %.0f ns (target <= 5000 ns: %s), %.1fx one inverse_dynamics (%.0f ns)\n",
      nn->parameter_count(), t_nn, t_nn <= 5000 ? "met" : "NOT met", t_nn / t_id, t_id);
  std::printf("  plain MLP, the previous default (%zu parameters): %.0f ns\n", mlp->parameter_count(), t_mlp);
  std::printf("  dissertation's two nets (%zu parameters): %.0f ns\n", th->parameter_count(), t_th);
  return 0;
}
