// Tests of the robot model and its dynamics: the dissertation's worked example
// (§2.3), textbook identities, and KDL / kdl_parser as independent references.
#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>
#include <functional>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <sstream>

#include <cmath>
#include <fstream>
#include <random>

#include "alloc_counter.hpp"
#include "densort/dynamics.hpp"
#include "densort/robot_model.hpp"

using namespace densort;

namespace {

const std::string kData = DENSORT_DATA_DIR;

RobotModel vp6242() { return load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml"); }
RobotModel thesis_dh() { return load_robot(kData + "/vp6242_thesis_dh.yaml"); }
RobotModel planar2() { return load_robot(kData + "/planar2.yaml"); }

VectorJ random_in(std::mt19937& g, const VectorJ& lo, const VectorJ& hi) {
  VectorJ v(lo.size());
  for (int i = 0; i < lo.size(); ++i) v(i) = std::uniform_real_distribution<double>(lo(i), hi(i))(g);
  return v;
}
VectorJ random_sym(std::mt19937& g, int n, double a) {
  return random_in(g, VectorJ::Constant(n, -a), VectorJ::Constant(n, a));
}

KDL::JntArray to_kdl(const VectorJ& v) {
  KDL::JntArray a(v.size());
  for (int i = 0; i < v.size(); ++i) a(i) = v(i);
  return a;
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

// KDL 1.5.1's ChainIdSolver_RNE / ChainDynParam mishandle a Joint offset
// (their result at q differs from the zero-offset chain at q + offset, which
// must be the same robot). The reference chain therefore carries no offsets and
// is evaluated at q + offset; Offsets.AreAJointAngleShift checks densort itself.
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

}  // namespace

// §2.3, Tables 2.1–2.2: D2.rne([pi/2 0],[1 2],[3 4]) = [0.7779 0.1974].
TEST(WorkedExample, InverseDynamicsMatchesDissertation) {
  Dynamics d(planar2());
  VectorJ q(2), qd(2), qdd(2), tau(2);
  q << M_PI / 2, 0;
  qd << 1, 2;
  qdd << 3, 4;
  d.inverse_dynamics(q, qd, qdd, tau);
  EXPECT_NEAR(tau(0), 0.777865, 1e-6);
  EXPECT_NEAR(tau(1), 0.197365, 1e-6);
}

// Eq. 2.14: M11 = 0.134695 + 0.063 cos q2, M12 = 0.014695 + 0.0315 cos q2, M22 = 0.014695.
TEST(WorkedExample, MassMatrixMatchesEq214) {
  Dynamics d(planar2());
  for (double q2 : {-2.5, -1.0, 0.0, 0.3, 1.2, 2.9}) {
    VectorJ q(2);
    q << 0.7, q2;
    MatrixJ M(2, 2);
    d.mass_matrix(q, M);
    EXPECT_NEAR(M(0, 0), 0.134695 + 0.063 * std::cos(q2), 1e-12);
    EXPECT_NEAR(M(0, 1), 0.014695 + 0.0315 * std::cos(q2), 1e-12);
    EXPECT_NEAR(M(1, 0), M(0, 1), 1e-15);
    EXPECT_NEAR(M(1, 1), 0.014695, 1e-12);
  }
}

class Identities : public ::testing::TestWithParam<std::string> {};

// rne(q,qd,qdd) = M qdd + rne(q,qd,0);  M = M^T > 0;  fd(q,qd,id(q,qd,qdd)) = qdd.
TEST_P(Identities, HoldOnRandomStates) {
  Dynamics d(GetParam() == "urdf" ? vp6242() : thesis_dh());
  const int n = d.dof();
  std::mt19937 g(42);
  const VectorJ lo = d.model().q_min(), hi = d.model().q_max();
  VectorJ tau(n), tau0(n), qdd2(n);
  MatrixJ M(n, n);
  for (int k = 0; k < 1000; ++k) {
    const VectorJ q = random_in(g, lo, hi), qd = random_sym(g, n, 3.0), qdd = random_sym(g, n, 10.0);
    d.inverse_dynamics(q, qd, qdd, tau);
    d.inverse_dynamics(q, qd, VectorJ::Zero(n), tau0);
    d.mass_matrix(q, M);
    const VectorJ rhs = M * qdd + tau0;
    ASSERT_LE((tau - rhs).norm(), 1e-10 * std::max(1.0, tau.norm())) << "k=" << k;
    ASSERT_LE((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-14);
    ASSERT_GT(Eigen::SelfAdjointEigenSolver<MatrixJ>(M).eigenvalues().minCoeff(), 0.0);
    ASSERT_TRUE(d.forward_dynamics(q, qd, tau, qdd2));
    ASSERT_LE((qdd2 - qdd).norm(), 1e-9 * std::max(1.0, qdd.norm())) << "k=" << k;
  }
}
INSTANTIATE_TEST_SUITE_P(Models, Identities, ::testing::Values("urdf", "thesis_dh"));

// KDL's own solvers on the chain the model came from: tau, M, G, C.
class AgainstKdl : public ::testing::TestWithParam<std::string> {};
TEST_P(AgainstKdl, TauMassGravityCoriolis) {
  const std::string which = GetParam();
  const RobotModel model = which == "urdf" ? vp6242() : which == "planar2" ? planar2() : thesis_dh();
  Dynamics d(model);
  const int n = d.dof();
  const KDL::Vector grav(model.gravity.x(), model.gravity.y(), model.gravity.z());
  VectorJ offset;
  const KDL::Chain ref = strip_offsets(model.chain, offset);
  KDL::ChainIdSolver_RNE id(ref, grav);
  KDL::ChainDynParam dp(ref, grav);
  std::mt19937 g(7);
  KDL::Wrenches f_ext(model.chain.getNrOfSegments(), KDL::Wrench::Zero());
  for (int k = 0; k < 200; ++k) {
    const VectorJ q = random_in(g, model.q_min(), model.q_max()), qd = random_sym(g, n, 3.0),
                  qdd = random_sym(g, n, 10.0);
    VectorJ tau(n), fric(n), grav_d(n), cor(n);
    MatrixJ M(n, n);
    d.inverse_dynamics(q, qd, qdd, tau);
    d.friction(qd, fric);
    d.mass_matrix(q, M);
    d.gravity(q, grav_d);
    d.coriolis(q, qd, cor);
    KDL::JntArray t_k(n), g_k(n), c_k(n);
    KDL::JntSpaceInertiaMatrix M_k(n);
    const KDL::JntArray kq = to_kdl(q + offset);
    ASSERT_GE(id.CartToJnt(kq, to_kdl(qd), to_kdl(qdd), f_ext, t_k), 0);
    ASSERT_GE(dp.JntToMass(kq, M_k), 0);
    ASSERT_GE(dp.JntToGravity(kq, g_k), 0);
    ASSERT_GE(dp.JntToCoriolis(kq, to_kdl(qd), c_k), 0);
    for (int i = 0; i < n; ++i) {
      const double rotor = model.drive[i].reflected_inertia();
      EXPECT_NEAR(tau(i) - rotor * qdd(i) - fric(i), t_k(i), 1e-9) << which << " joint " << i;
      EXPECT_NEAR(grav_d(i), g_k(i), 1e-9);
      EXPECT_NEAR(cor(i), c_k(i), 1e-9);
      for (int j = 0; j < n; ++j) EXPECT_NEAR(M(i, j) - (i == j ? rotor : 0.0), M_k(i, j), 1e-9);
    }
  }
}
INSTANTIATE_TEST_SUITE_P(Models, AgainstKdl, ::testing::Values("urdf", "planar2", "thesis_dh"));

// chain_of (what an unpickled model carries) is the model again: read back by
// model_from_chain it gives the same dynamics, and KDL's own solvers on it
// agree with KDL on the chain the model was loaded from (offsets stripped).
class ChainOf : public ::testing::TestWithParam<std::string> {};
TEST_P(ChainOf, IsTheModelAgain) {
  const RobotModel model = GetParam() == "urdf" ? vp6242() : thesis_dh();
  const int n = model.n;
  const KDL::Chain rebuilt = chain_of(model);
  ASSERT_EQ(static_cast<int>(rebuilt.getNrOfJoints()), n);
  const RobotModel back =
      model_from_chain(rebuilt, std::vector<JointDrive>(model.drive.begin(), model.drive.begin() + n), model.gravity,
                       model.name, model.source);
  Dynamics a(model), b(back);
  VectorJ offset;
  const KDL::Chain ref = strip_offsets(model.chain, offset);
  const KDL::Vector grav(model.gravity.x(), model.gravity.y(), model.gravity.z());
  KDL::ChainDynParam dp_ref(ref, grav), dp_new(rebuilt, grav);
  std::mt19937 g(11);
  for (int k = 0; k < 100; ++k) {
    const VectorJ q = random_in(g, model.q_min(), model.q_max()), qd = random_sym(g, n, 2), qdd = random_sym(g, n, 5);
    VectorJ ta(n), tb(n);
    a.inverse_dynamics(q, qd, qdd, ta);
    b.inverse_dynamics(q, qd, qdd, tb);
    EXPECT_LE((ta - tb).norm(), 1e-12);
    EXPECT_LE((a.forward_kinematics(q).p - b.forward_kinematics(q).p).norm(), 1e-14);
    KDL::JntSpaceInertiaMatrix M_ref(n), M_new(n);
    ASSERT_GE(dp_ref.JntToMass(to_kdl(q + offset), M_ref), 0);
    ASSERT_GE(dp_new.JntToMass(to_kdl(q), M_new), 0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) EXPECT_NEAR(M_ref(i, j), M_new(i, j), 1e-9) << i << "," << j;
  }
}
INSTANTIATE_TEST_SUITE_P(Models, ChainOf, ::testing::Values("urdf", "thesis_dh"));

// A joint offset is only a shift of the joint angle: theta = q + offset.
TEST(Offsets, AreAJointAngleShift) {
  const RobotModel with = thesis_dh();
  VectorJ offset;
  const KDL::Chain bare = strip_offsets(with.chain, offset);
  ASSERT_GT(offset.cwiseAbs().maxCoeff(), 1.0);
  const RobotModel without = model_from_chain(bare, std::vector<JointDrive>(with.drive.begin(), with.drive.begin() + 6),
                                              with.gravity, "bare", "test");
  Dynamics a(with), b(without);
  std::mt19937 g(5);
  for (int k = 0; k < 100; ++k) {
    const VectorJ q = random_sym(g, 6, 3), qd = random_sym(g, 6, 2), qdd = random_sym(g, 6, 5);
    VectorJ ta(6), tb(6);
    a.inverse_dynamics(q, qd, qdd, ta);
    b.inverse_dynamics(q + offset, qd, qdd, tb);
    EXPECT_LE((ta - tb).norm(), 1e-12);
  }
}

// densort reads URDFs with urdfdom directly; kdl_parser is the reference.
TEST(Urdf, OwnReaderMatchesKdlParser) {
  KDL::Tree tree;
  ASSERT_TRUE(kdl_parser::treeFromFile(kData + "/vp6242.urdf", tree));
  KDL::Chain ref;
  ASSERT_TRUE(tree.getChain("base_link", "flange", ref));
  const RobotModel mine = vp6242();
  const RobotModel theirs = model_from_chain(ref, std::vector<JointDrive>(mine.drive.begin(), mine.drive.begin() + 6),
                                             mine.gravity, "ref", "kdl_parser");
  Dynamics a(mine), b(theirs);
  std::mt19937 g(3);
  for (int k = 0; k < 100; ++k) {
    const VectorJ q = random_in(g, mine.q_min(), mine.q_max()), qd = random_sym(g, 6, 2), qdd = random_sym(g, 6, 5);
    VectorJ ta(6), tb(6);
    a.inverse_dynamics(q, qd, qdd, ta);
    b.inverse_dynamics(q, qd, qdd, tb);
    EXPECT_LE((ta - tb).norm(), 1e-12);
    const Transform Ta = a.forward_kinematics(q), Tb = b.forward_kinematics(q);
    EXPECT_LE((Ta.p - Tb.p).norm(), 1e-14);
  }
}

// docs/model.md: the public DH reproduces the URDF when q_DH = (q1, -q2, -q3, q4, -q5, q6).
TEST(Urdf, PublicDhAgreesOnFlangePose) {
  Dynamics urdf(vp6242());
  Dynamics dh(load_robot(kData + "/vp6242_public_dh.yaml"));
  std::mt19937 g(11);
  VectorJ sign(6);
  sign << 1, -1, -1, 1, -1, 1;
  // The DH flange frame differs from the URDF's by a constant rotation C.
  const VectorJ q0 = VectorJ::Zero(6);
  const Matrix3 C = dh.forward_kinematics(q0).R.transpose() * urdf.forward_kinematics(q0).R;
  for (int k = 0; k < 1000; ++k) {
    const VectorJ q = random_in(g, VectorJ::Constant(6, -M_PI), VectorJ::Constant(6, M_PI));
    const VectorJ q_dh = q.cwiseProduct(sign);
    const Transform Tu = urdf.forward_kinematics(q), Td = dh.forward_kinematics(q_dh);
    ASSERT_LE((Tu.p - Td.p).norm(), 1e-12) << "k=" << k;
    ASSERT_LE((Tu.R - Td.R * C).cwiseAbs().maxCoeff(), 1e-12) << "k=" << k;
  }
  // And the published dimensions: arm straight up, flange at 280+210+210+70 mm, x = -75 mm.
  const Transform T0 = urdf.forward_kinematics(q0);
  EXPECT_NEAR(T0.p.z(), 0.770, 1e-12);
  EXPECT_NEAR(T0.p.x(), -0.075, 1e-12);
}

// docs/model.md: gravity at joint 2 of about 12 N m with the arm horizontal.
TEST(Vp6242, GravityAtJoint2Horizontal) {
  Dynamics d(vp6242());
  VectorJ q = VectorJ::Zero(6), g(6);
  q(1) = M_PI / 2;
  d.gravity(q, g);
  EXPECT_GT(std::abs(g(1)), 10.0);
  EXPECT_LT(std::abs(g(1)), 16.0);
  q(1) = 0;
  d.gravity(q, g);  // straight up: only the small offsets of links 3-4 load joint 2
  EXPECT_LT(std::abs(g(1)), 3.0);
}

TEST(Vp6242, PayloadAddsItsGravityAndRestores) {
  Dynamics d(vp6242());
  VectorJ q = VectorJ::Zero(6), g0(6), g1(6), g2(6);
  q(1) = M_PI / 2;
  d.gravity(q, g0);
  RigidBody p;
  p.m = 1.0;
  {
    test::AllocationCounter c;
    d.set_payload(p);
    d.gravity(q, g1);
    EXPECT_EQ(c.count(), 0) << "set_payload must not allocate";
  }
  // A 1 kg point mass at the flange, 0.77 - 0.28 = 0.49 m from joint 2 when horizontal.
  EXPECT_NEAR(std::abs(g1(1) - g0(1)), 9.81 * 0.49, 1e-9);
  d.set_payload(RigidBody{});
  d.gravity(q, g2);
  EXPECT_LE((g2 - g0).norm(), 1e-12);
}

TEST(RealTime, CyclicMethodsAllocateNothing) {
  Dynamics d(vp6242());
  VectorJ q = VectorJ::Constant(6, 0.3), qd = VectorJ::Constant(6, 0.1), qdd = VectorJ::Constant(6, 0.2), out(6);
  MatrixJ M(6, 6);
  test::AllocationCounter c;
  for (int k = 0; k < 100; ++k) {
    d.inverse_dynamics(q, qd, qdd, out);
    d.mass_matrix(q, M);
    d.gravity(q, out);
    d.coriolis(q, qd, out);
    d.nonlinear_effects(q, qd, out);
    EXPECT_TRUE(d.forward_dynamics(q, qd, qdd, out));
    (void)d.forward_kinematics(q);
  }
  EXPECT_EQ(c.count(), 0);
}

// ---------------------------------------------------------------- bad input
TEST(BadInput, MissingFile) {
  const std::string e = error_of([] { load_robot("/nonexistent/robot.urdf", kData + "/vp6242_drive.yaml"); });
  EXPECT_NE(e.find("/nonexistent/robot.urdf"), std::string::npos) << e;
  EXPECT_NE(e.find("cannot open"), std::string::npos) << e;
  const std::string e2 = error_of([] { load_robot(kData + "/vp6242.urdf", "/nonexistent/drive.yaml"); });
  EXPECT_NE(e2.find("/nonexistent/drive.yaml"), std::string::npos) << e2;
}

TEST(BadInput, MalformedXmlAndYaml) {
  const std::string x = write_temp("bad.urdf", "<robot name='x'><link name='a'></robot");
  EXPECT_NE(error_of([&] { load_robot(x, kData + "/vp6242_drive.yaml"); }).find("bad.urdf: malformed URDF"),
            std::string::npos);
  const std::string y = write_temp("bad.yaml", "name: x\nlinks: [ {a: 1, d: \n");
  const std::string e = error_of([&] { load_robot(y); });
  EXPECT_NE(e.find("bad.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("malformed YAML"), std::string::npos) << e;
}

TEST(BadInput, UnknownLinkNames) {
  const std::string e =
      error_of([] { load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml", "base_link", "tool0"); });
  EXPECT_NE(e.find("unknown tip link 'tool0'"), std::string::npos) << e;
  const std::string e2 =
      error_of([] { load_robot(kData + "/vp6242.urdf", kData + "/vp6242_drive.yaml", "world", "flange"); });
  EXPECT_NE(e2.find("unknown base link 'world'"), std::string::npos) << e2;
}

TEST(BadInput, WrongLengthDhRows) {
  const std::string y =
      write_temp("short.yaml",
                 "name: x\nlinks:\n  - {a: 1, d: 0, alpha: 0, mass: 1, com: [0, 0], inertia: [1,1,1,0,0,0]}\n"
                 "drive: {joints: [{gear_ratio: 1, torque_constant: 1, position_limits_deg: [-1, 1]}]}\n");
  const std::string e = error_of([&] { load_robot(y); });
  EXPECT_NE(e.find("short.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("links[0].com"), std::string::npos) << e;
  EXPECT_NE(e.find("expected 3 numbers, got 2"), std::string::npos) << e;
  const std::string y2 = write_temp(
      "noalpha.yaml", "name: x\nlinks:\n  - {a: 1, d: 0, mass: 1, com: [0, 0, 0], inertia: [1,1,1,0,0,0]}\n");
  EXPECT_NE(error_of([&] { load_robot(y2); }).find("links[0].alpha': missing"), std::string::npos);
  // A drive file with the wrong number of joints.
  const std::string d =
      write_temp("drive5.yaml",
                 "joints:\n" + std::string("  - {gear_ratio: 1, torque_constant: 1, position_limits_deg: [-1, 1]}\n") +
                     "  - {gear_ratio: 1, torque_constant: 1, position_limits_deg: [-1, 1]}\n");
  const std::string e3 = error_of([&] { load_robot(kData + "/vp6242.urdf", d); });
  EXPECT_NE(e3.find("drive5.yaml"), std::string::npos) << e3;
  EXPECT_NE(e3.find("6 joints but the drive file lists 2"), std::string::npos) << e3;
}

TEST(BadInput, NegativeMassAndNonPhysicalInertia) {
  std::ifstream in(kData + "/vp6242.urdf");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string xml = ss.str();
  std::string neg = xml;
  neg.replace(neg.find("<mass value=\"2.5\"/>"), 19, "<mass value=\"-2.5\"/>");
  const std::string e = error_of([&] { load_robot(write_temp("neg.urdf", neg), kData + "/vp6242_drive.yaml"); });
  EXPECT_NE(e.find("neg.urdf: link 'link2' <inertial> <mass>: mass must be >= 0"), std::string::npos) << e;
  const std::string y =
      write_temp("tri.yaml",
                 "name: x\nlinks:\n  - {a: 1, d: 0, alpha: 0, mass: 1, com: [0, 0, 0], inertia: [1, 1, 5, 0, 0, 0]}\n"
                 "drive: {joints: [{gear_ratio: 1, torque_constant: 1, position_limits_deg: [-1, 1]}]}\n");
  const std::string e2 = error_of([&] { load_robot(y); });
  EXPECT_NE(e2.find("tri.yaml: field 'links[0].inertia'"), std::string::npos) << e2;
  EXPECT_NE(e2.find("triangle inequality"), std::string::npos) << e2;
  const std::string y3 =
      write_temp("negI.yaml",
                 "name: x\nlinks:\n  - {a: 1, d: 0, alpha: 0, mass: 1, com: [0, 0, 0], inertia: [-1, 1, 1, 0, 0, 0]}\n"
                 "drive: {joints: [{gear_ratio: 1, torque_constant: 1, position_limits_deg: [-1, 1]}]}\n");
  EXPECT_NE(error_of([&] { load_robot(y3); }).find("not positive semi-definite"), std::string::npos);
  const std::string y4 =
      write_temp("gear.yaml",
                 "name: x\nlinks:\n  - {a: 1, d: 0, alpha: 0, mass: 1, com: [0, 0, 0], inertia: [1, 1, 1, 0, 0, 0]}\n"
                 "drive: {joints: [{gear_ratio: -3, torque_constant: 1, position_limits_deg: [-1, 1]}]}\n");
  const std::string e4 = error_of([&] { load_robot(y4); });
  EXPECT_NE(e4.find("gear_ratio' must be > 0"), std::string::npos) << e4;
}
