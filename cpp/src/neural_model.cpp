#include "densort/neural_model.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <stdexcept>

#include "json_util.hpp"

namespace densort {

namespace {

NeuralInverseModel::Activation parse_act(const std::string& s, const std::string& where) {
  using A = NeuralInverseModel::Activation;
  if (s == "linear" || s == "purelin") return A::kLinear;
  if (s == "tanh" || s == "tansig") return A::kTanh;
  if (s == "radbas") return A::kRadbas;
  if (s == "satlins") return A::kSatlins;
  if (s == "relu") return A::kRelu;
  throw ConfigError(where + ": unknown activation '" + s + "' (linear, tanh, radbas, satlins, relu)");
}

NeuralInverseModel::Feature parse_feature(const std::string& s, const std::string& where) {
  using F = NeuralInverseModel::Feature;
  if (s == "q") return F::kQ;
  if (s == "qd") return F::kQd;
  if (s == "qdd") return F::kQdd;
  if (s == "sin_q") return F::kSinQ;
  if (s == "cos_q") return F::kCosQ;
  throw ConfigError(where + ": unknown feature '" + s + "' (q, qd, qdd, sin_q, cos_q)");
}

Eigen::VectorXd vec(const detail::Json& node, const std::string& where, const std::string& field, long size) {
  const std::vector<double> v = detail::json_numbers(node, where, field, size);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<long>(v.size()));
}

const detail::Json& field(const detail::Json& obj, const char* key, const std::string& where, const std::string& f) {
  return detail::json_at(obj, key, where, f + key);
}

}  // namespace

/// The parts of a weight file (docs/nn.md, "Weight file"); `f` is the network's field prefix.
struct WeightFileReader {
  using Json = detail::Json;
  using Net = NeuralInverseModel::Net;
  const std::string& path;
  int dof;

  void inputs(const Json& N, const std::string& f, Net& net) const {
    using namespace detail;
    const Json& in = field(N, "inputs", path, f);
    if (!in.is_array() || in.empty()) json_fail(path, f + "inputs", "expected a list of [feature, joint]");
    for (std::size_t i = 0; i < in.size(); ++i) {
      const std::string fi = f + "inputs[" + std::to_string(i) + "]";
      if (!in[i].is_array() || in[i].size() != 2) json_fail(path, fi, "expected [feature, joint]");
      const auto fe = parse_feature(json_string(in[i][0], path, fi + "[0]"), path + ": " + f + "inputs");
      const long j = json_integer(in[i][1], path, fi + "[1]", -1000000, 1000000);
      if (j < 0 || j >= dof) json_fail(path, fi + "[1]", "joint index out of range");
      net.inputs.emplace_back(fe, static_cast<int>(j));
    }
    const long ni = static_cast<long>(net.inputs.size());
    net.in_offset = vec(field(N, "input_offset", path, f), path, f + "input_offset", ni);
    net.in_scale = vec(field(N, "input_scale", path, f), path, f + "input_scale", ni);
  }

  void outputs(const Json& N, const std::string& f, std::vector<int>& covered, Net& net) const {
    using namespace detail;
    const Json& outs = field(N, "outputs", path, f);
    if (!outs.is_array() || outs.empty()) json_fail(path, f + "outputs", "expected a list of joint indices");
    for (std::size_t i = 0; i < outs.size(); ++i) {
      const long j = json_integer(outs[i], path, f + "outputs[" + std::to_string(i) + "]", -1000000, 1000000);
      if (j < 0 || j >= dof) json_fail(path, f + "outputs", "joint index out of range");
      if (covered[j]++) json_fail(path, f + "outputs", "joint " + std::to_string(j) + " is predicted by two networks");
      net.outputs.push_back(static_cast<int>(j));
    }
    const long no = static_cast<long>(net.outputs.size());
    net.out_scale = vec(field(N, "output_scale", path, f), path, f + "output_scale", no);
    net.out_offset = vec(field(N, "output_offset", path, f), path, f + "output_offset", no);
  }

  /// The layers; returns the last one's width.
  long layers(const Json& N, const std::string& f, Net& net) const {
    using namespace detail;
    const Json& layers = field(N, "layers", path, f);
    if (!layers.is_array() || layers.empty()) json_fail(path, f + "layers", "expected a non-empty list");
    long width = static_cast<long>(net.inputs.size());
    for (std::size_t l = 0; l < layers.size(); ++l) {
      const std::string lf = f + "layers[" + std::to_string(l) + "].";
      const Json& L = layers[l];
      const Json& W = field(L, "weight", path, lf);
      if (!W.is_array() || W.empty()) json_fail(path, lf + "weight", "expected a list of rows");
      NeuralInverseModel::Layer layer;
      layer.W.resize(static_cast<long>(W.size()), width);
      for (std::size_t r = 0; r < W.size(); ++r)
        layer.W.row(static_cast<long>(r)) =
            vec(W[r], path, lf + "weight[" + std::to_string(r) + "]", width).transpose();
      layer.b = vec(field(L, "bias", path, lf), path, lf + "bias", static_cast<long>(W.size()));
      layer.act = parse_act(json_string(field(L, "activation", path, lf), path, lf + "activation"),
                            path + ": " + lf + "activation");
      layer.h = Eigen::VectorXd::Zero(static_cast<long>(W.size()));
      width = static_cast<long>(W.size());
      net.layers.push_back(std::move(layer));
    }
    return width;
  }

