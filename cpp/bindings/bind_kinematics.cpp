// Bindings: Kinematics (forward kinematics, Jacobian, J̇q̇, manipulability,
// singularity distances) and its inverse kinematics (the closed form where
// the model has the geometry, the numerical solver otherwise), per pose and
// in batch forms. Every bad input raises densort.errors.ConfigError (a
// ValueError) naming the argument; docs/kinematics.md.
#include <pybind11/native_enum.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <memory>
#include <optional>

#include "bind_util.hpp"
#include "densort/closed_form_ik.hpp"
#include "densort/error.hpp"
#include "densort/kinematics.hpp"
#include "densort/numerical_ik.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

void bind_ik_result(py::module_& m);  // bind_ik_result.cpp

namespace densort::py_kin {

/// ConfigError for every bad argument (py_util's checks raise ValueError: rethrown).
template <class F>
auto checked(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const py::value_error& e) {
    throw ConfigError(e.what());
  }
}

VectorJ joints(const py::handle& obj, const char* name, int n) {
  return checked([&] { return to_vector(obj, name, n); });
}

/// A 4x4 homogeneous rigid transform, checked (shape, finite, last row, rigid).
Transform transform(const py::handle& obj, const std::string& name) {
  const CArray a = checked([&] { return as_array(obj, name.c_str(), "a 4x4 homogeneous transform"); });
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw ConfigError(name + ": expected a (4, 4) homogeneous transform, got shape " + shape_of(a));
  return checked([&] {
    const Transform T = transform_from_numpy(a, name.c_str());
    for (int j = 0; j < 4; ++j)
      if (!(std::abs(a.at(3, j) - (j == 3 ? 1.0 : 0.0)) <= 1e-12))
        throw ConfigError(name + ": the last row must be [0, 0, 0, 1]");
    require_rigid(T, name);
    return T;
  });
}

/// (N, 4, 4) transforms.
std::vector<Transform> transforms(const py::handle& obj, const char* name) {
  const CArray a = checked([&] { return as_array(obj, name, "an (N, 4, 4) array of transforms"); });
  if (a.ndim() != 3 || a.shape(1) != 4 || a.shape(2) != 4)
    throw ConfigError(std::string(name) + ": expected shape (N, 4, 4), got " + shape_of(a));
  std::vector<Transform> out;
  for (py::ssize_t k = 0; k < a.shape(0); ++k) {
    py::array_t<double> one({4, 4});
    std::copy(a.data() + 16 * k, a.data() + 16 * (k + 1), one.mutable_data());
    out.push_back(transform(one, std::string(name) + "[" + std::to_string(k) + "]"));
  }
  return out;
}

/// The Python Kinematics: the C++ kinematics and its solvers.
struct PyKinematics {
  std::shared_ptr<Kinematics> kin;
  std::optional<ClosedFormIk> closed;
  std::optional<NumericalIk> numerical;
  std::string no_closed_form;  // why the model has no closed form

  PyKinematics(const RobotModel& model, const std::optional<Mat>& tool) {
    const Transform T = tool ? transform(tool->obj, "tool") : Transform();
    kin = std::make_shared<Kinematics>(model, T);
    if (SphericalArm::has_geometry(*kin, &no_closed_form)) closed.emplace(*kin);
    numerical.emplace(*kin);
  }
  int n() const { return kin->dof(); }
};

}  // namespace densort::py_kin

using namespace densort::py_kin;

