// densort/rigid_body.hpp — inertial parameters of one rigid body.
//
// A body is (m, c, I_c): mass m [kg], centre of mass c [m] and the inertia
// tensor I_c [kg m^2] about the centre of mass, both expressed in the frame the
// body is attached to. This is the parametrisation of Craig (2005) §6.3 and of
// the dissertation's Table 2.2 / App. A ("I about link COG").
#pragma once

#include <string>

#include "densort/types.hpp"

namespace densort {

struct RigidBody {
  double m = 0.0;                 ///< mass [kg]
  Vector3 c = Vector3::Zero();    ///< centre of mass in the body frame [m]
  Matrix3 I_c = Matrix3::Zero();  ///< inertia about the COM, body-frame axes [kg m^2]

  /// Solid cylinder along the local z axis (densort's inertia estimate, docs/model.md):
  /// Izz = m r^2 / 2, Ixx = Iyy = m (3 r^2 + h^2) / 12.
  static RigidBody cylinder(double m, const Vector3& c, double r, double h);

  /// The same body expressed in another frame; T maps body-frame coordinates
  /// to the new frame (x_new = R x + p). I_c rotates as R I_c R^T.
  RigidBody transformed(const Transform& T) const;

  /// The union of two bodies expressed in the same frame (parallel-axis theorem,
  /// Craig eq. 6.25). Allocation-free; used to attach a payload at run time.
  static RigidBody combine(const RigidBody& a, const RigidBody& b);

  /// Spatial inertia about the frame origin, Featherstone (2008) eq. 2.63,
  /// ordering [angular; linear]:  [[I_c + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]].
  Matrix6 spatial() const;

  /// Throws std::invalid_argument naming `what` if the body is not physical:
  /// m < 0 or non-finite, I_c not symmetric, a negative principal moment, or a
  /// principal moment larger than the sum of the other two (triangle inequality).
  void validate(const std::string& what) const;
};

}  // namespace densort
