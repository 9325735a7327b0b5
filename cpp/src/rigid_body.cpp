#include "densort/rigid_body.hpp"
#include "densort/error.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace densort {

RigidBody RigidBody::cylinder(double m, const Vector3& c, double r, double h) {
  RigidBody b;
  b.m = m;
  b.c = c;
  const double ixx = m * (3.0 * r * r + h * h) / 12.0;
  b.I_c = Vector3(ixx, ixx, 0.5 * m * r * r).asDiagonal();
  return b;
}

RigidBody RigidBody::transformed(const Transform& T) const {
  RigidBody b;
  b.m = m;
  b.c = T.apply(c);
  b.I_c = T.R * I_c * T.R.transpose();
  return b;
}

RigidBody RigidBody::combine(const RigidBody& a, const RigidBody& b) {
  RigidBody s;
  s.m = a.m + b.m;
  if (s.m <= 0.0) return s;
  s.c = (a.m * a.c + b.m * b.c) / s.m;
  // Parallel-axis theorem: I_about_s = I_c + m ([d]x [d]x^T), d = c - s.c.
  const Vector3 da = a.c - s.c, db = b.c - s.c;
  const Matrix3 Sa = skew(da), Sb = skew(db);
  s.I_c = a.I_c + a.m * Sa * Sa.transpose() + b.I_c + b.m * Sb * Sb.transpose();
  return s;
}

Matrix6 RigidBody::spatial() const {
  const Matrix3 C = skew(c);
  Matrix6 I6;
  I6.topLeftCorner<3, 3>() = I_c + m * C * C.transpose();
  I6.topRightCorner<3, 3>() = m * C;
  I6.bottomLeftCorner<3, 3>() = m * C.transpose();
  I6.bottomRightCorner<3, 3>() = m * Matrix3::Identity();
  return I6;
}

void RigidBody::validate(const std::string& what) const {
  auto fail = [&](const std::string& msg) { throw ConfigError(what + ": " + msg); };
  if (!std::isfinite(m)) fail("mass is not finite");
  if (m < 0.0) {
    std::ostringstream s;
    s << "mass must be >= 0 kg (got " << m << ")";
    fail(s.str());
  }
  if (!c.allFinite()) fail("centre of mass is not finite");
  if (!I_c.allFinite()) fail("inertia is not finite");
  const double scale = std::max(1e-12, I_c.cwiseAbs().maxCoeff());
  if ((I_c - I_c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) fail("inertia tensor is not symmetric");
  Eigen::SelfAdjointEigenSolver<Matrix3> es(I_c);
  const Vector3 ev = es.eigenvalues();
  const double tol = 1e-12 + 1e-9 * scale;
  std::ostringstream s;
  if (ev.minCoeff() < -tol) {
    s << "inertia tensor is not positive semi-definite (principal moments " << ev.transpose() << " kg m^2)";
    fail(s.str());
  }
  for (int i = 0; i < 3; ++i) {
    if (ev(i) > ev((i + 1) % 3) + ev((i + 2) % 3) + tol) {
      s << "inertia tensor violates the triangle inequality (principal moments " << ev.transpose()
        << " kg m^2): no rigid body has it";
      fail(s.str());
    }
  }
}

}  // namespace densort
