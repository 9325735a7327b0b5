// densort/registry.hpp — every control law by id and name, with the factory
// that builds it. The engine's controller choices, its config names, the
// Python client's controller names and the CLI's choices all come from here
// (densort._core.controller_table()). A new law is one file in cpp/src/laws/
// and one row in cpp/src/registry.cpp (docs/architecture.md, "A new law").
#pragma once

#include <functional>
#include <memory>
#include <string_view>
#include <vector>

#include "densort/controller.hpp"

namespace densort {

/// What a law needs to be built.
struct LawArgs {
  std::shared_ptr<InverseModel> model;  ///< the controller's model (rigid body or a network)
  PidGains pid;
  VsGains vs;
  ModelPoint point = ModelPoint::kActual;
  bool force_gains = false;
};

struct LawInfo {
  ControllerKind id;
  const char* name;         ///< config and client name ("ctpid")
  const char* title;        ///< for people ("computed torque + PID (3.5)")
  CommandInterface claims;  ///< the command it produces
  bool needs_network;       ///< its model is a neural network (a `network:` in the engine config)
  std::function<std::unique_ptr<Controller>(const LawArgs&)> make;
};

/// Every registered law, in id order.
const std::vector<LawInfo>& laws();
/// By id or by name; nullptr if none.
const LawInfo* find_law(ControllerKind id) noexcept;
const LawInfo* find_law(std::string_view name) noexcept;
/// Build a law (throws std::invalid_argument for an unknown id or bad gains).
std::unique_ptr<Controller> make_controller(ControllerKind id, const LawArgs& args);
/// "ct, ctpid, ..." for messages.
std::string law_names();

}  // namespace densort
