// Private helpers for the bindings: numpy <-> fixed-capacity Eigen with
// argument-named ValueErrors (wrong shape, NaN, inf).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "densort/types.hpp"

namespace densort::py_util {

namespace py = pybind11;

inline VectorJ to_vector(const py::handle& obj, const char* name, int n, bool allow_nonfinite = false) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    throw py::value_error(std::string(name) + ": expected an array of " + std::to_string(n) + " numbers");
  }
  if (!a) throw py::value_error(std::string(name) + ": expected an array of " + std::to_string(n) + " numbers");
  if (a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ",), got " +
                          (a.ndim() == 1 ? "(" + std::to_string(a.shape(0)) + ",)" : std::to_string(a.ndim()) + "-d array"));
  VectorJ v(n);
  const double* d = a.data();
  for (int i = 0; i < n; ++i) {
    if (!allow_nonfinite && !std::isfinite(d[i]))
      throw py::value_error(std::string(name) + "[" + std::to_string(i) + "] is not finite");
    v(i) = d[i];
  }
  return v;
}

inline Vector3 to_vec3(const py::handle& obj, const char* name) {
  const VectorJ v = to_vector(obj, name, 3);
  return Vector3(v(0), v(1), v(2));
}

inline Matrix3 to_mat3(const py::handle& obj, const char* name) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3)
    throw py::value_error(std::string(name) + ": expected a 3x3 array");
  Matrix3 M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      M(r, c) = a.at(r, c);
      if (!std::isfinite(M(r, c))) throw py::value_error(std::string(name) + " is not finite");
    }
  return M;
}

template <class Derived>
py::array_t<double> to_numpy(const Eigen::MatrixBase<Derived>& m) {
  if (m.cols() == 1) {
    py::array_t<double> out(m.rows());
    auto r = out.mutable_unchecked<1>();
    for (Eigen::Index i = 0; i < m.rows(); ++i) r(i) = m(i, 0);
    return out;
  }
  py::array_t<double> out({m.rows(), m.cols()});
  auto r = out.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) r(i, j) = m(i, j);
  return out;
}

inline py::array_t<double> transform_to_numpy(const Transform& T) {
  py::array_t<double> out({4, 4});
  auto r = out.mutable_unchecked<2>();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) r(i, j) = (i < 3 && j < 3) ? T.R(i, j) : (i < 3 ? T.p(i) : (j == 3 ? 1.0 : 0.0));
  return out;
}

}  // namespace densort::py_util
