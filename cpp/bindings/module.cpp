// densort._core — the C++ library bound for Python. Private: use `densort`.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_model(py::module_& m);
void bind_control(py::module_& m);
void bind_auth(py::module_& m);
void bind_engine(py::module_& m);
void bind_ident(py::module_& m);
void bind_kinematics(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "densort C++ core (private; import densort instead)";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  // in dependency order: a signature names only classes bound before it (type stubs)
  bind_model(m);
  bind_ident(m);
  bind_control(m);
  bind_auth(m);
  bind_engine(m);
  bind_kinematics(m);
}
