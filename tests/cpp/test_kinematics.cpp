// Tests of the kinematics (kinematics.hpp), the closed-form and numerical
// inverse kinematics (closed_form_ik.hpp, numerical_ik.hpp): KDL's forward
// kinematics and finite differences as independent references (Pinocchio's
// are in tests/python/test_kinematics.py), every branch round-tripped, each
// failure reason, and the real-time property of every per-cycle call.
#include <gtest/gtest.h>

#include <functional>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <random>

#include "alloc_counter.hpp"
#include "densort/closed_form_ik.hpp"
#include "densort/error.hpp"
#include "densort/kinematics.hpp"
#include "densort/numerical_ik.hpp"

using namespace densort;

namespace {

const std::string kData = DENSORT_DATA_DIR;

RobotModel vp6242() { return load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml"); }

/// The VP6242 with every joint free over (-pi, pi]: all 8 branches exist.
RobotModel wide_open() {
  RobotModel m = vp6242();
  for (int i = 0; i < m.n; ++i) m.drive[i].q_min = -M_PI, m.drive[i].q_max = M_PI;
  return m;
}

VectorJ random_in(std::mt19937& g, const VectorJ& lo, const VectorJ& hi) {
  VectorJ v(lo.size());
  for (int i = 0; i < lo.size(); ++i) v(i) = std::uniform_real_distribution<double>(lo(i), hi(i))(g);
  return v;
}

Transform a_tool() {
  Transform T;
  T.R = Eigen::AngleAxisd(0.4, Vector3(1, 2, 3).normalized()).toRotationMatrix();
  T.p = Vector3(0.01, -0.02, 0.12);
  return T;
}

double pose_distance(const Transform& a, const Transform& b) {
  return (a.p - b.p).norm() + rotation_error(a.R, b.R).norm();
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no exception)";
}

Transform from_kdl(const KDL::Frame& F) {
  Transform T;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) T.R(r, c) = F.M(r, c);
  T.p = Vector3(F.p.x(), F.p.y(), F.p.z());
  return T;
}

// KDL 1.5.1's Segment ignores a joint offset at q = 0 (its tip frame is stored
// as pose(0)^-1 f_tip), while a DH table's theta is q + offset: the reference
// chain carries no offsets and is evaluated at q + offset (as in test_dynamics.cpp).
KDL::Chain strip_offsets(const KDL::Chain& in, VectorJ& offset) {
  KDL::Chain out;
  offset = VectorJ::Zero(in.getNrOfJoints());
  int j = 0;
  for (unsigned s = 0; s < in.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = in.getSegment(s);
    if (seg.getJoint().getType() == KDL::Joint::RotZ) {
      const KDL::Rotation R = seg.getJoint().pose(0.0).M;
      offset(j++) = std::atan2(R(1, 0), R(0, 0));
      out.addSegment(KDL::Segment(seg.getName(), KDL::Joint(seg.getJoint().getName(), KDL::Joint::RotZ),
                                  seg.getFrameToTip(), seg.getInertia()));
    } else {
      if (seg.getJoint().getType() != KDL::Joint::Fixed) ++j;
      out.addSegment(seg);
    }
  }
  return out;
}

/// The numerical solver without a time limit: the tests' answers do not depend on the machine's load.
NumericalIkOptions untimed(int restarts = 200) {
  NumericalIkOptions o;
  o.time_budget = 0;
  o.max_restarts = restarts;
  return o;
}

}  // namespace

