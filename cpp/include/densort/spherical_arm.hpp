// densort/spherical_arm.hpp — the geometry of a six-axis arm with a spherical
// wrist, read from its RobotModel, and the distance to each singularity.
//
// The closed-form inverse kinematics (closed_form_ik.hpp) needs, at q = 0:
//   - axis 1 perpendicular to axis 2 (they need not meet: a shoulder offset is allowed),
//   - axes 2 and 3 parallel (a planar arm between them),
//   - axes 4, 5 and 6 meeting at one point, the wrist centre c (a spherical
//     wrist: Pieper 1968), 4 perpendicular to 5, 5 perpendicular to 6, and 4
//     parallel to 6 (so that q5 = 0 is the wrist singularity),
// every condition within 1e-9 (m or, for a product of unit vectors, rad).
// The VP6242 (its URDF, and both of its DH tables) has this geometry. The
// numbers the closed form uses are all derived here from the model's joint
// origins; a model without the geometry is refused with a ConfigError that
// says which condition fails and by how much.
//
// Singularities, each as a distance with its own unit (0 at the singularity):
//   wrist    [rad]  the angle between the axes of joints 4 and 6, folded into
//                   [0, pi/2]: |q5| for |q5| <= pi/2 (J loses the rank of its
//                   wrist columns when axes 4 and 6 line up, q5 = 0);
//   elbow    [m]    the distance of the wrist centre from the plane through
//                   the (parallel) axes of joints 2 and 3: the arm stretched
//                   or folded, links 2-3's extension through the wrist centre;
//   shoulder [m]    the distance of the wrist centre from the plane through
//                   axis 1 spanned by the directions of axes 1 and 2 (for an
//                   arm without a lateral shoulder offset, like the VP6242, its
//                   distance from axis 1): the wrist centre on the axis of joint 1.
// Siciliano et al. (2009) §3.3 name the three; the distances are densort's.
#pragma once

#include <string>

#include "densort/kinematics.hpp"

namespace densort {

/// Distances to the three singularities (see above): wrist [rad], elbow [m], shoulder [m].
struct SingularityDistances {
  double wrist = 0.0;
  double elbow = 0.0;
  double shoulder = 0.0;
};

/// Which singularity.
enum class Singularity : int { kNone = 0, kWrist = 1, kElbow = 2, kShoulder = 3 };
const char* to_string(Singularity s) noexcept;

/// The closest singularity relative to per-kind thresholds: the kind whose
/// distance is the smallest multiple of its threshold (kNone if every
/// distance is at least its threshold). RT-safe.
Singularity closest_below(const SingularityDistances& d, const SingularityDistances& min) noexcept;

/// The constants of the closed form, all from the model at q = 0 (see above).
struct SphericalArm {
  // Frame F1: origin on axis 1 (r1), z = axis 1, y = axis 2, x = y x z.
  Matrix3 R_f1;           ///< F1's axes in the base frame (columns x, y, z)
  Vector3 r1;             ///< a point of axis 1 (joint 1's origin) [m]
  double d_off = 0;       ///< the wrist centre's constant y in F1 (lateral offset) [m]
  double A[2] = {0, 0};   ///< axis 2's point in F1's (x, z) plane [m]
  double B[2] = {0, 0};   ///< axis 3's point at q = 0, (x, z) [m]
  double C[2] = {0, 0};   ///< the wrist centre at q = 0, (x, z) [m]
  double L2 = 0, L3 = 0;  ///< |B - A|, |C - B| [m]
  double s3 = 1;          ///< +1 if axis 3 points along axis 2, -1 against it
  Vector3 c6;             ///< the wrist centre in frame 6 [m]
  double sigma = 1;       ///< +1 if axis 6 points along axis 4 at q5 = 0, -1 against
  double psi_h = 0;       ///< angle of (axis 5 x axis 4) in frame 4's xy plane [rad]

  /// Reads and checks the geometry; throws ConfigError naming the model and the condition.
  static SphericalArm from(const Kinematics& kin);
  /// Whether the model has the geometry; if not, `why` says which condition fails.
  static bool has_geometry(const Kinematics& kin, std::string* why = nullptr);

  /// The wrist centre's position in the base frame for joint frames f [m]. RT-safe.
  Vector3 wrist_centre(const JointFrames& f) const noexcept { return f.T[5].apply(c6); }
  /// The three distances at the joint frames f. RT-safe.
  SingularityDistances distances(const JointFrames& f) const noexcept;
  /// The branch bits (ik.hpp: shoulder back 1, elbow down 2, wrist flip 4) of
  /// the configuration q whose frames are f. RT-safe.
  int branch_of(const JointFrames& f, const VectorJ& q) const noexcept;
};

}  // namespace densort
