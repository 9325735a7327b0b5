#include "densort/neural_model.hpp"

#include <cmath>
#include <stdexcept>

#include "yaml_util.hpp"

namespace densort {

namespace {

NeuralInverseModel::Activation parse_act(const std::string& s, const std::string& where) {
  using A = NeuralInverseModel::Activation;
  if (s == "linear" || s == "purelin") return A::kLinear;
  if (s == "tanh" || s == "tansig") return A::kTanh;
  if (s == "radbas") return A::kRadbas;
  if (s == "satlins") return A::kSatlins;
  if (s == "relu") return A::kRelu;
  throw std::invalid_argument(where + ": unknown activation '" + s + "' (linear, tanh, radbas, satlins, relu)");
}

NeuralInverseModel::Feature parse_feature(const std::string& s, const std::string& where) {
  using F = NeuralInverseModel::Feature;
  if (s == "q") return F::kQ;
  if (s == "qd") return F::kQd;
  if (s == "qdd") return F::kQdd;
  if (s == "sin_q") return F::kSinQ;
  if (s == "cos_q") return F::kCosQ;
  throw std::invalid_argument(where + ": unknown feature '" + s + "' (q, qd, qdd, sin_q, cos_q)");
}

Eigen::VectorXd vec(const YAML::Node& node, const std::string& where, const std::string& field, long size) {
  if (!node || !node.IsSequence()) detail::yaml_fail(where, field, "expected a list of numbers", nullptr);
  if (size >= 0 && static_cast<long>(node.size()) != size)
    detail::yaml_fail(where, field, "expected " + std::to_string(size) + " numbers, got " + std::to_string(node.size()));
  Eigen::VectorXd v(node.size());
  for (std::size_t i = 0; i < node.size(); ++i) {
    try {
      v(i) = node[i].as<double>();
    } catch (const YAML::Exception&) {
      detail::yaml_fail(where, field + "[" + std::to_string(i) + "]", "expected a number");
    }
    if (!std::isfinite(v(i))) detail::yaml_fail(where, field + "[" + std::to_string(i) + "]", "must be finite");
  }
  return v;
}

}  // namespace

std::unique_ptr<NeuralInverseModel> NeuralInverseModel::load(const std::string& path, int dof) {
  using namespace detail;
  const YAML::Node root = yaml_load_file(path);  // JSON is YAML's flow subset
  if (!root.IsMap()) yaml_fail(path, "(top level)", "expected a JSON object");
  if (yaml_string(root, "format", path, "format") != "densort-nn") yaml_fail(path, "format", "expected \"densort-nn\"");
  const int version = static_cast<int>(yaml_double(root, "version", path, "version"));
  if (version != 1 && version != 2)
    yaml_fail(path, "version", "unsupported version " + std::to_string(version) + " (this build reads 1 and 2)");
  const int file_dof = static_cast<int>(yaml_double(root, "dof", path, "dof"));
  if (file_dof != dof)
    yaml_fail(path, "dof", "the network is for " + std::to_string(file_dof) + " joints, the robot has " + std::to_string(dof));
  std::unique_ptr<NeuralInverseModel> m(new NeuralInverseModel());
  m->n_ = dof;
  m->source_ = path;
  const YAML::Node nets = root["networks"];
  if (!nets || !nets.IsSequence() || nets.size() == 0) yaml_fail(path, "networks", "expected a non-empty list");
  std::vector<int> covered(dof, 0);
  for (std::size_t k = 0; k < nets.size(); ++k) {
    const std::string f = "networks[" + std::to_string(k) + "].";
    const YAML::Node N = nets[k];
    Net net;
    const YAML::Node in = N["inputs"];
    if (!in || !in.IsSequence() || in.size() == 0) yaml_fail(path, f + "inputs", "expected a list of [feature, joint]");
    for (std::size_t i = 0; i < in.size(); ++i) {
      if (!in[i].IsSequence() || in[i].size() != 2) yaml_fail(path, f + "inputs[" + std::to_string(i) + "]", "expected [feature, joint]");
      const Feature fe = parse_feature(in[i][0].as<std::string>(), path + ": " + f + "inputs");
      int j = -1;
      try {
        j = in[i][1].as<int>();
      } catch (const YAML::Exception&) {
        yaml_fail(path, f + "inputs[" + std::to_string(i) + "][1]", "expected a joint index");
      }
      if (j < 0 || j >= dof) yaml_fail(path, f + "inputs[" + std::to_string(i) + "][1]", "joint index out of range");
      net.inputs.emplace_back(fe, j);
    }
    const long ni = static_cast<long>(net.inputs.size());
    net.in_offset = vec(N["input_offset"], path, f + "input_offset", ni);
    net.in_scale = vec(N["input_scale"], path, f + "input_scale", ni);
    const YAML::Node outs = N["outputs"];
    if (!outs || !outs.IsSequence() || outs.size() == 0) yaml_fail(path, f + "outputs", "expected a list of joint indices");
    for (std::size_t i = 0; i < outs.size(); ++i) {
      const int j = outs[i].as<int>();
      if (j < 0 || j >= dof) yaml_fail(path, f + "outputs", "joint index out of range");
      if (covered[j]++) yaml_fail(path, f + "outputs", "joint " + std::to_string(j) + " is predicted by two networks");
      net.outputs.push_back(j);
    }
    const long no = static_cast<long>(net.outputs.size());
    net.out_scale = vec(N["output_scale"], path, f + "output_scale", no);
    net.out_offset = vec(N["output_offset"], path, f + "output_offset", no);
    const YAML::Node layers = N["layers"];
    if (!layers || !layers.IsSequence() || layers.size() == 0) yaml_fail(path, f + "layers", "expected a non-empty list");
    long width = ni;
    for (std::size_t l = 0; l < layers.size(); ++l) {
      const std::string lf = f + "layers[" + std::to_string(l) + "].";
      const YAML::Node L = layers[l];
      const YAML::Node W = L["weight"];
      if (!W || !W.IsSequence() || W.size() == 0) yaml_fail(path, lf + "weight", "expected a list of rows");
      Layer layer;
      layer.W.resize(static_cast<long>(W.size()), width);
      for (std::size_t r = 0; r < W.size(); ++r) {
        const Eigen::VectorXd row = vec(W[r], path, lf + "weight[" + std::to_string(r) + "]", width);
        layer.W.row(static_cast<long>(r)) = row.transpose();
      }
      layer.b = vec(L["bias"], path, lf + "bias", static_cast<long>(W.size()));
      layer.act = parse_act(yaml_string(L, "activation", path, lf + "activation"), path + ": " + lf + "activation");
      layer.h = Eigen::VectorXd::Zero(static_cast<long>(W.size()));
      width = static_cast<long>(W.size());
      net.layers.push_back(std::move(layer));
    }
    if (const YAML::Node H = N["head"]) {
      const std::string hf = f + "head.";
      if (yaml_string(H, "type", path, hf + "type") != "rigid_body") yaml_fail(path, hf + "type", "expected \"rigid_body\"");
      if (no != dof) yaml_fail(path, f + "outputs", "a rigid_body head predicts every joint");
      for (long i = 0; i < no; ++i)
        if (net.outputs[static_cast<std::size_t>(i)] != i) yaml_fail(path, f + "outputs", "a rigid_body head lists joints 0..n-1 in order");
      if (version < 2)
        yaml_fail(path, hf + "type", "version-1 rigid_body heads are not read: they scaled M per row, so it was not symmetric; retrain");
      net.rigid = true;
      net.qd_scale = vec(H["qd_scale"], path, hf + "qd_scale", dof);
      net.mass_scale = vec(H["mass_scale"], path, hf + "mass_scale", dof);
      net.viscous = vec(H["viscous"], path, hf + "viscous", dof);
      net.coulomb_v = vec(H["coulomb_velocity"], path, hf + "coulomb_velocity", -1);
      for (long c = 0; c < net.coulomb_v.size(); ++c)
        if (!(net.coulomb_v(c) > 0)) yaml_fail(path, hf + "coulomb_velocity", "must be > 0");
      const YAML::Node C = H["coulomb"];
      if (!C || !C.IsSequence() || static_cast<long>(C.size()) != dof) yaml_fail(path, hf + "coulomb", "expected one row per joint");
      net.coulomb.resize(dof, net.coulomb_v.size());
      for (int i = 0; i < dof; ++i)
        net.coulomb.row(i) = vec(C[i], path, hf + "coulomb[" + std::to_string(i) + "]", net.coulomb_v.size()).transpose();
      const long P = static_cast<long>(dof) * (dof + 1) / 2;
      net.vv = Eigen::VectorXd::Zero(P);
      net.dqdd = Eigen::VectorXd::Zero(dof);
      if (width != P + dof * P + dof)
        yaml_fail(path, f + "layers", "a rigid_body head needs " + std::to_string(P + dof * P + dof) +
                                          " outputs (M, C, g), the last layer has " + std::to_string(width));
    } else if (width != no) {
      yaml_fail(path, f + "layers", "the last layer has " + std::to_string(width) + " outputs but 'outputs' lists " +
                                        std::to_string(no) + " joints");
    }
    net.x = Eigen::VectorXd::Zero(ni);
    m->nets_.push_back(std::move(net));
  }
  for (int j = 0; j < dof; ++j)
    if (!covered[j]) yaml_fail(path, "networks", "no network predicts joint " + std::to_string(j));
  return m;
}

std::size_t NeuralInverseModel::parameter_count() const noexcept {
  std::size_t c = 0;
  for (const Net& n : nets_) {
    for (const Layer& l : n.layers) c += static_cast<std::size_t>(l.W.size() + l.b.size());
    if (n.rigid) c += static_cast<std::size_t>(n.viscous.size() + n.coulomb.size());
  }
  return c;
}

void NeuralInverseModel::tau(const VectorJ& q, const VectorJ& qd, const VectorJ& qdd, VectorJ& out) noexcept {
  for (Net& net : nets_) {
    for (std::size_t i = 0; i < net.inputs.size(); ++i) {
      const int j = net.inputs[i].second;
      double v = 0.0;
      switch (net.inputs[i].first) {
        case Feature::kQ: v = q(j); break;
        case Feature::kQd: v = qd(j); break;
        case Feature::kQdd: v = qdd(j); break;
        case Feature::kSinQ: v = std::sin(q(j)); break;
        case Feature::kCosQ: v = std::cos(q(j)); break;
      }
      net.x(static_cast<long>(i)) = (v - net.in_offset(static_cast<long>(i))) * net.in_scale(static_cast<long>(i));
    }
    const Eigen::VectorXd* h = &net.x;
    for (Layer& L : net.layers) {
      L.h.noalias() = L.W * (*h);
      L.h += L.b;
      switch (L.act) {
        case Activation::kLinear: break;
        case Activation::kTanh: L.h = L.h.array().tanh().matrix(); break;
        case Activation::kRadbas: L.h = (-L.h.array().square()).exp().matrix(); break;
        case Activation::kSatlins: L.h = L.h.array().max(-1.0).min(1.0).matrix(); break;
        case Activation::kRelu: L.h = L.h.array().max(0.0).matrix(); break;
      }
      h = &L.h;
    }
    if (net.rigid) {
      const Eigen::VectorXd& y = *h;
      const long n = n_, P = n * (n + 1) / 2;
      // the per-call products, once: v_j qd_j v_k qd_k for j <= k, and d_j qdd_j
      long p = 0;
      for (long j = 0; j < n; ++j)
        for (long k = j; k < n; ++k, ++p) net.vv(p) = qd(j) * net.qd_scale(j) * qd(k) * net.qd_scale(k);
      net.dqdd = net.mass_scale.cwiseProduct(qdd);
      for (long i = 0; i < n; ++i) {
        double m = 0.0;  // sum_j S_ij d_j qdd_j, M_ij = d_i d_j S_ij
        for (long j = 0; j < n; ++j) {
          const long a = i > j ? i : j, b = i > j ? j : i;
          m += y(a * (a + 1) / 2 + b) * net.dqdd(j);
        }
        const double acc = y(P + n * P + i) + y.segment(P + i * P, P).dot(net.vv);  // g_i + sum_p C_ip vv_p
        double t = net.mass_scale(i) * m + acc * net.out_scale(i) + net.out_offset(i) + net.viscous(i) * qd(i);
        for (long c = 0; c < net.coulomb_v.size(); ++c) t += net.coulomb(i, c) * std::tanh(qd(i) / net.coulomb_v(c));
        out(i) = t;
      }
      continue;
    }
    for (std::size_t k = 0; k < net.outputs.size(); ++k)
      out(net.outputs[k]) = (*h)(static_cast<long>(k)) * net.out_scale(static_cast<long>(k)) + net.out_offset(static_cast<long>(k));
  }
}

}  // namespace densort
