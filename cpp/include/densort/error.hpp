// densort/error.hpp — the root of every exception densort throws on purpose.
//
// `catch (const densort::Error& e)` catches what densort means and nothing
// else (libfranka's franka::Exception is the model). Each class also keeps the
// standard base a caller would expect, so `catch (const std::invalid_argument&)`
// still catches a bad config and `catch (const std::runtime_error&)` a drive
// that cannot be reached. densort::Error is a marker base, not a
// std::exception (a second std::exception base would make every
// `catch (const std::exception&)` ambiguous): its what() is the standard one.
//
// The bindings raise the Python classes of densort.errors for them:
// ConfigError -> densort.errors.ConfigError (a ValueError), DriveError ->
// DriveError (a RuntimeError), AuthError -> AuthError (a RuntimeError),
// StateError -> StateError (a RuntimeError), all under DensortError.
#pragma once

#include <stdexcept>

namespace densort {

/// The root: every exception densort throws on purpose derives from it.
class Error {
 public:
  virtual ~Error() = default;
  /// The message: what was refused and why, naming the file and field where there is one.
  virtual const char* what() const noexcept = 0;
};

/// A bad file, field, argument or value (a std::invalid_argument too).
class ConfigError : public std::invalid_argument, public Error {
 public:
  using std::invalid_argument::invalid_argument;
  const char* what() const noexcept override { return std::invalid_argument::what(); }
};

/// A drive that cannot be reached, set up or driven: its link, or the
/// controller's refusal of the set-up sequence (a std::runtime_error too).
class DriveError : public std::runtime_error, public Error {
 public:
  using std::runtime_error::runtime_error;
  const char* what() const noexcept override { return std::runtime_error::what(); }
};

/// A key file that cannot be read or made, the crypto library, or a refused
/// authority (docs/engine.md, "Authentication and authority"; a std::runtime_error too).
class AuthError : public std::runtime_error, public Error {
 public:
  using std::runtime_error::runtime_error;
  const char* what() const noexcept override { return std::runtime_error::what(); }
};

/// A call in the wrong state: a loop started twice, a drive activated twice,
/// an engine used after close (a std::logic_error too).
class StateError : public std::logic_error, public Error {
 public:
  using std::logic_error::logic_error;
  const char* what() const noexcept override { return std::logic_error::what(); }
};

}  // namespace densort
