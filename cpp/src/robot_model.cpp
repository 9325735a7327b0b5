#include "densort/robot_model.hpp"
#include "densort/error.hpp"

#include <urdf_parser/urdf_parser.h>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "yaml_util.hpp"

namespace densort {

namespace {

Transform from_kdl(const KDL::Frame& F) {
  Transform T;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) T.R(r, c) = F.M(r, c);
  T.p = Vector3(F.p.x(), F.p.y(), F.p.z());
  return T;
}

Vector3 from_kdl(const KDL::Vector& v) { return {v.x(), v.y(), v.z()}; }

/// A KDL RigidBodyInertia (stored about the frame origin) as (m, c, I_c).
RigidBody from_kdl(const KDL::RigidBodyInertia& I) {
  RigidBody b;
  b.m = I.getMass();
  b.c = from_kdl(I.getCOG());
  const KDL::RotationalInertia Io = I.getRotationalInertia();
  Matrix3 I_o;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) I_o(r, c) = Io.data[3 * r + c];
  const Matrix3 C = skew(b.c);
  b.I_c = I_o - b.m * C * C.transpose();  // parallel-axis theorem, back to the COM
  return b;
}

/// A rotation taking the z axis onto the unit vector a (Rodrigues).
Matrix3 rotation_z_to(const Vector3& a) {
  const Vector3 z(0, 0, 1);
  const Vector3 v = z.cross(a);
  const double c = z.dot(a);
  if (v.norm() < 1e-12) {
    if (c > 0) return Matrix3::Identity();
    Matrix3 R = Matrix3::Identity();  // a = -z: half turn about x
    R(1, 1) = -1;
    R(2, 2) = -1;
    return R;
  }
  const Matrix3 V = skew(v);
  return Matrix3::Identity() + V + V * V * (1.0 / (1.0 + c));
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string extension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  return dot == std::string::npos ? "" : path.substr(dot + 1);
}

}  // namespace

VectorJ RobotModel::q_min() const {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = drive[i].q_min;
  return v;
}
VectorJ RobotModel::q_max() const {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = drive[i].q_max;
  return v;
}
VectorJ RobotModel::qd_max() const {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = drive[i].qd_max;
  return v;
}
VectorJ RobotModel::qdd_max() const {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = drive[i].qdd_max;
  return v;
}
VectorJ RobotModel::tau_max() const {
  VectorJ v(n);
  for (int i = 0; i < n; ++i) v(i) = drive[i].torque_max();
  return v;
}
std::vector<std::string> RobotModel::joint_names() const {
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) out.push_back(drive[i].name);
  return out;
}

void RobotModel::validate() const {
  if (n < 1 || n > kMaxJoints)
    throw ConfigError(source + ": the chain has " + std::to_string(n) + " revolute joints; densort supports 1.." +
                      std::to_string(kMaxJoints));
  if (!gravity.allFinite()) throw ConfigError(source + ": field 'gravity' must be finite");
  for (int i = 0; i < n; ++i) {
    link[i].validate(source + ": link " + std::to_string(i + 1));
    drive[i].validate(source + ": joint " + std::to_string(i + 1) + " (" + drive[i].name + ")");
  }
}

RobotModel RobotModel::scaled(const VectorJ& mass_scale) const {
  if (mass_scale.size() != n) throw ConfigError("mass_scale must have one factor per joint");
  RobotModel out = *this;
  for (int i = 0; i < n; ++i) {
    if (!(std::isfinite(mass_scale(i)) && mass_scale(i) >= 0))
      throw ConfigError("mass_scale[" + std::to_string(i) + "] must be finite and >= 0");
    out.link[i].m *= mass_scale(i);
    out.link[i].I_c *= mass_scale(i);
  }
  return out;
}

