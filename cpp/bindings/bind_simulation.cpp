// Bindings of densort/simulation.hpp: Simulation, the engine on the simulated
// plant at a virtual clock (the experiments' and sweeps' runs). Its log is the
// status record (named as in status_t, status_arrays.hpp) and the true plant.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <functional>
#include <optional>

#include "bind_util.hpp"
#include "densort/simulation.hpp"
#include "status_arrays.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

namespace {

py::array_t<double> rows(const std::vector<double>& v, int steps, int n) {
  py::array_t<double> a({steps, n});
  std::copy(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(steps) * n, a.mutable_data());
  return a;
}

/// The status fields, then the simulation's own.
py::dict log_to_dict(const SimulationLog& L) {
  py::dict d = status_to_dict(L.status, nullptr, L.n);
  py::array_t<double> t(L.steps);
  std::copy(L.t.begin(), L.t.begin() + L.steps, t.mutable_data());
  d["t"] = t;
  const std::pair<const char*, const std::vector<double>*> fields[] = {{"q_true", &L.q_true},
                                                                       {"qd_true", &L.qd_true},
                                                                       {"qdd_true", &L.qdd_true},
                                                                       {"tau_applied", &L.tau_applied},
                                                                       {"tau_model", &L.tau_model},
                                                                       {"tau_error", &L.tau_error},
                                                                       {"eps", &L.eps}};
  for (const auto& f : fields) d[f.first] = rows(*f.second, L.steps, L.n);
  py::array_t<std::uint8_t> stop(L.steps);
  for (int k = 0; k < L.steps; ++k) stop.mutable_at(k) = L.on_stop[k];
  d["on_stop"] = stop;  // joints on a hard stop after the step, bit i = joint i+1
  d["rejected"] = py::cast(L.rejected);
  d["faulted"] = L.faulted;
  d["fault_step"] = L.fault_step;
  return d;
}

std::vector<Setpoint> setpoints_of(const py::list& setpoints, int n) {
  std::vector<Setpoint> sp;
  for (auto item : setpoints) {
    auto tup = item.cast<py::tuple>();
    if (tup.size() != 3) throw py::value_error("setpoints: each is (t, q, duration)");
    Setpoint p;
    p.t = tup[0].cast<double>();
    p.q = to_vector(tup[1], "setpoint q", n, true);
    p.duration = tup[2].cast<double>();
    sp.push_back(p);
  }
  return sp;
}

SimulationLog run(Simulation& s, const py::list& setpoints, double duration, ExcitationTrajectory* excitation,
                  double excitation_start) {
  const int n = s.plant().dof();
  const std::vector<Setpoint> sp = setpoints_of(setpoints, n);
  if (excitation && excitation->dof() != n) throw py::value_error("excitation: wrong number of joints");
  SimulationLog L;
  s.set_excitation(excitation, excitation_start);
  try {
    py::gil_scoped_release release;
    L = s.run(sp, duration);
  } catch (...) {
    s.set_excitation(nullptr, 0.0);
    throw;
  }
  s.set_excitation(nullptr, 0.0);
  return L;
}

constexpr double kDeg = M_PI / 180.0;

}  // namespace

void bind_simulation(py::module_& m) {
  py::class_<Simulation>(m, "Simulation",
                         "The engine on the simulated plant at a virtual clock, lock-step: the same sequencer, "
                         "supervisor and status record as densort-engine (densort/simulation.hpp).")
      .def(py::init([](const Scenario& s, ControllerKind kind, const PidGains& pid, const VsGains& vs, ModelPoint point,
                       bool force, const std::string& network, double following_error_deg, double position_margin_deg,
                       double velocity_factor) {
             const SimulationLimits lim{position_margin_deg * kDeg, velocity_factor, following_error_deg * kDeg};
             return std::make_unique<Simulation>(s, kind, pid, vs, point, force, network, lim);
           }),
           py::arg("scenario"), py::arg("kind"), py::arg("pid"), py::arg("vs"),
           py::arg_v("point", ModelPoint::kActual, "ModelPoint.ACTUAL"), py::arg("force") = false,
           py::arg("network") = "", py::arg("following_error_deg") = 10.0, py::arg("position_margin_deg") = 2.0,
           py::arg("velocity_factor") = 1.2,
           "The supervisor's limits are the engine's defaults (docs/engine.md, \"Supervisor\"): it latches FAULT "
           "beyond them, and the motors are off from there.")
      .def(
          "reset",
          [](Simulation& s, const Vec& q_true, const Vec& q_ref) {
            const int n = s.plant().dof();
            s.reset(to_vector(q_true, "q_true", n), to_vector(q_ref, "q_ref", n));
          },
          py::arg("q_true"), py::arg("q_ref"))
      .def(
          "run",
          [](Simulation& s, py::list setpoints, double duration,
             std::optional<std::reference_wrapper<ExcitationTrajectory>> excitation, double excitation_start) {
            return log_to_dict(
                run(s, setpoints, duration, excitation ? &excitation->get() : nullptr, excitation_start));
          },
          py::arg("setpoints"), py::arg("duration"), py::arg("excitation") = py::none(),
          py::arg("excitation_start") = 0.0,
          "Run lock-step (GIL released). setpoints: [(t [s], q [rad], duration [s])]. Returns a dict of arrays: the "
          "status fields (status_t's names and meanings: q measured, qd estimated) and the true plant (q_true, "
          "qd_true, qdd_true, tau_applied, tau_model, tau_error, eps, on_stop), t, rejected, faulted, fault_step.")
      .def_property(
          "half_step_prediction", [](Simulation& s) { return s.cycle().controller().half_step_prediction(); },
          [](Simulation& s, bool on) { s.cycle().controller().set_half_step_prediction(on); },
          "the active controller evaluates its model half a period ahead (default True)")
      .def_property_readonly(
          "stop_impacts", [](Simulation& s) { return s.plant().stop_impacts(); },
          "impacts of the plant's joints on their hard stops since reset (docs/model.md)")
      .def_property_readonly(
          "stops",
          [](Simulation& s) { return py::make_tuple(to_numpy(s.plant().stop_min()), to_numpy(s.plant().stop_max())); },
          "the plant's hard stops (q_min, q_max) [rad]");
}
