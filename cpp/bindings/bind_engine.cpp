// densort._core.LocalEngine: the engine in-process (cpp/src/io/local_engine.hpp),
// wrapped by densort.Engine (python/densort/engine.py). Status samples come
// back as numpy arrays under the names of status_t's fields.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bind_util.hpp"
#include "io/local_engine.hpp"
#include "status_arrays.hpp"

namespace py = pybind11;
using namespace densort;
using densort::py_util::to_vector;
using densort::py_util::Vec;

namespace {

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
          "take_status",
          [](LocalEngine& e) {
            const LocalEngine::Published p = e.take_status();
            return py_util::status_to_dict(p.samples, &p.wire, e.engine().dof());
          },
          "Status samples since the last call, as {status_t field: array}.")
      .def("latest",
           [](LocalEngine& e) {
             const std::vector<StatusWire> w{e.latest_wire()};
             return py_util::status_to_dict({e.latest()}, &w, e.engine().dof());
           })
      .def("close", &LocalEngine::close, "The safe stop (FAULT 25, final) and the end of the loop.");
}
