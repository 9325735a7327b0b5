// Bindings: RigidBody, JointDrive, RobotModel, Dynamics.
//
// RobotModel is the one model type of the Python API (Pinocchio's Model):
// load_robot, densort.vp6242() and the other factories return it, and
// Dynamics(model) is its workspace (Pinocchio's Data) with every algorithm,
// per state and in batch forms over N x n rows of states (roboticstoolbox's
// rne(Q, QD, QDD)). The factories once returned a Dynamics; the
// dynamics methods and `.model` still answer on a RobotModel, deprecated.
// Models, bodies, drives and workspaces print as tables and pickle.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <optional>

#include "bind_util.hpp"
#include "densort/dynamics.hpp"
#include "densort/robot_model.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

namespace {

constexpr double kDeg = 180.0 / M_PI;

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  return buf;
}

/// URDF roll-pitch-yaw [rad] of R = RotZ(yaw) RotY(pitch) RotX(roll).
Vector3 rpy(const Matrix3& R) {
  const double pitch = std::asin(std::max(-1.0, std::min(1.0, -R(2, 0))));
  return {std::atan2(R(2, 1), R(2, 2)), pitch, std::atan2(R(1, 0), R(0, 0))};
}

std::string frame_text(const Transform& T) {
  const Vector3 a = rpy(T.R) * kDeg + Vector3::Zero();  // + 0: no "-0.00"
  return format("xyz (%8.4f %8.4f %8.4f)  rpy (%7.2f %7.2f %7.2f)", T.p.x(), T.p.y(), T.p.z(), a.x(), a.y(), a.z());
}

/// A table like roboticstoolbox's print(robot): one row per joint with the
/// frame ^{i-1}T_i at q_i = 0, the limits, the link's mass and the gear.
std::string model_table(const RobotModel& r) {
  std::string s = format("RobotModel '%s': %d revolute joints, from %s\n", r.name.c_str(), r.n, r.source.c_str());
  s += " j  joint        frame ^{j-1}T_j at q_j = 0: xyz [m], rpy [deg]         q_min  q_max [deg]  qd_max [deg/s]"
       "  tau_max [N m]  mass [kg]  gear\n";
  for (int i = 0; i < r.n; ++i) {
    const JointDrive& d = r.drive[i];
    s += format("%2d  %-11.11s  %s  %7.1f %6.1f  %14.1f  %13.2f  %9.4f  %5.1f\n", i + 1, d.name.c_str(),
                frame_text(r.joint_origin[i]).c_str(), d.q_min * kDeg, d.q_max * kDeg, d.qd_max * kDeg, d.torque_max(),
                r.link[i].m, d.gear_ratio);
  }
  s += format("    flange       %s  (in frame %d)\n", frame_text(r.flange).c_str(), r.n);
  s += format("    gravity      (%.4g, %.4g, %.4g) m/s^2 in the base frame", r.gravity.x(), r.gravity.y(),
              r.gravity.z());
  return s;
}

std::string body_text(const RigidBody& b) {
  const Matrix3& I = b.I_c;
  return format(
      "RigidBody(mass=%.6g kg, com=[%.6g, %.6g, %.6g] m, inertia=[[%.6g, %.6g, %.6g], [%.6g, %.6g, %.6g], "
      "[%.6g, %.6g, %.6g]] kg m^2)",
      b.m, b.c.x(), b.c.y(), b.c.z(), I(0, 0), I(0, 1), I(0, 2), I(1, 0), I(1, 1), I(1, 2), I(2, 0), I(2, 1), I(2, 2));
}

// ----------------------------------------------------------------- pickling
// Every field by value: an unpickled model computes bit for bit what the
// original did. Its KDL chain is rebuilt from the data (chain_of).

py::tuple body_state(const RigidBody& b) { return py::make_tuple(b.m, to_numpy(b.c), to_numpy(b.I_c)); }

