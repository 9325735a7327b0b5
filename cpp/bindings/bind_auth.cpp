// densort._core: the key file and the MAC of densort/auth.hpp (so tests can
// check the C++ side against Python's standard library).
#include <pybind11/native_enum.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cctype>
#include <string>

#include "densort/auth.hpp"
#include "densort/supervisor.hpp"

namespace py = pybind11;
using namespace densort;

void bind_auth(py::module_& m) {
  m.def(
      "auth_sign",
      [](py::bytes key, const std::string& prefix, py::bytes data) {
        const std::string k = key, d = data;
        if (k.size() != auth::kKeyBytes) throw std::invalid_argument("auth_sign: the key has 32 bytes");
        auth::Key kk;
        std::copy(k.begin(), k.end(), kk.bytes.begin());
        std::uint8_t out[auth::kMacBytes];
        auth::sign(kk, prefix, reinterpret_cast<const std::uint8_t*>(d.data()), d.size(), out);
        return py::bytes(reinterpret_cast<const char*>(out), sizeof out);
      },
      py::arg("key"), py::arg("prefix"), py::arg("data"),
      "HMAC-SHA-256(key, prefix || 0x00 || data) (densort/auth.hpp)");
  m.def(
      "auth_load_key",
      [](const std::string& path) {
        const auth::Key k = auth::load_key(path);
        return py::bytes(reinterpret_cast<const char*>(k.bytes.data()), k.bytes.size());
      },
      py::arg("path"), "Read a key file as the engine does (raises RuntimeError naming the problem)");
  m.def("auth_default_key_path", &auth::default_key_path);
  // The reason codes and supervisor states, defined once in densort/supervisor.hpp;
  // densort.reasons mirrors them from here, as tables and as enum.IntEnum types.
  m.def(
      "reason_table",
      [] {
        std::vector<std::tuple<int, std::string, std::string>> t;
        for (Reason r : kAllReasons) t.emplace_back(static_cast<int>(r), name(r), to_string(r));
        return t;
      },
      "(code, name, text) of every reason code (densort/supervisor.hpp).");
  m.def(
      "state_table",
      [] {
        std::vector<std::tuple<int, std::string>> t;
        for (SupervisorState s : kAllStates) t.emplace_back(static_cast<int>(s), to_string(s));
        return t;
      },
      "(code, name) of every supervisor state (densort/supervisor.hpp).");
  {
    py::native_enum<SupervisorState> e(m, "SupervisorState", "enum.IntEnum",
                                       "The supervisor's states (status_t.state; densort/supervisor.hpp).");
    for (SupervisorState s : kAllStates) e.value(to_string(s), s);
    e.finalize();
  }
  {
    py::native_enum<Reason> e(
        m, "Reason", "enum.IntEnum",
        "Reason codes of refusals (last_refusal) and faults (fault_code); densort/supervisor.hpp.");
    for (Reason r : kAllReasons) {
      std::string upper = name(r);
      for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      e.value(upper.c_str(), r, to_string(r));
    }
    e.finalize();
  }
}
