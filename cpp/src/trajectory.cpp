#include "densort/trajectory.hpp"

#include <cmath>
#include <limits>

namespace densort {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPeakVel = 15.0 / 8.0;         // max of 30 s^2 (1 - s)^2: the quintic's peak velocity per h/T
const double kPeakAcc = 10.0 / std::sqrt(3.0);  // max |60 s - 180 s^2 + 120 s^3|: peak acceleration per h/T^2
constexpr double kBlendMinTime = 0.02;          // shortest natural stop [s] (20 cycles at 1 kHz)
constexpr double kBlendMaxTime = 10.0;
constexpr int kBlendCandidates = 16;                     // geometric grid between the two
const double kAccPeakAt = (3.0 - std::sqrt(3.0)) / 6.0;  // where the quintic's acceleration peaks (s)
constexpr double kSlack = 1e-12;                         // rounding allowance on the position box [rad]

/// The natural stop's extrema, exactly. With u = tau / tb in [0, 1]:
///   d(u)   = v0 tb (u - u^3 + u^4/2) + a0 tb^2 (u^2/2 - 2 u^3/3 + u^4/4)   [rad],
///   d'(u)  = (1 - u)^2 [v0 (1 + 2u) + a0 tb u]                             [rad/s],
///   d''(u) = (1 - u) [a0 - u (3 a0 + 6 v0 / tb)]                           [rad/s^2];
/// inside (0, 1) d' vanishes at u = -v0 / (2 v0 + a0 tb), d'' at
/// u = a0 tb / (6 v0 + 3 a0 tb), and d''' at u = (a0 + k) / (2k), k = 3 a0 + 6 v0 / tb.
struct StopExtrema {
  double lo = 0, hi = 0;  // range of d [rad]
  double v = 0, a = 0;    // max |d'|, max |d''|
};
StopExtrema stop_extrema(double v0, double a0, double tb) noexcept {
  StopExtrema x;
  auto d = [&](double u) {
    return v0 * tb * (u - u * u * u + 0.5 * u * u * u * u) +
           a0 * tb * tb * (0.5 * u * u - 2.0 / 3.0 * u * u * u + 0.25 * u * u * u * u);
  };
  auto w = [&](double u) { return (1 - u) * (1 - u) * (v0 * (1 + 2 * u) + a0 * tb * u); };
  auto b = [&](double u) { return (1 - u) * (a0 - u * (3 * a0 + 6 * v0 / tb)); };
  const double D = d(1.0);
  x.lo = std::min(0.0, D);
  x.hi = std::max(0.0, D);
  if (const double den = 2 * v0 + a0 * tb; den != 0.0) {
    const double u = -v0 / den;
    if (u > 0.0 && u < 1.0) {
      x.lo = std::min(x.lo, d(u));
      x.hi = std::max(x.hi, d(u));
    }
  }
  x.v = std::abs(v0);
  if (const double den = 6 * v0 + 3 * a0 * tb; den != 0.0) {
    const double u = a0 * tb / den;
    if (u > 0.0 && u < 1.0) x.v = std::max(x.v, std::abs(w(u)));
  }
  x.a = std::abs(a0);
  if (const double k = 3 * a0 + 6 * v0 / tb; k != 0.0) {
    const double u = (a0 + k) / (2 * k);
    if (u > 0.0 && u < 1.0) x.a = std::max(x.a, std::abs(b(u)));
  }
  return x;
}

}  // namespace

const char* to_string(TargetError e) noexcept {
  switch (e) {
    case TargetError::kNone: return "accepted";
    case TargetError::kWrongSize: return "target has the wrong number of joints";
    case TargetError::kNotFinite: return "target is not finite";
    case TargetError::kOutOfLimits: return "target outside the joint limits";
    case TargetError::kBadDuration: return "move duration must be in (0, 3600] s";
    case TargetError::kBeyondLimits: return "move beyond the velocity or acceleration limits";
  }
  return "unknown";
}

