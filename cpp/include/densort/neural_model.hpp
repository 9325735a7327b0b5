// densort/neural_model.hpp — a learned inverse-dynamics model f_hat(q, qd, qdd)
// (dissertation §5.1, §7.3), evaluated in the 1 kHz loop for control law 4:
//   tau = f_hat(x, u) - alpha Y - beta sgn_delta(Y)          (dissertation §7.3)
//
// One or more feed-forward networks, each mapping chosen input features to
// chosen joints' torques:
//   x_i = (feature_i - input_offset_i) * input_scale_i
//   h_0 = x,  h_k = act_k(W_k h_{k-1} + b_k)
//   tau_j = y_j * output_scale_j + output_offset_j
// Features: q, qd, qdd, sin_q, cos_q of a joint. Activations: linear, tanh,
// radbas (exp(-n^2)), satlins (clip to [-1, 1]), relu.
//
// Optional rigid-body head ("head": {"type": "rigid_body", ...}): the network
// sees q only and its outputs are the coefficients of the inverse-dynamics
// structure (Craig 2005 eq. 6.59; dissertation eq. 2.13), so qd and qdd enter
// exactly as physics says:
//   tau_i = sum_j d_i d_j S_ij(q) qdd_j
//           + s_i (sum_{j<=k} C_ijk(q) v_j qd_j v_k qd_k + g_i(q)) + o_i
//           + b_i qd_i + sum_c f_ic tanh(qd_i / w_c)
// so M_ij = d_i d_j S_ij is symmetric in physical units [kg m^2], as the
// inertia matrix must be (d: mass_scale [sqrt(kg m^2)]).
// y = [S packed lower-triangular (row i, col j<=i: i(i+1)/2 + j), P = n(n+1)/2;
//      C: for each i, the P pairs (j, k) with j <= k, in order j = 0.., k = j..;
//      g: n], so the last layer has P + nP + n outputs; v is qd_scale, b viscous,
// f coulomb (n x K) at tanh velocities w (K). The weight file is JSON
// ("densort-nn" version 1 or 2; a rigid_body head needs version 2, docs/nn.md),
// written by densort.nn.export. Loading validates and allocates; tau() is
// RT-safe (preallocated, noexcept).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "densort/inverse_model.hpp"

namespace densort {

class NeuralInverseModel final : public InverseModel {
 public:
  enum class Activation { kLinear, kTanh, kRadbas, kSatlins, kRelu };
  enum class Feature { kQ, kQd, kQdd, kSinQ, kCosQ };

  /// Read and validate a weight file for a robot with `dof` joints. Throws
  /// ConfigError (a std::invalid_argument) naming the file and the field on any problem
  /// (missing file, bad JSON, wrong version, shape mismatch, non-finite weight,
  /// a joint without or with two networks).
  static std::unique_ptr<NeuralInverseModel> load(const std::string& path, int dof);

  int dof() const noexcept override { return n_; }
  void tau(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& out) noexcept override;
  const std::string& source() const noexcept { return source_; }
  std::size_t parameter_count() const noexcept;

 private:
  struct Layer {
    Eigen::MatrixXd W;
    Eigen::VectorXd b;
    Activation act;
    Eigen::VectorXd h;  // preallocated output
  };
  struct Net {
    std::vector<std::pair<Feature, int>> inputs;
    Eigen::VectorXd in_offset, in_scale, out_scale, out_offset, x;
    std::vector<Layer> layers;
    std::vector<int> outputs;
    // rigid-body head (rigid = true)
    bool rigid = false;
    Eigen::VectorXd qd_scale, mass_scale, viscous, coulomb_v;
    Eigen::VectorXd vv, dqdd;  // preallocated: v_j qd_j v_k qd_k (j <= k), d_j qdd_j; once per call
    Eigen::MatrixXd coulomb;
  };
  friend struct WeightFileReader;  // the weight file's parts (neural_model.cpp)
  NeuralInverseModel() = default;
  int n_ = 0;
  std::string source_;
  std::vector<Net> nets_;
};

}  // namespace densort
