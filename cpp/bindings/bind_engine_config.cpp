// Bindings of densort/engine_config.hpp: the engine config's check and its table of keys.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "densort/engine_config.hpp"

namespace py = pybind11;
using namespace densort;

void bind_engine_config(py::module_& m) {
  m.def(
      "check_engine_config", [](const std::string& path) { (void)load_engine_config(path); }, py::arg("path"),
      "Raise ConfigError (a ValueError) naming the field if densort-engine would refuse this config.");
  m.def(
      "engine_config_keys",
      [] {
        py::list out;
        for (const ConfigKey& k : engine_config_keys()) {
          py::dict d;
          d["key"] = k.key;
          d["type"] = k.type;
          d["default"] = k.fallback;
          d["unit"] = k.unit;
          d["choices"] = k.choices;
          d["doc"] = k.doc;
          if (k.range.any())
            d["range"] = py::dict(py::arg("lo") = k.range.lo, py::arg("hi") = k.range.hi,
                                  py::arg("lo_open") = k.range.lo_open, py::arg("hi_open") = k.range.hi_open,
                                  py::arg("whole") = k.range.whole, py::arg("text") = k.range.text(k.unit));
          else d["range"] = py::none();
          out.append(d);
        }
        return out;
      },
      "The engine config's keys, in the order they are read (densort/engine_config.hpp): [{key, type, default, "
      "unit, choices, doc, range}]; range {lo, hi, lo_open, hi_open, whole, text} for a number, else None.");
  m.def("engine_config_help", &engine_config_help, py::arg("markdown") = false,
        "The keys as `densort-engine --help-config` prints them (markdown: docs/reference/engine-config.md).");
}
