// Laws 2, 3 and 4: computed torque + PID (3.5), with the variable-structure
// term of §7.2 (law 3), and with a neural network as the model (law 4, §7.3).
//   u = qdd_d - Kv ed - Kp e - Ki eps,  tau = M_hat(x) u + N_hat(x) = f_hat(x, u)   (3.5)
//   Y = F y = F_eps eps + F_e e + F_ed ed   (7.1),
//   v = -alpha Y - beta sgn_delta(Y),  sgn_delta(x) = x / (|x| + delta)  (App. E),
// v inside the model (tau = f_hat(x, u + v), the certified law of docs/lmi.md)
// or added to the torque (tau = f_hat(x, u) + v, the dissertation's §7.2).
#include <cmath>

#include "laws/laws.hpp"

namespace densort::builtin_laws {
namespace {

class CtPid final : public Controller {
 public:
  CtPid(ControllerKind kind, bool with_vs, const LawArgs& a)
      : Controller(kind, CommandInterface::kJointTorque, a.model, a.pid, a.vs, a.point), with_vs_(with_vs) {
    init_gains(a.pid, a.vs, a.force_gains);
  }
  void check_gains(const PidGains& pid, const VsGains& vs, bool force, const GainLimits* limits) const override {
    pid.validate(n_, force, limits);
    if (with_vs_) vs.validate(n_, limits);
  }
  void compute(const ControlInput& in, ControlOutput& out) noexcept override {
    errors(in, out);
    const VectorJ& q = *in.q;
    const VectorJ& qd = *in.qd;
    eps_ += out.e * in.dt;  // eps = ∫ e dt (rectangular rule at the loop rate)
    out.eps = eps_;
    u_ = *in.qdd_d - pid_.kv.cwiseProduct(out.ed) - pid_.kp.cwiseProduct(out.e) - pid_.ki.cwiseProduct(eps_);  // (3.5)
    if (with_vs_) {
      for (int i = 0; i < n_; ++i) {
        const double Y = vs_.f_eps(i) * eps_(i) + vs_.f_e(i) * out.e(i) + vs_.f_ed(i) * out.ed(i);  // Y = F y (7.1)
        out.Y(i) = Y;
        v_(i) = -(vs_.alpha(i) * Y + vs_.beta(i) * Y / (std::abs(Y) + vs_.boundary_layer));  // App. E
      }
      // model injection: the model's acceleration argument is u + v (docs/lmi.md)
      if (vs_.injection == VsInjection::kModel) u_ += v_;
    } else {
      out.Y.setZero();
    }
    const VectorJ& qx = point_ == ModelPoint::kActual ? q : *in.q_d;
    const VectorJ& qdx = point_ == ModelPoint::kActual ? qd : *in.qd_d;
    if (half_step_) {
      // The torque is held over the coming period: evaluate the model half a
      // period ahead, x_mid = (q + qd dt/2, qd + u dt/2), which removes the O(dt)
      // bias of the sampled loop in the velocity-dependent terms.
      q_x_ = qx + (0.5 * in.dt) * qdx;
      qd_x_ = qdx + (0.5 * in.dt) * u_;
      model_raw_->tau(q_x_, qd_x_, u_, out.tau_model);
    } else {
      model_raw_->tau(qx, qdx, u_, out.tau_model);
    }
    out.tau = out.tau_model;
    if (with_vs_ && vs_.injection == VsInjection::kTorque) out.tau += v_;  // the dissertation's §7.2
  }

 protected:
  double action(int i, double eps, double m, bool switching) const noexcept override {
    double c = pid_.ki(i) * eps;  // (3.5)
    if (with_vs_) {
      const double Y = vs_.f_eps(i) * eps;  // Y at zero error (7.1)
      double v = vs_.alpha(i) * Y;
      // The switching part beta sgn_delta(Y) (App. E) counts where this law takes the action
      // over (it then finds its own equilibrium eps, inside the layer), not where it hands it
      // on: what it holds on average while switching is not a function of eps (with the App. E
      // layer delta = 1e-13 it is +-beta for any eps != 0; handed on, it made eps = beta/(m ki),
      // hundreds of rad s, and a switch away from the dissertation's law mid-move faulted 27).
      if (switching) v += vs_.beta(i) * Y / (std::abs(Y) + vs_.boundary_layer);
      c += vs_.injection == VsInjection::kModel ? v : v / m;
    }
    return c;
  }
  bool action_needs_inertia() const noexcept override { return with_vs_ && vs_.injection == VsInjection::kTorque; }

 private:
  bool with_vs_;
};

}  // namespace

std::unique_ptr<Controller> make_ct_pid(const LawArgs& a) {
  return std::make_unique<CtPid>(ControllerKind::kCtPid, false, a);
}
std::unique_ptr<Controller> make_ct_pid_vs(const LawArgs& a) {
  return std::make_unique<CtPid>(ControllerKind::kCtPidVs, true, a);
}
std::unique_ptr<Controller> make_nn_vs(const LawArgs& a) {
  return std::make_unique<CtPid>(ControllerKind::kNnVs, true, a);
}

}  // namespace densort::builtin_laws
