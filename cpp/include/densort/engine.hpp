// densort/engine.hpp — the densort-engine core: drive + supervisor + control
// cycle, and the lock-free hand-off to the I/O thread.
//
// One RT cycle, step() (1 kHz; RT-safe: no allocation, no lock, no log), in
// this order (docs/architecture.md, "One cycle"; tests/python/test_cycle_order.py
// holds the code to it):
//   requests   the hand-off: a new network, commands, stops, the lease, the
//              newest gains, the schedule, the excitation, the newest setpoint
//   read       drive.read -> the measured state
//   trajectory the reference (ControlCycle::step, control_cycle.hpp)
//   estimate   the velocity
//   law        the active controller
//   limits     the torque clamp
//   supervise  the Supervisor's checks (a fault turns the motors off)
//   write      drive.write
//   record     one StatusSample (densort/status.hpp) into the RT -> I/O ring
// The I/O thread (engine_main.cpp) decodes and validates LCM messages, hands
// them over with submit_*(), and publishes the status samples it pops. What
// paces the cycles is a Pacer (densort/pacer.hpp).
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "densort/control_cycle.hpp"
#include "densort/drive.hpp"
#include "densort/engine_config.hpp"
#include "densort/mailbox.hpp"
#include "densort/neural_model.hpp"
#include "densort/status.hpp"
#include "densort/supervisor.hpp"