QuinticTrajectory::QuinticTrajectory(const VectorJ& q_min, const VectorJ& q_max)
    : q_min_(q_min),
      q_max_(q_max),
      v_lim_(VectorJ::Constant(q_min.size(), kInf)),
      a_lim_(VectorJ::Constant(q_min.size(), kInf)),
      p0_(VectorJ::Zero(q_min.size())),
      v0_(VectorJ::Zero(q_min.size())),
      a0_(VectorJ::Zero(q_min.size())),
      tb_(VectorJ::Zero(q_min.size())),
      d_end_(VectorJ::Zero(q_min.size())),
      c_(q_min.size(), 6) {
  reset(0.5 * (q_min + q_max));
}

void QuinticTrajectory::set_motion_limits(const VectorJ& qd_max, const VectorJ& qdd_max, double factor,
                                          TimeScaling policy) {
  v_lim_ = factor * qd_max;
  a_lim_ = factor * qdd_max;
  policy_ = policy;
}

void QuinticTrajectory::reset(const VectorJ& q) noexcept {
  q_ = q;
  qd_ = VectorJ::Zero(q.size());
  qdd_ = VectorJ::Zero(q.size());
  target_ = q;
  c_.setZero();
  c_.col(0) = q;
  p0_ = q;
  v0_.setZero();
  a0_.setZero();
  tb_.setZero();
  d_end_.setZero();
  t_ = T_ = t_end_ = 0.0;
  moving_ = false;
}

bool QuinticTrajectory::blend_fits(int i, double h, double tb, double T) const noexcept {
  const double p0 = q_(i), v0 = qd_(i), a0 = qdd_(i);
  // position. While the stop runs (tau < tb) the quintic moves monotonically
  // from p0 to p0 + h sigma(tb/T) (sigma = 10 s^3 - 15 s^4 + 6 s^5) and the stop
  // stays within its range (stop_extrema); afterwards the stop sits at D and the quintic goes on
  // monotonically to p0 + h (the sum to the target p0 + D + h).
  StopExtrema st;
  double D = 0.0, sig = 1.0;
  if (tb > 0.0) {
    st = stop_extrema(v0, a0, tb);
    D = 0.5 * v0 * tb + a0 * tb * tb / 12.0;
    const double x = T > 0.0 ? std::min(tb / T, 1.0) : 1.0;
    sig = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
  }
  const double box_lo = std::min(q_min_(i), p0) - kSlack, box_hi = std::max(q_max_(i), p0) + kSlack;
  const double mid = p0 + h * sig;
  if (!(std::min(p0, mid) + st.lo >= box_lo && std::max(p0, mid) + st.hi <= box_hi)) return false;
  if (!(std::min(mid, p0 + h) + D >= box_lo && std::max(mid, p0 + h) + D <= box_hi)) return false;
  // velocity and acceleration: while the stop runs (tau < tb) its peaks plus the
  // quintic's, which rises from 0 (30 s^2 (1-s)^2 grows on [0, 1/2], |60 s (1-s)(1-2s)|
  // on [0, (3 - sqrt 3)/6]); afterwards the quintic's peak alone.
  const double H = std::abs(h);
  const double vb = st.v, ab = st.a;
  double vq = 0.0, aq = 0.0;
  if (H > 0.0) {
    if (!(T > 0.0)) return false;
    const double sv = std::min(tb / T, 0.5), sa = std::min(tb / T, kAccPeakAt);
    vq = H / T * 30.0 * sv * sv * (1 - sv) * (1 - sv);
    aq = H / (T * T) * std::abs(60.0 * sa * (1 - sa) * (1 - 2 * sa));
  }
  const double V = std::max(vb + vq, H > 0.0 ? kPeakVel * H / T : 0.0);
  const double A = std::max(ab + aq, H > 0.0 ? kPeakAcc * H / (T * T) : 0.0);
  return V <= v_lim_(i) && A <= a_lim_(i);  // false on NaN
}

