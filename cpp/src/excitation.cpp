#include "densort/excitation.hpp"
#include "densort/error.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "json_util.hpp"

namespace densort {

ExcitationTrajectory::ExcitationTrajectory(const VectorJ& q0, const Coefficients& a, const Coefficients& b,
                                           double frequency_hz, int periods)
    : q0_(q0), start_(q0), a_(a), b_(b), f_(frequency_hz), periods_(periods) {
  const int n = static_cast<int>(q0.size());
  if (n < 1 || n > kMaxJoints) throw ConfigError("excitation: 1..6 joints");
  if (a.rows() != n || b.rows() != n || a.cols() != b.cols() || a.cols() < 1 || a.cols() > kMaxHarmonics)
    throw ConfigError("excitation: a and b must both be n x L with 1 <= L <= " + std::to_string(kMaxHarmonics));
  if (!(std::isfinite(f_) && f_ > 0.0 && f_ <= 100.0))
    throw ConfigError("excitation: frequency_hz must be in (0, 100] Hz");
  if (periods < 1 || periods > 100000) throw ConfigError("excitation: periods must be 1..100000");
  if (!q0.allFinite() || !a.allFinite() || !b.allFinite()) throw ConfigError("excitation: a value is not finite");
  VectorJ qd(n), qdd(n);
  evaluate(0.0, start_, qd, qdd);
  const double wf = 2.0 * M_PI * f_;
  for (int i = 0; i < n; ++i)
    if (std::abs(qd(i)) > 1e-9 || std::abs(qdd(i)) > 1e-9 * wf) {
      std::ostringstream s;
      s << "excitation: joint " << i + 1 << " does not start at rest (qd(0) = " << qd(i)
        << " rad/s, qdd(0) = " << qdd(i) << " rad/s^2; the design needs sum_l a_l = 0 and sum_l l b_l = 0)";
      throw ConfigError(s.str());
    }
}

// The excitation file (docs/identification.md): strict JSON, read with
// nlohmann-json; every refusal names the file and the field.
ExcitationTrajectory ExcitationTrajectory::load(const std::string& path, int dof) {
  using namespace detail;
  const Json root = json_load_file(path);
  if (!root.is_object()) json_fail(path, "(top level)", "expected a JSON object (an excitation file)");
  if (json_string(json_at(root, "format", path, "format"), path, "format") != "densort-excitation")
    json_fail(path, "format", "expected 'densort-excitation'");
  if (json_integer(json_at(root, "version", path, "version"), path, "version", 0, 1000000) != 1)
    json_fail(path, "version", "only version 1 is known");
  const double f = json_number(json_at(root, "frequency_hz", path, "frequency_hz"), path, "frequency_hz");
  const long periods = json_integer(json_at(root, "periods", path, "periods"), path, "periods", 1, 100000);
  const std::vector<double> q0v = json_numbers(json_at(root, "q0", path, "q0"), path, "q0", dof);
  auto read = [&](const char* key) {
    const Json& m = json_at(root, key, path, key);
    if (!m.is_array() || static_cast<int>(m.size()) != dof)
      json_fail(path, key, "expected " + std::to_string(dof) + " rows (one per joint) of harmonics");
    const int L = m[0].is_array() ? static_cast<int>(m[0].size()) : 0;
    if (L < 1 || L > kMaxHarmonics)
      json_fail(path, key, "expected 1.." + std::to_string(kMaxHarmonics) + " harmonics per joint");
    Coefficients c(dof, L);
    for (int i = 0; i < dof; ++i) {
      const std::string fi = std::string(key) + "[" + std::to_string(i) + "]";
      const Json& row = m[static_cast<std::size_t>(i)];
      if (!row.is_array() || static_cast<int>(row.size()) != L)
        json_fail(path, fi, "expected " + std::to_string(L) + " numbers (every joint has the same harmonics)");
      const std::vector<double> v = json_numbers(row, path, fi, L);
      for (int l = 0; l < L; ++l) c(i, l) = v[static_cast<std::size_t>(l)];
    }
    return c;
  };
  const Coefficients a = read("a"), b = read("b");
  if (a.cols() != b.cols()) json_fail(path, "b", "a and b must have the same number of harmonics");
  VectorJ q0(dof);
  for (int i = 0; i < dof; ++i) q0(i) = q0v[static_cast<std::size_t>(i)];
  try {
    return ExcitationTrajectory(q0, a, b, f, static_cast<int>(periods));
  } catch (const std::invalid_argument& e) {
    throw ConfigError(path + ": " + e.what());
  }
}

std::string ExcitationTrajectory::check_limits(const VectorJ& q_min, const VectorJ& q_max, const VectorJ& qd_max,
                                               double dt) const {
  const int n = dof();
  if (q_min.size() != n || q_max.size() != n || qd_max.size() != n) return "limits have the wrong number of joints";
  VectorJ q(n), qd(n), qdd(n);
  const long steps = std::lround(period() / dt);
  for (long k = 0; k <= steps; ++k) {
    evaluate(k * dt, q, qd, qdd);
    for (int i = 0; i < n; ++i) {
      std::ostringstream s;
      if (q(i) < q_min(i) || q(i) > q_max(i))
        s << "joint " << i + 1 << " leaves its position limits [" << q_min(i) * 180 / M_PI << ", "
          << q_max(i) * 180 / M_PI << "] deg at t = " << k * dt << " s (" << q(i) * 180 / M_PI << " deg)";
      else if (std::abs(qd(i)) > qd_max(i))
        s << "joint " << i + 1 << " exceeds its velocity limit " << qd_max(i) * 180 / M_PI << " deg/s at t = " << k * dt
          << " s (" << qd(i) * 180 / M_PI << " deg/s)";
      if (!s.str().empty()) return s.str();
    }
  }
  return "";
}

void ExcitationTrajectory::evaluate(double t, VectorJ& q, VectorJ& qd, VectorJ& qdd) const noexcept {
  const int n = dof();
  const double wf = 2.0 * M_PI * f_;
  const double tt = std::min(std::max(t, 0.0), duration());
  q = q0_;
  qd.setZero(n);
  qdd.setZero(n);
  for (int l = 0; l < a_.cols(); ++l) {
    const double wl = wf * (l + 1), s = std::sin(wl * tt), c = std::cos(wl * tt);
    for (int i = 0; i < n; ++i) {
      q(i) += (a_(i, l) * s - b_(i, l) * c) / wl;
      qd(i) += a_(i, l) * c + b_(i, l) * s;
      qdd(i) += wl * (-a_(i, l) * s + b_(i, l) * c);
    }
  }
}

void ExcitationTrajectory::step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept {
  if (moving_ && t_ >= duration() - 1e-9) {  // after the last period: hold the start pose exactly
    t_ = duration();
    moving_ = false;
  }
  if (!moving_) {
    q = start_;
    qd.setZero(dof());
    qdd.setZero(dof());
    return;
  }
  evaluate(t_, q, qd, qdd);
  t_ += dt;
}

}  // namespace densort