// ---------------------------------------------------------------- forward kinematics
TEST(Kinematics, EveryFrameMatchesKdl) {
  for (const std::string file : {"vp6242.urdf", "vp6242_thesis_dh.yaml", "vp6242_public_dh.yaml"}) {
    const RobotModel m = file == "vp6242.urdf" ? vp6242() : load_robot(kData + "/" + file);
    Kinematics kin(m);
    VectorJ offset;
    const KDL::Chain reference = strip_offsets(m.chain, offset);
    KDL::ChainFkSolverPos_recursive fk(reference);
    std::mt19937 g(3);
    for (int k = 0; k < 50; ++k) {
      const VectorJ q = random_in(g, m.q_min(), m.q_max());
      KDL::JntArray kq(m.n);
      for (int i = 0; i < m.n; ++i) kq(i) = q(i) + offset(i);
      for (unsigned s = 0; s < m.chain.getNrOfSegments(); ++s) {
        KDL::Frame F;
        ASSERT_GE(fk.JntToCart(kq, F, s + 1), 0);
        const int idx = kin.frame_index(m.chain.getSegment(s).getName());
        EXPECT_LE(pose_distance(kin.frame(q, idx), from_kdl(F)), 1e-13) << file << " frame " << s;
      }
      KDL::Frame F;
      fk.JntToCart(kq, F);
      EXPECT_LE(pose_distance(kin.flange(q), from_kdl(F)), 1e-13) << file;
    }
  }
}

TEST(Kinematics, ToolFrameIsFlangeTimesTool) {
  const Transform tool = a_tool();
  Kinematics kin(vp6242(), tool);
  std::mt19937 g(4);
  for (int k = 0; k < 20; ++k) {
    const VectorJ q = random_in(g, kin.model().q_min(), kin.model().q_max());
    EXPECT_LE(pose_distance(kin.forward(q), kin.flange(q) * tool), 1e-14);
    EXPECT_LE(pose_distance(kin.frame(q, kin.frame_index("tool")), kin.forward(q)), 1e-15);
    EXPECT_LE(pose_distance(kin.frame(q, kin.frame_index("base")), Transform()), 0.0);
  }
  const std::string e = error_of([&] { kin.frame_index("wrist"); });
  EXPECT_NE(e.find("unknown frame 'wrist'"), std::string::npos) << e;
  EXPECT_NE(e.find("link3"), std::string::npos) << e;
}

TEST(Kinematics, NonRigidToolIsRefusedNamingTheField) {
  Transform bad = a_tool();
  bad.R(0, 0) += 1e-6;  // not orthonormal
  std::string e = error_of([&] { Kinematics(vp6242(), bad); });
  EXPECT_EQ(e.rfind("tool: not a rigid transform", 0), 0u) << e;
  Transform mirror;
  mirror.R(2, 2) = -1;  // orthonormal, det -1
  e = error_of([&] { Kinematics(vp6242(), mirror); });
  EXPECT_NE(e.find("det R = -1"), std::string::npos) << e;
  Transform nan = a_tool();
  nan.p.x() = NAN;
  e = error_of([&] { Kinematics(vp6242(), nan); });
  EXPECT_NE(e.find("NaN"), std::string::npos) << e;
  Transform ok = a_tool();
  ok.R(0, 0) += 5e-11;  // within 1e-9
  EXPECT_EQ(error_of([&] { Kinematics(vp6242(), ok); }), "(no exception)");
  // ConfigError is a std::invalid_argument and a densort::Error
  try {
    Kinematics(vp6242(), bad);
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("tool"), std::string::npos);
  }
}

// ---------------------------------------------------------------- Jacobian, J̇q̇
TEST(Kinematics, JacobianIsTheDerivativeOfTheToolPose) {
  Kinematics kin(vp6242(), a_tool());
  std::mt19937 g(5);
  const double h = 1e-6;
  for (int k = 0; k < 30; ++k) {
    const VectorJ q = random_in(g, kin.model().q_min(), kin.model().q_max());
    Jacobian J;
    kin.jacobian(q, J);
    ASSERT_EQ(J.cols(), 6);
    const Transform T = kin.forward(q);
    for (int i = 0; i < 6; ++i) {
      VectorJ qp = q, qm = q;
      qp(i) += h, qm(i) -= h;
      const Transform Tp = kin.forward(qp), Tm = kin.forward(qm);
      const Vector3 v = (Tp.p - Tm.p) / (2 * h);
      const Vector3 w = (rotation_vector(Tp.R * T.R.transpose()) - rotation_vector(Tm.R * T.R.transpose())) / (2 * h);
      EXPECT_LE((J.block<3, 1>(0, i) - v).norm(), 1e-8);
      EXPECT_LE((J.block<3, 1>(3, i) - w).norm(), 1e-8);
    }
  }
}