RobotModel model_from_chain(const KDL::Chain& chain, const std::vector<JointDrive>& drives, const Vector3& gravity,
                            const std::string& name, const std::string& source) {
  RobotModel m;
  m.name = name;
  m.source = source;
  m.chain = chain;
  m.gravity = gravity;
  // T_acc: from the current joint frame (or the base, k = -1) to the parent
  // frame of the segment being read.
  Transform T_acc;
  int k = -1;
  for (unsigned s = 0; s < chain.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = chain.getSegment(s);
    const KDL::Joint& jnt = seg.getJoint();
    const Transform f_tip = from_kdl(seg.getFrameToTip());
    const RigidBody body_tip = from_kdl(seg.getInertia());  // in the segment's tip frame
    if (jnt.getType() == KDL::Joint::Fixed) {
      const Transform T_tip = T_acc * from_kdl(seg.pose(0.0));
      if (k >= 0) m.link[k] = RigidBody::combine(m.link[k], body_tip.transformed(T_tip));
      T_acc = T_tip;
      continue;
    }
    const bool revolute = jnt.getType() == KDL::Joint::RotAxis || jnt.getType() == KDL::Joint::RotX ||
                          jnt.getType() == KDL::Joint::RotY || jnt.getType() == KDL::Joint::RotZ;
    if (!revolute)
      throw ConfigError(source + ": joint '" + jnt.getName() + "': only revolute and fixed joints are supported");
    if (k + 1 >= kMaxJoints)
      throw ConfigError(source + ": more than " + std::to_string(kMaxJoints) + " revolute joints");
    // Q: a frame on the axis with z along it. The joint is Q RotZ(q + offset) Q^-1.
    Transform Q;
    Q.R = rotation_z_to(from_kdl(jnt.JointAxis()).normalized());
    Q.p = from_kdl(jnt.JointOrigin());
    const Transform P0 = Q.inverse() * from_kdl(jnt.pose(0.0)) * Q;  // = RotZ(offset)
    const double offset = std::atan2(P0.R(1, 0), P0.R(0, 0));
    const Transform P1 = Q.inverse() * from_kdl(jnt.pose(1.0)) * Q;  // must be RotZ(1 + offset)
    if ((P1.R - rot_z(1.0 + offset)).cwiseAbs().maxCoeff() > 1e-9)
      throw ConfigError(source + ": joint '" + jnt.getName() + "': a joint scale other than 1 is not supported");
    ++k;
    Transform Roff;
    Roff.R = rot_z(offset);
    m.joint_origin[k] = T_acc * Q * Roff;
    // Link frame -> segment tip frame is constant (the rotation commutes with
    // RotZ): (Q RotZ(off) RotZ(q))^-1 * Q RotZ(q + off) Q^-1 * f_tip = Q^-1 f_tip.
    const Transform E_tip = Q.inverse() * f_tip;
    m.link[k] = body_tip.transformed(E_tip);
    T_acc = E_tip;
  }
  m.n = k + 1;
  m.flange = T_acc;
  if (static_cast<int>(drives.size()) != m.n)
    throw ConfigError(source + ": the robot has " + std::to_string(m.n) + " joints but " +
                      std::to_string(drives.size()) + " drive entries were given");
  for (int i = 0; i < m.n; ++i) m.drive[i] = drives[i];
  m.validate();
  return m;
}

namespace {

KDL::Frame to_kdl(const Transform& T) {
  KDL::Frame F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F.M(r, c) = T.R(r, c);
  F.p = KDL::Vector(T.p.x(), T.p.y(), T.p.z());
  return F;
}

/// (m, c, I_c) as KDL's RigidBodyInertia (KDL takes the inertia about the COM).
KDL::RigidBodyInertia to_kdl(const RigidBody& b) {
  const Matrix3& I = b.I_c;
  return KDL::RigidBodyInertia(b.m, KDL::Vector(b.c.x(), b.c.y(), b.c.z()),
                               KDL::RotationalInertia(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2)));
}

}  // namespace

KDL::Chain chain_of(const RobotModel& m) {
  KDL::Chain chain;
  chain.addSegment(KDL::Segment("base", KDL::Joint("base_fixed", KDL::Joint::Fixed), to_kdl(m.joint_origin[0])));
  for (int i = 0; i < m.n; ++i) {
    const Transform tip = i + 1 < m.n ? m.joint_origin[i + 1] : m.flange;  // in frame i
    // KDL keeps a segment's inertia in its tip frame
    chain.addSegment(KDL::Segment(m.drive[i].name + "_link", KDL::Joint(m.drive[i].name, KDL::Joint::RotZ), to_kdl(tip),
                                  to_kdl(m.link[i].transformed(tip.inverse()))));
  }
  return chain;
}

