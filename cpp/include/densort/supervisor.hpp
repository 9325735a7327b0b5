// densort/supervisor.hpp — the engine's safety logic: explicit states, checks
// every cycle, and the reason codes every refusal and fault reports in status.
//
// The state table (docs/engine.md, "Supervisor") is the contract; in short:
//   HOLDING  --setpoint-->  TRACKING  --move done-->  HOLDING
//   HOLDING/TRACKING --HOLD or lease expiry--> PAUSED --RESUME--> TRACKING/HOLDING
//   HOLDING/TRACKING/PAUSED --check fails--> FAULT(first cause)
//   any --ESTOP--> ESTOP (an earlier fault keeps its code: the first cause)
//   FAULT/ESTOP --RESET--> HOLDING, never after shutdown() (a signal is final)
// FAULT and ESTOP cut motor power (the drive's brakes hold the arm) and stay
// latched until an explicit RESET. Checks each cycle (RT-safe): measured
// positions finite and within the limits plus a margin, |qd| within the
// velocity limit, the following error |q - q_ref| within its limit (the
// libfranka joint-position-error reflex, Denso's excessive-deviation error),
// the drive reporting no fault, the commanded torque finite.
#pragma once

#include <cstdint>

#include "densort/types.hpp"

namespace densort {

enum class SupervisorState : std::int8_t { kHolding = 1, kTracking = 2, kPaused = 3, kFault = 4, kEstop = 5 };
inline constexpr SupervisorState kAllStates[] = {SupervisorState::kHolding, SupervisorState::kTracking,
                                                 SupervisorState::kPaused, SupervisorState::kFault,
                                                 SupervisorState::kEstop};

/// Reason codes, for refusals (last_refusal) and faults (fault_code).
enum class Reason : std::int32_t {
  kNone = 0,
  // refusals of incoming messages
  kUndecodable = 1,          ///< wrong fingerprint, truncated or malformed bytes
  kWrongLength = 2,          ///< bytes left over after the message (oversized)
  kNotFinite = 3,            ///< NaN or inf in a field
  kOutOfLimits = 4,          ///< target outside the joint limits
  kBadDuration = 5,          ///< duration not in (0, 3600] s
  kUnknownController = 6,    ///< controller id not 1..4, or not available (NN without a network)
  kUnknownCommand = 7,       ///< command id not 1..5
  kBadGains = 8,             ///< gains fail validation (Routh (3.21), negative alpha/beta, ...)
  kNotAllowedNow = 9,        ///< e.g. a setpoint while PAUSED, FAULT or ESTOP
  kQueueFull = 10,           ///< the command queue to the RT thread is full
  kWrongJointCount = 11,     ///< njoints in a message does not match the robot
  kBadNetwork = 12,          ///< network file unreadable, corrupt or mismatched
  kNotOnThisDrive = 13,      ///< a torque controller on a position-only drive (b-CAP slave mode), or the reverse
  kUnauthenticated = 14,     ///< no valid MAC under the engine's key (docs/engine.md, authentication)
  kReplayed = 15,            ///< seq not newer than the client's last, or the message is stale
  kNotLeaseHolder = 16,      ///< needs command authority, and the sender does not hold the lease
  kLeaseBusy = 17,           ///< another client holds the lease
  kBeyondMotionLimits = 18,  ///< the move would exceed the velocity / acceleration limits (policy: refuse)
  kNetworkTooSlow = 19,      ///< the network's evaluation time is over the loop's budget
  // faults
  kJointLimit = 20,      ///< measured position beyond the limits + margin
  kVelocityLimit = 21,   ///< |qd| beyond the joint's velocity limit
  kNonFiniteState = 22,  ///< measured state or computed torque not finite
  kDriveFault = 23,      ///< the drive reports a fault
  kEstopCommand = 24,    ///< ESTOP command received
  kSignal = 25,          ///< SIGINT / SIGTERM: safe stop before exit
  kDriveLinkLost = 26,   ///< no state from the drive
  kFollowingError = 27,  ///< |q - q_ref| beyond the following-error limit of a joint
  // more refusals
  kForceNotPermitted = 30,  ///< gains with force: the engine config does not allow force
  kOldVersion = 31,         ///< a message type of an older densort protocol (fingerprint known)
  kTooManyClients = 32,     ///< the engine tracks no more clients in its replay window
  kShuttingDown = 33,       ///< the engine is stopping (after a signal): the stop is final
  kSuperseded = 34,         ///< a newer request of the same kind replaced it before the loop took it
  kWrongInstance = 35,      ///< addressed to another engine instance (a restarted engine, or another one)
  kNoNetworkLaw = 36,       ///< a network was sent, but this engine has no NN + VS law (its config names no network)
};
/// Every code, for tables and the Python mirror (densort.reasons).
inline constexpr Reason kAllReasons[] = {Reason::kNone,
                                         Reason::kUndecodable,
                                         Reason::kWrongLength,
                                         Reason::kNotFinite,
                                         Reason::kOutOfLimits,
                                         Reason::kBadDuration,
                                         Reason::kUnknownController,
                                         Reason::kUnknownCommand,
                                         Reason::kBadGains,
                                         Reason::kNotAllowedNow,
                                         Reason::kQueueFull,
                                         Reason::kWrongJointCount,
                                         Reason::kBadNetwork,
                                         Reason::kNotOnThisDrive,
                                         Reason::kUnauthenticated,
                                         Reason::kReplayed,
                                         Reason::kNotLeaseHolder,
                                         Reason::kLeaseBusy,
                                         Reason::kBeyondMotionLimits,
                                         Reason::kNetworkTooSlow,
                                         Reason::kJointLimit,
                                         Reason::kVelocityLimit,
                                         Reason::kNonFiniteState,
                                         Reason::kDriveFault,
                                         Reason::kEstopCommand,
                                         Reason::kSignal,
                                         Reason::kDriveLinkLost,
                                         Reason::kFollowingError,
                                         Reason::kForceNotPermitted,
                                         Reason::kOldVersion,
                                         Reason::kTooManyClients,
                                         Reason::kShuttingDown,
                                         Reason::kSuperseded,
                                         Reason::kWrongInstance,
                                         Reason::kNoNetworkLaw};
/// Short identifier of a reason ("joint_limit", ...), for enums and logs.
const char* name(Reason r) noexcept;
const char* to_string(Reason r) noexcept;
const char* to_string(SupervisorState s) noexcept;

struct SupervisorLimits {
  VectorJ q_min, q_max, qd_max;    ///< [rad], [rad/s]
  double position_margin = 0.035;  ///< allowed overshoot of the limits [rad] (2 deg)
  double velocity_factor = 1.2;    ///< fault above velocity_factor * qd_max
  VectorJ following_error;         ///< fault when |q - q_ref| exceeds this [rad] (empty: 10 deg on every joint)
};

class Supervisor {
 public:
  explicit Supervisor(SupervisorLimits limits) : lim_(std::move(limits)) {}