namespace densort {

/// Who sent a request: the client's id and its request number (both echoed
/// in the reply; docs/engine.md, "Authentication and authority").
struct Requester {
  std::int64_t client_id = 0;  ///< 0: an internal caller (tests, the schedule): no reply is sent
  std::int64_t seq = -1;
  constexpr Requester() = default;
  constexpr Requester(std::int64_t client, std::int64_t s) : client_id(client), seq(s) {}
  /// An internal caller's request number (implicit: `submit_setpoint(7, ...)`).
  constexpr Requester(std::int64_t s) : seq(s) {}  // NOLINT(google-explicit-constructor)
};

/// Fixed-size messages between the threads (trivially copyable).
struct SetpointIn {
  Requester who;
  double q[kMaxJoints];
  double duration;
};
struct GainsIn {
  Requester who;
  double kp[kMaxJoints], kv[kMaxJoints], ki[kMaxJoints];
  double f_eps[kMaxJoints], f_e[kMaxJoints], f_ed[kMaxJoints], alpha[kMaxJoints], beta[kMaxJoints];
  double boundary_layer;
  std::int8_t vs_injection;  ///< VsInjection
};
/// Copy flat per-joint gain arrays (a GainsIn, or an LCM gains_t) into the
/// gains structures; fixed capacity, so RT-safe.
template <class Flat>
void unpack_gains(const Flat& g, int n, PidGains& pid, VsGains& vs) noexcept {
  for (VectorJ* v : {&pid.kp, &pid.kv, &pid.ki, &vs.f_eps, &vs.f_e, &vs.f_ed, &vs.alpha, &vs.beta}) v->resize(n);
  for (int i = 0; i < n; ++i) {
    pid.kp(i) = g.kp[i];
    pid.kv(i) = g.kv[i];
    pid.ki(i) = g.ki[i];
    vs.f_eps(i) = g.f_eps[i];
    vs.f_e(i) = g.f_e[i];
    vs.f_ed(i) = g.f_ed[i];
    vs.alpha(i) = g.alpha[i];
    vs.beta(i) = g.beta[i];
  }
  vs.boundary_layer = g.boundary_layer;
  vs.injection = static_cast<VsInjection>(g.vs_injection);
}
/// The other way: the gains structures into flat per-joint arrays.
template <class Flat>
void pack_gains(const PidGains& pid, const VsGains& vs, int n, Flat& g) noexcept {
  for (int i = 0; i < n; ++i) {
    g.kp[i] = pid.kp(i);
    g.kv[i] = pid.kv(i);
    g.ki[i] = pid.ki(i);
    g.f_eps[i] = vs.f_eps(i);
    g.f_e[i] = vs.f_e(i);
    g.f_ed[i] = vs.f_ed(i);
    g.alpha[i] = vs.alpha(i);
    g.beta[i] = vs.beta(i);
  }
  g.boundary_layer = vs.boundary_layer;
  g.vs_injection = static_cast<std::int8_t>(vs.injection);
}

/// Command ids (lcm_types/densort/command_t.lcm).
enum class Command : std::int8_t {
  kSelectController = 1,
  kHold = 2,
  kResume = 3,
  kEstop = 4,
  kReset = 5,
  kAcquire = 6,
  kRenew = 7,
  kRelease = 8,
};
struct CommandIn {
  Requester who;
  std::int8_t command;
  std::int8_t controller;
};
/// What the loop did with a request (RT -> I/O; published as reply_t).
struct ReplyEvent {
  Requester who;
  std::int8_t request = 0;  ///< 1 setpoint, 2 gains, 3 command, 4 network (reply_t constants)
  std::int8_t command = 0;  ///< for a command: its id
  std::int32_t result = 0;  ///< Reason (0: applied)
  std::int8_t state = 0;    ///< supervisor state after it
  double duration = 0.0;    ///< a setpoint's planned duration [s]
  std::int64_t cycle = -1;  ///< the cycle that applied it (status.cycle), or the latest when refused outside the loop
};
enum class RequestKind : std::int8_t { kSetpoint = 1, kGains = 2, kCommand = 3, kNetwork = 4 };
class Engine {
 public:
  /// When the drive is activated. The drive's lifecycle follows ros2_control's
  /// hardware interface: configured (no connection) when the engine is built,
  /// activated (connected, set up, commanding) just before the loop's first cycle.
  enum class DriveStart { kNow, kDeferred };
  /// Builds the controllers and configures the drive; with DriveStart::kNow
  /// (the default: the in-process Engine, tests) it also calls activate_drive().
  explicit Engine(const EngineConfig& cfg, DriveStart start = DriveStart::kNow);
  /// Connects the drive, runs its set-up sequence (b-CAP: motors on, into
  /// slave mode, whose watchdog then runs), takes the start pose and resets the
  /// controllers on it. Blocks until the remote side answers; throws
  /// DriveError (a std::runtime_error) if it does not. Not RT; once (StateError after).
  /// Call it right before the first step(): engine_main does, after its own
  /// set-up, so the controller's watchdog waits one cycle for the first
  /// target, not for the process's start-up (docs/engine.md, "Threads").
  void activate_drive();
  bool drive_active() const noexcept { return activated_; }

  int dof() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }

  // ---- I/O thread: validate and hand over. Return kNone if accepted (the
  // loop's own answer then comes as a ReplyEvent), else the refusal. ----
  Reason submit_setpoint(Requester who, const double* q, int n, double duration) noexcept;
  Reason submit_gains(Requester who, const PidGains& pid, const VsGains& vs, bool force);
  Reason submit_command(Requester who, int command, int controller) noexcept;
  /// The stop path (docs/engine.md, "Stops"): no queue that a burst can fill.
  /// Each call bumps a counter that the RT thread reads every cycle; the stop
  /// is applied on the next cycle. Returns the request's generation: the stop
  /// has been applied once stops_applied() reaches it. Any thread, RT-safe.
  std::uint64_t request_estop() noexcept { return estop_gen_.fetch_add(1) + 1; }
  std::uint64_t request_hold() noexcept { return hold_gen_.fetch_add(1) + 1; }
  std::uint64_t estops_applied() const noexcept { return estop_done_.load(); }
  std::uint64_t holds_applied() const noexcept { return hold_done_.load(); }
  /// The command lease as the I/O thread grants it: the RT thread HOLDs once
  /// CLOCK_MONOTONIC passes `deadline_ns` (0: no lease). Any thread.
  void set_lease(std::int64_t holder, std::int64_t deadline_ns) noexcept {
    lease_holder_.store(holder);
    lease_deadline_ns_.store(deadline_ns);
  }
  std::int64_t lease_expiries() const noexcept { return lease_expiries_.load(); }
  void refuse(Reason r) noexcept;
  /// Load and validate a weight file, time its evaluation against the
  /// config's network_budget_us, then hand it to the RT thread, which swaps it
  /// in between two cycles; also frees the models the RT thread retired.
  /// Allocates and reads a file: call it on a loader thread, never the I/O or
  /// RT thread (engine_main.cpp does). The swap's reply comes as a ReplyEvent.
  Reason submit_network(Requester who, const std::string& path);
  ~Engine();
  bool pop_status(StatusSample& s) noexcept { return status_.pop(s); }
  bool pop_reply(ReplyEvent& r) noexcept { return replies_.pop(r); }
  std::size_t status_backlog() const noexcept { return status_.size(); }
  std::int64_t replies_dropped() const noexcept { return replies_dropped_.load(); }
  const EngineConfig& config() const noexcept { return cfg_; }

