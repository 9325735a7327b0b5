// densort/engine.hpp — the densort-engine core: drive + supervisor + control
// cycle, and the lock-free hand-off to the I/O thread.
//
// One RT cycle (step(), 1 kHz, RT-safe: no allocation, no lock, no log):
//   drain mailboxes (commands FIFO, latest setpoint, latest gains)
//   -> drive.read -> supervisor checks -> ControlCycle (estimate, trajectory,
//   controller, limits) -> drive.write -> status sample into the RT->I/O ring.
// The I/O thread (engine_main.cpp) decodes and validates LCM messages, hands
// them over with submit_*(), and publishes the status samples it pops.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "densort/control_cycle.hpp"
#include "densort/drive.hpp"
#include "densort/drives/bcap_drive.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/mailbox.hpp"
#include "densort/neural_model.hpp"
#include "densort/scenario.hpp"
#include "densort/simulation.hpp"
#include "densort/supervisor.hpp"

namespace densort {

/// Which drive the engine runs against (config `drive:`, or --drive URL).
struct DriveConfig {
  DriveKind kind = DriveKind::kSim;
  StreamDriveConfig stream;
  BcapDriveConfig bcap;
};
/// "sim" | "stream+udp://HOST:PORT" | "stream+tcp://..." | "bcap+udp://..." | "bcap+tcp://...";
/// sets kind, transport, host and port (other fields kept). Throws std::invalid_argument.
void parse_drive_url(const std::string& url, DriveConfig& d);

/// Everything the engine needs, from its YAML config (see data/engine/*.yaml).
struct EngineConfig {
  std::string source;
  Scenario scenario;
  PidGains pid;
  VsGains vs;
  bool force_gains = false;
  bool allow_force = false;  ///< accept gains with force (Routh (3.21) not checked); off by default
  GainLimits gain_limits;    ///< upper bounds on accepted gains (beta: the joints' torque limits)
  ControllerKind controller = ControllerKind::kCtPid;
  ModelPoint point = ModelPoint::kActual;
  bool half_step_prediction = true;  ///< laws 1-4 evaluate the model half a period ahead (false: the textbook law)
  VectorJ start_q;                   ///< initial plant pose [rad] (SimDrive)
  double blend_time = 0.2;           ///< bumpless switch fade [s]
  double hold_time = 0.5;            ///< HOLD: stop over this time [s]
  double position_margin = 0.035;    ///< supervisor limit margin [rad]
  VectorJ following_error;           ///< following-error limit per joint [rad] (config following_error_deg, default 10)
  TimeScaling setpoint_policy = TimeScaling::kScale;  ///< a move too fast for the limits: lengthen it, or refuse it
  double motion_limit_factor = 0.9;  ///< moves are planned to this fraction of the velocity / acceleration limits
  double network_budget_us = 100.0;  ///< a network must evaluate within this (median of its trial runs) [us]
  double lease_timeout = 0.5;        ///< command lease: expires after this long without renewal [s]
  std::vector<Setpoint> schedule;    ///< setpoints at fixed times (deterministic runs)
  std::string network;               ///< weight file for law 4 (empty: NN + VS unavailable)
  DriveConfig drive;                 ///< sim (default), RC7M stream, or b-CAP slave mode
  std::string excitation;            ///< identification: excitation file played once (empty: none)
  double excitation_start = 0.0;     ///< engine time [s] it starts at (docs/identification.md)
};
/// Check the controller against the drive (position only on b-CAP, torque
/// laws elsewhere); throws std::invalid_argument naming `where`.
void check_controller_for_drive(const EngineConfig& c, const std::string& where);
EngineConfig load_engine_config(const std::string& path);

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
struct StatusSample {
  std::int64_t utime, cycle;
  double q[kMaxJoints], qd[kMaxJoints], q_ref[kMaxJoints], qd_ref[kMaxJoints], qdd_ref[kMaxJoints];
  double target[kMaxJoints], tau_cmd[kMaxJoints], current_cmd[kMaxJoints], e[kMaxJoints], Y[kMaxJoints];
  std::int8_t controller, state;
  std::int32_t fault_code;
  std::int64_t last_setpoint_seq, last_command_seq, last_gains_seq, last_network_seq;
  bool moving, saturated, blending;
  double compute_us, wake_us;
  // the drive link
  std::int8_t drive;
  bool drive_fresh;
  std::int32_t drive_misses;
  double drive_rtt_us;
  std::int64_t drive_missed, drive_lost, drive_received, drive_rejected, drive_resends, drive_error;
  // authority
  std::int64_t lease_holder;
  double lease_left_ms;
  double move_duration;
  // the drive's read side (measured currents and torques, per-joint words)
  bool current_measured;
  double current_meas[kMaxJoints], tau_meas[kMaxJoints];
  std::int32_t joint_status[kMaxJoints], joint_error[kMaxJoints];
  std::int64_t drive_slave_misses, drive_foreign;
  std::int64_t drive_stamp_us;  ///< the drive's own clock at its newest sample [us] (b-CAP RC8 time stamp; -1 none)
};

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
  /// std::runtime_error if it does not. Not RT; once (std::logic_error after).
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
  /// One cycle at engine time t [s] (utime for status). RT-safe. Before
  /// activate_drive() it does nothing (no cycle is counted).
  void step(double t, std::int64_t utime) noexcept;
  /// Timing of the last cycle, recorded into the status sample. RT-safe.
  void set_timing(double wake_us, double compute_us) noexcept {
    wake_us_ = wake_us;
    compute_us_ = compute_us;
  }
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

 private:
  void apply_command(const CommandIn& c) noexcept;
  void reply(const Requester& who, RequestKind kind, Reason r, int command = 0, double duration = 0.0) noexcept;
  void pause_with_hold() noexcept;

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
  std::int64_t last_sp_seq_ = -1, last_cmd_seq_ = -1, last_gains_seq_ = -1;
  SetpointIn last_target_{}, rt_sp_{};
  Requester rt_gains_who_{};
  bool have_last_target_ = false;
  double wake_us_ = 0, compute_us_ = 0;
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
  std::int64_t last_net_seq_ = -1;
  // identification: the config's excitation, started once (docs/identification.md)
  std::unique_ptr<ExcitationTrajectory> excitation_;
  bool excitation_tried_ = false;
};

}  // namespace densort