TEST(Kinematics, JdotQdotIsTheDerivativeOfJQdot) {
  // d/dt (J(q(t)) qd) at qdd = 0 along q(t) = q + t qd: central differences, 1e-7
  for (const bool dh : {false, true}) {
    Kinematics kin(dh ? load_robot(kData + "/vp6242_thesis_dh.yaml") : vp6242(), a_tool());
    std::mt19937 g(6);
    const double h = 1e-5;
    for (int k = 0; k < 30; ++k) {
      const VectorJ q = random_in(g, kin.model().q_min(), kin.model().q_max());
      const VectorJ qd = random_in(g, VectorJ::Constant(6, -2), VectorJ::Constant(6, 2));
      Jacobian Jp, Jm;
      kin.jacobian(q + h * qd, Jp);
      kin.jacobian(q - h * qd, Jm);
      const Vector6 fd = (Jp * qd - Jm * qd) / (2 * h);
      EXPECT_LE((kin.jdot_qdot(q, qd) - fd).norm(), 1e-7) << k;
    }
  }
}

TEST(Kinematics, ManipulabilityIsTheProductOfSingularValues) {
  Kinematics kin(vp6242());
  std::mt19937 g(7);
  for (int k = 0; k < 20; ++k) {
    const VectorJ q = random_in(g, kin.model().q_min(), kin.model().q_max());
    Jacobian J;
    kin.jacobian(q, J);
    const Eigen::MatrixXd Jx = J;
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jx);
    EXPECT_NEAR(kin.manipulability(q), svd.singularValues().prod(), 1e-14);
  }
  VectorJ q = VectorJ::Zero(6);
  q(2) = 0.5;  // q5 = 0: the wrist singular
  EXPECT_LE(kin.manipulability(q), 1e-15);
  Kinematics planar(load_robot(kData + "/planar2.yaml"));
  VectorJ q2(2);
  q2 << 0.3, 0.8;
  // planar 2R: sqrt(det(J^T J)) = a1 a2 |sin q2| on the translational rows plus the rotational ones
  Jacobian J2;
  planar.jacobian(q2, J2);
  const Eigen::MatrixXd J2x = J2;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd2(J2x);
  EXPECT_NEAR(planar.manipulability(q2), svd2.singularValues().prod(), 1e-14);
}

// ---------------------------------------------------------------- geometry and singularities
TEST(SphericalArm, TheVp6242HasItAndOthersAreRefused) {
  std::string why;
  EXPECT_TRUE(SphericalArm::has_geometry(Kinematics(vp6242()), &why)) << why;
  EXPECT_TRUE(SphericalArm::has_geometry(Kinematics(load_robot(kData + "/vp6242_thesis_dh.yaml")), &why)) << why;
  EXPECT_TRUE(SphericalArm::has_geometry(Kinematics(load_robot(kData + "/vp6242_public_dh.yaml")), &why)) << why;
  std::string e = error_of([] { ClosedFormIk ik(Kinematics(load_robot(kData + "/planar2.yaml"))); });
  EXPECT_NE(e.find("needs 6 joints"), std::string::npos) << e;
  RobotModel off = vp6242();
  off.joint_origin[5].p.x() += 0.01;  // joint 6 1 cm off the wrist centre
  e = error_of([&] { ClosedFormIk ik{Kinematics(off)}; });
  EXPECT_NE(e.find("axis 6 must pass through the meeting point"), std::string::npos) << e;
  EXPECT_NE(e.find("off by 0.01"), std::string::npos) << e;
  RobotModel skew = vp6242();
  skew.joint_origin[2].R = Eigen::AngleAxisd(0.01, Vector3::UnitX()).toRotationMatrix() * skew.joint_origin[2].R;
  e = error_of([&] { ClosedFormIk ik{Kinematics(skew)}; });
  EXPECT_NE(e.find("axes 2 and 3 must be parallel"), std::string::npos) << e;
}

