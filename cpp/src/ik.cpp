#include "densort/ik.hpp"

namespace densort {

const char* to_string(IkStatus s) noexcept {
  switch (s) {
    case IkStatus::kOk: return "ok";
    case IkStatus::kNotFinite: return "not finite";
    case IkStatus::kNotUnitQuaternion: return "quaternion (w, x, y, z) not unit within 1e-6";
    case IkStatus::kNotRigid: return "target rotation not orthonormal with det +1 within 1e-9";
    case IkStatus::kUnreachable: return "unreachable";
    case IkStatus::kJointLimits: return "outside the joint limits";
    case IkStatus::kSingular: return "too close to a singularity";
    case IkStatus::kNotConverged: return "no solution found within the budget";
    case IkStatus::kWrongSize: return "wrong number of joints";
  }
  return "unknown";
}

namespace ik_branch {
const char* name(int branch) noexcept {
  static const char* const kNames[8] = {"front-up-noflip", "back-up-noflip", "front-down-noflip", "back-down-noflip",
                                        "front-up-flip",   "back-up-flip",   "front-down-flip",   "back-down-flip"};
  return branch >= 0 && branch < 8 ? kNames[branch] : "none";
}
}  // namespace ik_branch

}  // namespace densort
