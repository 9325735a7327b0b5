// densort/controller.hpp — the control laws of the dissertation (§3, §7.2, §7.3) behind one interface.
//
// Errors (dissertation §3):  e = q - q_d,  ed = qd - qd_d,  eps = ∫ e dt.
// Hats are the controller's model (InverseModel).
//  1. Computed torque, open loop (3.1):
//       tau = M_hat(q_d) qdd_d + V_hat(q_d, qd_d) qd_d + F_hat + G_hat(q_d)
//  2. Computed torque + PID (3.5):
//       tau = M_hat(x)(qdd_d - Kv ed - Kp e - Ki eps) + N_hat(x),
//       x = (q, qd) by default, x = (q_d, qd_d) as in Fig. 3.7 (ModelPoint::kDesired).
//       Error dynamics with an exact model: e''' + Kv e'' + Kp e' + Ki e = 0,
//       stable iff ki > 0, kp > 0, kv > 0 and kp kv > ki (Routh, 3.21).
//  3. CT + PID + variable structure, with the sliding variable
//       Y_i = F_eps,i eps_i + F_e,i e_i + F_ed,i ed_i   (Y = F y, eq. 7.1),
//       sgn_delta(x) = x / (|x| + delta)  (App. E; delta is the boundary layer),
//       v = -alpha Y - beta ⊙ sgn_delta(Y), injected in one of two places
//       (VsGains::injection):
//     model  (default of `densort lmi design`; the certified law, docs/lmi.md):
//       tau = M_hat(x)(u + v) + N_hat(x) = f_hat(x, u + v),
//       so v enters the error system (4.1) as an acceleration through B, where
//       the LMI certificate puts it; alpha [1/s per unit Y], beta [rad/s^2].
//     torque (the dissertation's §7.2, kept for the reproduction):
//       tau = f_hat(x, u) + v,   alpha [N m per unit Y], beta [N m];
//       v then reaches the error system through M(q)^-1, which no certificate
//       of (4.10) covers (docs/lmi.md).
//     The printed law writes "+beta sign(Y) + alpha Y"; with e = q - q_d the
//     correction must oppose Y, so densort subtracts it.
//  4. Neural network + VS (§5.1, §7.3): law 3 with f_hat a learned model
//     (model injection feeds u + v to the network; no certificate covers it).
//  5. Position (not a torque law): the reference q_d goes to a drive with its
//     own servo (b-CAP slave mode); e and ed are reported, tau = 0.
//  6. PD + gravity compensation (Takegaki and Arimoto, 1981), the textbook
//     regulator: tau = G_hat(q) - Kp e - Kd ed, constant Kp, Kd > 0.
// Each law is its own class (cpp/src/laws/) behind this interface, found by
// id or name in the registry (densort/registry.hpp; docs/architecture.md has
// the recipe for a new one). Every controller is RT-safe after construction:
// compute() is noexcept and allocates nothing.
#pragma once

#include <memory>
#include <string>

#include "densort/inverse_model.hpp"
#include "densort/types.hpp"

namespace YAML {
class Node;
}