double QuinticTrajectory::min_duration(int i, double h, double tb) const noexcept {
  // The bounds of blend_fits fall monotonically with T: bisect for the shortest T.
  if (!blend_fits(i, h, tb, 3600.0)) return kInf;
  if (h == 0.0) return 0.0;
  if (tb == 0.0)  // from rest: the quintic's peaks in closed form
    return std::max(kPeakVel * std::abs(h) / v_lim_(i), std::sqrt(kPeakAcc * std::abs(h) / a_lim_(i)));
  double lo = 0.0, hi = 3600.0;
  for (int k = 0; k < 80 && hi - lo > 1e-7 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (blend_fits(i, h, tb, mid) ? hi : lo) = mid;
  }
  return hi;
}

bool QuinticTrajectory::general_fits(const VectorJ& qf, double T) const noexcept {
  // The general quintic (2.16) from (q_, qd_, qdd_) to (qf, 0, 0) over T: its
  // extrema exactly (jerk roots in closed form; acceleration and velocity roots
  // by bisection on the intervals where their derivative keeps its sign).
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  for (int i = 0; i < qf.size(); ++i) {
    const double h = qf(i) - q_(i), v0 = qd_(i), a0 = qdd_(i);
    const double c[6] = {q_(i),
                         v0,
                         0.5 * a0,
                         (20.0 * h - 12.0 * v0 * T - 3.0 * a0 * T2) / (2.0 * T3),
                         (-30.0 * h + 16.0 * v0 * T + 3.0 * a0 * T2) / (2.0 * T4),
                         (12.0 * h - 6.0 * v0 * T - a0 * T2) / (2.0 * T5)};
    for (double ck : c)
      if (!std::isfinite(ck)) return false;  // e.g. T = 5e-324: T^3 underflows
    auto pos = [&](double t) { return c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))); };
    auto vel = [&](double t) { return c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5]))); };
    auto acc = [&](double t) { return 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5])); };
    // jerk 6 c3 + 24 c4 t + 60 c5 t^2 = 0
    double knots[8];
    int nk = 0;
    knots[nk++] = 0.0;
    const double qa = 60 * c[5], qb = 24 * c[4], qc = 6 * c[3];
    if (qa != 0.0) {
      const double disc = qb * qb - 4 * qa * qc;
      if (disc >= 0.0) {
        const double r = std::sqrt(disc), x1 = (-qb - r) / (2 * qa), x2 = (-qb + r) / (2 * qa);
        for (double x : {std::min(x1, x2), std::max(x1, x2)})
          if (x > 0.0 && x < T) knots[nk++] = x;
      }
    } else if (qb != 0.0) {
      const double x = -qc / qb;
      if (x > 0.0 && x < T) knots[nk++] = x;
    }
    knots[nk++] = T;
    // acceleration extrema at the knots; its roots (velocity extrema) between them
    double roots_a[8];
    int na = 0;
    roots_a[na++] = 0.0;
    for (int k = 0; k < nk; ++k)
      if (!(std::abs(acc(knots[k])) <= a_lim_(i) * (1 + 1e-12))) return false;
    auto root = [](auto f, double lo, double hi) {
      double flo = f(lo);
      for (int it = 0; it < 100 && hi - lo > 1e-15 * (1 + hi); ++it) {
        const double mid = 0.5 * (lo + hi), fm = f(mid);
        if ((fm < 0) == (flo < 0)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      return 0.5 * (lo + hi);
    };
    for (int k = 0; k + 1 < nk; ++k)
      if ((acc(knots[k]) < 0) != (acc(knots[k + 1]) < 0)) roots_a[na++] = root(acc, knots[k], knots[k + 1]);
    roots_a[na++] = T;
    for (int k = 0; k < na; ++k)
      if (!(std::abs(vel(roots_a[k])) <= v_lim_(i) * (1 + 1e-12))) return false;
    // position extrema: the velocity's roots between the acceleration's
    const double box_lo = std::min(q_min_(i), q_(i)) - kSlack, box_hi = std::max(q_max_(i), q_(i)) + kSlack;
    for (int k = 0; k < na; ++k) {
      const double x = pos(roots_a[k]);
      if (!(x >= box_lo && x <= box_hi)) return false;
      if (k + 1 < na && (vel(roots_a[k]) < 0) != (vel(roots_a[k + 1]) < 0)) {
        const double y = pos(root(vel, roots_a[k], roots_a[k + 1]));
        if (!(y >= box_lo && y <= box_hi)) return false;
      }
    }
  }
  return true;
}

