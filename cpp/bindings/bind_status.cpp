// Bindings of densort/status.hpp: the status record's field list.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "densort/status.hpp"

namespace py = pybind11;

void bind_status(py::module_& m) {
  m.def(
      "status_fields",
      [] {
        py::list out;
        for (const densort::StatusFieldInfo& f : densort::status_fields()) {
          py::dict d;
          d["name"] = f.name;
          d["lcm_type"] = f.lcm_type;
          d["count"] = f.count;
          d["per_joint"] = f.per_joint;
          d["origin"] = f.origin;
          d["doc"] = f.doc;
          out.append(d);
        }
        return out;
      },
      "The status record's field list (densort/status.hpp), in status_t's order: [{name, lcm_type, count, "
      "per_joint, origin, doc}]; origin 'cycle' (every cycle), 'wire' (set as it is published), 'seal' (the MAC) "
      "or 'local' (not in status_t).");
}
