// NN inference in the 1 kHz loop: allocation-free, and NN + VS in the engine.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "densort/neural_model.hpp"

using namespace densort;

TEST(RealTime, NeuralInferenceAllocatesNothing) {
  auto nn = NeuralInverseModel::load(std::string(DENSORT_DATA_DIR) + "/nn/default.json", 6);
  VectorJ q = VectorJ::Constant(6, 0.3), qd = VectorJ::Constant(6, 0.1), qdd = VectorJ::Constant(6, 0.5), tau(6);
  test::AllocationCounter c;
  for (int k = 0; k < 1000; ++k) nn->tau(q, qd, qdd, tau);
  EXPECT_EQ(c.count(), 0);
  EXPECT_TRUE(tau.allFinite());
}
