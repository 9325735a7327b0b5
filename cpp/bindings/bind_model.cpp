// Bindings: RigidBody, JointDrive, RobotModel, Dynamics.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bind_util.hpp"
#include "densort/dynamics.hpp"
#include "densort/robot_model.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

void bind_model(py::module_& m) {
  py::class_<RigidBody>(m, "RigidBody", "Mass m [kg], COM c [m] and inertia about the COM I_c [kg m^2].")
      .def(py::init([](double mass, py::object com, py::object inertia) {
             RigidBody b;
             b.m = mass;
             b.c = to_vec3(com, "com");
             b.I_c = to_mat3(inertia, "inertia");
             b.validate("payload");
             return b;
           }),
           py::arg("mass"), py::arg("com"), py::arg("inertia"))
      .def_property_readonly("mass", [](const RigidBody& b) { return b.m; })
      .def_property_readonly("com", [](const RigidBody& b) { return to_numpy(b.c); })
      .def_property_readonly("inertia", [](const RigidBody& b) { return to_numpy(b.I_c); });

  py::class_<JointDrive>(m, "JointDrive", "Drive-train parameters of one joint (dissertation Table 6.1; docs/model.md).")
      .def_readonly("name", &JointDrive::name)
      .def_readonly("gear_ratio", &JointDrive::gear_ratio)
      .def_readonly("torque_constant", &JointDrive::torque_constant)
      .def_readonly("encoder_counts_per_deg", &JointDrive::encoder_counts_per_deg)
      .def_readonly("rotor_inertia", &JointDrive::rotor_inertia)
      .def_readonly("viscous_friction", &JointDrive::viscous_friction)
      .def_readonly("coulomb_friction", &JointDrive::coulomb_friction)
      .def_readonly("coulomb_smoothing", &JointDrive::coulomb_smoothing)
      .def_readonly("q_min", &JointDrive::q_min)
      .def_readonly("q_max", &JointDrive::q_max)
      .def_readonly("qd_max", &JointDrive::qd_max)
      .def_readonly("current_max", &JointDrive::current_max)
      .def_property_readonly("torque_max", &JointDrive::torque_max);

  py::class_<RobotModel>(m, "RobotModel", "Kinematic and dynamic parameters of a serial arm (data only).")
      .def_readonly("name", &RobotModel::name)
      .def_readonly("source", &RobotModel::source)
      .def_readonly("dof", &RobotModel::n)
      .def_property_readonly("joint_names", &RobotModel::joint_names)
      .def_property_readonly("drives",
                             [](const RobotModel& r) { return std::vector<JointDrive>(r.drive.begin(), r.drive.begin() + r.n); })
      .def_property_readonly("links",
                             [](const RobotModel& r) { return std::vector<RigidBody>(r.link.begin(), r.link.begin() + r.n); })
      .def_property_readonly("q_min", [](const RobotModel& r) { return to_numpy(r.q_min()); })
      .def_property_readonly("q_max", [](const RobotModel& r) { return to_numpy(r.q_max()); })
      .def_property_readonly("qd_max", [](const RobotModel& r) { return to_numpy(r.qd_max()); })
      .def_property_readonly("tau_max", [](const RobotModel& r) { return to_numpy(r.tau_max()); })
      .def_property_readonly("gravity_vector", [](const RobotModel& r) { return to_numpy(r.gravity); })
      .def(
          "scaled", [](const RobotModel& r, py::object s) { return r.scaled(to_vector(s, "mass_scale", r.n)); },
          py::arg("mass_scale"), "A copy with link i's mass and inertia scaled by mass_scale[i].");

  m.def("load_robot", &load_robot, py::arg("robot_file"), py::arg("drive_file") = "",
        py::arg("base_link") = "base_link", py::arg("tip_link") = "flange",
        "Load a URDF or standard-DH YAML model and its drive file; errors name file and field.");

  py::class_<Dynamics>(m, "Dynamics",
                       "Rigid-body dynamics workspace of a RobotModel: tau = M qdd + N (2.1), qdd = M^-1 (tau - N) (2.2).")
      .def(py::init<RobotModel>(), py::arg("model"))
      .def_property_readonly("model", &Dynamics::model)
      .def_property_readonly("dof", &Dynamics::dof)
      .def(
          "inverse_dynamics",
          [](Dynamics& d, py::object q, py::object qd, py::object qdd) {
            const int n = d.dof();
            VectorJ tau(n);
            d.inverse_dynamics(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(qdd, "qdd", n), tau);
            return to_numpy(tau);
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), "tau [N m] by recursive Newton-Euler (eqs. 2.4-2.12).")
      .def(
          "mass_matrix",
          [](Dynamics& d, py::object q) {
            const int n = d.dof();
            MatrixJ M(n, n);
            d.mass_matrix(to_vector(q, "q", n), M);
            return to_numpy(M);
          },
          py::arg("q"), "M(q) [kg m^2], rotor inertia included.")
      .def(
          "coriolis",
          [](Dynamics& d, py::object q, py::object qd) {
            const int n = d.dof();
            VectorJ c(n);
            d.coriolis(to_vector(q, "q", n), to_vector(qd, "qd", n), c);
            return to_numpy(c);
          },
          py::arg("q"), py::arg("qd"), "V(q,qd) qd [N m].")
      .def(
          "gravity",
          [](Dynamics& d, py::object q) {
            const int n = d.dof();
            VectorJ g(n);
            d.gravity(to_vector(q, "q", n), g);
            return to_numpy(g);
          },
          py::arg("q"), "G(q) [N m].")
      .def(
          "friction",
          [](Dynamics& d, py::object qd) {
            const int n = d.dof();
            VectorJ f(n);
            d.friction(to_vector(qd, "qd", n), f);
            return to_numpy(f);
          },
          py::arg("qd"), "F(qd) [N m].")
      .def(
          "nonlinear_effects",
          [](Dynamics& d, py::object q, py::object qd) {
            const int n = d.dof();
            VectorJ N(n);
            d.nonlinear_effects(to_vector(q, "q", n), to_vector(qd, "qd", n), N);
            return to_numpy(N);
          },
          py::arg("q"), py::arg("qd"), "N(q,qd) = V qd + F + G [N m].")
      .def(
          "mass_matrix_batch",
          [](Dynamics& d, py::array_t<double, py::array::c_style | py::array::forcecast> Q) {
            const int n = d.dof();
            if (Q.ndim() != 2 || Q.shape(1) != n) throw py::value_error("Q: expected shape (samples, dof)");
            py::array_t<double> out({Q.shape(0), static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(n)});
            auto q = Q.unchecked<2>();
            auto o = out.mutable_unchecked<3>();
            VectorJ qk(n);
            MatrixJ M(n, n);
            for (py::ssize_t k = 0; k < Q.shape(0); ++k) {
              for (int i = 0; i < n; ++i) qk(i) = q(k, i);
              if (!qk.allFinite()) throw py::value_error("Q: every entry must be finite");
              d.mass_matrix(qk, M);
              for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) o(k, i, j) = M(i, j);
            }
            return out;
          },
          py::arg("Q"), "M(q) for every row q of Q: shape (samples, dof, dof).")
      .def(
          "nonlinear_effects_batch",
          [](Dynamics& d, py::array_t<double, py::array::c_style | py::array::forcecast> Q,
             py::array_t<double, py::array::c_style | py::array::forcecast> QD) {
            const int n = d.dof();
            if (Q.ndim() != 2 || Q.shape(1) != n || QD.ndim() != 2 || QD.shape(1) != n || QD.shape(0) != Q.shape(0))
              throw py::value_error("Q, QD: expected two arrays of shape (samples, dof)");
            py::array_t<double> out({Q.shape(0), static_cast<py::ssize_t>(n)});
            auto q = Q.unchecked<2>();
            auto v = QD.unchecked<2>();
            auto o = out.mutable_unchecked<2>();
            VectorJ qk(n), vk(n), N(n);
            for (py::ssize_t k = 0; k < Q.shape(0); ++k) {
              for (int i = 0; i < n; ++i) {
                qk(i) = q(k, i);
                vk(i) = v(k, i);
              }
              if (!qk.allFinite() || !vk.allFinite()) throw py::value_error("Q, QD: every entry must be finite");
              d.nonlinear_effects(qk, vk, N);
              for (int i = 0; i < n; ++i) o(k, i) = N(i);
            }
            return out;
          },
          py::arg("Q"), py::arg("QD"), "N(q, qd) for every row pair: shape (samples, dof).")
      .def(
          "forward_dynamics",
          [](Dynamics& d, py::object q, py::object qd, py::object tau) {
            const int n = d.dof();
            VectorJ qdd(n);
            if (!d.forward_dynamics(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(tau, "tau", n), qdd))
              throw std::runtime_error("forward_dynamics: M(q) is not positive definite or the result is not finite");
            return to_numpy(qdd);
          },
          py::arg("q"), py::arg("qd"), py::arg("tau"), "qdd [rad/s^2] = M^-1 (tau - N) (2.2).")
      .def(
          "forward_kinematics",
          [](Dynamics& d, py::object q) { return transform_to_numpy(d.forward_kinematics(to_vector(q, "q", d.dof()))); },
          py::arg("q"), "Base -> flange homogeneous transform (4x4).")
      .def(
          "set_payload",
          [](Dynamics& d, double mass, py::object com, py::object inertia) {
            RigidBody b;
            b.m = mass;
            b.c = to_vec3(com, "com");
            b.I_c = inertia.is_none() ? Matrix3::Zero() : to_mat3(inertia, "inertia");
            b.validate("payload");
            d.set_payload(b);
          },
          py::arg("mass"), py::arg("com"), py::arg("inertia") = py::none(),
          "Rigid payload at the flange: mass [kg], COM and inertia about it in the flange frame.")
      .def_property_readonly("payload", &Dynamics::payload);
}