namespace {

SingularityDistances distances_arg(const std::optional<std::map<std::string, double>>& d) {
  SingularityDistances out;
  if (!d) return out;
  for (const auto& [k, v] : *d) {
    if (!(std::isfinite(v) && v >= 0)) throw ConfigError("min_distance['" + k + "']: must be finite and >= 0");
    if (k == "wrist") out.wrist = v;
    else if (k == "elbow") out.elbow = v;
    else if (k == "shoulder") out.shoulder = v;
    else throw ConfigError("min_distance: unknown key '" + k + "' (wrist [rad], elbow [m], shoulder [m])");
  }
  return out;
}

IkResult solve_one(PyKinematics& self, const Transform& T, const VectorJ& seed, const std::string& solver,
                   const IkOptions& opt) {
  if (solver == "numerical" || (solver == "auto" && !self.closed)) return self.numerical->solve(T, seed);
  if (solver != "auto" && solver != "closed_form")
    throw ConfigError("solver: expected 'auto', 'closed_form' or 'numerical', got '" + solver + "'");
  if (!self.closed) throw ConfigError("solver: the model has no closed form: " + self.no_closed_form);
  return self.closed->solve(T, seed, opt);
}

py::array_t<double> stack(const std::vector<Transform>& Ts) {
  py::array_t<double> out({static_cast<py::ssize_t>(Ts.size()), py::ssize_t(4), py::ssize_t(4)});
  auto r = out.mutable_unchecked<3>();
  for (py::ssize_t k = 0; k < static_cast<py::ssize_t>(Ts.size()); ++k)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        r(k, i, j) = (i < 3 && j < 3) ? Ts[k].R(i, j) : (i < 3 ? Ts[k].p(i) : (j == 3 ? 1.0 : 0.0));
  return out;
}

int frame_arg(const PyKinematics& self, const std::optional<std::string>& frame) {
  return self.kin->frame_index(frame ? *frame : std::string("tool"));
}

void bind_forward(py::class_<PyKinematics>& c) {
  c.def(
       "fk",
       [](const PyKinematics& self, const Vec& q, const std::optional<std::string>& frame) {
         return transform_to_numpy(self.kin->frame(joints(q.obj, "q", self.n()), frame_arg(self, frame)));
       },
       py::arg("q"), py::arg("frame") = py::none(),
       "The pose (4, 4) of the tool, or of the named frame (see frames), in the base frame, at joint angles q "
       "[rad]; positions in m.")
      .def(
          "fk_batch",
          [](const PyKinematics& self, const Rows& Q, const std::optional<std::string>& frame) {
            const CArray a = checked([&] { return to_rows(Q, "Q", self.n()); });
            const int f = frame_arg(self, frame);
            std::vector<Transform> out(a.shape(0));
            VectorJ q(self.n());
            for (py::ssize_t k = 0; k < a.shape(0); ++k) row(a, k, q), out[k] = self.kin->frame(q, f);
            return stack(out);
          },
          py::arg("Q"), py::arg("frame") = py::none(), "fk for every row of Q (N, n) [rad]: (N, 4, 4).")
      .def(
          "jacobian",
          [](const PyKinematics& self, const Vec& q) {
            Jacobian J;
            self.kin->jacobian(joints(q.obj, "q", self.n()), J);
            return to_numpy(J);
          },
          py::arg("q"),
          "Geometric Jacobian (6, n) of the tool origin, rows [v; w] in the base frame (Pinocchio's "
          "LOCAL_WORLD_ALIGNED): [m/s; rad/s] per rad/s.")
      .def(
          "jacobian_batch",
          [](const PyKinematics& self, const Rows& Q) {
            const CArray a = checked([&] { return to_rows(Q, "Q", self.n()); });
            py::array_t<double> out({a.shape(0), py::ssize_t(6), py::ssize_t(self.n())});
            auto r = out.mutable_unchecked<3>();
            VectorJ q(self.n());
            Jacobian J;
            for (py::ssize_t k = 0; k < a.shape(0); ++k) {
              row(a, k, q);
              self.kin->jacobian(q, J);
              for (int i = 0; i < 6; ++i)
                for (int j = 0; j < self.n(); ++j) r(k, i, j) = J(i, j);
            }
            return out;
          },
          py::arg("Q"), "jacobian for every row of Q (N, n): (N, 6, n).")
      .def(
          "jdot_qdot",
          [](const PyKinematics& self, const Vec& q, const Vec& qd) {
            return to_numpy(self.kin->jdot_qdot(joints(q.obj, "q", self.n()), joints(qd.obj, "qd", self.n())));
          },
          py::arg("q"), py::arg("qd"),
          "J̇(q, qd) qd (6,): the tool origin's acceleration [m/s^2; rad/s^2] in the base frame at qdd = 0 "
          "(Pinocchio's classical acceleration, LOCAL_WORLD_ALIGNED).")
      .def(
          "manipulability",
          [](const PyKinematics& self, const Vec& q) { return self.kin->manipulability(joints(q.obj, "q", self.n())); },
          py::arg("q"), "Yoshikawa's sqrt(det(J J^T)) (n = 6; sqrt(det(J^T J)) for n < 6): 0 at a singularity.");
}

void bind_inverse(py::class_<PyKinematics>& c);
void bind_batch(py::class_<PyKinematics>& c);

}  // namespace