TEST(SphericalArm, DistancesMeanWhatTheySay) {
  ClosedFormIk ik{Kinematics(vp6242())};
  const SphericalArm& a = ik.geometry();
  // the VP6242's numbers, derived from the URDF: a3 = 75 mm, d4 = 210 mm, no lateral offset
  EXPECT_NEAR(a.L2, 0.21, 1e-15);
  EXPECT_NEAR(a.L3, std::hypot(0.075, 0.21), 1e-15);
  EXPECT_NEAR(a.d_off, 0.0, 1e-15);
  VectorJ q(6);
  q << 0.3, 0.4, 1.2, 0.5, 0.25, -0.7;
  SingularityDistances d = ik.distances(q);
  EXPECT_NEAR(d.wrist, 0.25, 1e-12);  // |q5|
  // elbow: the wrist centre's distance from the plane of axes 2, 3 is L3 |sin(q3 - q3*)|, q3* = atan(75/210)
  EXPECT_NEAR(d.elbow, a.L3 * std::abs(std::sin(1.2 - std::atan2(0.075, 0.21))), 1e-12);
  // shoulder: the wrist centre's distance from axis 1 (x in the arm's plane)
  JointFrames f;
  ik.kinematics().frames(q, f);
  const Vector3 c = a.wrist_centre(f);
  EXPECT_NEAR(d.shoulder, std::hypot(c.x(), c.y()), 1e-12);
  q(4) = -2.0;
  EXPECT_NEAR(ik.distances(q).wrist, M_PI - 2.0, 1e-12);  // folded into [0, pi/2]
  q(2) = std::atan2(0.075, 0.21);
  EXPECT_LE(ik.distances(q).elbow, 1e-15);
}

// ---------------------------------------------------------------- closed form
TEST(ClosedFormIk, AllEightBranchesRoundTripAndAreLabelled) {
  ClosedFormIk ik{Kinematics(wide_open(), a_tool())};
  std::mt19937 g(8);
  const VectorJ lo = VectorJ::Constant(6, -3.1), hi = VectorJ::Constant(6, 3.1);
  int total = 0;
  for (int k = 0; k < 500; ++k) {
    const VectorJ q = random_in(g, lo, hi);
    const Transform T = ik.kinematics().forward(q);
    ClosedFormIk::Base base[ClosedFormIk::kMaxBase];
    IkStatus why;
    double detail;
    const int n = ik.base_solutions(T, q, base, &why, &detail);
    ASSERT_EQ(n, 8) << k;
    int seen = 0;
    for (int b = 0; b < n; ++b) {
      EXPECT_LE(pose_distance(ik.kinematics().forward(base[b].q), T), 2e-10);
      EXPECT_EQ(ik.branch_of(base[b].q), base[b].branch) << ik_branch::name(base[b].branch);
      seen |= 1 << base[b].branch;
    }
    EXPECT_EQ(seen, 0xff);  // each of the 8 once
    IkSolutions all;
    ik.solve_all(T, q, all);
    bool found = false;
    for (int s = 0; s < all.count; ++s) found |= (all.q[s] - q).cwiseAbs().maxCoeff() < 1e-9;
    EXPECT_TRUE(found) << k;
    total += all.count;
  }
  EXPECT_GE(total, 8 * 500);
}

