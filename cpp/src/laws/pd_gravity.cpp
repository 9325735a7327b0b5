// PD + gravity compensation (S. Takegaki and S. Arimoto, "A new feedback
// method for dynamic control of manipulators", ASME J. Dyn. Syst. Meas.
// Control 103, 1981, pp. 119-125):
//   tau = G_hat(q) - Kp e - Kd ed,   e = q - q_d,  ed = qd - qd_d,
// with constant diagonal Kp, Kd > 0. For a constant target the closed loop is
// globally asymptotically stable with an exact G_hat (Lyapunov function: the
// kinetic energy plus e^T Kp e / 2); for a moving reference it is a tracking
// law without feed-forward, so it lags where computed torque does not.
// densort's gains are accelerations, as for law 2: Kp = diag(M_hat_ii(0)) kp,
// Kd = diag(M_hat_ii(0)) kv, M_hat_ii(0) the model's inertia at the zero pose,
// so that the same kp [1/s^2] and kv [1/s] give every joint a comparable
// bandwidth whatever its inertia (0.01 to 0.44 kg m^2 on the VP6242).
// G_hat(q) = f_hat(q, 0, 0) (friction vanishes at rest).
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "densort/error.hpp"
#include "laws/laws.hpp"

namespace densort::builtin_laws {
namespace {

class PdGravity final : public Controller {
 public:
  explicit PdGravity(const LawArgs& a)
      : Controller(ControllerKind::kPdGravity, CommandInterface::kJointTorque, a.model, a.pid, a.vs, a.point),
        m_diag_(VectorJ::Zero(n_)),
        zero_(VectorJ::Zero(n_)),
        g_(VectorJ::Zero(n_)) {
    // the model's inertia at the zero pose, M_ii = f_hat(0, 0, e_i) - f_hat(0, 0, 0)
    VectorJ unit = VectorJ::Zero(n_), t1(n_), t0(n_);
    model_->tau(zero_, zero_, zero_, t0);
    for (int i = 0; i < n_; ++i) {
      unit.setZero();
      unit(i) = 1.0;
      model_->tau(zero_, zero_, unit, t1);
      m_diag_(i) = t1(i) - t0(i);
      if (!(m_diag_(i) > 0.0)) throw ConfigError("pd_gravity: the model's inertia at the zero pose is not positive");
    }
    init_gains(a.pid, a.vs, a.force_gains);
  }
  bool integrates() const noexcept override { return false; }
  void check_gains(const PidGains& pid, const VsGains&, bool force, const GainLimits* limits) const override {
    pid.validate(n_, /*force: no Routh test here*/ true, limits);
    if (force) return;
    for (int i = 0; i < n_; ++i)
      if (!(pid.kp(i) > 0.0 && pid.kv(i) > 0.0)) {
        std::ostringstream s;
        s << "pd_gravity: joint " << i + 1 << " needs kp > 0 and kv > 0 (got kp=" << pid.kp(i) << ", kv=" << pid.kv(i)
          << ")";
        throw ConfigError(s.str());
      }
  }
  void compute(const ControlInput& in, ControlOutput& out) noexcept override {
    errors(in, out);
    model_raw_->tau(*in.q, zero_, zero_, g_);  // G_hat(q)
    out.tau_model = g_;
    out.tau = g_ - m_diag_.cwiseProduct(pid_.kp.cwiseProduct(out.e) + pid_.kv.cwiseProduct(out.ed));
    out.Y.setZero();
    out.eps = eps_;
  }

 private:
  VectorJ m_diag_, zero_, g_;
};

}  // namespace

std::unique_ptr<Controller> make_pd_gravity(const LawArgs& a) { return std::make_unique<PdGravity>(a); }

}  // namespace densort::builtin_laws
