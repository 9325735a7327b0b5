// Bindings: trajectory, velocity estimator, gains, controllers, plant,
// scenarios and the lock-step simulation.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <charconv>
#include <functional>
#include <optional>

#include "bind_util.hpp"
#include "densort/controller.hpp"
#include "densort/engine.hpp"
#include "densort/neural_model.hpp"
#include "densort/registry.hpp"
#include "densort/scenario.hpp"
#include "densort/trajectory.hpp"
#include "densort/velocity_estimator.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

namespace {

VectorJ opt_vec(const std::optional<Vec>& o, const char* name, int n, const VectorJ& fallback) {
  return o ? to_vector(*o, name, n) : fallback;
}

/// The shortest text that reads back as exactly x (as Python's repr of a float).
std::string number_text(double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string list_text(const VectorJ& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number_text(v(i));
  return s + "]";
}

// Pickled gains are checked again when read: finite, one entry per joint, the
// VS set as VsGains::validate has it; a PID set keeps the Routh test it had
// (it was made with force when it fails it, so it is read back with force).
py::tuple pid_state(const PidGains& g) { return py::make_tuple(out(g.kp), out(g.kv), out(g.ki)); }
PidGains pid_from_state(const py::tuple& t) {
  if (t.size() != 3) throw py::value_error("PidGains: expected (kp, kv, ki)");
  const int n = static_cast<int>(py::len(t[0]));
  if (n < 1 || n > kMaxJoints) throw py::value_error("PidGains: 1..6 joints");
  PidGains g;
  g.kp = to_vector(t[0], "kp", n);
  g.kv = to_vector(t[1], "kv", n);
  g.ki = to_vector(t[2], "ki", n);
  g.validate(n, true);
  return g;
}
py::tuple vs_state(const VsGains& g) {
  return py::make_tuple(out(g.f_eps), out(g.f_e), out(g.f_ed), out(g.alpha), out(g.beta), g.boundary_layer,
                        std::string(to_string(g.injection)));
}
VsGains vs_from_state(const py::tuple& t) {
  if (t.size() != 7)
    throw py::value_error("VsGains: expected (f_eps, f_e, f_ed, alpha, beta, boundary_layer, injection)");
  const int n = static_cast<int>(py::len(t[0]));
  if (n < 1 || n > kMaxJoints) throw py::value_error("VsGains: 1..6 joints");
  VsGains g;
  g.f_eps = to_vector(t[0], "f_eps", n);
  g.f_e = to_vector(t[1], "f_e", n);
  g.f_ed = to_vector(t[2], "f_ed", n);
  g.alpha = to_vector(t[3], "alpha", n);
  g.beta = to_vector(t[4], "beta", n);
  g.boundary_layer = t[5].cast<double>();
  const std::string inj = t[6].cast<std::string>();
  if (inj != "model" && inj != "torque") throw py::value_error("VsGains: injection 'model' or 'torque'");
  g.injection = inj == "model" ? VsInjection::kModel : VsInjection::kTorque;
  g.validate(n);
  return g;
}

}  // namespace

void bind_control(py::module_& m) {
  py::enum_<ControllerKind>(m, "ControllerKind")
      .value("CT", ControllerKind::kComputedTorque, "law 1, open-loop computed torque (3.1)")
      .value("CTPID", ControllerKind::kCtPid, "law 2, computed torque + PID (3.5)")
      .value("CTPID_VS", ControllerKind::kCtPidVs, "law 3, CT + PID + variable structure (§7.2)")
      .value("NN_VS", ControllerKind::kNnVs, "law 4, neural network + variable structure (§7.3)")
      .value("POSITION", ControllerKind::kPosition, "position streaming to a drive with its own servo (b-CAP)")
      .value("PD_GRAVITY", ControllerKind::kPdGravity, "PD + gravity compensation (Takegaki and Arimoto 1981)");
  m.def(
      "controller_table",
      [] {
        std::vector<std::tuple<int, std::string, std::string, std::string, bool>> t;
        for (const LawInfo& l : laws())
          t.emplace_back(static_cast<int>(l.id), l.name, l.title,
                         l.claims == CommandInterface::kJointTorque ? "torque" : "position", l.needs_network);
        return t;
      },
      "Every registered control law: (id, name, title, command interface, needs a network); densort/registry.hpp.");
  py::enum_<ModelPoint>(m, "ModelPoint")
      .value("ACTUAL", ModelPoint::kActual, "model evaluated at the measured state (default)")
      .value("DESIRED", ModelPoint::kDesired, "model evaluated at the desired state (Fig. 3.7)");

  py::class_<QuinticTrajectory>(m, "QuinticTrajectory",
                                "Quintic reference generator, C² on retargets (dissertation §2.4, App. B).")
      .def(py::init([](const Vec& lo, const Vec& hi) {
             auto a = py::array_t<double>::ensure(lo.obj);
             if (!a) throw py::value_error("q_min: expected an array");
             const int n = static_cast<int>(a.size());
             if (n < 1 || n > kMaxJoints) throw py::value_error("q_min: 1..6 joints");
             return QuinticTrajectory(to_vector(lo, "q_min", n), to_vector(hi, "q_max", n));
           }),
           py::arg("q_min"), py::arg("q_max"))
      .def(
          "reset",
          [](QuinticTrajectory& t, const Vec& q) { t.reset(to_vector(q, "q", static_cast<int>(t.q().size()))); },
          py::arg("q"))
      .def(
          "set_target",
          [](QuinticTrajectory& t, const Vec& q, double T) {
            const int n = static_cast<int>(t.q().size());
            auto a = py::array_t<double, py::array::forcecast>::ensure(q.obj);
            if (!a || a.ndim() != 1 || a.shape(0) != n)
              throw py::value_error("target: " + std::string(to_string(TargetError::kWrongSize)));
            const TargetError e = t.set_target(to_vector(q, "target", n, true), T);
            if (e != TargetError::kNone) throw py::value_error(std::string("target refused: ") + to_string(e));
          },
          py::arg("q"), py::arg("duration"), "Start a move; raises ValueError with the reason if refused.")
      .def(
          "step",
          [](QuinticTrajectory& t, double dt) {
            const int n = static_cast<int>(t.q().size());
            VectorJ q(n), qd(n), qdd(n);
            t.step(dt, q, qd, qdd);
            return std::make_tuple(out(q), out(qd), out(qdd));
          },
          py::arg("dt"), "Advance dt seconds; returns (q, qd, qdd).")
      .def(
          "set_motion_limits",
          [](QuinticTrajectory& t, const Vec& qd_max, const Vec& qdd_max, double factor, const std::string& policy) {
            const int n = static_cast<int>(t.q().size());
            if (!(factor > 0.0 && factor <= 1.0)) throw py::value_error("factor must be in (0, 1]");
            if (policy != "scale" && policy != "refuse") throw py::value_error("policy: 'scale' or 'refuse'");
            t.set_motion_limits(to_vector(qd_max, "qd_max", n), to_vector(qdd_max, "qdd_max", n), factor,
                                policy == "scale" ? TimeScaling::kScale : TimeScaling::kRefuse);
          },
          py::arg("qd_max"), py::arg("qdd_max"), py::arg("factor") = 0.9, py::arg("policy") = "scale",
          "Velocity [rad/s] and acceleration [rad/s^2] limits; moves are planned to factor x them "
          "(policy 'scale' lengthens a move that needs it, 'refuse' refuses it).")
      .def("stop", &QuinticTrajectory::stop, py::arg("duration"),
           "Natural stop of the motion in progress over about duration s; False if no stop keeps the limits.")
      .def_property_readonly("moving", &QuinticTrajectory::moving)
      .def_property_readonly("duration", &QuinticTrajectory::duration, "planned duration of the current move [s]")
      .def_property_readonly("time_in_move", &QuinticTrajectory::time_in_move)
      .def_property_readonly("target", [](const QuinticTrajectory& t) { return out(t.target()); });

  py::class_<VelocityEstimator>(m, "VelocityEstimator", "Filtered finite difference of encoder positions.")
      .def(py::init<int, double, int>(), py::arg("dof"), py::arg("cutoff_hz") = 100.0, py::arg("order") = 2)
      .def(
          "reset",
          [](VelocityEstimator& v, const Vec& q) { v.reset(to_vector(q, "q", static_cast<int>(v.qd().size()))); },
          py::arg("q"))
      .def(
          "update",
          [](VelocityEstimator& v, const Vec& q, double dt) {
            return out(v.update(to_vector(q, "q", static_cast<int>(v.qd().size())), dt));
          },
          py::arg("q"), py::arg("dt"))
      .def_property_readonly("cutoff_hz", &VelocityEstimator::cutoff_hz);

  py::class_<PidGains>(m, "PidGains", "Diagonal PID gains of (3.5).")
      .def(py::init([](const std::optional<Vec>& kp, const std::optional<Vec>& kv, const std::optional<Vec>& ki,
                       int dof, bool force) {
             if (dof < 1 || dof > kMaxJoints) throw py::value_error("dof: 1..6 joints");
             PidGains g = PidGains::thesis(dof);
             g.kp = opt_vec(kp, "kp", dof, g.kp);
             g.kv = opt_vec(kv, "kv", dof, g.kv);
             g.ki = opt_vec(ki, "ki", dof, g.ki);
             g.validate(dof, force);
             return g;
           }),
           py::arg("kp") = py::none(), py::arg("kv") = py::none(), py::arg("ki") = py::none(), py::arg("dof") = 6,
           py::arg("force") = false,
           "Defaults: the dissertation's Kp = Kv = 80, Ki = 4. Refuses gains failing (3.21) unless force.")
      .def_property_readonly(
          "kp", [](const PidGains& g) { return out(g.kp); }, "[1/s^2]")
      .def_property_readonly(
          "kv", [](const PidGains& g) { return out(g.kv); }, "[1/s]")
      .def_property_readonly(
          "ki", [](const PidGains& g) { return out(g.ki); }, "[1/s^3]")
      .def_property_readonly("dof", [](const PidGains& g) { return static_cast<int>(g.kp.size()); })
      .def("__repr__",
           [](const PidGains& g) {
             return "PidGains(kp=" + list_text(g.kp) + ", kv=" + list_text(g.kv) + ", ki=" + list_text(g.ki) +
                    ", dof=" + std::to_string(g.kp.size()) + ")";
           })
      .def(py::pickle(&pid_state, &pid_from_state));

  py::class_<VsGains>(m, "VsGains", "Variable-structure gains of §7.2: Y = F y, -alpha Y - beta sgn_delta(Y).")
      .def(py::init([](const std::optional<Mat>& F_arg, const std::optional<Vec>& alpha, const std::optional<Vec>& beta,
                       double boundary_layer, int dof, const std::string& injection) {
             if (dof < 1 || dof > kMaxJoints) throw py::value_error("dof: 1..6 joints");
             VsGains g = VsGains::thesis();
             if (injection == "model") g.injection = VsInjection::kModel;
             else if (injection != "torque")
               throw py::value_error("injection: expected 'model' (inside M_hat, certified) or 'torque' (§7.2), got '" +
                                     injection + "'");
             if (dof != 6) {
               g.f_eps = VectorJ::Constant(dof, 1.73);
               g.f_e = VectorJ::Constant(dof, 2.05);
               g.f_ed = VectorJ::Constant(dof, 0.9);
               g.alpha = VectorJ::Constant(dof, 16);
               g.beta = VectorJ::Constant(dof, 2);
             }
             if (F_arg) {
               auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(F_arg->obj);
               if (!a) throw py::value_error("F: expected (3,) or (dof, 3)");
               if (a.ndim() == 1 && a.shape(0) == 3) {
                 g.f_eps.setConstant(a.at(0));
                 g.f_e.setConstant(a.at(1));
                 g.f_ed.setConstant(a.at(2));
               } else if (a.ndim() == 2 && a.shape(0) == dof && a.shape(1) == 3) {
                 for (int i = 0; i < dof; ++i) {
                   g.f_eps(i) = a.at(i, 0);
                   g.f_e(i) = a.at(i, 1);
                   g.f_ed(i) = a.at(i, 2);
                 }
               } else {
                 throw py::value_error("F: expected shape (3,) or (dof, 3)");
               }
             }
             g.alpha = opt_vec(alpha, "alpha", dof, g.alpha);
             g.beta = opt_vec(beta, "beta", dof, g.beta);
             g.boundary_layer = boundary_layer;
             g.validate(dof);
             return g;
           }),
           py::arg("F") = py::none(), py::arg("alpha") = py::none(), py::arg("beta") = py::none(),
           py::arg("boundary_layer") = 1e-13, py::arg("dof") = 6, py::arg("injection") = "torque",
           "Defaults: the dissertation's F (7.1), alpha (7.2), beta, delta = 1e-13 (App. E) and its torque injection "
           "(§7.2). injection='model' puts v = -alpha Y - beta sgn(Y) inside M_hat (alpha [1/s], beta [rad/s^2]): "
           "the certified law of docs/lmi.md.")
      .def_property_readonly("F",
                             [](const VsGains& g) {
                               py::array_t<double> a({static_cast<int>(g.f_e.size()), 3});
                               auto r = a.mutable_unchecked<2>();
                               for (int i = 0; i < g.f_e.size(); ++i) {
                                 r(i, 0) = g.f_eps(i);
                                 r(i, 1) = g.f_e(i);
                                 r(i, 2) = g.f_ed(i);
                               }
                               return a;
                             })
      .def_property_readonly("alpha", [](const VsGains& g) { return out(g.alpha); })
      .def_property_readonly("beta", [](const VsGains& g) { return out(g.beta); })
      .def_property_readonly("dof", [](const VsGains& g) { return static_cast<int>(g.alpha.size()); })
      .def("__repr__",
           [](const VsGains& g) {  // the constructor's arguments: eval(repr(g)) is g again
             std::string F = "[";
             for (Eigen::Index i = 0; i < g.f_e.size(); ++i)
               F += std::string(i ? ", " : "") + "[" + number_text(g.f_eps(i)) + ", " + number_text(g.f_e(i)) + ", " +
                    number_text(g.f_ed(i)) + "]";
             return "VsGains(F=" + F + "], alpha=" + list_text(g.alpha) + ", beta=" + list_text(g.beta) +
                    ", boundary_layer=" + number_text(g.boundary_layer) + ", dof=" + std::to_string(g.alpha.size()) +
                    ", injection='" + to_string(g.injection) + "')";
           })
      .def(py::pickle(&vs_state, &vs_from_state))
      .def_readonly("boundary_layer", &VsGains::boundary_layer)
      .def_property_readonly(
          "injection", [](const VsGains& g) { return std::string(to_string(g.injection)); },
          "'model' (inside M_hat) or 'torque' (the dissertation's §7.2)");

  m.def(
      "load_gains",
      [](const std::string& path, int dof) {
        PidGains pid;
        VsGains vs;
        bool force = false;
        load_gains_file(path, dof, pid, vs, force);
        return py::make_tuple(pid, vs, force);
      },
      py::arg("path"), py::arg("dof") = 6, "Read a gains YAML file: (PidGains, VsGains, force).");

  py::class_<Controller, std::unique_ptr<Controller>>(m, "Controller",
                                                      "A control law of the registry with a rigid-body model.")
      .def(py::init([](ControllerKind kind, const RobotModel& model, const PidGains& pid, const VsGains& vs,
                       ModelPoint point, bool force) {
             return make_controller(kind,
                                    LawArgs{std::make_shared<RigidBodyInverseModel>(model), pid, vs, point, force});
           }),
           py::arg("kind"), py::arg("model"), py::arg("pid"), py::arg("vs"),
           py::arg_v("point", ModelPoint::kActual, "ModelPoint.ACTUAL"), py::arg("force") = false)
      .def("reset", &Controller::reset)
      .def_property_readonly("kind", &Controller::kind)
      .def_property_readonly("name", [](const Controller& c) { return std::string(to_string(c.kind())); })
      .def_property("half_step_prediction", &Controller::half_step_prediction, &Controller::set_half_step_prediction,
                    "evaluate the model at x + xd dt/2 (default True)")
      .def(
          "compute",
          [](Controller& c, const Vec& q, const Vec& qd, const Vec& q_d, const Vec& qd_d, const Vec& qdd_d, double dt) {
            const int n = c.dof();
            const VectorJ a = to_vector(q, "q", n), b = to_vector(qd, "qd", n), d1 = to_vector(q_d, "q_d", n),
                          d2 = to_vector(qd_d, "qd_d", n), d3 = to_vector(qdd_d, "qdd_d", n);
            ControlOutput out(n);
            c.compute(ControlInput{&a, &b, &d1, &d2, &d3, dt}, out);
            py::dict r;
            r["tau"] = py_util::out(out.tau);
            r["tau_model"] = py_util::out(out.tau_model);
            r["e"] = py_util::out(out.e);
            r["ed"] = py_util::out(out.ed);
            r["eps"] = py_util::out(out.eps);
            r["Y"] = py_util::out(out.Y);
            return r;
          },
          py::arg("q"), py::arg("qd"), py::arg("q_d"), py::arg("qd_d"), py::arg("qdd_d"), py::arg("dt") = 1e-3);

  py::class_<Scenario>(m, "Scenario", "An uncertainty scenario: the true plant and the controller's model.")
      .def_readonly("name", &Scenario::name)
      .def_readonly("source", &Scenario::source)
      .def_readonly("description", &Scenario::description)
      .def_readonly("plant", &Scenario::plant)
      .def_readonly("model", &Scenario::model)
      .def_readonly("payload", &Scenario::payload)
      .def_readonly("substeps", &Scenario::substeps)
      .def_readonly("quantise", &Scenario::quantise)
      .def_readonly("velocity_cutoff_hz", &Scenario::velocity_cutoff_hz)
      .def_readonly("delay_cycles", &Scenario::delay_cycles)
      .def_property_readonly("integrator",
                             [](const Scenario& s) {
                               return s.integrator == Integrator::kRk4                ? "rk4"
                                      : s.integrator == Integrator::kRk4FrozenInertia ? "rk4_frozen_inertia"
                                                                                      : "rk4_frozen_rigid_body";
                             })
      .def_readonly("encoder_noise_counts", &Scenario::encoder_noise)
      .def_readonly("dt", &Scenario::dt);
  m.def("load_scenario", &load_scenario, py::arg("path"), "Read a scenario YAML; errors name the file and field.");

  py::class_<NeuralInverseModel, std::unique_ptr<NeuralInverseModel>>(
      m, "NeuralInverseModel",
      "A learned f_hat(q, qd, qdd) from a densort-nn weight file, as the 1 kHz loop evaluates it.")
      .def(py::init([](const std::string& path, int dof) { return NeuralInverseModel::load(path, dof); }),
           py::arg("path"), py::arg("dof") = 6)
      .def_property_readonly("parameter_count", &NeuralInverseModel::parameter_count)
      .def(
          "tau",
          [](NeuralInverseModel& nn, const Vec& q, const Vec& qd, const Vec& qdd) {
            const int n = nn.dof();
            VectorJ tau(n);
            nn.tau(to_vector(q, "q", n), to_vector(qd, "qd", n), to_vector(qdd, "qdd", n), tau);
            return out(tau);
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"))
      .def(
          "tau_batch",
          [](NeuralInverseModel& nn, const Rows& X_arg) {
            const int n = nn.dof();
            const CArray X = to_rows(X_arg, "X", 3 * n);
            py::array_t<double> out({X.shape(0), static_cast<py::ssize_t>(n)});
            auto x = X.unchecked<2>();
            auto o = out.mutable_unchecked<2>();
            VectorJ q(n), qd(n), qdd(n), t(n);
            for (py::ssize_t k = 0; k < X.shape(0); ++k) {
              for (int i = 0; i < n; ++i) {
                q(i) = x(k, i);
                qd(i) = x(k, n + i);
                qdd(i) = x(k, 2 * n + i);
              }
              nn.tau(q, qd, qdd, t);
              for (int i = 0; i < n; ++i) o(k, i) = t(i);
            }
            return out;
          },
          py::arg("X"), "Evaluate rows [q, qd, qdd] (C++ inference, float64).");
}