TEST(ClosedFormIk, RandomPosesWithinTheLimitsRoundTrip) {
  ClosedFormIk ik{Kinematics(vp6242(), a_tool())};
  const RobotModel& m = ik.kinematics().model();
  std::mt19937 g(9);
  int branches[8] = {};
  for (int k = 0; k < 20000; ++k) {
    const VectorJ q = random_in(g, m.q_min(), m.q_max());
    const Transform T = ik.kinematics().forward(q);
    const IkResult r = ik.solve(T, q);
    ASSERT_TRUE(r.ok()) << k << " " << to_string(r.status);
    EXPECT_LE((r.q - q).cwiseAbs().maxCoeff(), 1e-8) << k;  // the nearest to the seed is q itself
    EXPECT_LE(r.position_error, 1e-10);
    EXPECT_LE(r.rotation_error, 1e-10);
    EXPECT_EQ(r.branch, ik.branch_of(q));
    ++branches[r.branch];
    // from another seed: some solution, within the limits, with the residual
    const IkResult r2 = ik.solve(T, random_in(g, m.q_min(), m.q_max()));
    ASSERT_TRUE(r2.ok());
    EXPECT_TRUE(((r2.q - m.q_min()).minCoeff() >= -1e-12) && ((m.q_max() - r2.q).minCoeff() >= -1e-12));
    EXPECT_LE(pose_distance(ik.kinematics().forward(r2.q), T), 2e-10);
  }
  // within the VP6242's limits (q3 >= 20 deg, past the elbow singularity at 19.65 deg): front-up and back-down
  EXPECT_GT(branches[0] + branches[4], 0);
  EXPECT_GT(branches[3] + branches[7], 0);
  EXPECT_EQ(branches[1] + branches[2] + branches[5] + branches[6], 0);
}

TEST(ClosedFormIk, WristSingularPoseKeepsTheSeedsQ4) {
  ClosedFormIk ik{Kinematics(vp6242())};
  VectorJ q(6);
  q << 0.2, 0.3, 1.0, 0.4, 0.0, 0.9;  // q5 = 0: only q4 + q6 defined
  const Transform T = ik.kinematics().forward(q);
  VectorJ seed = q;
  seed(3) = -0.5;
  const IkResult r = ik.solve(T, seed);
  ASSERT_TRUE(r.ok()) << to_string(r.status);
  EXPECT_NEAR(r.q(3), -0.5, 1e-12);
  EXPECT_NEAR(r.q(3) + r.q(5), q(3) + q(5), 1e-9);
  EXPECT_LE(r.position_error + r.rotation_error, 1e-10);
}

TEST(ClosedFormIk, EachFailureHasItsReason) {
  ClosedFormIk ik{Kinematics(vp6242())};
  const VectorJ seed = VectorJ::Constant(6, 0.5);
  Transform far;
  far.p = Vector3(2.0, 0, 0.5);
  IkResult r = ik.solve(far, seed);
  EXPECT_EQ(r.status, IkStatus::kUnreachable);
  // the wrist centre (2, 0, 0.43) is this far beyond the stretched arm from axis 2 (0, 0, 0.28)
  EXPECT_NEAR(r.detail, std::hypot(2.0, 0.43 - 0.28) - 0.21 - std::hypot(0.075, 0.21), 1e-12);
  // joint limits: joint 1 narrowed to +-0.1 rad, a wrist centre at azimuth 1 rad (front) or 1 - pi (back)
  RobotModel narrow = vp6242();
  narrow.drive[0].q_min = -0.1, narrow.drive[0].q_max = 0.1;
  ClosedFormIk ik_narrow{Kinematics(narrow)};
  VectorJ q(6);
  q << 1.0, 0.3, 1.2, 0.2, 0.6, 0.1;
  r = ik_narrow.solve(ik.kinematics().forward(q), seed);
  EXPECT_EQ(r.status, IkStatus::kJointLimits);
  EXPECT_EQ(r.joint, 0);
  EXPECT_NEAR(r.detail, 0.9, 1e-9);  // 1.0 against the limit 0.1
  // singular: the wrist centre 5 mm from axis 1, every branch 5 mm from the shoulder singularity
  IkOptions o;
  o.min_distance.shoulder = 0.01;
  q << 0.0, 0.0, 0.35, 0.0, 0.7, 0.0;  // the wrist centre 1.5 mm from axis 1
  for (int it = 0; it < 20; ++it) {    // Newton on q2 for a 5 mm shoulder distance
    const double d0 = ik.distances(q).shoulder;
    VectorJ qh = q;
    qh(1) += 1e-7;
    q(1) -= (d0 - 0.005) / ((ik.distances(qh).shoulder - d0) / 1e-7);
  }
  ASSERT_NEAR(ik.distances(q).shoulder, 0.005, 1e-9);
  r = ik.solve(ik.kinematics().forward(q), q, o);
  EXPECT_EQ(r.status, IkStatus::kSingular);
  EXPECT_EQ(r.singularity, Singularity::kShoulder);
  EXPECT_NEAR(r.detail, 0.005, 1e-9);
  EXPECT_TRUE(ik.solve(ik.kinematics().forward(q), q).ok());  // without the threshold it solves
  // bad input
  Transform T = ik.kinematics().forward(seed);
  VectorJ nan = seed;
  nan(2) = NAN;
  EXPECT_EQ(ik.solve(T, nan).status, IkStatus::kNotFinite);
  Transform sheared = T;
  sheared.R(0, 1) += 1e-6;
  EXPECT_EQ(ik.solve(sheared, seed).status, IkStatus::kNotRigid);
  Pose p = to_pose(T);
  p.w *= 1.0 + 2e-6, p.x *= 1.0 + 2e-6, p.y *= 1.0 + 2e-6, p.z *= 1.0 + 2e-6;
  EXPECT_EQ(ik.solve(p, seed).status, IkStatus::kNotUnitQuaternion);
  p = to_pose(T);
  p.w *= 1.0 + 5e-7, p.x *= 1.0 + 5e-7, p.y *= 1.0 + 5e-7, p.z *= 1.0 + 5e-7;  // within 1e-6: accepted
  EXPECT_TRUE(ik.solve(p, seed).ok());
  p.p.y() = INFINITY;
  EXPECT_EQ(ik.solve(p, seed).status, IkStatus::kNotFinite);
  EXPECT_EQ(ik.solve(T, VectorJ::Zero(5)).status, IkStatus::kWrongSize);
}

