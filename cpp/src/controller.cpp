#include "densort/controller.hpp"
#include "densort/error.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "yaml_util.hpp"

namespace densort {

const char* to_string(VsInjection k) noexcept {
  switch (k) {
    case VsInjection::kModel: return "model";
    case VsInjection::kTorque: return "torque";
  }
  return "unknown";
}

PidGains PidGains::thesis(int n) {
  return {VectorJ::Constant(n, 80.0), VectorJ::Constant(n, 80.0), VectorJ::Constant(n, 4.0)};
}

void PidGains::validate(int n, bool force, const GainLimits* limits) const {
  if (kp.size() != n || kv.size() != n || ki.size() != n)
    throw ConfigError("pid gains: kp, kv, ki need " + std::to_string(n) + " entries each");
  if (!kp.allFinite() || !kv.allFinite() || !ki.allFinite()) throw ConfigError("pid gains: every gain must be finite");
  if (limits) {
    for (auto [v, max, name] : {std::tuple<const VectorJ*, double, const char*>{&kp, limits->kp_max, "kp"},
                                {&kv, limits->kv_max, "kv"},
                                {&ki, limits->ki_max, "ki"}})
      for (int i = 0; i < n; ++i)
        if (!(std::abs((*v)(i)) <= max)) {
          std::ostringstream s;
          s << "pid gains: " << name << " of joint " << i + 1 << " (" << (*v)(i) << ") is beyond the engine's bound "
            << max << " (gain_limits." << name << "_max)";
          throw ConfigError(s.str());
        }
  }
  if (force) return;
  for (int i = 0; i < n; ++i) {
    if (!(ki(i) > 0.0 && kp(i) > 0.0 && kv(i) > 0.0 && kp(i) > ki(i) / kv(i))) {
      std::ostringstream s;
      s << "pid gains of joint " << i + 1 << " (kp=" << kp(i) << ", kv=" << kv(i) << ", ki=" << ki(i)
        << ") fail the Routh condition (3.21): need ki > 0, kp > 0, kv > 0 and kp*kv > ki; "
        << "the error polynomial s^3 + kv s^2 + kp s + ki would be unstable (set force: true to override)";
      throw ConfigError(s.str());
    }
  }
}

VsGains VsGains::thesis() {
  VsGains g;
  g.f_eps = VectorJ::Constant(6, 1.73);
  g.f_e = VectorJ::Constant(6, 2.05);
  g.f_ed = VectorJ::Constant(6, 0.90);
  g.alpha = VectorJ(6);
  g.alpha << 64, 64, 64, 16, 16, 8;
  g.beta = VectorJ(6);
  g.beta << 2, 20, 20, 2, 20.0 / 3.0, 4;
  g.boundary_layer = 1e-13;
  g.injection = VsInjection::kTorque;
  return g;
}

void VsGains::validate(int n, const GainLimits* limits) const {
  auto chk = [&](const VectorJ& v, const char* name, bool nonneg) {
    if (v.size() != n)
      throw ConfigError(std::string("vs gains: '") + name + "' needs " + std::to_string(n) + " entries");
    if (!v.allFinite()) throw ConfigError(std::string("vs gains: '") + name + "' must be finite");
    if (nonneg && v.minCoeff() < 0.0) throw ConfigError(std::string("vs gains: '") + name + "' must be >= 0");
  };
  chk(f_eps, "F (eps column)", false);
  chk(f_e, "F (e column)", false);
  chk(f_ed, "F (ed column)", false);
  chk(alpha, "alpha", true);
  chk(beta, "beta", true);
  if (!(std::isfinite(boundary_layer) && boundary_layer > 0.0))
    throw ConfigError("vs gains: 'boundary_layer' must be > 0");
  if (injection != VsInjection::kModel && injection != VsInjection::kTorque)
    throw ConfigError("vs gains: 'injection' must be model or torque");
  if (!limits) return;
  auto bound = [&](const VectorJ& v, double max, const char* name, const char* key, int only = -1) {
    for (int i = 0; i < n; ++i)
      if ((only < 0 || i == only) && !(std::abs(v(i)) <= max)) {
        std::ostringstream s;
        s << "vs gains: " << name << " of joint " << i + 1 << " (" << v(i) << ") is beyond the engine's bound " << max
          << " (gain_limits." << key << ")";
        throw ConfigError(s.str());
      }
  };
  bound(f_eps, limits->f_max, "F (eps column)", "f_max");
  bound(f_e, limits->f_max, "F (e column)", "f_max");
  bound(f_ed, limits->f_max, "F (ed column)", "f_max");
  bound(alpha, limits->alpha_max, "alpha", "alpha_max");
  if (injection == VsInjection::kModel)
    bound(beta, limits->beta_accel_max, "beta (an acceleration with model injection)", "beta_accel_max");
  else if (limits->beta_max.size() == n)
    for (int i = 0; i < n; ++i) bound(beta, limits->beta_max(i), "beta", "beta_max (the joint's torque limit)", i);
}

Controller::Controller(ControllerKind kind, CommandInterface interface, std::shared_ptr<InverseModel> model,
                       PidGains pid, VsGains vs, ModelPoint point)
    : kind_(kind), interface_(interface), n_(model ? model->dof() : 0), model_(std::move(model)), point_(point) {
  if (!model_) throw ConfigError("controller: no inverse model given");
  model_raw_ = model_.get();
  pid_ = std::move(pid);
  vs_ = std::move(vs);
  eps_ = VectorJ::Zero(n_);
  u_ = VectorJ::Zero(n_);
  v_ = VectorJ::Zero(n_);
  q_x_ = VectorJ::Zero(n_);
  qd_x_ = VectorJ::Zero(n_);
  m_keep_ = VectorJ::Ones(n_);
}

void Controller::inertia_diagonal(const VectorJ& q, VectorJ& m) noexcept {
  m.setOnes(n_);
  if (!action_needs_inertia()) return;
  // M_hat_ii(q) = tau(q, 0, e_i)_i - tau(q, 0, 0)_i: tau is affine in qdd (workspaces of compute())
  qd_x_.setZero(n_);
  u_.setZero(n_);
  model_raw_->tau(q, qd_x_, u_, q_x_);  // q_x_ = the torque at rest, g(q)
  for (int i = 0; i < n_; ++i) {
    u_.setZero(n_);
    u_(i) = 1.0;
    model_raw_->tau(q, qd_x_, u_, v_);
    const double mii = v_(i) - q_x_(i);
    m(i) = mii > 1e-9 && std::isfinite(mii) ? mii : 1.0;
  }
}

void Controller::integral_action(const VectorJ& q, VectorJ& c) noexcept {
  inertia_diagonal(q, m_keep_);
  c.setZero(n_);
  for (int i = 0; i < n_; ++i) c(i) = action(i, eps_(i), m_keep_(i), false);
}

void Controller::set_integral_action(const VectorJ& q, const VectorJ& c) noexcept {
  inertia_diagonal(q, m_keep_);
  for (int i = 0; i < n_; ++i) {
    eps_(i) = 0.0;
    if (!integrates() || !std::isfinite(c(i))) continue;
    const double m = m_keep_(i);
    auto f = [&](double x) { return action(i, x, m, true) - c(i); };
    double lo = -1.0, hi = 1.0;
    for (int k = 0; k < 80 && f(lo) > 0.0; ++k) lo *= 2.0;
    for (int k = 0; k < 80 && f(hi) < 0.0; ++k) hi *= 2.0;
    if (!(f(lo) <= 0.0 && f(hi) >= 0.0)) continue;  // no integral action (ki = 0, no VS): eps = 0
    for (int it = 0; it < 200 && hi - lo > 1e-15 * (1.0 + std::abs(lo) + std::abs(hi)); ++it) {
      const double mid = 0.5 * (lo + hi);
      (f(mid) < 0.0 ? lo : hi) = mid;
    }
    eps_(i) = 0.5 * (lo + hi);
  }
}

void Controller::set_gains(const PidGains& pid, const VsGains& vs, bool force) {
  check_gains(pid, vs, force);
  pid_ = pid;
  vs_ = vs;
}

void parse_gains(const YAML::Node& root, const std::string& where, int n, PidGains& pid, VsGains& vs, bool& force) {
  using namespace detail;
  auto vec = [&](const YAML::Node& parent, const std::string& key, const std::string& field, const VectorJ& fallback) {
    if (!parent[key]) return fallback;
    const YAML::Node node = parent[key];
    VectorJ out(n);
    if (node.IsScalar()) {
      out.setConstant(yaml_double(parent, key, where, field));
      return out;
    }
    const auto v = yaml_vector(parent, key, where, field, n);
    for (int i = 0; i < n; ++i) out(i) = v[i];
    return out;
  };
  pid = PidGains::thesis(n);
  vs = VsGains::thesis();
  if (n != 6) {
    vs.alpha = VectorJ::Constant(n, 16);
    vs.beta = VectorJ::Constant(n, 2);
    vs.f_eps = VectorJ::Constant(n, 1.73);
    vs.f_e = VectorJ::Constant(n, 2.05);
    vs.f_ed = VectorJ::Constant(n, 0.9);
  }
  force = false;
  if (const YAML::Node p = root["pid"]) {
    if (!p.IsMap()) yaml_fail(where, "pid", "expected a mapping with kp, kv, ki", &p);
    pid.kp = vec(p, "kp", "pid.kp", pid.kp);
    pid.kv = vec(p, "kv", "pid.kv", pid.kv);
    pid.ki = vec(p, "ki", "pid.ki", pid.ki);
    if (p["force"]) {
      try {
        force = p["force"].as<bool>();
      } catch (const YAML::Exception&) {
        yaml_fail(where, "pid.force", "expected true or false", &p);
      }
    }
  }
  if (const YAML::Node v = root["vs"]) {
    if (!v.IsMap()) yaml_fail(where, "vs", "expected a mapping", &v);
    if (v["F"]) {
      const YAML::Node F = v["F"];
      if (F.IsSequence() && F.size() == 3 && F[0].IsScalar()) {
        const auto f = yaml_vector(v, "F", where, "vs.F", 3);
        vs.f_eps = VectorJ::Constant(n, f[0]);
        vs.f_e = VectorJ::Constant(n, f[1]);
        vs.f_ed = VectorJ::Constant(n, f[2]);
      } else if (F.IsSequence() && static_cast<int>(F.size()) == n) {
        for (int i = 0; i < n; ++i) {
          std::vector<double> row;
          try {
            row = F[i].as<std::vector<double>>();
          } catch (const YAML::Exception&) {
            yaml_fail(where, "vs.F[" + std::to_string(i) + "]", "expected [F_eps, F_e, F_ed]", &F);
          }
          if (row.size() != 3) yaml_fail(where, "vs.F[" + std::to_string(i) + "]", "expected 3 numbers", &F);
          vs.f_eps(i) = row[0];
          vs.f_e(i) = row[1];
          vs.f_ed(i) = row[2];
        }
      } else {
        yaml_fail(where, "vs.F", "expected [F_eps, F_e, F_ed] or one such row per joint", &F);
      }
    }
    vs.alpha = vec(v, "alpha", "vs.alpha", vs.alpha);
    vs.beta = vec(v, "beta", "vs.beta", vs.beta);
    vs.boundary_layer = yaml_double(v, "boundary_layer", where, "vs.boundary_layer", false, vs.boundary_layer);
    const std::string inj = yaml_string(v, "injection", where, "vs.injection", false, to_string(vs.injection));
    if (inj == "model") vs.injection = VsInjection::kModel;
    else if (inj == "torque") vs.injection = VsInjection::kTorque;
    else
      yaml_fail(where, "vs.injection",
                "expected 'model' (inside M_hat, certified) or 'torque' (the dissertation's §7.2)", &v);
  }
  try {
    pid.validate(n, force);
    vs.validate(n);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(where + ": " + e.what());
  }
}

void load_gains_file(const std::string& path, int n, PidGains& pid, VsGains& vs, bool& force) {
  const YAML::Node root = detail::yaml_load_file(path);
  if (!root.IsMap()) detail::yaml_fail(path, "(top level)", "expected a mapping with 'pid' and/or 'vs'");
  parse_gains(root, path, n, pid, vs, force);
}

}  // namespace densort