namespace {

/// The URDF, parsed once (urdfdom), with what densort needs checked and named:
/// the links, the joint types, finite non-negative masses, physical inertias.
urdf::ModelInterfaceSharedPtr parse_checked_urdf(const std::string& path, const std::string& base_link,
                                                 const std::string& tip_link) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(read_text(path));
  if (!model) throw ConfigError(path + ": malformed URDF (urdfdom could not parse it)");
  if (!model->getLink(base_link)) throw ConfigError(path + ": unknown base link '" + base_link + "'");
  if (!model->getLink(tip_link)) throw ConfigError(path + ": unknown tip link '" + tip_link + "'");
  for (urdf::LinkConstSharedPtr l = model->getLink(tip_link); l && l->name != base_link; l = l->getParent()) {
    if (!l->parent_joint)
      throw ConfigError(path + ": link '" + tip_link + "' does not descend from '" + base_link + "'");
    const urdf::JointConstSharedPtr& j = l->parent_joint;
    if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS) {
      const Vector3 axis(j->axis.x, j->axis.y, j->axis.z);
      if (axis.norm() < 1e-9) throw ConfigError(path + ": joint '" + j->name + "' <axis>: zero axis");
    } else if (j->type != urdf::Joint::FIXED) {
      throw ConfigError(path + ": joint '" + j->name + "': only revolute, continuous and fixed are supported");
    }
    if (l->inertial) {
      const urdf::Inertial& in = *l->inertial;
      const std::string where = path + ": link '" + l->name + "' <inertial>";
      if (!std::isfinite(in.mass) || in.mass < 0) {
        std::ostringstream s;
        s << where << " <mass>: mass must be >= 0 kg (got " << in.mass << ")";
        throw ConfigError(s.str());
      }
      RigidBody b;
      b.m = in.mass;
      b.I_c << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      b.validate(where + " <inertia>");  // symmetric positive semidefinite, triangle inequalities
    }
  }
  return model;
}

}  // namespace

KDL::Chain chain_from_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link) {
  const urdf::ModelInterfaceSharedPtr model = parse_checked_urdf(path, base_link, tip_link);
  KDL::Tree tree;
  if (!kdl_parser::treeFromUrdfModel(*model, tree)) throw ConfigError(path + ": kdl_parser could not build a tree");
  KDL::Chain chain;
  if (!tree.getChain(base_link, tip_link, chain))
    throw ConfigError(path + ": no chain from '" + base_link + "' to '" + tip_link + "'");
  return chain;
}