TargetError QuinticTrajectory::set_target(const VectorJ& qf, double T) noexcept {
  if (qf.size() != q_.size()) return TargetError::kWrongSize;
  if (!qf.allFinite()) return TargetError::kNotFinite;
  for (int i = 0; i < qf.size(); ++i)
    if (qf(i) < q_min_(i) || qf(i) > q_max_(i)) return TargetError::kOutOfLimits;
  if (!(std::isfinite(T) && T > 0.0 && T <= 3600.0)) return TargetError::kBadDuration;
  if (qf == target_) return TargetError::kNone;  // App. B: the same target changes nothing
  // 1. The general quintic (2.16) from the current reference, if it keeps every
  //    limit over the requested T (from rest it is the quintic of §2.4).
  if (general_fits(qf, T)) {
    start_general(qf, T);
    return TargetError::kNone;
  }
  // 2. A quintic from rest plus, per joint, the natural stop of the motion in
  //    progress: per joint the stop time that allows the shortest duration.
  VectorJ tb(q_.size());
  double T_need = 0.0;
  if (!plan_blends(qf, T, tb, T_need)) return TargetError::kBeyondLimits;  // no duration keeps the limits
  if (T_need > T) {
    if (policy_ == TimeScaling::kRefuse || T_need > 3600.0) return TargetError::kBeyondLimits;
    T = T_need;
  }
  start_blended(qf, T, tb);
  return TargetError::kNone;
}

void QuinticTrajectory::start_general(const VectorJ& qf, double T) noexcept {
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  for (int i = 0; i < qf.size(); ++i) {
    const double h = qf(i) - q_(i), v0 = qd_(i), a0 = qdd_(i);
    c_(i, 0) = q_(i);
    c_(i, 1) = v0;
    c_(i, 2) = 0.5 * a0;
    c_(i, 3) = (20.0 * h - 12.0 * v0 * T - 3.0 * a0 * T2) / (2.0 * T3);
    c_(i, 4) = (-30.0 * h + 16.0 * v0 * T + 3.0 * a0 * T2) / (2.0 * T4);
    c_(i, 5) = (12.0 * h - 6.0 * v0 * T - a0 * T2) / (2.0 * T5);
  }
  tb_.setZero();
  d_end_.setZero();
  p0_ = q_;
  target_ = qf;
  t_ = 0.0;
  T_ = t_end_ = T;
  moving_ = true;
}

bool QuinticTrajectory::plan_blends(const VectorJ& qf, double T, VectorJ& tb, double& T_need) const noexcept {
  for (int i = 0; i < qf.size(); ++i) {
    const bool at_rest = qd_(i) == 0.0 && qdd_(i) == 0.0;
    double best_T = kInf, best_tb = 0.0;
    if (at_rest) {
      best_T = min_duration(i, qf(i) - q_(i), 0.0);
    } else {
      for (int k = 0; k <= kBlendCandidates; ++k) {
        const double cand = kBlendMinTime * std::pow(kBlendMaxTime / kBlendMinTime, double(k) / kBlendCandidates);
        const double D = 0.5 * qd_(i) * cand + qdd_(i) * cand * cand / 12.0;
        const double h = qf(i) - D - q_(i);
        // the requested T if it fits (no scaling needed), else the shortest
        const double Tk = blend_fits(i, h, cand, T) ? 0.0 : min_duration(i, h, cand);
        if (Tk < best_T) {
          best_T = Tk;
          best_tb = cand;
        }
      }
    }
    if (!(best_T < kInf)) return false;
    tb(i) = best_tb;
    T_need = std::max(T_need, best_T);
  }
  return true;
}