RigidBody body_from_state(const py::handle& t, const std::string& what) {
  const py::tuple s = t.cast<py::tuple>();
  if (s.size() != 3) throw py::value_error(what + ": expected (mass, com, inertia)");
  RigidBody b;
  b.m = s[0].cast<double>();
  b.c = to_vec3(s[1], "com");
  b.I_c = to_mat3(s[2], "inertia");
  b.validate(what);
  return b;
}

// (clang-format 14 reflows this macro differently on each run, so it is left as written)
// clang-format off
#define DENSORT_DRIVE_FIELDS(X) \
  X(gear_ratio) X(torque_constant) X(encoder_counts_per_deg) X(rotor_inertia) X(viscous_friction) \
  X(coulomb_friction) X(coulomb_smoothing) X(q_min) X(q_max) X(qd_max) X(qdd_max) X(current_max)
// clang-format on

py::dict drive_state(const JointDrive& d) {
  py::dict s;
  s["name"] = d.name;
#define X(f) s[#f] = d.f;
  DENSORT_DRIVE_FIELDS(X)
#undef X
  return s;
}

JointDrive drive_from_state(const py::handle& h) {
  const py::dict s = h.cast<py::dict>();
  JointDrive d;
  d.name = s["name"].cast<std::string>();
#define X(f) d.f = s[#f].cast<double>();
  DENSORT_DRIVE_FIELDS(X)
#undef X
  d.validate("unpickled joint '" + d.name + "'");
  return d;
}

constexpr int kModelStateVersion = 1;

py::dict model_state(const RobotModel& r) {
  py::dict s;
  s["version"] = kModelStateVersion;
  s["name"] = r.name;
  s["source"] = r.source;
  py::list origins, links, drives;
  for (int i = 0; i < r.n; ++i) {
    origins.append(transform_to_numpy(r.joint_origin[i]));
    links.append(body_state(r.link[i]));
    drives.append(drive_state(r.drive[i]));
  }
  s["joint_origin"] = origins;
  s["link"] = links;
  s["drive"] = drives;
  s["flange"] = transform_to_numpy(r.flange);
  s["gravity"] = to_numpy(r.gravity);
  return s;
}

RobotModel model_from_state(const py::dict& s) {
  if (!s.contains("version") || s["version"].cast<int>() != kModelStateVersion)
    throw py::value_error("RobotModel: unknown pickle version (this densort reads version " +
                          std::to_string(kModelStateVersion) + ")");
  RobotModel r;
  r.name = s["name"].cast<std::string>();
  r.source = s["source"].cast<std::string>();
  const py::list origins = s["joint_origin"], links = s["link"], drives = s["drive"];
  r.n = static_cast<int>(origins.size());
  if (r.n < 1 || r.n > kMaxJoints || links.size() != origins.size() || drives.size() != origins.size())
    throw py::value_error("RobotModel: the pickled joints, links and drives must be 1..6 and as many");
  for (int i = 0; i < r.n; ++i) {
    r.joint_origin[i] = transform_from_numpy(origins[i], "joint_origin");
    r.link[i] = body_from_state(links[i], r.source + ": link " + std::to_string(i + 1));
    r.drive[i] = drive_from_state(drives[i]);
  }
  r.flange = transform_from_numpy(s["flange"], "flange");
  r.gravity = to_vec3(s["gravity"], "gravity");
  r.validate();
  r.chain = chain_of(r);
  return r;
}

// ------------------------------------------------- the dynamics, per state and in batch

/// rows(Q) -> (N, n): f(q_k, ..., out_k) for each row k of the inputs.
template <int Inputs, class F>
RowMatrixXd batch(Dynamics& d, const std::array<const Rows*, Inputs>& in, const std::array<const char*, Inputs>& names,
                  F&& f) {
  const int n = d.dof();
  std::array<CArray, Inputs> a;
  a[0] = to_rows(*in[0], names[0], n);
  const py::ssize_t N = a[0].shape(0);
  for (int j = 1; j < Inputs; ++j) a[j] = to_rows(*in[j], names[j], n, N);
  RowMatrixXd out(N, n);
  std::array<VectorJ, Inputs> x;
  for (auto& v : x) v.resize(n);
  VectorJ y(n);
  for (py::ssize_t k = 0; k < N; ++k) {
    for (int j = 0; j < Inputs; ++j) row(a[j], k, x[j]);
    f(x, y, k);
    out.row(k) = y.transpose();
  }
  return out;
}