  // ---- RT thread ----
  /// One cycle at engine time t [s] (utime for status): requests -> cycle ->
  /// record (the order above). RT-safe. Before activate_drive() it does
  /// nothing (no cycle is counted).
  void step(double t, std::int64_t utime) noexcept;
  /// Timing of the last cycle, recorded into the next status sample. RT-safe.
  void set_timing(double wake_us, double compute_us) noexcept {
    tally_.wake_us = wake_us;
    tally_.compute_us = compute_us;
  }
  /// The status sample of the last cycle (also pushed to the RT -> I/O ring).
  const StatusSample& last_status() const noexcept { return status_sample_; }
  /// Safe stop (signal): hold, then motors off. RT-safe.
  void request_stop() noexcept { stop_requested_.store(true); }
  /// The drive paces the loop (stream drive): wait for its next state frame. RT-safe.
  bool drive_clocked() const noexcept { return drive_->clocked(); }
  bool wait_drive(long timeout_ns) noexcept { return drive_->wait(timeout_ns); }
  /// Clean drive stop after the RT loop ended (not RT).
  void shutdown_drive() noexcept { drive_->deactivate(); }
  Drive& drive() noexcept { return *drive_; }

  // counters (any thread)
  std::int64_t cycles() const noexcept { return cycles_.load(); }
  std::int64_t refusals() const noexcept { return refusals_.load(); }
  std::int64_t accepted() const noexcept { return accepted_.load(); }
  std::int64_t status_dropped() const noexcept { return dropped_.load(); }
  Reason last_refusal() const noexcept { return static_cast<Reason>(last_refusal_.load()); }
  SupervisorState state() const noexcept { return static_cast<SupervisorState>(state_atomic_.load()); }

  ControlCycle& cycle() noexcept { return *cycle_; }
  Plant& plant() noexcept { return plant_; }

  // ---- runs on the simulated plant (Simulation, simulation.hpp). Not RT. ----
  /// Put the simulated plant at q_true (at rest), the reference at q_ref and
  /// the supervisor in HOLDING; activates the drive the first time. Throws
  /// StateError on another drive than sim.
  void restart(const VectorJ& q_true, const VectorJ& q_ref);
  /// Replace the schedule (the config's `schedule:`); its times count from t = 0 of step().
  void set_schedule(std::vector<Setpoint> schedule);
  /// What became of the schedule's setpoints, in order (kNone: applied); the
  /// first schedule_taken() of them are due and taken.
  const std::vector<Reason>& schedule_outcomes() const noexcept { return schedule_outcome_; }
  std::size_t schedule_taken() const noexcept { return next_sched_; }
  /// Play `e` (not owned; null: none) once, at engine time `start` [s], as the
  /// config's `excitation:` is; refused unless the reference rests at its start.
  void set_excitation(ExcitationTrajectory* e, double start) noexcept;
  /// The excitation was due and refused (not at rest at its start, or not accepting setpoints).
  bool excitation_refused() const noexcept { return excitation_refused_; }

