// Law 1: computed torque, open loop (dissertation eq. 3.1),
//   tau = M_hat(q_d) qdd_d + V_hat(q_d, qd_d) qd_d + F_hat + G_hat(q_d),
// the model evaluated on the reference (half a period ahead by default: the
// torque is held over the coming period). No feedback: §3.2 shows how a 1 deg
// initial error diverges.
#include "laws/laws.hpp"

namespace densort::builtin_laws {
namespace {

class ComputedTorque final : public Controller {
 public:
  explicit ComputedTorque(const LawArgs& a)
      : Controller(ControllerKind::kComputedTorque, CommandInterface::kJointTorque, a.model, a.pid, a.vs, a.point) {
    init_gains(a.pid, a.vs, a.force_gains);
  }
  bool integrates() const noexcept override { return false; }
  void check_gains(const PidGains&, const VsGains&, bool, const GainLimits*) const override {}  // no gains
  void compute(const ControlInput& in, ControlOutput& out) noexcept override {
    errors(in, out);
    if (half_step_) {
      q_x_ = *in.q_d + (0.5 * in.dt) * *in.qd_d + (0.125 * in.dt * in.dt) * *in.qdd_d;
      qd_x_ = *in.qd_d + (0.5 * in.dt) * *in.qdd_d;
      model_raw_->tau(q_x_, qd_x_, *in.qdd_d, out.tau_model);  // (3.1)
    } else {
      model_raw_->tau(*in.q_d, *in.qd_d, *in.qdd_d, out.tau_model);  // (3.1)
    }
    out.tau = out.tau_model;
    out.Y.setZero();
    out.eps = eps_;
  }
};

}  // namespace

std::unique_ptr<Controller> make_computed_torque(const LawArgs& a) { return std::make_unique<ComputedTorque>(a); }

}  // namespace densort::builtin_laws
