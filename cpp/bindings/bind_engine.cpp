// densort._core.LocalEngine: the engine in-process (cpp/src/io/local_engine.hpp),
// wrapped by densort.Engine (python/densort/engine.py). Status samples come
// back as numpy arrays under the names of status_t's fields.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bind_util.hpp"
#include "io/local_engine.hpp"

namespace py = pybind11;
using namespace densort;
using densort::py_util::to_vector;
using densort::py_util::Vec;

namespace {

/// Samples -> {field: array}, the names of status_t (njoints columns for per-joint fields).
py::dict samples_to_dict(const std::vector<StatusSample>& v, int n) {
  const py::ssize_t N = static_cast<py::ssize_t>(v.size());
  py::dict d;
  auto joint = [&](const char* name, auto member) {
    py::array_t<double> a({N, static_cast<py::ssize_t>(n)});
    auto r = a.mutable_unchecked<2>();
    for (py::ssize_t k = 0; k < N; ++k)
      for (int i = 0; i < n; ++i) r(k, i) = (v[static_cast<std::size_t>(k)].*member)[i];
    d[name] = a;
  };
  auto joint_int = [&](const char* name, auto member) {
    py::array_t<std::int32_t> a({N, static_cast<py::ssize_t>(n)});
    auto r = a.mutable_unchecked<2>();
    for (py::ssize_t k = 0; k < N; ++k)
      for (int i = 0; i < n; ++i) r(k, i) = (v[static_cast<std::size_t>(k)].*member)[i];
    d[name] = a;
  };
  auto scalar = [&](const char* name, auto member, auto type_tag) {
    using T = decltype(type_tag);
    py::array_t<T> a(N);
    auto r = a.template mutable_unchecked<1>();
    for (py::ssize_t k = 0; k < N; ++k) r(k) = static_cast<T>(v[static_cast<std::size_t>(k)].*member);
    d[name] = a;
  };
  scalar("utime", &StatusSample::utime, std::int64_t{});
  scalar("cycle", &StatusSample::cycle, std::int64_t{});
  joint("q", &StatusSample::q);
  joint("qd", &StatusSample::qd);
  joint("q_ref", &StatusSample::q_ref);
  joint("qd_ref", &StatusSample::qd_ref);
  joint("qdd_ref", &StatusSample::qdd_ref);
  joint("target", &StatusSample::target);
  joint("tau_cmd", &StatusSample::tau_cmd);
  joint("current_cmd", &StatusSample::current_cmd);
  joint("e", &StatusSample::e);
  joint("Y", &StatusSample::Y);
  joint("current_meas", &StatusSample::current_meas);
  joint("tau_meas", &StatusSample::tau_meas);
  joint_int("joint_status", &StatusSample::joint_status);
  joint_int("joint_error", &StatusSample::joint_error);
  scalar("controller", &StatusSample::controller, std::int8_t{});
  scalar("state", &StatusSample::state, std::int8_t{});
  scalar("fault_code", &StatusSample::fault_code, std::int32_t{});
  scalar("last_setpoint_seq", &StatusSample::last_setpoint_seq, std::int64_t{});
  scalar("last_command_seq", &StatusSample::last_command_seq, std::int64_t{});
  scalar("last_gains_seq", &StatusSample::last_gains_seq, std::int64_t{});
  scalar("last_network_seq", &StatusSample::last_network_seq, std::int64_t{});
  scalar("moving", &StatusSample::moving, bool{});
  scalar("saturated", &StatusSample::saturated, bool{});
  scalar("blending", &StatusSample::blending, bool{});
  scalar("compute_us", &StatusSample::compute_us, double{});
  scalar("wake_us", &StatusSample::wake_us, double{});
  scalar("drive", &StatusSample::drive, std::int8_t{});
  scalar("drive_fresh", &StatusSample::drive_fresh, bool{});
  scalar("drive_misses", &StatusSample::drive_misses, std::int32_t{});
  scalar("drive_rtt_us", &StatusSample::drive_rtt_us, double{});
  scalar("drive_missed", &StatusSample::drive_missed, std::int64_t{});
  scalar("drive_lost", &StatusSample::drive_lost, std::int64_t{});
  scalar("drive_error", &StatusSample::drive_error, std::int64_t{});
  scalar("current_measured", &StatusSample::current_measured, bool{});
  scalar("lease_holder", &StatusSample::lease_holder, std::int64_t{});
  scalar("move_duration", &StatusSample::move_duration, double{});
  py::array_t<std::int8_t> nj(N);
  auto r = nj.mutable_unchecked<1>();
  for (py::ssize_t k = 0; k < N; ++k) r(k) = static_cast<std::int8_t>(n);
  d["njoints"] = nj;
  return d;
}

py::dict reply_to_dict(const ReplyEvent& e) {
  py::dict d;
  d["seq"] = e.who.seq;
  d["client_id"] = e.who.client_id;
  d["request"] = static_cast<int>(e.request);
  d["command"] = static_cast<int>(e.command);
  d["result"] = static_cast<int>(e.result);
  d["state"] = static_cast<int>(e.state);
  d["duration"] = e.duration;
  d["cycle"] = e.cycle;
  return d;
}

}  // namespace

