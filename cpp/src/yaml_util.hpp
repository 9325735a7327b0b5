// Private helpers: typed YAML field access with errors that name file and field.
#pragma once

#include <yaml-cpp/yaml.h>

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "densort/error.hpp"

namespace densort::detail {

[[noreturn]] inline void yaml_fail(const std::string& where, const std::string& field, const std::string& msg,
                                   const YAML::Node* node = nullptr) {
  std::string loc = where;
  if (node && node->Mark().line >= 0) loc += ":" + std::to_string(node->Mark().line + 1);
  throw ConfigError(loc + ": field '" + field + "': " + msg);
}

/// Refuse a key written twice in any mapping of the document (YAML 1.2 says
/// keys are unique; yaml-cpp would keep the first silently).
inline void yaml_refuse_duplicates(const YAML::Node& n, const std::string& where, const std::string& field = "") {
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : "(non-scalar key)";
      const std::string f = field.empty() ? k : field + "." + k;
      if (!seen.insert(k).second) yaml_fail(where, f, "written twice (keys must be unique)", &kv.first);
      yaml_refuse_duplicates(kv.second, where, f);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i)
      yaml_refuse_duplicates(n[i], where, field + "[" + std::to_string(i) + "]");
  }
}

/// Load a YAML file: a regular file of at most 16 MB (a FIFO or a device is
/// refused, never read), parsed, with duplicate keys refused.
inline YAML::Node yaml_load_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ConfigError(path + ": cannot open file");
  if (!S_ISREG(st.st_mode)) throw ConfigError(path + ": not a regular file");
  if (st.st_size > (16 << 20)) throw ConfigError(path + ": larger than 16 MB");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open file");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ":" + std::to_string(e.mark.line + 1) + ": malformed YAML: " + e.msg);
  }
  yaml_refuse_duplicates(root, path);
  return root;
}

/// Refuse keys of a mapping that are not in `known`, naming the closest known
/// one (a misspelt field would otherwise be ignored silently).
inline void yaml_known_keys(const YAML::Node& map, const std::vector<std::string>& known, const std::string& where,
                            const std::string& prefix = "") {
  if (!map.IsMap()) return;
  auto distance = [](const std::string& a, const std::string& b) {
    std::vector<std::size_t> d(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) d[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      std::size_t prev = d[0];
      d[0] = i;
      for (std::size_t j = 1; j <= b.size(); ++j) {
        const std::size_t cur = d[j];
        d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0 : 1)});
        prev = cur;
      }
    }
    return d[b.size()];
  };
  for (const auto& kv : map) {
    const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : "";
    bool ok = false;
    std::string best;
    std::size_t best_d = 1000;
    for (const std::string& c : known) {
      if (k == c) ok = true;
      const std::size_t dd = distance(k, c);
      if (dd < best_d) best_d = dd, best = c;
    }
    if (!ok) {
      std::string all;
      for (const std::string& c : known) all += std::string(all.empty() ? "" : ", ") + c;
      yaml_fail(where, prefix + k,
                "unknown field" + (best_d <= 3 ? " (did you mean '" + prefix + best + "'?)" : std::string()) +
                    "; known: " + all,
                &kv.first);
    }
  }
}

inline void yaml_known_keys(const YAML::Node& map, std::initializer_list<const char*> known, const std::string& where,
                            const std::string& prefix = "") {
  yaml_known_keys(map, std::vector<std::string>(known.begin(), known.end()), where, prefix);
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