void QuinticTrajectory::start_blended(const VectorJ& qf, double T, const VectorJ& tb) noexcept {
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  double t_end = T;
  for (int i = 0; i < qf.size(); ++i) {
    const double v0 = qd_(i), a0 = qdd_(i), b = tb(i);
    const double D = b > 0.0 ? 0.5 * v0 * b + a0 * b * b / 12.0 : 0.0;
    const double h = qf(i) - D - q_(i);
    c_(i, 0) = q_(i);
    c_(i, 1) = 0.0;
    c_(i, 2) = 0.0;
    c_(i, 3) = (20.0 * h) / (2.0 * T3);
    c_(i, 4) = (-30.0 * h) / (2.0 * T4);
    c_(i, 5) = (12.0 * h) / (2.0 * T5);
    v0_(i) = b > 0.0 ? v0 : 0.0;
    a0_(i) = b > 0.0 ? a0 : 0.0;
    tb_(i) = b;
    d_end_(i) = D;
    t_end = std::max(t_end, b);
  }
  p0_ = q_;
  target_ = qf;
  t_ = 0.0;
  T_ = T;
  t_end_ = t_end;
  moving_ = true;
}

bool QuinticTrajectory::stop(double T) noexcept {
  if (!moving_ && qd_.isZero(0.0) && qdd_.isZero(0.0)) return true;
  VectorJ tb(q_.size()), qf(q_.size());
  for (int i = 0; i < q_.size(); ++i) {
    const double v0 = qd_(i), a0 = qdd_(i);
    if (v0 == 0.0 && a0 == 0.0) {
      tb(i) = 0.0;
      qf(i) = q_(i);
      continue;
    }
    // Prefer the requested time; among the stops that keep every limit, the
    // one closest to it (in ratio).
    double best = -1.0, best_score = kInf;
    for (int k = -1; k <= kBlendCandidates; ++k) {
      const double cand = k < 0 ? std::max(T, kBlendMinTime)
                                : kBlendMinTime * std::pow(kBlendMaxTime / kBlendMinTime, double(k) / kBlendCandidates);
      if (!blend_fits(i, 0.0, cand, 1.0)) continue;  // the stop alone must keep the limits
      const double score = std::abs(std::log(cand / std::max(T, kBlendMinTime)));
      if (score < best_score) {
        best_score = score;
        best = cand;
      }
    }
    if (best < 0.0) return false;
    tb(i) = best;
    qf(i) = q_(i) + 0.5 * v0 * best + a0 * best * best / 12.0;
  }
  double t_end = 0.0;
  for (int i = 0; i < q_.size(); ++i) {
    c_.row(i).setZero();
    c_(i, 0) = q_(i);
    v0_(i) = qd_(i);
    a0_(i) = qdd_(i);
    tb_(i) = tb(i);
    d_end_(i) = qf(i) - q_(i);
    t_end = std::max(t_end, tb(i));
  }
  p0_ = q_;
  target_ = qf;
  t_ = 0.0;
  T_ = kBlendMinTime;  // the main part is at rest (h = 0)
  t_end_ = std::max(t_end, T_);
  moving_ = true;
  return true;
}

