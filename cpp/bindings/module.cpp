// densort._core — the C++ library bound for Python. Private: use `densort`.
// One bind_<concept>.cpp per public header (cpp/include/densort/), as Pinocchio does.
#include <pybind11/pybind11.h>

#include "densort/error.hpp"

namespace py = pybind11;

void bind_model(py::module_& m);
void bind_control(py::module_& m);
void bind_auth(py::module_& m);
void bind_engine(py::module_& m);
void bind_ident(py::module_& m);
void bind_kinematics(py::module_& m);
void bind_simulation(py::module_& m);
void bind_status(py::module_& m);
void bind_engine_config(py::module_& m);

namespace {

/// densort::Error's classes as densort.errors' (each also the built-in base
/// its C++ class has: ConfigError a ValueError, the others a RuntimeError);
/// any other std::invalid_argument a ValueError.
void raise(const char* cls, const char* what) {
  PyErr_SetString(py::module_::import("densort.errors").attr(cls).ptr(), what);
}

void register_errors() {
  (void)py::module_::import("densort.errors");  // at initialisation: it imports nothing from the package
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const densort::ConfigError& e) {
      raise("ConfigError", e.what());
    } catch (const densort::DriveError& e) {
      raise("DriveError", e.what());
    } catch (const densort::AuthError& e) {
      raise("AuthError", e.what());
    } catch (const densort::StateError& e) {
      raise("StateError", e.what());
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "densort C++ core (private; import densort instead)";
  register_errors();
  // in dependency order: a signature names only classes bound before it (type stubs)
  bind_model(m);
  bind_ident(m);
  bind_control(m);
  bind_simulation(m);
  bind_auth(m);
  bind_status(m);
  bind_engine_config(m);
  bind_engine(m);
  bind_kinematics(m);
}