 private:
  // the cycle, in its order (docs/architecture.md, "One cycle")
  void take_requests(double t) noexcept;
  void run_cycle() noexcept;
  void record(std::int64_t utime) noexcept;
  // requests, in the order they are taken
  void swap_network() noexcept;
  void apply_stops() noexcept;
  void check_lease() noexcept;
  void take_gains() noexcept;
  void run_schedule(double t) noexcept;
  void start_excitation(double t) noexcept;
  void take_setpoint() noexcept;
  void supervise(bool got) noexcept;
  void apply_command(const CommandIn& c) noexcept;
  void reply(const Requester& who, RequestKind kind, Reason r, int command = 0, double duration = 0.0) noexcept;
  void pause_with_hold() noexcept;
  void build_drive();
  void build_laws();

  int n_;
  double dt_;
  EngineConfig cfg_;
  Plant plant_;
  std::unique_ptr<Drive> drive_;
  std::unique_ptr<ControlCycle> cycle_;
  Supervisor sup_;
  DriveState st_;
  DriveCommand cmd_;
  VectorJ q_min_, q_max_, target_buf_;
  PidGains rt_pid_;
  VsGains rt_vs_;
  std::size_t next_sched_ = 0;
  std::vector<Reason> schedule_outcome_;  // one per schedule entry (sized with the schedule: RT-safe)
  CycleTally tally_;                      // the sequence numbers, timing and lease the status records
  StatusSample status_sample_{};
  VectorJ tau_per_amp_;  // G Kt per joint (Table 6.1): tau_meas = G Kt i
  SetpointIn last_target_{}, rt_sp_{};
  Requester rt_gains_who_{};
  bool have_last_target_ = false;
  bool stopping_ = false;
  bool activated_ = false;  // activate_drive() ran (written before the RT thread starts)
  // hand-off. Setpoints and gains: FIFOs, drained every cycle; the newest
  // applies and the older ones are answered kSuperseded (each request gets
  // one answer). Commands: a FIFO, applied in order. Stops: counters.
  SpscQueue<SetpointIn, 64> setpoints_;
  SpscQueue<GainsIn, 16> gains_;
  SpscQueue<CommandIn, 256> commands_;
  SpscQueue<StatusSample, 8192> status_;
  SpscQueue<ReplyEvent, 4096> replies_;
  std::atomic<std::uint64_t> estop_gen_{0}, hold_gen_{0}, estop_done_{0}, hold_done_{0};
  std::atomic<std::int64_t> lease_holder_{0}, lease_deadline_ns_{0}, lease_expiries_{0};
  std::int64_t lease_expired_at_ = 0;
  std::atomic<std::int64_t> cycles_{0}, refusals_{0}, accepted_{0}, dropped_{0}, replies_dropped_{0};
  std::atomic<std::int32_t> last_refusal_{0};
  std::atomic<std::int8_t> state_atomic_{1};
  std::atomic<bool> stop_requested_{false};
  // neural-network models: owned here, swapped by pointer
  std::unique_ptr<NeuralInverseModel> nn_initial_;
  std::atomic<NeuralInverseModel*> nn_pending_{nullptr};
  std::atomic<std::int64_t> nn_pending_seq_{-1}, nn_pending_client_{0};
  SpscQueue<InverseModel*, 16> nn_retired_;
  // identification: the config's excitation (or set_excitation's), started once (docs/identification.md)
  std::unique_ptr<ExcitationTrajectory> excitation_owned_;
  ExcitationTrajectory* excitation_ = nullptr;
  double excitation_start_ = 0.0;
  bool excitation_tried_ = false, excitation_refused_ = false;
};

}  // namespace densort
