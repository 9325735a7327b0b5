// Bindings: identification — the regressor Y(q, qd, qdd) (regressor.hpp), the
// standard parameters of a model and back, and the excitation reference
// (excitation.hpp). Batch forms take (N, n) arrays and release the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "bind_util.hpp"
#include "densort/excitation.hpp"
#include "densort/regressor.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

Eigen::MatrixXd to_matrix(const Mat& m, const char* name) {
  Array a = Array::ensure(m.obj);
  if (!a || a.ndim() != 2) throw py::value_error(std::string(name) + ": expected a 2-d array");
  Eigen::MatrixXd M(a.shape(0), a.shape(1));
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    for (py::ssize_t j = 0; j < a.shape(1); ++j) M(i, j) = a.at(i, j);
  return M;
}

/// A 13 n parameter vector (to_vector's VectorJ holds at most 6 entries).
ParameterVector to_parameters(const Vec& v, int size) {
  Array a = Array::ensure(v.obj);
  if (!a || a.ndim() != 1 || a.shape(0) != size)
    throw py::value_error("pi: expected shape (" + std::to_string(size) + ",)");
  ParameterVector p(size);
  for (int i = 0; i < size; ++i) {
    p(i) = a.at(i);
    if (!std::isfinite(p(i))) throw py::value_error("pi[" + std::to_string(i) + "] is not finite");
  }
  return p;
}

}  // namespace