namespace densort {

/// A control law's id on the wire (command_t.controller, status_t.controller).
/// The built-ins are named here; the registry (densort/registry.hpp) holds
/// every law, these and any added, with its name and its factory.
enum class ControllerKind : int {
  kComputedTorque = 1,  ///< law 1 (3.1)
  kCtPid = 2,           ///< law 2 (3.5)
  kCtPidVs = 3,         ///< law 3 (§7.2)
  kNnVs = 4,            ///< law 4 (§7.3)
  kPosition = 5,        ///< position streaming (b-CAP slave mode): the drive's own servo tracks q_d; tau = 0
  kPdGravity = 6,       ///< PD + gravity compensation (Takegaki and Arimoto 1981)
};
/// Ids are 1 .. kMaxLaws - 1.
inline constexpr int kMaxLaws = 16;
/// The law's registered name ("ctpid", ...), "unknown" if none.
const char* to_string(ControllerKind k) noexcept;

/// Which command a law produces, and so which drives can run it.
enum class CommandInterface : int {
  kJointTorque = 0,    ///< tau [N m] per joint (the simulated plant, the RC7M current stream)
  kJointPosition = 1,  ///< q_d [rad] per joint, tracked by the drive's own servo (b-CAP slave mode)
};

enum class ModelPoint : int { kActual = 0, kDesired = 1 };

/// Upper bounds on gains that the engine accepts (config `gain_limits`).
/// Defaults: the PID's error poles well below the 1 kHz loop (a triple pole at
/// -p has kv = 3p, kp = 3p^2, ki = p^3; p = 133 1/s gives the bounds), VS terms
/// within the joints' torque.
struct GainLimits {
  double kp_max = 4e4;       ///< [1/s^2]
  double kv_max = 400.0;     ///< [1/s]
  double ki_max = 2e6;       ///< [1/s^3]
  double f_max = 1e3;        ///< |F| entries (7.1)
  double alpha_max = 500.0;  ///< [N m per unit Y] (torque injection) or [1/s] (model injection)
  VectorJ beta_max;          ///< torque injection: [N m] per joint (empty: no bound); the engine uses the torque limits
  double beta_accel_max = 1e4;  ///< model injection: beta is an acceleration [rad/s^2]
};

/// Diagonal PID gains of (3.5), one entry per joint.
struct PidGains {
  VectorJ kp, kv, ki;
  /// Throws std::invalid_argument if a gain is non-finite, beyond `limits`
  /// (magnitude), or the Routh condition (3.21) fails on a joint, unless
  /// `force` (then finiteness and the bounds only). The Routh test is written
  /// kp > ki / kv, which cannot overflow.
  void validate(int n, bool force = false, const GainLimits* limits = nullptr) const;
  /// The dissertation's §7.1 gains: Ki = 4, Kp = 80, Kv = 80.
  static PidGains thesis(int n);
};

/// Where the variable-structure term v = -alpha Y - beta sgn_delta(Y) enters (law 3).
enum class VsInjection : int {
  kModel = 0,   ///< inside the model, tau = f_hat(x, u + v): v is an acceleration (certified, docs/lmi.md)
  kTorque = 1,  ///< added to the torque, tau = f_hat(x, u) + v: the dissertation's §7.2
};
const char* to_string(VsInjection k) noexcept;

/// Variable-structure term of §7.2: Y = F y, v = -alpha Y - beta sgn_delta(Y).
/// Units follow the injection: model: alpha [1/s], beta [rad/s^2];
/// torque: alpha [N m per unit Y], beta [N m].
struct VsGains {
  VectorJ f_eps, f_e, f_ed;       ///< rows of F (7.1) per joint
  VectorJ alpha;                  ///< per unit Y (7.2)
  VectorJ beta;                   ///< bound on the disturbance (acceleration or torque, see injection)
  double boundary_layer = 1e-13;  ///< delta of sgn_delta [units of Y]
  /// A gains set without this setting is the dissertation's (torque), as every
  /// other field a gains file leaves out takes the dissertation's value.
  VsInjection injection = VsInjection::kTorque;
  void validate(int n, const GainLimits* limits = nullptr) const;
  /// F = (1.73, 2.05, 0.90), alpha = (64,64,64,16,16,8), beta = (2,20,20,2,6.67,4), delta = 1e-13, torque injection.
  static VsGains thesis();
};

/// What a controller reads each cycle.
struct ControlInput {
  const VectorJ* q;      ///< measured position [rad]
  const VectorJ* qd;     ///< estimated velocity [rad/s]
  const VectorJ* q_d;    ///< reference [rad]
  const VectorJ* qd_d;   ///< [rad/s]
  const VectorJ* qdd_d;  ///< [rad/s^2]
  double dt;             ///< [s]
};

/// What a controller writes each cycle (before the torque limits).
struct ControlOutput {
  VectorJ tau;         ///< commanded joint torque [N m]
  VectorJ tau_model;   ///< the model part f_hat(x, u) [N m]
  VectorJ e, ed, eps;  ///< tracking errors [rad], [rad/s], [rad s]
  VectorJ Y;           ///< sliding variable (zero without VS)
  explicit ControlOutput(int n = 0)
      : tau(VectorJ::Zero(n)),
        tau_model(VectorJ::Zero(n)),
        e(VectorJ::Zero(n)),
        ed(VectorJ::Zero(n)),
        eps(VectorJ::Zero(n)),
        Y(VectorJ::Zero(n)) {}
};

/// The interface of a control law (one per class in cpp/src/laws/), and the
/// state every law shares: the gains, the model, the integral of the error.
class Controller {
 public:
  virtual ~Controller() = default;

  ControllerKind kind() const noexcept { return kind_; }
  /// The command interface this law claims.
  CommandInterface interface() const noexcept { return interface_; }
  int dof() const noexcept { return n_; }
  /// Zero the integral of the error. RT-safe.
  void reset() noexcept { eps_.setZero(); }
  /// One control cycle. RT-safe.
  virtual void compute(const ControlInput& in, ControlOutput& out) noexcept = 0;
  /// Does the law integrate the error (its integral carries over a switch)?
  virtual bool integrates() const noexcept { return true; }

