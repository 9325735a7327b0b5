// Private helpers: typed YAML field access with errors that name file and field.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <fstream>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace densort::detail {

[[noreturn]] inline void yaml_fail(const std::string& where, const std::string& field, const std::string& msg,
                                   const YAML::Node* node = nullptr) {
  std::string loc = where;
  if (node && node->Mark().line >= 0) loc += ":" + std::to_string(node->Mark().line + 1);
  throw std::invalid_argument(loc + ": field '" + field + "': " + msg);
}

inline YAML::Node yaml_load_file(const std::string& path) {
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::invalid_argument(path + ": cannot open file");
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(path + ":" + std::to_string(e.mark.line + 1) + ": malformed YAML: " + e.msg);
  }
}

inline double yaml_double(const YAML::Node& parent, const std::string& key, const std::string& where,
                          const std::string& field, bool required = true, double fallback = 0.0) {
  const YAML::Node n = parent[key];
  if (!n) {
    if (required) yaml_fail(where, field, "missing", &parent);
    return fallback;
  }
  double v = 0.0;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    yaml_fail(where, field, "expected a number", &n);
  }
  if (!std::isfinite(v)) yaml_fail(where, field, "must be finite", &n);
  return v;
}

inline std::vector<double> yaml_vector(const YAML::Node& parent, const std::string& key, const std::string& where,
                                       const std::string& field, int size, bool required = true) {
  const YAML::Node n = parent[key];
  if (!n) {
    if (required) yaml_fail(where, field, "missing", &parent);
    return {};
  }
  if (!n.IsSequence()) yaml_fail(where, field, "expected a list of " + std::to_string(size) + " numbers", &n);
  if (size >= 0 && static_cast<int>(n.size()) != size)
    yaml_fail(where, field, "expected " + std::to_string(size) + " numbers, got " + std::to_string(n.size()), &n);
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    double v = 0.0;
    try {
      v = n[i].as<double>();
    } catch (const YAML::Exception&) {
      yaml_fail(where, field + "[" + std::to_string(i) + "]", "expected a number", &n);
    }
    if (!std::isfinite(v)) yaml_fail(where, field + "[" + std::to_string(i) + "]", "must be finite", &n);
    out.push_back(v);
  }
  return out;
}

inline std::string yaml_string(const YAML::Node& parent, const std::string& key, const std::string& where,
                               const std::string& field, bool required = true, const std::string& fallback = "") {
  const YAML::Node n = parent[key];
  if (!n) {
    if (required) yaml_fail(where, field, "missing", &parent);
    return fallback;
  }
  try {
    return n.as<std::string>();
  } catch (const YAML::Exception&) {
    yaml_fail(where, field, "expected a string", &n);
  }
}

/// A path named inside a config file: absolute as is; relative against the
/// file's folder, then its parent (the data folder); if neither exists, the
/// first, so that the loader's error names it.
inline std::string resolve_path(const std::string& file, const std::string& config_path) {
  if (file.empty() || file[0] == '/') return file;
  const auto slash = config_path.find_last_of('/');
  const std::string d = slash == std::string::npos ? "." : config_path.substr(0, slash);
  for (const std::string& c : {d + "/" + file, d + "/../" + file})
    if (std::ifstream(c).good()) return c;
  return d + "/" + file;
}

}  // namespace densort::detail