// ---------------------------------------------------------------- numerical
TEST(NumericalIk, AgreesWithTheClosedForm) {
  const Kinematics kin(vp6242(), a_tool());
  ClosedFormIk cf{kin};
  NumericalIk num{kin, untimed()};
  std::mt19937 g(10);
  const VectorJ lo = kin.model().q_min(), hi = kin.model().q_max();
  for (int k = 0; k < 300; ++k) {
    const VectorJ q = random_in(g, lo, hi);
    const Transform T = kin.forward(q);
    const IkResult r = num.solve(T, random_in(g, lo, hi));
    ASSERT_TRUE(r.ok()) << k << " " << to_string(r.status);
    EXPECT_LE(r.position_error, 1e-10);
    EXPECT_LE(r.rotation_error, 1e-10);
    // the numerical solution is one of the closed form's (the same point, 2 pi equivalents aside)
    IkSolutions all;
    cf.solve_all(T, r.q, all);
    double best = INFINITY;
    for (int s = 0; s < all.count; ++s) best = std::min(best, (all.q[s] - r.q).cwiseAbs().maxCoeff());
    EXPECT_LE(best, 1e-6) << k;
    EXPECT_EQ(r.branch, cf.branch_of(r.q));
  }
}

TEST(NumericalIk, ServesOtherArms) {
  for (const std::string file : {"vp6242_public_dh.yaml", "planar2.yaml"}) {
    const Kinematics kin(load_robot(kData + "/" + file));
    NumericalIk num{kin, untimed()};
    std::mt19937 g(11);
    int ok = 0;
    for (int k = 0; k < 100; ++k) {
      const VectorJ q = random_in(g, kin.model().q_min(), kin.model().q_max());
      const IkResult r = num.solve(kin.forward(q), random_in(g, kin.model().q_min(), kin.model().q_max()));
      ok += r.ok();
      if (r.ok()) EXPECT_LE(pose_distance(kin.forward(r.q), kin.forward(q)), 2e-10);
    }
    EXPECT_EQ(ok, 100) << file;
  }
}