void bind_engine(py::module_& m) {
  using io::LocalEngine;
  py::class_<LocalEngine>(m, "LocalEngine",
                          "The engine in-process: the same Engine, Loop and Gate as densort-engine, one local client "
                          "(use densort.Engine).")
      .def(py::init([](const std::string& config, const std::string& clock, bool realtime, const std::string& scenario,
                       const std::string& drive) {
             EngineConfig c = load_engine_config(config);
             if (!drive.empty()) {
               parse_drive_url(drive, c.drive);
               check_controller_for_drive(c, "drive " + drive);
             }
             if (!scenario.empty()) {
               c.scenario = load_scenario(scenario);
               c.gain_limits.beta_max = c.scenario.plant.tau_max();
               if (c.start_q.size() != c.scenario.plant.n)
                 throw std::invalid_argument("scenario '" + scenario + "' has another joint count than the config");
             }
             if (clock != "virtual" && clock != "wall") throw py::value_error("clock: 'virtual' or 'wall'");
             return std::make_unique<LocalEngine>(c, clock == "wall" ? ClockKind::kWall : ClockKind::kVirtual,
                                                  realtime);
           }),
           py::arg("config"), py::arg("clock") = "virtual", py::arg("realtime") = false, py::arg("scenario") = "",
           py::arg("drive") = "")
      .def_property_readonly("dof", [](LocalEngine& e) { return e.engine().dof(); })
      .def_property_readonly("dt", [](LocalEngine& e) { return e.engine().dt(); })
      .def_property_readonly("instance", &LocalEngine::instance)
      .def_property_readonly("client_id", &LocalEngine::client_id)
      .def_property_readonly("clock", [](LocalEngine& e) { return e.clock() == ClockKind::kWall ? "wall" : "virtual"; })
      .def(
          "setpoint",
          [](LocalEngine& e, const Vec& q, double duration) {
            const int n = e.engine().dof();
            const VectorJ v = to_vector(q, "q", n, true);
            return e.setpoint(v.data(), n, duration);
          },
          py::arg("q"), py::arg("duration"), "Send a setpoint [rad], [s]; returns its seq.")
      .def("gains", &LocalEngine::gains, py::arg("pid"), py::arg("vs"), py::arg("force") = false)
      .def("command", &LocalEngine::command, py::arg("command"), py::arg("controller") = 0)
      .def("stop", &LocalEngine::stop, py::arg("estop"))
      .def("network", &LocalEngine::network, py::arg("path"))
      .def(
          "reply",
          [](LocalEngine& e, std::int64_t seq, int max_cycles) -> std::optional<py::dict> {
            ReplyEvent r;
            bool got;
            {
              py::gil_scoped_release release;
              got = e.reply(seq, r, max_cycles);
            }
            if (!got) return std::nullopt;
            return reply_to_dict(r);
          },
          py::arg("seq"), py::arg("max_cycles") = 1000,
          "The reply to request seq (running the loop until it comes), or None.")
      .def(
          "step",
          [](LocalEngine& e, std::int64_t n) {
            py::gil_scoped_release release;
            e.step(n);
          },
          py::arg("cycles"), "Virtual clock: run this many cycles; wall clock: wait as many periods.")
      .def(
          "take_status", [](LocalEngine& e) { return samples_to_dict(e.take_status(), e.engine().dof()); },
          "Status samples since the last call, as {status_t field: array}.")
      .def("latest", [](LocalEngine& e) { return samples_to_dict({e.latest()}, e.engine().dof()); })
      .def("close", &LocalEngine::close, "The safe stop (FAULT 25, final) and the end of the loop.");
}
