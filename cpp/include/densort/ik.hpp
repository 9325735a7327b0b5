// densort/ik.hpp — what an inverse-kinematics solver returns: the status with
// its reason, the joint angles, the branch, and the residual (docs/kinematics.md).
//
// A solution's residual is the position error |p - p_target| [m] and the
// orientation error |log(R_target R^T)| [rad] of the tool frame (pose.hpp);
// every solver reports a solution only if both are <= 1e-10.
//
// Branches of a six-axis arm with a spherical wrist (spherical_arm.hpp), as bits:
//   shoulder  front (0) / back (1):  the wrist centre on the +x side of axis 1 in
//             frame F1 (x = axis 2 x axis 1) once joint 1 has turned, or the -x side;
//   elbow     up (0) / down (2):     the elbow (axis 3) above the line from
//             axis 2 to the wrist centre, seen with the arm reaching forward;
//   wrist     no-flip (0) / flip (4): sin q5 > 0 / sin q5 < 0.
// So up to 8 branches; within the VP6242's joint limits (q3 in [20, 160] deg,
// while the elbow singularity is at q3 = 19.65 deg) only front-up and
// back-down exist, so 4, each with q6 and q6 -/+ 2 pi when J6's +-360 deg allow.
#pragma once

#include <array>
#include <limits>

#include "densort/spherical_arm.hpp"
#include "densort/types.hpp"

namespace densort {

/// Why an inverse kinematics failed (or kOk). Stable numbers: they travel in replies.
enum class IkStatus : int {
  kOk = 0,
  kNotFinite = 1,          ///< NaN or inf in the target or the seed
  kNotUnitQuaternion = 2,  ///< the target's quaternion is not unit within 1e-6
  kNotRigid = 3,           ///< the target's R is not a rotation within 1e-9
  kUnreachable = 4,        ///< no joint angles reach the pose (detail: how far out of reach [m])
  kJointLimits = 5,        ///< solutions exist, none within the joint limits (detail: by how much [rad])
  kSingular = 6,           ///< solutions within the limits are all too close to a singularity (detail: distance)
  kNotConverged = 7,       ///< the numerical solver's budget ran out (detail: best residual)
  kWrongSize = 8,          ///< the seed has not dof() entries
};
const char* to_string(IkStatus s) noexcept;

/// Branch bits (see above); -1: no branch (a model without the closed-form geometry).
namespace ik_branch {
inline constexpr int kShoulderBack = 1;
inline constexpr int kElbowDown = 2;
inline constexpr int kWristFlip = 4;
inline constexpr int kAny = -1;
/// "front-up-noflip" ... "back-down-flip"; "none" for -1.
const char* name(int branch) noexcept;
}  // namespace ik_branch

/// What a solver may accept.
struct IkOptions {
  /// Solutions closer to a singularity than these (wrist [rad], elbow [m],
  /// shoulder [m]; 0: no threshold) are refused, kSingular.
  SingularityDistances min_distance{0.0, 0.0, 0.0};
  /// Only solutions of this branch (ik_branch bits), or ik_branch::kAny.
  int branch = ik_branch::kAny;
};

struct IkResult {
  IkStatus status = IkStatus::kNotConverged;
  VectorJ q;        ///< the solution [rad] (the seed, unchanged, on failure)
  int branch = -1;  ///< ik_branch bits of q, -1 if none
  double position_error = std::numeric_limits<double>::infinity();  ///< [m]
  double rotation_error = std::numeric_limits<double>::infinity();  ///< [rad]
  /// kUnreachable: distance out of reach [m]; kJointLimits: the nearest solution's
  /// largest excursion beyond a limit [rad]; kSingular: the closest distance
  /// (its unit that of `singularity`); kNotConverged: the best residual [m + rad].
  double detail = 0.0;
  int joint = -1;                                ///< kJointLimits: the joint (0-based) of that excursion
  Singularity singularity = Singularity::kNone;  ///< kSingular: which one
  int iterations = 0;                            ///< numerical solver: iterations used
  int restarts = 0;                              ///< numerical solver: restarts used
  bool ok() const noexcept { return status == IkStatus::kOk; }
};

/// Every solution of a pose (closed form), fixed capacity.
struct IkSolutions {
  static constexpr int kCapacity = 64;
  int count = 0;
  std::array<VectorJ, kCapacity> q;
  std::array<int, kCapacity> branch{};
  IkResult summary;  ///< status kOk if count > 0, else why there is none
};

}  // namespace densort