  /// A rigid-body head (version 2): M, C, g from the last layer, friction of its own.
  void head(const Json& H, const std::string& f, long version, long width, Net& net) const {
    using namespace detail;
    const std::string hf = f + "head.";
    const long no = static_cast<long>(net.outputs.size());
    if (json_string(field(H, "type", path, hf), path, hf + "type") != "rigid_body")
      json_fail(path, hf + "type", "expected \"rigid_body\"");
    if (no != dof) json_fail(path, f + "outputs", "a rigid_body head predicts every joint");
    for (long i = 0; i < no; ++i)
      if (net.outputs[static_cast<std::size_t>(i)] != i)
        json_fail(path, f + "outputs", "a rigid_body head lists joints 0..n-1 in order");
    if (version < 2)
      json_fail(path, hf + "type",
                "version-1 rigid_body heads are not read: they scaled M per row, so it was not symmetric; retrain");
    net.rigid = true;
    net.qd_scale = vec(field(H, "qd_scale", path, hf), path, hf + "qd_scale", dof);
    net.mass_scale = vec(field(H, "mass_scale", path, hf), path, hf + "mass_scale", dof);
    net.viscous = vec(field(H, "viscous", path, hf), path, hf + "viscous", dof);
    net.coulomb_v = vec(field(H, "coulomb_velocity", path, hf), path, hf + "coulomb_velocity", -1);
    for (long c = 0; c < net.coulomb_v.size(); ++c)
      if (!(net.coulomb_v(c) > 0)) json_fail(path, hf + "coulomb_velocity", "must be > 0");
    const Json& C = field(H, "coulomb", path, hf);
    if (!C.is_array() || static_cast<long>(C.size()) != dof)
      json_fail(path, hf + "coulomb", "expected one row per joint");
    net.coulomb.resize(dof, net.coulomb_v.size());
    for (int i = 0; i < dof; ++i)
      net.coulomb.row(i) =
          vec(C[static_cast<std::size_t>(i)], path, hf + "coulomb[" + std::to_string(i) + "]", net.coulomb_v.size())
              .transpose();
    const long P = static_cast<long>(dof) * (dof + 1) / 2;
    net.vv = Eigen::VectorXd::Zero(P);
    net.dqdd = Eigen::VectorXd::Zero(dof);
    if (width != P + dof * P + dof)
      json_fail(path, f + "layers",
                "a rigid_body head needs " + std::to_string(P + dof * P + dof) +
                    " outputs (M, C, g), the last layer has " + std::to_string(width));
  }

  /// Network k of the file.
  Net net(const Json& N, std::size_t k, long version, std::vector<int>& covered) const {
    using namespace detail;
    const std::string f = "networks[" + std::to_string(k) + "].";
    if (!N.is_object()) json_fail(path, "networks[" + std::to_string(k) + "]", "expected an object");
    Net net;
    inputs(N, f, net);
    outputs(N, f, covered, net);
    const long width = layers(N, f, net);
    const long no = static_cast<long>(net.outputs.size());
    if (N.contains("head")) {
      head(N["head"], f, version, width, net);
    } else if (width != no) {
      json_fail(path, f + "layers",
                "the last layer has " + std::to_string(width) + " outputs but 'outputs' lists " + std::to_string(no) +
                    " joints");
    }
    net.x = Eigen::VectorXd::Zero(static_cast<long>(net.inputs.size()));
    return net;
  }
};

// The weight file (docs/nn.md, "Weight file"): strict JSON, read with
// nlohmann-json; every refusal names the file and the field.
std::unique_ptr<NeuralInverseModel> NeuralInverseModel::load(const std::string& path, int dof) {
  using namespace detail;
  const Json root = json_load_file(path);
  if (!root.is_object()) json_fail(path, "(top level)", "expected a JSON object");
  if (json_string(json_at(root, "format", path, "format"), path, "format") != "densort-nn")
    json_fail(path, "format", "expected \"densort-nn\"");
  const long version = json_integer(json_at(root, "version", path, "version"), path, "version", 0, 1000000);
  if (version != 1 && version != 2)
    json_fail(path, "version", "unsupported version " + std::to_string(version) + " (this build reads 1 and 2)");
  const long file_dof = json_integer(json_at(root, "dof", path, "dof"), path, "dof", 0, 1000000);
  if (file_dof != dof)
    json_fail(path, "dof",
              "the network is for " + std::to_string(file_dof) + " joints, the robot has " + std::to_string(dof));
  std::unique_ptr<NeuralInverseModel> m(new NeuralInverseModel());
  m->n_ = dof;
  m->source_ = path;
  const Json& nets = json_at(root, "networks", path, "networks");
  if (!nets.is_array() || nets.empty()) json_fail(path, "networks", "expected a non-empty list");
  std::vector<int> covered(dof, 0);
  const WeightFileReader read{path, dof};
  for (std::size_t k = 0; k < nets.size(); ++k) m->nets_.push_back(read.net(nets[k], k, version, covered));
  for (int j = 0; j < dof; ++j)
    if (!covered[j]) json_fail(path, "networks", "no network predicts joint " + std::to_string(j));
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
      out(net.outputs[k]) =
          (*h)(static_cast<long>(k)) * net.out_scale(static_cast<long>(k)) + net.out_offset(static_cast<long>(k));
  }
}

}  // namespace densort
