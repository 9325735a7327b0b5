// Private helpers for the bindings: numpy <-> fixed-capacity Eigen with
// argument-named ValueErrors (wrong shape, NaN, inf).
//
// Array arguments are typed in signatures and stubs as pybind11/eigen.h types
// them (`Annotated[ArrayLike, float64, "[m, 1]"]` for a vector, `"[m, n]"`
// for N x n rows of states), but checked inside the function, where the
// argument's name and its expected size are known: a bad shape, a string or
// a NaN raises a ValueError that names the argument ("q: expected shape (6,),
// got (5,)") instead of pybind11's generic TypeError. Results are returned as
// Eigen types (a vector as shape (n,), rows as a C-contiguous (N, n) array).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "densort/types.hpp"

namespace densort::py_util {

namespace py = pybind11;

/// N x n rows (one state per row), C order: what the batch forms take and return.
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// An array argument whose signature is the Eigen type E's and whose value is
/// the Python object itself, converted and checked by to_vector / to_rows.
template <class E>
struct ArrayArg {
  py::object obj;
};
using Vec = ArrayArg<Eigen::VectorXd>;  ///< one joint-space vector, shape (n,)
using Rows = ArrayArg<RowMatrixXd>;     ///< N joint-space vectors, shape (N, n)
using Mat = ArrayArg<Eigen::MatrixXd>;  ///< a matrix (3x3 inertia, n x L coefficients, ...)

}  // namespace densort::py_util

namespace pybind11::detail {
template <class E>
struct type_caster<densort::py_util::ArrayArg<E>> {
  PYBIND11_TYPE_CASTER(densort::py_util::ArrayArg<E>, make_caster<E>::name);
  bool load(handle src, bool) {
    if (!src) return false;
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
  static handle cast(const densort::py_util::ArrayArg<E>& a, return_value_policy, handle) { return a.obj.inc_ref(); }
};
}  // namespace pybind11::detail

namespace densort::py_util {

using CArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

inline CArray as_array(const py::handle& obj, const char* name, const std::string& expected) {
  CArray a;
  try {
    a = CArray::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  if (!a) throw py::value_error(std::string(name) + ": expected " + expected);
  return a;
}

inline VectorJ to_vector(const py::handle& obj, const char* name, int n, bool allow_nonfinite = false) {
  const CArray a = as_array(obj, name, "an array of " + std::to_string(n) + " numbers");
  if (a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ",), got " + shape_of(a));
  VectorJ v(n);
  const double* d = a.data();
  for (int i = 0; i < n; ++i) {
    if (!allow_nonfinite && !std::isfinite(d[i]))
      throw py::value_error(std::string(name) + "[" + std::to_string(i) + "] is not finite");
    v(i) = d[i];
  }
  return v;
}
inline VectorJ to_vector(const Vec& v, const char* name, int n, bool allow_nonfinite = false) {
  return to_vector(v.obj, name, n, allow_nonfinite);
}

/// N x n rows, every entry finite; rows < 0 accepts any N.
inline CArray to_rows(const Rows& r, const char* name, int n, py::ssize_t rows = -1) {
  const std::string want =
      "shape (" + (rows < 0 ? std::string("N") : std::to_string(rows)) + ", " + std::to_string(n) + ")";
  CArray a = as_array(r.obj, name, "an array of " + want);
  if (a.ndim() != 2 || a.shape(1) != n || (rows >= 0 && a.shape(0) != rows))
    throw py::value_error(std::string(name) + ": expected " + want + ", got " + shape_of(a));
  const double* d = a.data();
  for (py::ssize_t k = 0; k < a.size(); ++k)
    if (!std::isfinite(d[k]))
      throw py::value_error(std::string(name) + ": row " + std::to_string(k / n) + " is not finite");
  return a;
}

/// Row k of an (N, n) array as a joint vector.
inline void row(const CArray& a, py::ssize_t k, VectorJ& v) {
  const double* d = a.data() + k * a.shape(1);
  for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = d[i];
}

inline Vector3 to_vec3(const py::handle& obj, const char* name) {
  const VectorJ v = to_vector(obj, name, 3);
  return Vector3(v(0), v(1), v(2));
}
inline Vector3 to_vec3(const Vec& v, const char* name) { return to_vec3(v.obj, name); }

inline Matrix3 to_mat3(const py::handle& obj, const char* name) {
  const CArray a = as_array(obj, name, "a 3x3 array");
  if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3)
    throw py::value_error(std::string(name) + ": expected a 3x3 array, got shape " + shape_of(a));
  Matrix3 M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      M(r, c) = a.at(r, c);
      if (!std::isfinite(M(r, c))) throw py::value_error(std::string(name) + " is not finite");
    }
  return M;
}
inline Matrix3 to_mat3(const Mat& m, const char* name) { return to_mat3(m.obj, name); }

/// A joint vector as the Eigen type returned to Python: a float64 array of shape (n,).
inline Eigen::VectorXd out(const VectorJ& v) { return v; }
/// A joint-space matrix as a C-contiguous (n, n) float64 array.
inline RowMatrixXd out(const MatrixJ& M) { return M; }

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

/// The inverse of transform_to_numpy, for unpickling: a 4x4 homogeneous transform.
inline Transform transform_from_numpy(const py::handle& obj, const char* name) {
  const CArray a = as_array(obj, name, "a 4x4 array");
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw py::value_error(std::string(name) + ": expected a 4x4 array, got shape " + shape_of(a));
  Transform T;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T.R(i, j) = a.at(i, j);
    T.p(i) = a.at(i, 3);
  }
  if (!T.R.allFinite() || !T.p.allFinite()) throw py::value_error(std::string(name) + " is not finite");
  return T;
}

}  // namespace densort::py_util