void bind_kinematics(py::module_& m) {
  static py::object config_error = py::module_::import("densort.errors").attr("ConfigError");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      PyErr_SetString(config_error.ptr(), e.what());
    }
  });
  bind_ik_result(m);
  py::class_<PyKinematics> c(m, "Kinematics",
                             "Forward and inverse kinematics of a RobotModel and a tool (docs/kinematics.md). Frames: "
                             "base (the model's frame 0), flange, tool = flange @ tool. Poses are (4, 4) homogeneous "
                             "transforms in the base frame, positions in m, angles in rad.");
  c.def(py::init<const RobotModel&, const std::optional<Mat>&>(), py::arg("model"), py::arg("tool") = py::none(),
        "tool: the (4, 4) rigid transform flange -> tool (None: the flange); ConfigError if it is not rigid "
        "(R orthonormal within 1e-9, det +1, finite).")
      .def_property_readonly("dof", &PyKinematics::n, "Number of joints n.")
      .def_property_readonly(
          "model", [](const PyKinematics& s) { return s.kin->model(); }, "The RobotModel (a copy).")
      .def_property_readonly(
          "tool", [](const PyKinematics& s) { return transform_to_numpy(s.kin->tool()); }, "flange -> tool (4, 4).")
      .def_property_readonly(
          "frames", [](const PyKinematics& s) { return s.kin->frame_names(); },
          "Names fk(q, frame=...) takes: 'base', the model file's frames (URDF links, DH link names), 'tool'.")
      .def_property_readonly(
          "has_closed_form", [](const PyKinematics& s) { return s.closed.has_value(); },
          "Whether the model has the geometry of the closed-form IK (a spherical wrist; spherical_arm.hpp).");
  bind_forward(c);
  bind_inverse(c);
  bind_batch(c);
}