  SupervisorState state() const noexcept { return state_; }
  Reason fault() const noexcept { return fault_; }
  bool motor_on() const noexcept { return state_ != SupervisorState::kFault && state_ != SupervisorState::kEstop; }
  bool latched() const noexcept { return !motor_on(); }

  /// Check one cycle's measurement (q, qd), reference q_ref and output tau;
  /// latches FAULT on the first violation, in this order: drive fault, non-finite
  /// state or torque, joint limit, velocity limit, following error. Returns
  /// true while the motors may stay on. RT-safe.
  bool check(const VectorJ& q, const VectorJ& qd, const VectorJ& q_ref, const VectorJ& tau, bool drive_fault) noexcept;
  /// Enter FAULT (if not latched already: the first cause is kept) with a reason. RT-safe.
  void trip(Reason r) noexcept;
  /// Enter ESTOP; an earlier fault keeps its code. RT-safe.
  void estop() noexcept;
  /// Leave FAULT / ESTOP into HOLDING. Refused after shutdown() (returns
  /// kShuttingDown) and when not latched (kNotAllowedNow). RT-safe.
  Reason reset() noexcept;
  /// The final stop (a signal): FAULT with kSignal unless latched already, and
  /// no RESET afterwards. RT-safe.
  void shutdown() noexcept;
  bool final() const noexcept { return final_; }
  void set_tracking(bool moving) noexcept;
  void pause() noexcept;
  void resume(bool moving) noexcept;
  bool accepts_setpoints() const noexcept {
    return state_ == SupervisorState::kHolding || state_ == SupervisorState::kTracking;
  }

 private:
  SupervisorLimits lim_;
  SupervisorState state_ = SupervisorState::kHolding;
  Reason fault_ = Reason::kNone;
  bool final_ = false;
};

}  // namespace densort