TEST(NumericalIk, EachFailureHasItsReason) {
  const Kinematics kin(vp6242());
  const VectorJ seed = VectorJ::Constant(6, 0.5);
  NumericalIk num{kin, untimed()};
  Transform far;
  far.p = Vector3(2.0, 0, 0.5);
  IkResult r = num.solve(far, seed);
  EXPECT_EQ(r.status, IkStatus::kUnreachable);
  EXPECT_GT(r.detail, 1.0);  // beyond the reach bound by more than a metre
  Transform near_far;        // within the reach bound (a sum of link lengths, 0.69 m), still out of reach (0.63 m)
  near_far.p = Vector3(0.0, 0.0, 0.155 + 0.66);
  ASSERT_LT((near_far.p - kin.model().joint_origin[0].p).norm(), kin.reach());
  r = NumericalIk(kin, untimed(20)).solve(near_far, seed);  // every restart runs: not "out of time"
  EXPECT_EQ(r.status, IkStatus::kUnreachable) << to_string(r.status);
  RobotModel narrow = vp6242();
  narrow.drive[0].q_min = -0.1, narrow.drive[0].q_max = 0.1;
  NumericalIk num_narrow{Kinematics(narrow), untimed(30)};
  VectorJ q(6);
  q << 1.0, 0.3, 1.2, 0.2, 0.6, 0.1;
  r = num_narrow.solve(kin.forward(q), VectorJ::Zero(6).cwiseMax(narrow.q_min()).cwiseMin(narrow.q_max()));
  EXPECT_EQ(r.status, IkStatus::kJointLimits) << to_string(r.status);
  EXPECT_EQ(r.joint, 0);
  NumericalIkOptions picky = untimed(10);
  picky.min_manipulability = 1.0;  // more than any configuration has (about 0.01 m^3 at most)
  NumericalIk num_picky{kin, picky};
  r = num_picky.solve(kin.forward(q), seed);
  EXPECT_EQ(r.status, IkStatus::kSingular);
  EXPECT_GT(r.detail, 0.0);
  EXPECT_LT(r.detail, 1.0);
  NumericalIkOptions hasty;
  hasty.max_iterations = 1;
  hasty.time_budget = 1e-9;
  NumericalIk num_hasty{kin, hasty};
  r = num_hasty.solve(kin.forward(q), -seed);
  EXPECT_EQ(r.status, IkStatus::kNotConverged);
  EXPECT_GT(r.detail, 0.0);
  EXPECT_EQ(num.solve(kin.forward(q), VectorJ::Zero(3)).status, IkStatus::kWrongSize);
  EXPECT_NE(error_of([&] {
              NumericalIk(kin, NumericalIkOptions{10, 5, 1e-3, 1e-6});
            }).find("tolerance"),
            std::string::npos);
}

// ---------------------------------------------------------------- real time
TEST(RealTime, KinematicsAndIkAllocateNothing) {
  const Kinematics kin(vp6242(), a_tool());
  ClosedFormIk cf{kin};
  NumericalIk num{kin};
  VectorJ q(6), qd(6);
  q << 0.3, 0.2, 1.1, -0.4, 0.8, 0.2;
  qd << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  const Transform T = kin.forward(q);
  const VectorJ seed = q + VectorJ::Constant(6, 0.05);
  Jacobian J;
  JointFrames f;
  IkSolutions all;
  double sink = 0;
  test::AllocationCounter c;
  for (int k = 0; k < 50; ++k) {
    sink += kin.forward(q).p.x() + kin.flange(q).p.y() + kin.frame(q, 3).p.z();
    kin.frames(q, f);
    kin.jacobian(q, J);
    sink += J(0, 0) + kin.jdot_qdot(q, qd)(1) + kin.manipulability(q);
    sink += cf.distances(q).wrist + cf.branch_of(q);
    const IkResult r = cf.solve(T, seed);
    cf.solve_all(T, seed, all);
    const IkResult rp = cf.solve(to_pose(T), seed);
    const IkResult rn = num.solve(T, seed);
    sink += r.q(0) + all.count + rp.q(1) + rn.q(2);
  }
  EXPECT_EQ(c.count(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}
