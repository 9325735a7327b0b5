// Bindings: IkStatus and IkResult (densort/ik.hpp), what Kinematics.ik returns.
#include <pybind11/native_enum.h>
#include <pybind11/pybind11.h>

#include <cstdio>

#include "bind_util.hpp"
#include "densort/ik.hpp"

namespace py = pybind11;
using namespace densort;
using namespace densort::py_util;

namespace {

constexpr IkStatus kAllStatus[] = {IkStatus::kOk,       IkStatus::kNotFinite,    IkStatus::kNotUnitQuaternion,
                                   IkStatus::kNotRigid, IkStatus::kUnreachable,  IkStatus::kJointLimits,
                                   IkStatus::kSingular, IkStatus::kNotConverged, IkStatus::kWrongSize};
constexpr const char* kStatusNames[] = {"OK",           "NOT_FINITE", "NOT_UNIT_QUATERNION", "NOT_RIGID", "UNREACHABLE",
                                        "JOINT_LIMITS", "SINGULAR",   "NOT_CONVERGED",       "WRONG_SIZE"};

/// What went wrong, in words and numbers (the status's detail, ik.hpp).
std::string reason(const IkResult& r) {
  char buf[200];
  switch (r.status) {
    case IkStatus::kUnreachable:
      if (r.detail > 0) {
        std::snprintf(buf, sizeof buf, "unreachable: %.3g m out of reach", r.detail);
        return buf;
      }
      return "unreachable: no solution of the requested branch";
    case IkStatus::kJointLimits:
      std::snprintf(buf, sizeof buf, "outside the joint limits: joint %d by %.3g deg", r.joint + 1,
                    r.detail * 180.0 / M_PI);
      return buf;
    case IkStatus::kSingular:
      if (r.singularity == Singularity::kNone)
        std::snprintf(buf, sizeof buf, "too close to a singularity: manipulability %.3g", r.detail);
      else
        std::snprintf(buf, sizeof buf, "too close to the %s singularity: %.3g %s", to_string(r.singularity), r.detail,
                      r.singularity == Singularity::kWrist ? "rad" : "m");
      return buf;
    case IkStatus::kNotConverged:
      std::snprintf(buf, sizeof buf, "no solution found within the budget (best residual %.3g)", r.detail);
      return buf;
    default: return to_string(r.status);
  }
}

}  // namespace

void bind_ik_result(py::module_& m) {
  {
    py::native_enum<IkStatus> e(m, "IkStatus", "enum.IntEnum",
                                "Why an inverse kinematics failed, or OK (densort/ik.hpp; docs/kinematics.md).");
    for (std::size_t k = 0; k < std::size(kAllStatus); ++k) e.value(kStatusNames[k], kAllStatus[k]);
    e.finalize();
  }
  py::class_<IkResult>(m, "IkResult", "An inverse kinematics' answer: .ok, .q [rad], .reason, .branch.")
      .def_property_readonly("ok", &IkResult::ok, "Whether a solution was found (residual <= 1e-10 m and rad).")
      .def_property_readonly(
          "q", [](const IkResult& r) { return out(r.q); }, "The joint angles [rad] (the seed on failure).")
      .def_readonly("status", &IkResult::status, "IkStatus.")
      .def_property_readonly("reason", &reason, "'ok', or why not, with the numbers (docs/kinematics.md).")
      .def_property_readonly(
          "branch",
          [](const IkResult& r) -> py::object {
            return r.branch < 0 ? py::object(py::none()) : py::object(py::str(ik_branch::name(r.branch)));
          },
          "'front-up-noflip' ... 'back-down-flip' (shoulder, elbow, wrist), None without the closed-form geometry.")
      .def_readonly("branch_bits", &IkResult::branch,
                    "The branch as bits: shoulder back 1, elbow down 2, wrist flip 4.")
      .def_readonly("position_error", &IkResult::position_error, "|p - p_target| of the tool [m].")
      .def_readonly("rotation_error", &IkResult::rotation_error, "|log(R_target R^T)| of the tool [rad].")
      .def_readonly("detail", &IkResult::detail,
                    "UNREACHABLE: m out of reach; JOINT_LIMITS: rad beyond; SINGULAR: the distance; NOT_CONVERGED: "
                    "best residual.")
      .def_property_readonly(
          "joint",
          [](const IkResult& r) -> py::object { return r.joint < 0 ? py::object(py::none()) : py::int_(r.joint); },
          "JOINT_LIMITS: the joint (0-based) beyond its limit.")
      .def_property_readonly(
          "singularity",
          [](const IkResult& r) -> py::object {
            return r.singularity == Singularity::kNone ? py::object(py::none()) : py::str(to_string(r.singularity));
          },
          "SINGULAR: 'wrist', 'elbow' or 'shoulder' (None: the numerical solver's manipulability).")
      .def_readonly("iterations", &IkResult::iterations, "Numerical solver: iterations used.")
      .def_readonly("restarts", &IkResult::restarts, "Numerical solver: restarts used.")
      .def("__repr__", [](const IkResult& r) {
        std::string q;
        for (int i = 0; i < r.q.size(); ++i) q += (i ? ", " : "") + std::to_string(r.q(i)).substr(0, 8);
        return "IkResult(" + (r.ok() ? std::string("ok, branch ") + ik_branch::name(r.branch) : reason(r)) + ", q=[" +
               q + "])";
      });
}