TargetError QuinticTrajectory::set_target_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0,
                                               const VectorJ& qf, double T) noexcept {
  if (q0.size() != q_.size() || qd0.size() != q_.size() || qdd0.size() != q_.size()) return TargetError::kWrongSize;
  if (!q0.allFinite() || !qd0.allFinite() || !qdd0.allFinite()) return TargetError::kNotFinite;
  const VectorJ q = q_, qd = qd_, qdd = qdd_;
  const bool moving = moving_;
  q_ = q0;
  qd_ = qd0;
  qdd_ = qdd0;
  moving_ = true;  // a move from a moving state, even to the current target
  const TargetError e = set_target(qf, T);
  if (e != TargetError::kNone) {
    q_ = q;
    qd_ = qd;
    qdd_ = qdd;
    moving_ = moving;
  }
  return e;
}

bool QuinticTrajectory::stop_from(const VectorJ& q0, const VectorJ& qd0, const VectorJ& qdd0, double T) noexcept {
  if (q0.size() != q_.size() || qd0.size() != q_.size() || qdd0.size() != q_.size()) return false;
  if (!q0.allFinite() || !qd0.allFinite() || !qdd0.allFinite()) return false;
  const VectorJ q = q_, qd = qd_, qdd = qdd_;
  const bool moving = moving_;
  q_ = q0;
  qd_ = qd0;
  qdd_ = qdd0;
  moving_ = true;
  if (stop(T)) return true;
  q_ = q;
  qd_ = qd;
  qdd_ = qdd;
  moving_ = moving;
  return false;
}

void QuinticTrajectory::evaluate() noexcept {
  const double t = std::min(t_, T_), t2 = t * t, t3 = t2 * t, t4 = t3 * t, t5 = t4 * t;
  for (int i = 0; i < q_.size(); ++i) {
    q_(i) = c_(i, 0) + c_(i, 1) * t + c_(i, 2) * t2 + c_(i, 3) * t3 + c_(i, 4) * t4 + c_(i, 5) * t5;
    if (t_ < T_) {
      qd_(i) = c_(i, 1) + 2 * c_(i, 2) * t + 3 * c_(i, 3) * t2 + 4 * c_(i, 4) * t3 + 5 * c_(i, 5) * t4;
      qdd_(i) = 2 * c_(i, 2) + 6 * c_(i, 3) * t + 12 * c_(i, 4) * t2 + 20 * c_(i, 5) * t3;
    } else {
      qd_(i) = qdd_(i) = 0.0;
    }
    const double b = tb_(i);
    if (b > 0.0) {  // the natural stop of the motion the move started from
      if (t_ < b) {
        const double v0 = v0_(i), a0 = a0_(i), u = t_;
        const double e3 = -(v0 / (b * b) + 2.0 * a0 / (3.0 * b)), e4 = v0 / (2.0 * b * b * b) + a0 / (4.0 * b * b);
        q_(i) += v0 * u + 0.5 * a0 * u * u + e3 * u * u * u + e4 * u * u * u * u;
        qd_(i) += v0 + a0 * u + 3.0 * e3 * u * u + 4.0 * e4 * u * u * u;
        qdd_(i) += a0 + 6.0 * e3 * u + 12.0 * e4 * u * u;
      } else {
        q_(i) += d_end_(i);
      }
    }
  }
}

void QuinticTrajectory::step(double dt, VectorJ& q, VectorJ& qd, VectorJ& qdd) noexcept {
  // Sample at the current time in the move, then advance the clock: the first
  // cycle after set_target() returns the move's start state, so the reference
  // of cycle k is q_d(t_k), aligned with the measurement of cycle k.
  if (moving_) {
    if (t_ >= t_end_ - 1e-9) {  // end of the move (1 ns tolerance for the summed dt): hold the target exactly
      t_ = t_end_;
      moving_ = false;
      q_ = target_;
      qd_.setZero();
      qdd_.setZero();
    } else {
      evaluate();
      t_ += dt;
    }
  }
  q = q_;
  qd = qd_;
  qdd = qdd_;
}

}  // namespace densort
