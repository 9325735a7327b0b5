// Position streaming (not a torque law): the reference q_d goes to a drive
// with its own servo (b-CAP slave mode); e and ed are reported, tau = 0.
#include "laws/laws.hpp"

namespace densort::builtin_laws {
namespace {

class Position final : public Controller {
 public:
  explicit Position(const LawArgs& a)
      : Controller(ControllerKind::kPosition, CommandInterface::kJointPosition, a.model, a.pid, a.vs, a.point) {
    init_gains(a.pid, a.vs, a.force_gains);
  }
  bool integrates() const noexcept override { return false; }
  void check_gains(const PidGains&, const VsGains&, bool, const GainLimits*) const override {}
  void compute(const ControlInput& in, ControlOutput& out) noexcept override {
    errors(in, out);
    out.tau.setZero();
    out.tau_model.setZero();
    out.Y.setZero();
    out.eps = eps_;
  }
};

}  // namespace

std::unique_ptr<Controller> make_position(const LawArgs& a) { return std::make_unique<Position>(a); }

}  // namespace densort::builtin_laws
