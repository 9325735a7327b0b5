// Private: the factories of the built-in laws, one file each (registry.cpp
// lists them).
#pragma once

#include "densort/registry.hpp"

namespace densort::builtin_laws {

std::unique_ptr<Controller> make_computed_torque(const LawArgs& a);  // computed_torque.cpp
std::unique_ptr<Controller> make_ct_pid(const LawArgs& a);           // ct_pid.cpp
std::unique_ptr<Controller> make_ct_pid_vs(const LawArgs& a);        // ct_pid.cpp
std::unique_ptr<Controller> make_nn_vs(const LawArgs& a);            // ct_pid.cpp
std::unique_ptr<Controller> make_position(const LawArgs& a);         // position.cpp
std::unique_ptr<Controller> make_pd_gravity(const LawArgs& a);       // pd_gravity.cpp

}  // namespace densort::builtin_laws