namespace {

RobotModel load_urdf(const std::string& path, const std::string& drive_file, const std::string& base,
                     const std::string& tip) {
  // parsed once (urdfdom), converted by kdl_parser
  const urdf::ModelInterfaceSharedPtr model = parse_checked_urdf(path, base, tip);
  KDL::Tree tree;
  KDL::Chain chain;
  if (!kdl_parser::treeFromUrdfModel(*model, tree) || !tree.getChain(base, tip, chain))
    throw ConfigError(path + ": kdl_parser could not build the chain '" + base + "' -> '" + tip + "'");
  if (drive_file.empty()) throw ConfigError(path + ": a URDF model needs a drive file");
  const auto drives = load_drive_file(drive_file, static_cast<int>(chain.getNrOfJoints()));
  return model_from_chain(chain, drives, Vector3(0, 0, -9.81), model->getName(), path);
}

RobotModel load_dh(const std::string& path, const std::string& drive_file) {
  using namespace detail;
  const YAML::Node root = yaml_load_file(path);
  if (!root.IsMap()) yaml_fail(path, "(top level)", "expected a mapping");
  const std::string name = yaml_string(root, "name", path, "name", false, "robot");
  const std::string conv = yaml_string(root, "convention", path, "convention", false, "standard_dh");
  if (conv != "standard_dh")
    yaml_fail(path, "convention", "only 'standard_dh' is supported (got '" + conv + "')", &root);
  Vector3 g(0, 0, -9.81);
  if (root["gravity"]) {
    const auto gv = yaml_vector(root, "gravity", path, "gravity", 3);
    g = Vector3(gv[0], gv[1], gv[2]);
  }
  const YAML::Node links = root["links"];
  if (!links || !links.IsSequence() || links.size() == 0) yaml_fail(path, "links", "expected a non-empty list", &root);
  KDL::Chain chain;
  for (std::size_t i = 0; i < links.size(); ++i) {
    const YAML::Node L = links[i];
    const std::string f = "links[" + std::to_string(i) + "].";
    if (!L.IsMap()) yaml_fail(path, "links[" + std::to_string(i) + "]", "expected a mapping", &L);
    const double a = yaml_double(L, "a", path, f + "a");
    const double d = yaml_double(L, "d", path, f + "d");
    const double alpha = yaml_double(L, "alpha", path, f + "alpha");
    const double offset = yaml_double(L, "offset", path, f + "offset", false, 0.0);
    // direction -1: the table's joint variable is the negative of the robot's
    // (theta = offset - q), e.g. a DH table whose joint variables are another
    // tool's (App. A's toolbox angles) used with densort's native angles.
    const double direction = yaml_double(L, "direction", path, f + "direction", false, 1.0);
    if (direction != 1.0 && direction != -1.0) yaml_fail(path, f + "direction", "must be 1 or -1", &L);
    RigidBody b;
    b.m = yaml_double(L, "mass", path, f + "mass");
    const auto c = yaml_vector(L, "com", path, f + "com", 3);
    b.c = Vector3(c[0], c[1], c[2]);
    const auto I = yaml_vector(L, "inertia", path, f + "inertia (ixx iyy izz ixy ixz iyz)", 6);
    b.I_c << I[0], I[3], I[4], I[3], I[1], I[5], I[4], I[5], I[2];
    if (b.m < 0) {
      std::ostringstream s;
      s << "mass must be >= 0 kg (got " << b.m << ")";
      yaml_fail(path, f + "mass", s.str(), &L);
    }
    b.validate(path + ": field '" + f + "inertia'");
    const std::string lname = yaml_string(L, "name", path, f + "name", false, "link" + std::to_string(i + 1));
    chain.addSegment(KDL::Segment(
        lname,
        direction > 0 ? KDL::Joint("joint" + std::to_string(i + 1), KDL::Joint::RotZ, 1.0, offset)
                      // a rotation by q about -z is RotZ(-q): theta = offset - q
                      : KDL::Joint("joint" + std::to_string(i + 1), KDL::Vector::Zero(), KDL::Vector(0, 0, -1),
                                   KDL::Joint::RotAxis, 1.0, -offset),
        KDL::Frame::DH(a, alpha, d, 0.0),
        KDL::RigidBodyInertia(
            b.m, KDL::Vector(b.c.x(), b.c.y(), b.c.z()),
            KDL::RotationalInertia(b.I_c(0, 0), b.I_c(1, 1), b.I_c(2, 2), b.I_c(0, 1), b.I_c(0, 2), b.I_c(1, 2)))));
  }
  std::vector<JointDrive> drives;
  const int nj = static_cast<int>(links.size());
  if (!drive_file.empty()) {
    drives = load_drive_file(drive_file, nj);
  } else if (root["drive"]) {
    drives = parse_drive_node(root["drive"], path + ": drive", nj);
  } else {
    yaml_fail(path, "drive", "no drive file given and no inline 'drive:' section", &root);
  }
  return model_from_chain(chain, drives, g, name, path);
}

}  // namespace

RobotModel load_robot(const std::string& robot_file, const std::string& drive_file, const std::string& base_link,
                      const std::string& tip_link) {
  const std::string ext = extension(robot_file);
  if (ext == "urdf" || ext == "xml") return load_urdf(robot_file, drive_file, base_link, tip_link);
  if (ext == "yaml" || ext == "yml") return load_dh(robot_file, drive_file);
  throw ConfigError(robot_file + ": unknown model format (expected .urdf or a .yaml DH table)");
}

}  // namespace densort