void bind_ident(py::module_& m) {
  m.attr("JOINT_PARAMETERS") = kJointParameters;
  py::class_<Regressor>(m, "Regressor",
                        "tau = Y(q, qd, qdd) pi from densort's Newton-Euler recursion (regressor.hpp); 13 standard "
                        "parameters per joint [m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, Ia, fv, fc].")
      .def(py::init<const RobotModel&, double>(), py::arg("model"), py::arg("coulomb_smoothing") = -1.0,
           "coulomb_smoothing < 0: each joint's value from the model's drives (0 = sign).")
      .def_property_readonly("dof", &Regressor::dof)
      .def_property_readonly("parameters", &Regressor::parameters)
      .def_property_readonly("names", &Regressor::names)
      .def(
          "matrix",
          [](Regressor& r, const Vec& q, const Vec& qd, const Vec& qdd) {
            const int n = r.dof();
            RegressorMatrix Y;
            r.compute(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(qdd, "qdd", n), Y);
            return to_numpy(Y);
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), "Y (n, 13 n).")
      .def(
          "matrix_batch",
          [](Regressor& r, const Rows& Q_arg, const Rows& QD_arg, const Rows& QDD_arg) {
            const int n = r.dof(), p = r.parameters();
            const CArray Q = to_rows(Q_arg, "q", n);
            const py::ssize_t N = Q.shape(0);
            const CArray QD = to_rows(QD_arg, "qd", n, N), QDD = to_rows(QDD_arg, "qdd", n, N);
            py::array_t<double> out({N, static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(p)});
            double* o = out.mutable_data();
            const double *q = Q.data(), *qd = QD.data(), *qdd = QDD.data();
            {
              py::gil_scoped_release release;
              VectorJ a(n), b(n), c(n);
              RegressorMatrix Y;
              for (py::ssize_t k = 0; k < N; ++k) {
                for (int i = 0; i < n; ++i) {
                  a(i) = q[k * n + i];
                  b(i) = qd[k * n + i];
                  c(i) = qdd[k * n + i];
                }
                r.compute(a, b, c, Y);
                for (int i = 0; i < n; ++i)
                  for (int j = 0; j < p; ++j) o[(k * n + i) * p + j] = Y(i, j);
              }
            }
            return out;
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), "Y for N samples: (N, n) arrays in, (N, n, 13 n) out.");
  m.def(
      "standard_parameters",
      [](const RobotModel& model, const std::optional<RigidBody>& payload) {
        return to_numpy(standard_parameters(model, payload.value_or(RigidBody{})));
      },
      py::arg("model"), py::arg("payload") = py::none(),
      "The 13 n standard parameters of a model, payload merged into the last link.");
  m.def(
      "model_with_parameters",
      [](const RobotModel& model, const Vec& pi, double smoothing) {
        return model_with_parameters(model, to_parameters(pi, kJointParameters * model.n), smoothing);
      },
      py::arg("model"), py::arg("pi"), py::arg("coulomb_smoothing") = -1.0,
      "A copy of the model with these standard parameters; ValueError naming the link if one is not physical.");

  m.def(
      "robot_frames",
      [](const RobotModel& r) {
        py::list origins;
        for (int i = 0; i < r.n; ++i) origins.append(transform_to_numpy(r.joint_origin[i]));
        return py::make_tuple(origins, transform_to_numpy(r.flange));
      },
      py::arg("model"),
      "(joint_origins, flange): ^{i-1}T_i at q_i = 0 (joint i turns about its local z) and ^nT_flange, 4x4 each.");

  py::class_<ExcitationTrajectory>(
      m, "ExcitationTrajectory",
      "Periodic Fourier-series excitation (Swevers et al. 1997), at rest at each period's ends.")
      .def(py::init([](const Vec& q0, const Mat& a, const Mat& b, double f, int periods) {
             const Eigen::MatrixXd A = to_matrix(a, "a"), B = to_matrix(b, "b");
             if (A.rows() < 1 || A.rows() > kMaxJoints || A.cols() > ExcitationTrajectory::kMaxHarmonics ||
                 B.rows() != A.rows() || B.cols() != A.cols())
               throw py::value_error("a, b: expected two (n, L) arrays, n <= 6, L <= 32");
             const int n = static_cast<int>(A.rows());
             return ExcitationTrajectory(to_vector(q0, "q0", n), A, B, f, periods);
           }),
           py::arg("q0"), py::arg("a"), py::arg("b"), py::arg("frequency_hz"), py::arg("periods"))
      .def_static("load", &ExcitationTrajectory::load, py::arg("path"), py::arg("dof") = 6)
      .def_property_readonly("dof", &ExcitationTrajectory::dof)
      .def_property_readonly("period", &ExcitationTrajectory::period)
      .def_property_readonly("duration", &ExcitationTrajectory::duration)
      .def_property_readonly("periods", &ExcitationTrajectory::periods)
      .def_property_readonly("start", [](const ExcitationTrajectory& e) { return to_numpy(e.start()); })
      .def(
          "evaluate",
          [](const ExcitationTrajectory& e, const Vec& t_arg) {
            Array t = Array::ensure(t_arg.obj);
            if (!t || t.ndim() != 1) throw py::value_error("t: expected a 1-d array of times [s]");
            const int n = e.dof();
            const py::ssize_t N = t.shape(0);
            py::array_t<double> q({N, static_cast<py::ssize_t>(n)}), qd({N, static_cast<py::ssize_t>(n)}),
                qdd({N, static_cast<py::ssize_t>(n)});
            VectorJ a(n), b(n), c(n);
            for (py::ssize_t k = 0; k < N; ++k) {
              e.evaluate(t.at(k), a, b, c);
              for (int i = 0; i < n; ++i) {
                q.mutable_at(k, i) = a(i);
                qd.mutable_at(k, i) = b(i);
                qdd.mutable_at(k, i) = c(i);
              }
            }
            return py::make_tuple(q, qd, qdd);
          },
          py::arg("t"), "(q, qd, qdd), each (N, n), at the times t [s] (clamped to [0, duration]).")
      .def(
          "check_limits",
          [](const ExcitationTrajectory& e, const Vec& lo, const Vec& hi, const Vec& vmax, double dt) {
            const int n = e.dof();
            return e.check_limits(to_vector(lo, "q_min", n), to_vector(hi, "q_max", n), to_vector(vmax, "qd_max", n),
                                  dt);
          },
          py::arg("q_min"), py::arg("q_max"), py::arg("qd_max"), py::arg("dt") = 1e-3,
          "'' if one period stays within the limits, else what leaves them.");
}