namespace {

void bind_inverse(py::class_<PyKinematics>& c) {
  c.def(
       "singularity_distances",
       [](const PyKinematics& self, const Vec& q) {
         if (!self.closed) throw ConfigError("the model has not the geometry: " + self.no_closed_form);
         const SingularityDistances d = self.closed->distances(joints(q.obj, "q", self.n()));
         py::dict out;
         out["wrist"] = d.wrist, out["elbow"] = d.elbow, out["shoulder"] = d.shoulder;
         return out;
       },
       py::arg("q"),
       "{'wrist': angle between axes 4 and 6 folded into [0, pi/2] [rad], 'elbow': the wrist centre's distance from "
       "the plane of axes 2-3 [m], 'shoulder': its distance from axis 1 [m]}; each 0 at its singularity.")
      .def(
          "ik",
          [](PyKinematics& self, const Mat& T, const Vec& q_seed, const std::string& solver,
             const std::optional<std::map<std::string, double>>& min_distance, int branch) {
            IkOptions o;
            o.min_distance = distances_arg(min_distance);
            o.branch = branch;
            return solve_one(self, transform(T.obj, "T"), joints(q_seed.obj, "q_seed", self.n()), solver, o);
          },
          py::arg("T"), py::arg("q_seed"), py::arg("solver") = "auto", py::arg("min_distance") = py::none(),
          py::arg("branch") = -1,
          "Joint angles [rad] putting the tool at T (4, 4, base frame), the solution nearest q_seed: an IkResult "
          "(.ok, .q, .reason, .branch). solver: 'auto' (the closed form if has_closed_form, else 'numerical'), "
          "'closed_form', 'numerical'. min_distance: {'wrist': rad, 'elbow': m, 'shoulder': m}, solutions closer "
          "to a singularity are refused (closed form). branch: 0..7 (IkResult.branch_bits) or -1 for any.")
      .def(
          "ik_all",
          [](PyKinematics& self, const Mat& T, const std::optional<Vec>& q_seed) {
            if (!self.closed) throw ConfigError("ik_all needs the closed form: " + self.no_closed_form);
            const VectorJ seed = q_seed ? joints(q_seed->obj, "q_seed", self.n()) : VectorJ::Zero(self.n());
            auto all = std::make_unique<IkSolutions>();
            const Transform Tt = transform(T.obj, "T");
            self.closed->solve_all(Tt, seed, *all);
            std::vector<IkResult> out;
            for (int s = 0; s < all->count; ++s) {
              IkResult r = all->summary;
              r.q = all->q[s], r.branch = all->branch[s];
              const Transform F = self.kin->forward(r.q);
              r.position_error = (F.p - Tt.p).norm(), r.rotation_error = rotation_error(Tt.R, F.R).norm();
              out.push_back(r);
            }
            return out;
          },
          py::arg("T"), py::arg("q_seed") = py::none(),
          "Every solution within the joint limits (closed form; 2 pi equivalents included), as IkResults; [] if "
          "none (ik() says why). q_seed fixes the free joint at a singularity (default zeros).");
}

void bind_batch(py::class_<PyKinematics>& c) {
  c.def(
      "ik_batch",
      [](PyKinematics& self, const py::array& Ts, const py::array& q_seed, const std::string& solver) {
        const std::vector<Transform> T = transforms(Ts, "T");
        const py::ssize_t N = static_cast<py::ssize_t>(T.size());
        const CArray seeds = checked([&] {
          const CArray a = as_array(q_seed, "q_seed", "(n,) or (N, n)");
          if (a.ndim() == 1) {
            const VectorJ s = joints(a, "q_seed", self.n());
            CArray rows({N, py::ssize_t(self.n())});
            for (py::ssize_t k = 0; k < N; ++k)
              std::copy(s.data(), s.data() + self.n(), rows.mutable_data() + k * self.n());
            return rows;
          }
          return to_rows(Rows{a}, "q_seed", self.n(), N);
        });
        py::array_t<double> Q({N, py::ssize_t(self.n())});
        py::array_t<bool> ok(N);
        py::array_t<int> status(N), branch(N);
        VectorJ seed(self.n());
        for (py::ssize_t k = 0; k < N; ++k) {
          row(seeds, k, seed);
          const IkResult r = solve_one(self, T[k], seed, solver, IkOptions{});
          for (int i = 0; i < self.n(); ++i) Q.mutable_at(k, i) = r.ok() ? r.q(i) : NAN;
          ok.mutable_at(k) = r.ok(), status.mutable_at(k) = static_cast<int>(r.status), branch.mutable_at(k) = r.branch;
        }
        py::dict out;
        out["q"] = Q, out["ok"] = ok, out["status"] = status, out["branch"] = branch;
        return out;
      },
      py::arg("T"), py::arg("q_seed"), py::arg("solver") = "auto",
      "ik for every pose of T (N, 4, 4), seeds (n,) for all or (N, n): {'q': (N, n) [rad] (NaN rows where it "
      "failed), 'ok': (N,), 'status': (N,) IkStatus codes, 'branch': (N,) branch bits}.");
  ;
}

}  // namespace