  const PidGains& pid() const noexcept { return pid_; }
  const VsGains& vs() const noexcept { return vs_; }
  /// Replace gains (validated first; throws, so call outside the RT loop or
  /// validate beforehand). The integral state is kept (bumpless for the PID part).
  void set_gains(const PidGains& pid, const VsGains& vs, bool force = false);
  /// Replace gains already validated (by set_gains' checks on another thread). RT-safe.
  void set_gains_unchecked(const PidGains& pid, const VsGains& vs) noexcept {
    pid_ = pid;
    vs_ = vs;
  }
  /// Validate gains for this law without applying them (throws std::invalid_argument).
  virtual void check_gains(const PidGains& pid, const VsGains& vs, bool force = false,
                           const GainLimits* limits = nullptr) const = 0;
  void set_model_point(ModelPoint p) noexcept { point_ = p; }
  /// Laws 1–4 evaluate f_hat at the state predicted half a period ahead (the
  /// torque is held for the period): x_mid = (q + qd dt/2, qd + u dt/2). On by
  /// default; off gives the textbook sampled law. With an exact model at 1 kHz
  /// it cuts the CT + PID tracking error from 0.0107° to 0.0004° (exact scenario).
  void set_half_step_prediction(bool on) noexcept { half_step_ = on; }
  bool half_step_prediction() const noexcept { return half_step_; }
  /// Seed the integral eps (rad s). RT-safe.
  void set_integral(const VectorJ& eps) noexcept { eps_ = eps; }
  /// What the integral state holds (docs/engine.md, "Switching laws and gains"):
  /// the acceleration [rad/s^2] it applies at zero error, per joint,
  ///   c_i = ki_i eps_i                                                 (PID, 3.5)
  ///   c_i = ki_i eps_i + alpha_i Y_i,  Y_i = F_eps,i eps_i                          (+ VS, 7.1)
  /// (a torque-injected VS term, §7.2, divided by M_hat_ii(q)); the law taking the
  /// action over also counts its switching part beta_i sgn_delta(Y_i) (App. E), and so
  /// finds its own equilibrium eps. It is the law's
  /// estimate of the model's error at rest, and what a switch or a gain change
  /// carries over: eps itself means different things to different laws (a PID
  /// holds a 1 rad/s^2 error with eps = 1/ki, the certified VS law with about
  /// 1/(ki + alpha F_eps), 10x less), and carried as is it made a switch from
  /// CT + PID to CT + PID + VS at rest leave 6 deg of error for 33 deg. RT-safe.
  void integral_action(const VectorJ& q, VectorJ& c) noexcept;
  /// Set eps so that integral_action(q) = c: each c_i increases with eps_i, so
  /// a bisection finds it. A law without an integral keeps eps = 0. RT-safe.
  void set_integral_action(const VectorJ& q, const VectorJ& c) noexcept;
  /// Swap the inverse model used from the next compute() on; returns the old
  /// one (its owner frees it, outside the RT thread). Same dof required. RT-safe.
  InverseModel* swap_model(InverseModel* m) noexcept {
    InverseModel* old = model_raw_;
    model_raw_ = m;
    return old;
  }
  InverseModel* model() noexcept { return model_raw_; }
  const VectorJ& integral() const noexcept { return eps_; }

 protected:
  /// `model` is the controller's inverse-dynamics estimate (shared, not owned
  /// exclusively, so a network can be swapped in by the owner). Laws call
  /// init_gains() at the end of their constructor.
  Controller(ControllerKind kind, CommandInterface interface, std::shared_ptr<InverseModel> model, PidGains pid,
             VsGains vs, ModelPoint point);
  void init_gains(const PidGains& pid, const VsGains& vs, bool force) { set_gains(pid, vs, force); }
  /// c_i(eps_i) of integral_action(); `m` is M_hat_ii(q) where
  /// action_needs_inertia() says so (else 1).
  /// `switching`: count a switching term's value (where the law takes the action over).
  virtual double action(int i, double eps, double m, bool switching) const noexcept {
    (void)m;
    (void)switching;
    return integrates() ? pid_.ki(i) * eps : 0.0;
  }
  virtual bool action_needs_inertia() const noexcept { return false; }
  /// M_hat_ii(q) into m where action_needs_inertia(), else ones. RT-safe.
  void inertia_diagonal(const VectorJ& q, VectorJ& m) noexcept;
  /// e = q - q_d, ed = qd - qd_d into out.
  static void errors(const ControlInput& in, ControlOutput& out) noexcept {
    out.e = *in.q - *in.q_d;
    out.ed = *in.qd - *in.qd_d;
  }

  ControllerKind kind_;
  CommandInterface interface_;
  int n_;
  std::shared_ptr<InverseModel> model_;
  InverseModel* model_raw_ = nullptr;  // what compute() uses (model_ or a swapped-in one)
  PidGains pid_;
  VsGains vs_;
  ModelPoint point_;
  bool half_step_ = true;
  VectorJ eps_, u_, v_, q_x_, qd_x_;  // v_: the VS term (acceleration or torque)
  VectorJ m_keep_;                    // M_hat_ii of the last integral_action()
};

/// Parse `pid:` and `vs:` of a gains YAML node; `where` prefixes errors.
void parse_gains(const YAML::Node& node, const std::string& where, int n, PidGains& pid, VsGains& vs, bool& force);
/// Load a gains file (see python/densort/data/gains/thesis.yaml).
void load_gains_file(const std::string& path, int n, PidGains& pid, VsGains& vs, bool& force);

}  // namespace densort
