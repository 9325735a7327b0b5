// Private helper of the bindings: status samples as numpy arrays, one per
// field of the list (densort/status.hpp), named as in status_t; per-joint
// fields as (samples, joints) arrays, the others as (samples,).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <vector>

#include "densort/status.hpp"

namespace densort::py_util {

namespace py = pybind11;

template <class S, class T>
void put_column(py::dict& d, const char* name, const std::vector<S>& v, T S::*member) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  auto r = a.template mutable_unchecked<1>();
  for (std::size_t k = 0; k < v.size(); ++k) r(static_cast<py::ssize_t>(k)) = v[k].*member;
  d[name] = a;
}

template <class S, class T, std::size_t N>
void put_column(py::dict& d, const char* name, const std::vector<S>& v, T (S::*member)[N], int n) {
  py::array_t<T> a({static_cast<py::ssize_t>(v.size()), static_cast<py::ssize_t>(n)});
  auto r = a.template mutable_unchecked<2>();
  for (std::size_t k = 0; k < v.size(); ++k)
    for (int i = 0; i < n; ++i) r(static_cast<py::ssize_t>(k), i) = (v[k].*member)[i];
  d[name] = a;
}

#define DENSORT_PY_COLUMN_S(name, from) put_column(d, #name, (from), &std::decay_t<decltype((from)[0])>::name);
#define DENSORT_PY_COLUMN_J(name, from) put_column(d, #name, (from), &std::decay_t<decltype((from)[0])>::name, n);
#define DENSORT_PY_SAMPLE(name, type, shape, source, doc) DENSORT_PY_COLUMN_##shape(name, samples)
#define DENSORT_PY_WIRE(name, type, shape, source, doc) DENSORT_PY_COLUMN_##shape(name, *wire)

/// {field: array} for the samples (and their WIRE fields, if given), n joints wide.
inline py::dict status_to_dict(const std::vector<StatusSample>& samples, const std::vector<StatusWire>* wire, int n) {
  py::dict d;
  DENSORT_STATUS_FIELDS(DENSORT_PY_SAMPLE, DENSORT_PY_SAMPLE, DENSORT_STATUS_NONE, DENSORT_STATUS_NONE)
  if (wire) {
    DENSORT_STATUS_FIELDS(DENSORT_STATUS_NONE, DENSORT_STATUS_NONE, DENSORT_PY_WIRE, DENSORT_STATUS_NONE)
  }
  return d;
}

}  // namespace densort::py_util