void deprecated(const std::string& what) {
  if (PyErr_WarnEx(PyExc_DeprecationWarning, what.c_str(), 1) < 0) throw py::error_already_set();
}

/// The Dynamics kept with a model for the deprecated calls (one per model, so
/// a payload set through it stays).
py::object workspace(py::object self) {
  py::dict attrs = self.attr("__dict__");
  if (!attrs.contains("_dynamics")) attrs["_dynamics"] = py::cast(Dynamics(self.cast<const RobotModel&>()));
  return attrs["_dynamics"];
}

// The API of the releases when densort.vp6242() returned a Dynamics: the
// methods answer on a RobotModel, warning.
constexpr const char* kDeprecatedMethods[] = {
    "inverse_dynamics",       "mass_matrix",      "coriolis",           "gravity",     "friction",
    "nonlinear_effects",      "forward_dynamics", "forward_kinematics", "set_payload", "mass_matrix_batch",
    "nonlinear_effects_batch"};

}  // namespace

void bind_model(py::module_& m) {
  py::class_<RigidBody>(m, "RigidBody", "Mass m [kg], COM c [m] and inertia about the COM I_c [kg m^2].")
      .def(py::init([](double mass, const Vec& com, const Mat& inertia) {
             RigidBody b;
             b.m = mass;
             b.c = to_vec3(com, "com");
             b.I_c = to_mat3(inertia, "inertia");
             b.validate("payload");
             return b;
           }),
           py::arg("mass"), py::arg("com"), py::arg("inertia"))
      .def_property_readonly("mass", [](const RigidBody& b) { return b.m; })
      .def_property_readonly("com", [](const RigidBody& b) -> Eigen::VectorXd { return b.c; })
      .def_property_readonly("inertia", [](const RigidBody& b) -> RowMatrixXd { return b.I_c; })
      .def("__repr__", &body_text)
      .def(py::pickle(&body_state, [](const py::tuple& t) { return body_from_state(t, "unpickled body"); }));

  py::class_<JointDrive>(m, "JointDrive",
                         "Drive-train parameters of one joint (dissertation Table 6.1; docs/model.md).")
      .def_readonly("name", &JointDrive::name)
      .def_readonly("gear_ratio", &JointDrive::gear_ratio, "G, motor turns per joint turn")
      .def_readonly("torque_constant", &JointDrive::torque_constant, "Kt, motor side [N m/A]")
      .def_readonly("encoder_counts_per_deg", &JointDrive::encoder_counts_per_deg)
      .def_readonly("rotor_inertia", &JointDrive::rotor_inertia, "Jm, motor side [kg m^2]")
      .def_readonly("viscous_friction", &JointDrive::viscous_friction, "b [N m s/rad]")
      .def_readonly("coulomb_friction", &JointDrive::coulomb_friction, "tau_c [N m]")
      .def_readonly("coulomb_smoothing", &JointDrive::coulomb_smoothing, "[rad/s]; 0 = sign()")
      .def_readonly("q_min", &JointDrive::q_min, "[rad]")
      .def_readonly("q_max", &JointDrive::q_max, "[rad]")
      .def_readonly("qd_max", &JointDrive::qd_max, "[rad/s]")
      .def_readonly("qdd_max", &JointDrive::qdd_max, "[rad/s^2]")
      .def_readonly("current_max", &JointDrive::current_max, "[A]")
      .def_property_readonly("torque_max", &JointDrive::torque_max, "G Kt i_max [N m]")
      .def("__repr__",
           [](const JointDrive& d) {
             return format(
                 "JointDrive('%s': G %.6g, Kt %.6g N m/A, Jm %.6g kg m^2, b %.6g N m s/rad, tau_c %.6g N m, "
                 "q [%.2f, %.2f] deg, qd_max %.2f deg/s, i_max %.6g A)",
                 d.name.c_str(), d.gear_ratio, d.torque_constant, d.rotor_inertia, d.viscous_friction,
                 d.coulomb_friction, d.q_min * kDeg, d.q_max * kDeg, d.qd_max * kDeg, d.current_max);
           })
      .def(py::pickle(&drive_state, [](const py::dict& s) { return drive_from_state(s); }));

  py::class_<RobotModel> model_class(
      m, "RobotModel", py::dynamic_attr(),
      "Kinematic and dynamic parameters of a serial arm (data only; compute with Dynamics(model)).");
  model_class.def_readonly("name", &RobotModel::name)
      .def_readonly("source", &RobotModel::source)
      .def_readonly("dof", &RobotModel::n)
      .def_property_readonly("joint_names", &RobotModel::joint_names)
      .def_property_readonly(
          "drives", [](const RobotModel& r) { return std::vector<JointDrive>(r.drive.begin(), r.drive.begin() + r.n); })
      .def_property_readonly(
          "links", [](const RobotModel& r) { return std::vector<RigidBody>(r.link.begin(), r.link.begin() + r.n); })
      .def_property_readonly(
          "q_min", [](const RobotModel& r) { return out(r.q_min()); }, "[rad]")
      .def_property_readonly(
          "q_max", [](const RobotModel& r) { return out(r.q_max()); }, "[rad]")
      .def_property_readonly(
          "qd_max", [](const RobotModel& r) { return out(r.qd_max()); }, "[rad/s]")
      .def_property_readonly(
          "tau_max", [](const RobotModel& r) { return out(r.tau_max()); }, "G Kt i_max [N m]")
      .def_property_readonly(
          "gravity_vector", [](const RobotModel& r) -> Eigen::VectorXd { return r.gravity; },
          "[m/s^2] in the base frame")
      .def(
          "scaled", [](const RobotModel& r, const Vec& s) { return r.scaled(to_vector(s, "mass_scale", r.n)); },
          py::arg("mass_scale"), "A copy with link i's mass and inertia scaled by mass_scale[i].")
      .def("__repr__", &model_table)
      .def(py::pickle([](const RobotModel& r) { return model_state(r); },
                      [](const py::dict& s) { return model_from_state(s); }))
      .def_property_readonly(
          "model",
          [](const RobotModel& self) -> const RobotModel& {
            deprecated(
                "densort.vp6242() and the other factories return the RobotModel itself now, as load_robot "
                "does: drop '.model' (deprecated)");
            return self;  // the same Python object (pybind11 finds the instance it has)
          },
          py::return_value_policy::reference_internal,
          "Deprecated: the model itself (the factories of earlier versions returned a Dynamics).")
      .def_property_readonly(
          "payload",
          [](py::object self) {
            deprecated("RobotModel.payload is deprecated: the model is data; use densort.Dynamics(model).payload");
            return workspace(self).cast<const Dynamics&>().payload();
          },
          "Deprecated: use Dynamics(model).payload.");
  for (const char* name : kDeprecatedMethods)
    model_class.def(
        name,
        [name](py::object self, py::args args, py::kwargs kwargs) {
          deprecated(std::string("RobotModel.") + name + " is deprecated: the model is data; compute with " +
                     "densort.Dynamics(model)." + name);
          return workspace(self).attr(name)(*args, **kwargs);
        },
        (std::string("Deprecated: use densort.Dynamics(model).") + name + ".").c_str());

  m.def("load_robot", &load_robot, py::arg("robot_file"), py::arg("drive_file") = "",
        py::arg("base_link") = "base_link", py::arg("tip_link") = "flange",
        "Load a URDF or standard-DH YAML model and its drive file; errors name file and field.");

  py::class_<Dynamics>(
      m, "Dynamics",
      "Rigid-body dynamics workspace of a RobotModel: tau = M qdd + N (2.1), qdd = M^-1 (tau - N) (2.2). "
      "Each method takes one state (arrays of shape (n,)); the *_batch forms take N states as rows "
      "(N, n) and loop in C++.")
      .def(py::init<RobotModel>(), py::arg("model"))
      .def_property_readonly("model", &Dynamics::model)
      .def_property_readonly("dof", &Dynamics::dof)
      .def(
          "inverse_dynamics",
          [](Dynamics& d, const Vec& q, const Vec& qd, const Vec& qdd) {
            const int n = d.dof();
            VectorJ tau(n);
            d.inverse_dynamics(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(qdd, "qdd", n), tau);
            return out(tau);
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), "tau [N m] by recursive Newton-Euler (eqs. 2.4-2.12).")
      .def(
          "mass_matrix",
          [](Dynamics& d, const Vec& q) {
            const int n = d.dof();
            MatrixJ M(n, n);
            d.mass_matrix(to_vector(q, "q", n), M);
            return out(M);
          },
          py::arg("q"), "M(q) [kg m^2], rotor inertia included.")
      .def(
          "coriolis",
          [](Dynamics& d, const Vec& q, const Vec& qd) {
            const int n = d.dof();
            VectorJ c(n);
            d.coriolis(to_vector(q, "q", n), to_vector(qd, "qd", n), c);
            return out(c);
          },
          py::arg("q"), py::arg("qd"), "V(q,qd) qd [N m].")
      .def(
          "gravity",
          [](Dynamics& d, const Vec& q) {
            const int n = d.dof();
            VectorJ g(n);
            d.gravity(to_vector(q, "q", n), g);
            return out(g);
          },
          py::arg("q"), "G(q) [N m].")
      .def(
          "friction",
          [](Dynamics& d, const Vec& qd) {
            const int n = d.dof();
            VectorJ f(n);
            d.friction(to_vector(qd, "qd", n), f);
            return out(f);
          },
          py::arg("qd"), "F(qd) [N m].")
      .def(
          "nonlinear_effects",
          [](Dynamics& d, const Vec& q, const Vec& qd) {
            const int n = d.dof();
            VectorJ N(n);
            d.nonlinear_effects(to_vector(q, "q", n), to_vector(qd, "qd", n), N);
            return out(N);
          },
          py::arg("q"), py::arg("qd"), "N(q,qd) = V qd + F + G [N m].")
      .def(
          "forward_dynamics",
          [](Dynamics& d, const Vec& q, const Vec& qd, const Vec& tau) {
            const int n = d.dof();
            VectorJ qdd(n);
            if (!d.forward_dynamics(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(tau, "tau", n), qdd))
              throw std::runtime_error("forward_dynamics: M(q) is not positive definite or the result is not finite");
            return out(qdd);
          },
          py::arg("q"), py::arg("qd"), py::arg("tau"), "qdd [rad/s^2] = M^-1 (tau - N) (2.2).")
      .def(
          "forward_kinematics",
          [](Dynamics& d, const Vec& q) {
            return transform_to_numpy(d.forward_kinematics(to_vector(q, "q", d.dof())));
          },
          py::arg("q"), "Base -> flange homogeneous transform (4x4).")
      // ---- batch forms: row k of every input is one state; row k of the result is its answer
      .def(
          "inverse_dynamics_batch",
          [](Dynamics& d, const Rows& Q, const Rows& QD, const Rows& QDD) {
            return batch<3>(d, {&Q, &QD, &QDD}, {"Q", "QD", "QDD"},
                            [&](const auto& x, VectorJ& y, py::ssize_t) { d.inverse_dynamics(x[0], x[1], x[2], y); });
          },
          py::arg("Q"), py::arg("QD"), py::arg("QDD"),
          "tau for every row (q, qd, qdd): (N, n) arrays in, (N, n) out [N m] (roboticstoolbox's rne(Q, QD, QDD)).")
      .def(
          "gravity_batch",
          [](Dynamics& d, const Rows& Q) {
            return batch<1>(d, {&Q}, {"Q"}, [&](const auto& x, VectorJ& y, py::ssize_t) { d.gravity(x[0], y); });
          },
          py::arg("Q"), "G(q) for every row q of Q: (N, n) [N m].")
      .def(
          "coriolis_batch",
          [](Dynamics& d, const Rows& Q, const Rows& QD) {
            return batch<2>(d, {&Q, &QD}, {"Q", "QD"},
                            [&](const auto& x, VectorJ& y, py::ssize_t) { d.coriolis(x[0], x[1], y); });
          },
          py::arg("Q"), py::arg("QD"), "V(q, qd) qd for every row pair: (N, n) [N m].")
      .def(
          "nonlinear_effects_batch",
          [](Dynamics& d, const Rows& Q, const Rows& QD) {
            return batch<2>(d, {&Q, &QD}, {"Q", "QD"},
                            [&](const auto& x, VectorJ& y, py::ssize_t) { d.nonlinear_effects(x[0], x[1], y); });
          },
          py::arg("Q"), py::arg("QD"), "N(q, qd) for every row pair: (N, n) [N m].")
      .def(
          "forward_dynamics_batch",
          [](Dynamics& d, const Rows& Q, const Rows& QD, const Rows& TAU) {
            return batch<3>(d, {&Q, &QD, &TAU}, {"Q", "QD", "TAU"}, [&](const auto& x, VectorJ& y, py::ssize_t k) {
              if (!d.forward_dynamics(x[0], x[1], x[2], y))
                throw std::runtime_error("forward_dynamics_batch: row " + std::to_string(k) +
                                         ": M(q) is not positive definite or the result is not finite");
            });
          },
          py::arg("Q"), py::arg("QD"), py::arg("TAU"), "qdd for every row (q, qd, tau): (N, n) [rad/s^2].")
      .def(
          "mass_matrix_batch",
          [](Dynamics& d, const Rows& Qin) {
            const int n = d.dof();
            const CArray Q = to_rows(Qin, "Q", n);
            py::array_t<double> res({Q.shape(0), static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(n)});
            auto o = res.mutable_unchecked<3>();
            VectorJ qk(n);
            MatrixJ M(n, n);
            for (py::ssize_t k = 0; k < Q.shape(0); ++k) {
              row(Q, k, qk);
              d.mass_matrix(qk, M);
              for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) o(k, i, j) = M(i, j);
            }
            return res;
          },
          py::arg("Q"), "M(q) for every row q of Q: shape (N, n, n) [kg m^2].")
      .def(
          "set_payload",
          [](Dynamics& d, double mass, const Vec& com, const std::optional<Mat>& inertia) {
            RigidBody b;
            b.m = mass;
            b.c = to_vec3(com, "com");
            b.I_c = inertia ? to_mat3(*inertia, "inertia") : Matrix3::Zero();
            b.validate("payload");
            d.set_payload(b);
          },
          py::arg("mass"), py::arg("com"), py::arg("inertia") = py::none(),
          "Rigid payload at the flange: mass [kg], COM and inertia about it in the flange frame.")
      .def_property_readonly("payload", &Dynamics::payload)
      .def("__repr__",
           [](const Dynamics& d) {
             return "Dynamics of " + model_table(d.model()) + "\n    payload      " + body_text(d.payload());
           })
      .def(py::pickle([](const Dynamics& d) { return py::make_tuple(model_state(d.model()), body_state(d.payload())); },
                      [](const py::tuple& t) {
                        if (t.size() != 2) throw py::value_error("Dynamics: expected (model, payload)");
                        Dynamics d(model_from_state(t[0].cast<py::dict>()));
                        d.set_payload(body_from_state(t[1], "payload"));
                        return d;
                      }));
}
