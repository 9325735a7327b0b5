// Private helpers: strict JSON files (nlohmann-json) with errors that name
// the file and the field. For the files densort writes as JSON: network
// weights (docs/nn.md) and excitation trajectories (docs/identification.md).
//
// Strict means: a regular file of at most 16 MB (a FIFO or a device is never
// read), RFC 8259 JSON only (no NaN / Infinity, no comments, no YAML), every
// key of an object once (nlohmann would keep the last silently), numbers
// finite and of the type the field needs.
#pragma once

#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <cmath>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>
#include "densort/error.hpp"

namespace densort::detail {

using Json = nlohmann::json;

[[noreturn]] inline void json_fail(const std::string& where, const std::string& field, const std::string& msg) {
  throw ConfigError(where + ": field '" + field + "': " + msg);
}

inline Json json_load_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ConfigError(path + ": cannot open file");
  if (!S_ISREG(st.st_mode)) throw ConfigError(path + ": not a regular file");
  if (st.st_size > (16 << 20)) throw ConfigError(path + ": larger than 16 MB");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open file");
  std::vector<std::set<std::string>> keys;  // one per open object
  std::string dup;
  const Json::parser_callback_t cb = [&](int, Json::parse_event_t ev, Json& parsed) {
    if (ev == Json::parse_event_t::object_start) keys.emplace_back();
    else if (ev == Json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    else if (ev == Json::parse_event_t::key && !keys.empty() && !keys.back().insert(parsed.get<std::string>()).second &&
             dup.empty())
      dup = parsed.get<std::string>();
    return true;
  };
  Json root;
  try {
    root = Json::parse(in, cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const Json::parse_error& e) {
    throw ConfigError(path + ": malformed JSON (byte " + std::to_string(e.byte) + "): " + e.what());
  } catch (const Json::exception& e) {  // e.g. a number beyond a double's range (out_of_range.406)
    throw ConfigError(path + ": malformed JSON: " + e.what());
  }
  if (!dup.empty()) json_fail(path, dup, "written twice (keys must be unique)");
  return root;
}

/// A field of an object, which must be there.
inline const Json& json_at(const Json& obj, const std::string& key, const std::string& where,
                           const std::string& field) {
  if (!obj.is_object()) json_fail(where, field, "expected an object around it");
  const auto it = obj.find(key);
  if (it == obj.end()) json_fail(where, field, "missing");
  return *it;
}

inline double json_number(const Json& v, const std::string& where, const std::string& field) {
  if (!v.is_number()) json_fail(where, field, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) json_fail(where, field, "must be finite");
  return d;
}

/// An integer in [lo, hi] (an integral JSON number: 3, not 3.5 or "3").
inline long json_integer(const Json& v, const std::string& where, const std::string& field, long lo, long hi) {
  const double d = json_number(v, where, field);
  if (d != std::floor(d) || d < static_cast<double>(lo) || d > static_cast<double>(hi))
    json_fail(where, field, "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
  return static_cast<long>(d);
}

inline std::string json_string(const Json& v, const std::string& where, const std::string& field) {
  if (!v.is_string()) json_fail(where, field, "expected a string");
  return v.get<std::string>();
}

/// A list of finite numbers, of `size` entries if size >= 0.
inline std::vector<double> json_numbers(const Json& v, const std::string& where, const std::string& field, long size) {
  if (!v.is_array()) json_fail(where, field, "expected a list of numbers");
  if (size >= 0 && static_cast<long>(v.size()) != size)
    json_fail(where, field, "expected " + std::to_string(size) + " numbers, got " + std::to_string(v.size()));
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i)
    out.push_back(json_number(v[i], where, field + "[" + std::to_string(i) + "]"));
  return out;
}

}  // namespace densort::detail
