#include "densort/registry.hpp"
#include "densort/error.hpp"

#include <stdexcept>
#include <string>

#include "laws/laws.hpp"

namespace densort {

const std::vector<LawInfo>& laws() {
  using CI = CommandInterface;
  static const std::vector<LawInfo> table = {
      {ControllerKind::kComputedTorque, "ct", "computed torque, open loop (3.1)", CI::kJointTorque, false,
       builtin_laws::make_computed_torque},
      {ControllerKind::kCtPid, "ctpid", "computed torque + PID (3.5)", CI::kJointTorque, false,
       builtin_laws::make_ct_pid},
      {ControllerKind::kCtPidVs, "ctpid_vs",
       "computed torque + PID + variable structure (§7.2; certified: docs/lmi.md)", CI::kJointTorque, false,
       builtin_laws::make_ct_pid_vs},
      {ControllerKind::kNnVs, "nn_vs", "neural network + variable structure (§7.3)", CI::kJointTorque, true,
       builtin_laws::make_nn_vs},
      {ControllerKind::kPosition, "position", "position streaming: the drive's own servo tracks q_d (b-CAP)",
       CI::kJointPosition, false, builtin_laws::make_position},
      {ControllerKind::kPdGravity, "pd_gravity", "PD + gravity compensation (Takegaki and Arimoto 1981)",
       CI::kJointTorque, false, builtin_laws::make_pd_gravity},
  };
  return table;
}

const LawInfo* find_law(ControllerKind id) noexcept {
  for (const LawInfo& l : laws())
    if (l.id == id) return &l;
  return nullptr;
}

const LawInfo* find_law(std::string_view name) noexcept {
  for (const LawInfo& l : laws())
    if (name == l.name) return &l;
  return nullptr;
}

std::string law_names() {
  std::string s;
  for (const LawInfo& l : laws()) s += std::string(s.empty() ? "" : ", ") + l.name;
  return s;
}

std::unique_ptr<Controller> make_controller(ControllerKind id, const LawArgs& args) {
  const LawInfo* l = find_law(id);
  if (!l)
    throw ConfigError("controller id " + std::to_string(static_cast<int>(id)) + ": no such law (" + law_names() + ")");
  if (!args.model) throw ConfigError("controller: no inverse model given");
  return l->make(args);
}

const char* to_string(ControllerKind k) noexcept {
  const LawInfo* l = find_law(k);
  return l ? l->name : "unknown";
}

}  // namespace densort
