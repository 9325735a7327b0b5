// densort/control_cycle.hpp — the control of one 1 kHz cycle, the RT path:
//   trajectory -> estimate -> law -> limits
// (ControlCycle::step). The engine reads the drive before it, and supervises
// and writes after it: the cycle's whole order is densort/engine.hpp's and
// docs/architecture.md's ("One cycle"). Used unchanged by the engine's RT
// thread, the in-process engine and the lock-step simulations, so what Python
// tests is what runs.
#pragma once

#include <array>
#include <memory>

#include "densort/controller.hpp"
#include "densort/drive.hpp"
#include "densort/excitation.hpp"
#include "densort/trajectory.hpp"
#include "densort/velocity_estimator.hpp"

namespace densort {

/// Everything one cycle computed, for status and logs.
struct CycleRecord {
  VectorJ q, qd;             ///< measured position, estimated velocity
  VectorJ q_d, qd_d, qdd_d;  ///< reference
  ControlOutput ctrl;        ///< controller output (tau before limits, e, Y, ...)
  VectorJ tau_cmd;           ///< torque after the limits [N m]
  VectorJ current_cmd;       ///< commanded motor current [A]
  bool saturated = false;    ///< some joint hit its torque limit
  bool fault = false;        ///< non-finite input or output: zero current sent
  bool blending = false;     ///< a controller / gains switch is being cross-faded
  explicit CycleRecord(int n = 0)
      : q(VectorJ::Zero(n)),
        qd(VectorJ::Zero(n)),
        q_d(VectorJ::Zero(n)),
        qd_d(VectorJ::Zero(n)),
        qdd_d(VectorJ::Zero(n)),
        ctrl(n),
        tau_cmd(VectorJ::Zero(n)),
        current_cmd(VectorJ::Zero(n)) {}
};

class ControlCycle {
 public:
  ControlCycle(const RobotModel& robot, std::unique_ptr<Controller> controller, double dt, double velocity_cutoff_hz,
               int velocity_order = 2);

  int dof() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }
  /// Start: estimator primed at the measured q, reference holding q_ref. RT-safe.
  void reset(const VectorJ& q_measured, const VectorJ& q_ref) noexcept;
  /// A new target (see QuinticTrajectory::set_target); during an excitation it
  /// ends the excitation and the move starts from its reference state. RT-safe.
  TargetError set_target(const VectorJ& q, double T) noexcept;
  /// One cycle's control: state in, command out, in the order
  /// trajectory -> estimate -> law -> limits. A non-finite state or torque gives a
  /// fault and zero current with motors off. A state that is not fresh (a lost
  /// frame of a remote drive) holds the last command: the estimator and the
  /// controller wait for the next fresh sample, whose age (drive periods)
  /// scales the finite difference. The reference advances one period per
  /// cycle, or, when it follows the drive's clock, one period per fresh sample
  /// (see follow_drive_clock). RT-safe.
  void step(const DriveState& state, DriveCommand& cmd) noexcept;
  /// For a drive that is the clock (the RC7M stream side ticks the plant): a
  /// cycle without a fresh state (the RC7M side was late) is not a period of
  /// the robot's time, so it does not advance the reference; otherwise each
  /// late frame would put the reference a period ahead of the robot. Frames
  /// lost (age > 1) do not jump it ahead either: the reference runs on the
  /// samples the controller acts on, and drive_lost counts how far it trails
  /// the robot's clock. (Catching up by the age was measured too: on this VM
  /// it put joint 5's peak at up to 4.6 deg against 2.5 deg without, as each
  /// catch-up steps the error the VS term switches on; docs/rc7m.md.)
  void follow_drive_clock(bool on) noexcept { follow_drive_clock_ = on; }

  const CycleRecord& record() const noexcept { return rec_; }
  Controller& controller() noexcept { return *active_; }

