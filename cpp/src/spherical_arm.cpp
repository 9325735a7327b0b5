#include "densort/spherical_arm.hpp"

#include <cmath>
#include <sstream>

#include "densort/error.hpp"

namespace densort {

namespace {

constexpr double kTol = 1e-9;  // [m], or [rad] for products of unit vectors

/// One failed condition: the message, and the amount it fails by.
struct Check {
  std::ostringstream why;
  bool ok = true;
  void require(bool cond, const char* what, double value) {
    if (cond || !ok) return;
    ok = false;
    why.precision(3);
    why << what << " (off by " << value << ", allowed " << kTol << ")";
  }
};

/// The wrist centre: where axes 4 and 5 meet (their common normal's midpoint).
Vector3 meeting_point(const Vector3& p4, const Vector3& w4, const Vector3& p5, const Vector3& w5, double* gap) {
  const Vector3 w0 = p4 - p5;
  const double b = w4.dot(w5), d = w4.dot(w0), e = w5.dot(w0), den = 1.0 - b * b;
  const double t = (b * e - d) / den, u = (e - b * d) / den;
  const Vector3 P = p4 + t * w4, Q = p5 + u * w5;
  *gap = (P - Q).norm();
  return 0.5 * (P + Q);
}

void check_geometry(const Kinematics& kin, Check& c, SphericalArm* out) {
  const RobotModel& m = kin.model();
  c.require(m.n == 6, "the closed form needs 6 joints", std::abs(m.n - 6));
  if (!c.ok) return;
  JointFrames f;
  kin.frames(VectorJ::Zero(6), f);
  Vector3 w[6], r[6];
  for (int i = 0; i < 6; ++i) w[i] = f.axis(i), r[i] = f.origin(i);
  c.require(std::abs(w[0].dot(w[1])) <= kTol, "axis 1 must be perpendicular to axis 2", std::abs(w[0].dot(w[1])));
  c.require(w[1].cross(w[2]).norm() <= kTol, "axes 2 and 3 must be parallel", w[1].cross(w[2]).norm());
  c.require(std::abs(w[3].dot(w[4])) <= kTol, "axis 4 must be perpendicular to axis 5", std::abs(w[3].dot(w[4])));
  c.require(std::abs(w[4].dot(w[5])) <= kTol, "axis 5 must be perpendicular to axis 6", std::abs(w[4].dot(w[5])));
  c.require(w[3].cross(w[5]).norm() <= kTol, "axes 4 and 6 must be parallel at q = 0", w[3].cross(w[5]).norm());
  if (!c.ok) return;
  double gap = 0;
  const Vector3 centre = meeting_point(r[3], w[3], r[4], w[4], &gap);
  c.require(gap <= kTol, "axes 4 and 5 must meet (spherical wrist)", gap);
  const double off6 = (centre - r[5]).cross(w[5]).norm();
  c.require(off6 <= kTol, "axis 6 must pass through the meeting point of axes 4 and 5 (spherical wrist)", off6);
  if (!c.ok || !out) return;
  SphericalArm& a = *out;
  const Vector3 z = w[0], y = w[1], x = y.cross(z);
  a.R_f1.col(0) = x, a.R_f1.col(1) = y, a.R_f1.col(2) = z;
  a.r1 = r[0];
  a.d_off = y.dot(centre - r[0]);
  const Vector3 pa = r[1] - r[0], pb = r[2] - r[0], pc = centre - r[0];
  a.A[0] = x.dot(pa), a.A[1] = z.dot(pa);
  a.B[0] = x.dot(pb), a.B[1] = z.dot(pb);
  a.C[0] = x.dot(pc), a.C[1] = z.dot(pc);
  a.L2 = std::hypot(a.B[0] - a.A[0], a.B[1] - a.A[1]);
  a.L3 = std::hypot(a.C[0] - a.B[0], a.C[1] - a.B[1]);
  c.require(a.L2 > 1e-6, "axis 3 must be off axis 2 (link 2 of nonzero length)", a.L2);
  c.require(a.L3 > 1e-6, "the wrist centre must be off axis 3", a.L3);
  a.s3 = w[2].dot(w[1]) > 0 ? 1.0 : -1.0;
  a.c6 = f.T[5].inverse().apply(centre);
  const Vector3 ez(0, 0, 1);
  const Matrix3& R5 = m.joint_origin[4].R;
  const Vector3 g = R5.transpose() * ez, n6 = m.joint_origin[5].R * ez, h = (R5 * ez).cross(ez);
  a.sigma = g.dot(n6) > 0 ? 1.0 : -1.0;
  a.psi_h = std::atan2(h.y(), h.x());
}

}  // namespace

const char* to_string(Singularity s) noexcept {
  switch (s) {
    case Singularity::kNone: return "none";
    case Singularity::kWrist: return "wrist";
    case Singularity::kElbow: return "elbow";
    case Singularity::kShoulder: return "shoulder";
  }
  return "unknown";
}

Singularity closest_below(const SingularityDistances& d, const SingularityDistances& min) noexcept {
  Singularity which = Singularity::kNone;
  double worst = 1.0;  // distance / threshold
  auto consider = [&](double dist, double thr, Singularity s) {
    if (!(thr > 0.0)) return;
    const double ratio = dist / thr;
    if (ratio < worst) worst = ratio, which = s;
  };
  consider(d.wrist, min.wrist, Singularity::kWrist);
  consider(d.elbow, min.elbow, Singularity::kElbow);
  consider(d.shoulder, min.shoulder, Singularity::kShoulder);
  return which;
}

bool SphericalArm::has_geometry(const Kinematics& kin, std::string* why) {
  Check c;
  SphericalArm a;
  check_geometry(kin, c, &a);
  if (!c.ok && why) *why = c.why.str();
  return c.ok;
}

SphericalArm SphericalArm::from(const Kinematics& kin) {
  Check c;
  SphericalArm a;
  check_geometry(kin, c, &a);
  if (!c.ok)
    throw ConfigError(kin.model().source + ": model '" + kin.model().name +
                      "' has not the geometry of the closed-form inverse kinematics: " + c.why.str());
  return a;
}

SingularityDistances SphericalArm::distances(const JointFrames& f) const noexcept {
  SingularityDistances d;
  const Vector3 z4 = f.axis(3), z6 = f.axis(5);
  d.wrist = std::atan2(z4.cross(z6).norm(), std::abs(z4.dot(z6)));
  const Vector3 c = wrist_centre(f);
  const Vector3 z2 = f.axis(1), o2 = f.origin(1), o3 = f.origin(2);
  const Vector3 n_elbow = z2.cross(o3 - o2).normalized();
  d.elbow = std::abs(n_elbow.dot(c - o2));
  const Vector3 n_shoulder = f.axis(0).cross(z2).normalized();
  d.shoulder = std::abs(n_shoulder.dot(c - f.origin(0)));
  return d;
}

int SphericalArm::branch_of(const JointFrames& f, const VectorJ& q) const noexcept {
  const Vector3 c = wrist_centre(f);
  const Vector3 x = f.axis(1).cross(f.axis(0));  // F1's x once joint 1 has turned
  const bool back = x.dot(c - f.origin(0)) < 0;
  // y of (axis 3 - axis 2) x (c - axis 2), y along axis 2: the elbow's side of the line axis 2 -> c
  const double cross = (f.origin(2) - f.origin(1)).cross(c - f.origin(1)).dot(f.axis(1));
  const bool up = back ? cross < 0 : cross > 0;
  const bool flip = std::sin(q(4)) < 0;
  return (back ? 1 : 0) | (up ? 0 : 2) | (flip ? 4 : 0);
}

}  // namespace densort
