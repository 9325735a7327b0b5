// densort/supervisor.hpp — the engine's safety logic: explicit states, checks
// every cycle, and the reason codes every refusal and fault reports in status.
//
// States:   HOLDING  --setpoint-->  TRACKING  --move done-->  HOLDING
//           HOLDING/TRACKING --HOLD--> PAUSED --RESUME--> TRACKING/HOLDING
//           any --fault--> FAULT ; any --ESTOP--> ESTOP ; FAULT/ESTOP --RESET--> HOLDING
// FAULT and ESTOP cut motor power (the drive's brakes hold the arm) and stay
// latched until an explicit RESET. Checks each cycle (RT-safe): measured
// positions finite and within the limits plus a margin, |qd| within the
// velocity limit, the drive reporting no fault, the commanded torque finite.
#pragma once

#include <cstdint>

#include "densort/types.hpp"

namespace densort {

enum class SupervisorState : std::int8_t { kHolding = 1, kTracking = 2, kPaused = 3, kFault = 4, kEstop = 5 };

/// Reason codes, for refusals (last_refusal) and faults (fault_code).
enum class Reason : std::int32_t {
  kNone = 0,
  // refusals of incoming messages
  kUndecodable = 1,        ///< wrong fingerprint, truncated or malformed bytes
  kWrongLength = 2,        ///< bytes left over after the message (oversized)
  kNotFinite = 3,          ///< NaN or inf in a field
  kOutOfLimits = 4,        ///< target outside the joint limits
  kBadDuration = 5,        ///< duration not in (0, 3600] s
  kUnknownController = 6,  ///< controller id not 1..4, or not available (NN without a network)
  kUnknownCommand = 7,     ///< command id not 1..5
  kBadGains = 8,           ///< gains fail validation (Routh (3.21), negative alpha/beta, ...)
  kNotAllowedNow = 9,      ///< e.g. a setpoint while PAUSED, FAULT or ESTOP
  kQueueFull = 10,         ///< the command queue to the RT thread is full
  kWrongJointCount = 11,   ///< njoints in a message does not match the robot
  kBadNetwork = 12,        ///< network file unreadable, corrupt or mismatched (or no NN controller configured)
  kNotOnThisDrive = 13,    ///< a torque controller on a position-only drive (b-CAP slave mode), or the reverse
  // faults
  kJointLimit = 20,        ///< measured position beyond the limits + margin
  kVelocityLimit = 21,     ///< |qd| beyond the joint's velocity limit
  kNonFiniteState = 22,    ///< measured state or computed torque not finite
  kDriveFault = 23,        ///< the drive reports a fault
  kEstopCommand = 24,      ///< ESTOP command received
  kSignal = 25,            ///< SIGINT / SIGTERM: safe stop before exit
  kDriveLinkLost = 26,     ///< no state from the drive
};
const char* to_string(Reason r) noexcept;
const char* to_string(SupervisorState s) noexcept;

struct SupervisorLimits {
  VectorJ q_min, q_max, qd_max;  ///< [rad], [rad/s]
  double position_margin = 0.035;  ///< allowed overshoot of the limits [rad] (2 deg)
  double velocity_factor = 1.2;    ///< fault above velocity_factor * qd_max
};

class Supervisor {
 public:
  explicit Supervisor(SupervisorLimits limits) : lim_(std::move(limits)) {}

  SupervisorState state() const noexcept { return state_; }
  Reason fault() const noexcept { return fault_; }
  bool motor_on() const noexcept { return state_ != SupervisorState::kFault && state_ != SupervisorState::kEstop; }
  bool latched() const noexcept { return !motor_on(); }

  /// Check one cycle's measurement and output; latches FAULT on the first
  /// violation. Returns true while the motors may stay on. RT-safe.
  bool check(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, bool drive_fault) noexcept;
  /// Enter FAULT (if not latched already) with a reason. RT-safe.
  void trip(Reason r) noexcept;
  void estop() noexcept;
  /// Leave FAULT / ESTOP into HOLDING. RT-safe.
  void reset() noexcept;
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
};

}  // namespace densort