  // ---- several controllers and bumpless switching (the engine) ----
  /// Make another controller available for switching. Allocates: configure time only.
  void add_controller(std::unique_ptr<Controller> c);
  bool has_controller(ControllerKind k) const noexcept;
  Controller* controller(ControllerKind k) noexcept;
  /// Switch at the next cycle. Bumpless: the integral eps carries over, and
  /// over blend_time [s] both laws run every cycle and the torque is their
  /// cross-fade, tau = (1 - l) tau_old + l tau_new, l rising linearly from 0
  /// (the switch cycle gives the old law's torque) to 1. Both laws stay live,
  /// so a switching (VS) term keeps switching during the fade instead of being
  /// frozen into an offset. A request during a fade waits for its end. RT-safe.
  bool request_switch(ControllerKind k, double blend_time) noexcept;
  /// New gains for the active controller at the next cycle (already validated),
  /// cross-faded from the old gains in the same way. RT-safe.
  void request_gains(const PidGains& pid, const VsGains& vs, double blend_time) noexcept;
  /// Reference limits of moves (QuinticTrajectory::set_motion_limits) from the
  /// robot's velocity and acceleration limits. Not RT (configure time).
  void set_motion_limits(double factor, TimeScaling policy);
  /// Stop smoothly (QuinticTrajectory::stop); false if no stop keeps the
  /// limits (the move goes on to its target). RT-safe.
  bool hold(double T) noexcept;
  /// Re-prime after a fault: hold at the measured position, integrals zeroed. RT-safe.
  void reprime(const VectorJ& q_measured) noexcept;
  QuinticTrajectory& trajectory() noexcept { return traj_; }

  // ---- identification: an excitation as the reference (docs/identification.md) ----
  /// Play `e` (not owned; it must outlive the run) from the next cycle instead
  /// of the quintic reference; afterwards the quintic holds e.start(). Refused
  /// (false) unless the reference holds at rest at e.start() within 1e-6 rad,
  /// so it starts without a step. HOLD, a new target, reset and reprime end it. RT-safe.
  bool start_excitation(ExcitationTrajectory& e) noexcept;
  bool exciting() const noexcept { return excitation_ != nullptr; }
  /// Stop playing the excitation (the reference stays where it was). RT-safe.
  void end_excitation() noexcept;
  const VectorJ& tau_max() const noexcept { return tau_max_; }

 private:
  // the steps of step(), in order
  void advance_reference() noexcept;                // trajectory: quintic (2.16) or excitation -> q_d, qd_d, qdd_d
  void estimate(const DriveState& s) noexcept;      // estimate: filtered difference of the encoders -> qd
  void run_law() noexcept;                          // law: the active controller (a cross-fade on a switch)
  void apply_limits(const DriveState& s) noexcept;  // limits: torque clamp tau_max = G Kt i_max; a fault gives 0
  void start_blend(const VectorJ& q) noexcept;
  int n_;
  double dt_;
  bool follow_drive_clock_ = false;
  VectorJ qd_max_, qdd_max_;
  VectorJ tau_max_, torque_per_amp_;
  VelocityEstimator est_;
  std::int64_t last_stamp_us_ = -1;  // the drive's stamp of the last fresh sample [us] (-1: none)
  QuinticTrajectory traj_;
  std::array<std::unique_ptr<Controller>, kMaxLaws> controllers_;  // by id
  Controller* active_ = nullptr;
  CycleRecord rec_;
  // switching state: a request waits in pending_ / pending_gains_ until the
  // fade in progress (if any) ends; during a fade old_ (a switch) or old_pid_,
  // old_vs_ (a gains change, old_gains_) give the old law's torque.
  Controller* pending_ = nullptr;
  bool pending_gains_ = false;
  PidGains new_pid_, old_pid_;
  VsGains new_vs_, old_vs_;
  Controller* old_ = nullptr;
  bool old_gains_ = false;
  double pending_blend_ = 0.0, blend_left_ = 0.0, blend_total_ = 0.0;
  ControlOutput old_out_;
  VectorJ eps_keep_, eps_old_gains_, action_keep_;
  ExcitationTrajectory* excitation_ = nullptr;  // playing, or null
};

}  // namespace densort
