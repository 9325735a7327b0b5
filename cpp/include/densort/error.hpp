// densort/error.hpp — the root of the exceptions densort throws on purpose.
//
// densort::Error is the C++ library's root, as densort.errors.DensortError is
// Python's. ConfigError is a bad file, field or argument: its message names
// the file or argument and the field, and what was expected. It is also a
// std::invalid_argument (the type the loaders threw before it), so existing
// `catch (const std::invalid_argument&)` handlers still see it; the bindings
// raise densort.errors.ConfigError (a ValueError) for it.
#pragma once

#include <stdexcept>
#include <string>

namespace densort {

/// Marker root: catch (const densort::Error&) catches every densort error.
/// Each concrete error also derives from one standard exception (what()).
class Error {
 public:
  virtual ~Error() = default;
  virtual const char* message() const noexcept = 0;
};

/// A bad file, field or argument (configure time, never in the 1 kHz loop).
class ConfigError : public std::invalid_argument, public Error {
 public:
  explicit ConfigError(const std::string& what) : std::invalid_argument(what) {}
  const char* message() const noexcept override { return what(); }
};

}  // namespace densort
