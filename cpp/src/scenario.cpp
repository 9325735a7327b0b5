#include "densort/scenario.hpp"

#include <cmath>
#include <fstream>

#include "densort/drive.hpp"

#include "yaml_util.hpp"

namespace densort {

namespace {

RigidBody parse_body(const YAML::Node& parent, const std::string& key, const std::string& where) {
  using namespace detail;
  RigidBody b;
  const YAML::Node n = parent[key];
  if (!n || n.IsNull()) return b;
  if (!n.IsMap()) yaml_fail(where, key, "expected {mass, com, inertia}", &n);
  b.m = yaml_double(n, "mass", where, key + ".mass");
  const auto c = yaml_vector(n, "com", where, key + ".com", 3, false);
  if (!c.empty()) b.c = Vector3(c[0], c[1], c[2]);
  const auto I = yaml_vector(n, "inertia", where, key + ".inertia (ixx iyy izz ixy ixz iyz)", 6, false);
  if (!I.empty()) b.I_c << I[0], I[3], I[4], I[3], I[1], I[5], I[4], I[5], I[2];
  b.validate(where + ": field '" + key + "'");
  return b;
}

RobotModel parse_robot(const YAML::Node& n, const std::string& where, const std::string& section,
                       const std::string& path) {
  using namespace detail;
  const std::string robot = yaml_string(n, "robot", where, section + ".robot");
  const std::string drive = yaml_string(n, "drive", where, section + ".drive", false, "");
  const std::string base = yaml_string(n, "base_link", where, section + ".base_link", false, "base_link");
  const std::string tip = yaml_string(n, "tip_link", where, section + ".tip_link", false, "flange");
  return load_robot(detail::resolve_path(robot, path), drive.empty() ? "" : detail::resolve_path(drive, path), base,
                    tip);
}

/// The plant's friction smoothing, integrator, encoders and current noise; returns the smoothing [rad/s].
double parse_plant_basics(const YAML::Node& p, const std::string& path, Scenario& s) {
  using namespace detail;
  const double smooth = yaml_double(p, "coulomb_smoothing", path, "plant.coulomb_smoothing", false, 0.02);
  if (!(smooth > 0.0))
    yaml_fail(path, "plant.coulomb_smoothing", "must be > 0 [rad/s] (the plant needs smooth friction)", &p);
  for (int i = 0; i < s.plant.n; ++i) s.plant.drive[i].coulomb_smoothing = smooth;
  s.substeps = static_cast<int>(yaml_double(p, "substeps", path, "plant.substeps", false, 4));
  if (s.substeps < 1 || s.substeps > 1000) yaml_fail(path, "plant.substeps", "must be in 1..1000", &p);
  const std::string integ = yaml_string(p, "integrator", path, "plant.integrator", false, "rk4");
  if (integ == "rk4") s.integrator = Integrator::kRk4;
  else if (integ == "rk4_frozen_inertia") s.integrator = Integrator::kRk4FrozenInertia;
  else if (integ == "rk4_frozen_rigid_body") s.integrator = Integrator::kRk4FrozenRigidBody;
  else
    yaml_fail(path, "plant.integrator",
              "expected rk4, rk4_frozen_inertia or rk4_frozen_rigid_body, got '" + integ + "'", &p);
  if (p["quantise_encoders"]) {
    try {
      s.quantise = p["quantise_encoders"].as<bool>();
    } catch (const YAML::Exception&) {
      yaml_fail(path, "plant.quantise_encoders", "expected true or false", &p);
    }
  }
  s.current_noise = yaml_double(p, "current_noise_A", path, "plant.current_noise_A", false, 0.0);
  if (!(s.current_noise >= 0.0 && s.current_noise <= 10.0))
    yaml_fail(path, "plant.current_noise_A", "must be in [0, 10] A (standard deviation)", &p);
  s.current_noise_seed =
      static_cast<unsigned>(yaml_double(p, "current_noise_seed", path, "plant.current_noise_seed", false, 1));
  return smooth;
}

/// Plant uncertainty (docs/sweeps.md): per-link mass/inertia factor (COM unchanged), per-joint
/// friction factor (viscous b and Coulomb tau_c alike).
void parse_plant_scales(const YAML::Node& p, const std::string& path, Scenario& s) {
  using namespace detail;
  if (p["mass_scale"]) {
    const auto f = yaml_vector(p, "mass_scale", path, "plant.mass_scale", s.plant.n);
    VectorJ v(s.plant.n);
    for (int i = 0; i < s.plant.n; ++i) {
      if (!(f[i] > 0 && f[i] <= 100))
        yaml_fail(path, "plant.mass_scale[" + std::to_string(i) + "]", "must be in (0, 100]", &p);
      v(i) = f[i];
    }
    s.plant = s.plant.scaled(v);
  }
  if (p["friction_scale"]) {
    const auto f = yaml_vector(p, "friction_scale", path, "plant.friction_scale", s.plant.n);
    for (int i = 0; i < s.plant.n; ++i) {
      if (!(f[i] >= 0 && f[i] <= 100))
        yaml_fail(path, "plant.friction_scale[" + std::to_string(i) + "]", "must be in [0, 100]", &p);
      s.plant.drive[i].viscous_friction *= f[i];
      s.plant.drive[i].coulomb_friction *= f[i];
    }
  }
}

/// Plant uncertainty: a transport delay and encoder noise (the simulated drive's).
void parse_plant_link(const YAML::Node& p, const std::string& path, Scenario& s) {
  using namespace detail;
  const double delay = yaml_double(p, "delay_cycles", path, "plant.delay_cycles", false, 0);
  if (!(delay >= 0 && delay <= kMaxDriveDelay && delay == std::floor(delay)))
    yaml_fail(path, "plant.delay_cycles", "must be a whole number of periods in 0.." + std::to_string(kMaxDriveDelay),
              &p);
  s.delay_cycles = static_cast<int>(delay);
  s.encoder_noise = yaml_double(p, "encoder_noise_counts", path, "plant.encoder_noise_counts", false, 0.0);
  if (!(s.encoder_noise >= 0.0 && s.encoder_noise <= 1e6))
    yaml_fail(path, "plant.encoder_noise_counts", "must be in [0, 1e6] counts (standard deviation)", &p);
  if (s.encoder_noise > 0.0)
    for (int i = 0; i < s.plant.n; ++i)
      if (!(s.plant.drive[i].encoder_quantum() > 0.0))
        yaml_fail(path, "plant.encoder_noise_counts",
                  "needs an encoder resolution (encoder_counts_per_deg) on every joint; joint " +
                      std::to_string(i + 1) + " has an ideal encoder",
                  &p);
  const double eseed = yaml_double(p, "encoder_noise_seed", path, "plant.encoder_noise_seed", false, 1);
  if (!(eseed >= 0 && eseed <= 4294967295.0 && eseed == std::floor(eseed)))
    yaml_fail(path, "plant.encoder_noise_seed", "must be a whole number in 0..2^32-1", &p);
  s.encoder_noise_seed = static_cast<unsigned>(eseed);
}

/// The controller's model: its mass scale, friction (the plant's smoothing by default), payload.
void parse_model(const YAML::Node& m, const std::string& path, double smooth, Scenario& s) {
  using namespace detail;
  if (m["mass_scale"]) {
    const auto f = yaml_vector(m, "mass_scale", path, "model.mass_scale", s.model.n);
    VectorJ v(s.model.n);
    for (int i = 0; i < s.model.n; ++i) {
      if (f[i] < 0) yaml_fail(path, "model.mass_scale[" + std::to_string(i) + "]", "must be >= 0", &m);
      v(i) = f[i];
    }
    s.model = s.model.scaled(v);
  }
  bool friction = true;
  if (m["friction"]) {
    try {
      friction = m["friction"].as<bool>();
    } catch (const YAML::Exception&) {
      yaml_fail(path, "model.friction", "expected true or false", &m);
    }
  }
  if (!friction) {
    for (int i = 0; i < s.model.n; ++i) s.model.drive[i].viscous_friction = s.model.drive[i].coulomb_friction = 0.0;
  } else {
    // The model's Coulomb law defaults to the plant's (tanh with the same scale).
    const double ms = yaml_double(m, "coulomb_smoothing", path, "model.coulomb_smoothing", false, smooth);
    if (ms < 0) yaml_fail(path, "model.coulomb_smoothing", "must be >= 0 (0 = sign)", &m);
    for (int i = 0; i < s.model.n; ++i) s.model.drive[i].coulomb_smoothing = ms;
  }
  s.model_payload = parse_body(m, "payload", path);
}

}  // namespace

Scenario load_scenario(const std::string& path) {
  using namespace detail;
  const YAML::Node root = yaml_load_file(path);
  if (!root.IsMap()) yaml_fail(path, "(top level)", "expected a mapping with 'plant' and 'model'");
  Scenario s;
  s.source = path;
  s.name = yaml_string(root, "name", path, "name");
  s.description = yaml_string(root, "description", path, "description", false, "");
  const YAML::Node p = root["plant"];
  if (!p || !p.IsMap()) yaml_fail(path, "plant", "missing or not a mapping", &root);
  s.plant = parse_robot(p, path, "plant", path);
  s.payload = parse_body(p, "payload", path);
  const double smooth = parse_plant_basics(p, path, s);
  parse_plant_scales(p, path, s);
  parse_plant_link(p, path, s);
  const YAML::Node m = root["model"];
  if (!m || !m.IsMap()) yaml_fail(path, "model", "missing or not a mapping", &root);
  s.model = parse_robot(m, path, "model", path);
  if (s.model.n != s.plant.n) yaml_fail(path, "model.robot", "the model and the plant have different joint counts", &m);
  parse_model(m, path, smooth, s);
  if (const YAML::Node e = root["estimator"]) {
    s.velocity_cutoff_hz = yaml_double(e, "cutoff_hz", path, "estimator.cutoff_hz", false, 100.0);
    if (s.velocity_cutoff_hz < 0) yaml_fail(path, "estimator.cutoff_hz", "must be >= 0 (0 = unfiltered)", &e);
    s.velocity_order = static_cast<int>(yaml_double(e, "order", path, "estimator.order", false, 2));
    if (s.velocity_order != 1 && s.velocity_order != 2) yaml_fail(path, "estimator.order", "must be 1 or 2", &e);
  }
  s.dt = yaml_double(root, "dt", path, "dt", false, 1e-3);
  if (!(s.dt > 0 && s.dt <= 0.1)) yaml_fail(path, "dt", "must be in (0, 0.1] s", &root);
  return s;
}

}  // namespace densort
