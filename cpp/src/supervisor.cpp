#include "densort/supervisor.hpp"

#include <cmath>

namespace densort {

const char* to_string(Reason r) noexcept {
  switch (r) {
    case Reason::kNone: return "none";
    case Reason::kUndecodable: return "undecodable message (wrong fingerprint, truncated or malformed)";
    case Reason::kWrongLength: return "message longer than its type (oversized)";
    case Reason::kNotFinite: return "NaN or inf in a field";
    case Reason::kOutOfLimits: return "target outside the joint limits";
    case Reason::kBadDuration: return "duration not in (0, 3600] s";
    case Reason::kUnknownController: return "unknown or unavailable controller";
    case Reason::kUnknownCommand: return "unknown command";
    case Reason::kBadGains: return "gains fail validation";
    case Reason::kNotAllowedNow: return "not allowed in the current state";
    case Reason::kQueueFull: return "command queue full";
    case Reason::kWrongJointCount: return "wrong joint count";
    case Reason::kNotOnThisDrive: return "controller not available on this drive";
    case Reason::kBadNetwork: return "network file refused";
    case Reason::kJointLimit: return "joint limit exceeded";
    case Reason::kVelocityLimit: return "velocity limit exceeded";
    case Reason::kNonFiniteState: return "non-finite state or torque";
    case Reason::kDriveFault: return "drive fault";
    case Reason::kEstopCommand: return "e-stop";
    case Reason::kSignal: return "stopped by signal";
    case Reason::kDriveLinkLost: return "drive link lost";
    case Reason::kUnauthenticated: return "unauthenticated (no valid MAC under the engine's key)";
    case Reason::kReplayed: return "replayed or stale message";
    case Reason::kNotLeaseHolder: return "not the holder of the command lease";
    case Reason::kLeaseBusy: return "another client holds the command lease";
    case Reason::kBeyondMotionLimits: return "move beyond the velocity or acceleration limits";
    case Reason::kNetworkTooSlow: return "network evaluation over the loop's time budget";
    case Reason::kFollowingError: return "following error beyond its limit";
    case Reason::kForceNotPermitted: return "force not permitted by the engine config";
    case Reason::kOldVersion: return "message of an older densort protocol version";
    case Reason::kTooManyClients: return "too many clients";
    case Reason::kShuttingDown: return "engine shutting down";
    case Reason::kSuperseded: return "superseded by a newer request";
    case Reason::kWrongInstance: return "addressed to another engine instance";
    case Reason::kNoNetworkLaw: return "no NN + VS law here (the engine config names no network)";
  }
  return "unknown";
}

const char* name(Reason r) noexcept {
  switch (r) {
    case Reason::kNone: return "none";
    case Reason::kUndecodable: return "undecodable";
    case Reason::kWrongLength: return "wrong_length";
    case Reason::kNotFinite: return "not_finite";
    case Reason::kOutOfLimits: return "out_of_limits";
    case Reason::kBadDuration: return "bad_duration";
    case Reason::kUnknownController: return "unknown_controller";
    case Reason::kUnknownCommand: return "unknown_command";
    case Reason::kBadGains: return "bad_gains";
    case Reason::kNotAllowedNow: return "not_allowed_now";
    case Reason::kQueueFull: return "queue_full";
    case Reason::kWrongJointCount: return "wrong_joint_count";
    case Reason::kBadNetwork: return "bad_network";
    case Reason::kNotOnThisDrive: return "not_on_this_drive";
    case Reason::kUnauthenticated: return "unauthenticated";
    case Reason::kReplayed: return "replayed";
    case Reason::kNotLeaseHolder: return "not_lease_holder";
    case Reason::kLeaseBusy: return "lease_busy";
    case Reason::kBeyondMotionLimits: return "beyond_motion_limits";
    case Reason::kNetworkTooSlow: return "network_too_slow";
    case Reason::kJointLimit: return "joint_limit";
    case Reason::kVelocityLimit: return "velocity_limit";
    case Reason::kNonFiniteState: return "non_finite_state";
    case Reason::kDriveFault: return "drive_fault";
    case Reason::kEstopCommand: return "estop";
    case Reason::kSignal: return "signal";
    case Reason::kDriveLinkLost: return "drive_link_lost";
    case Reason::kFollowingError: return "following_error";
    case Reason::kForceNotPermitted: return "force_not_permitted";
    case Reason::kOldVersion: return "old_version";
    case Reason::kTooManyClients: return "too_many_clients";
    case Reason::kShuttingDown: return "shutting_down";
    case Reason::kSuperseded: return "superseded";
    case Reason::kWrongInstance: return "wrong_instance";
    case Reason::kNoNetworkLaw: return "no_network_law";
  }
  return "unknown";
}

const char* to_string(SupervisorState s) noexcept {
  switch (s) {
    case SupervisorState::kHolding: return "HOLDING";
    case SupervisorState::kTracking: return "TRACKING";
    case SupervisorState::kPaused: return "PAUSED";
    case SupervisorState::kFault: return "FAULT";
    case SupervisorState::kEstop: return "ESTOP";
  }
  return "unknown";
}

bool Supervisor::check(const VectorJ& q, const VectorJ& qd, const VectorJ& q_ref, const VectorJ& tau,
                       bool drive_fault) noexcept {
  if (latched()) return false;
  if (drive_fault) {
    trip(Reason::kDriveFault);
    return false;
  }
  if (!q.allFinite() || !qd.allFinite() || !tau.allFinite()) {
    trip(Reason::kNonFiniteState);
    return false;
  }
  for (int i = 0; i < q.size(); ++i) {
    if (q(i) < lim_.q_min(i) - lim_.position_margin || q(i) > lim_.q_max(i) + lim_.position_margin) {
      trip(Reason::kJointLimit);
      return false;
    }
    if (std::abs(qd(i)) > lim_.velocity_factor * lim_.qd_max(i)) {
      trip(Reason::kVelocityLimit);
      return false;
    }
  }
  for (int i = 0; i < q.size(); ++i) {
    const double limit = lim_.following_error.size() == q.size() ? lim_.following_error(i) : 10.0 * M_PI / 180.0;
    if (!(std::abs(q(i) - q_ref(i)) <= limit)) {  // also trips on a non-finite reference
      trip(Reason::kFollowingError);
      return false;
    }
  }
  return true;
}

void Supervisor::trip(Reason r) noexcept {
  if (latched()) return;
  state_ = SupervisorState::kFault;
  fault_ = r;
}

void Supervisor::estop() noexcept {
  if (state_ != SupervisorState::kFault) fault_ = Reason::kEstopCommand;  // a fault keeps its first cause
  state_ = SupervisorState::kEstop;
}

Reason Supervisor::reset() noexcept {
  if (final_) return Reason::kShuttingDown;
  if (!latched()) return Reason::kNotAllowedNow;
  state_ = SupervisorState::kHolding;
  fault_ = Reason::kNone;
  return Reason::kNone;
}

void Supervisor::shutdown() noexcept {
  trip(Reason::kSignal);
  final_ = true;
}

void Supervisor::set_tracking(bool moving) noexcept {
  if (state_ == SupervisorState::kHolding || state_ == SupervisorState::kTracking)
    state_ = moving ? SupervisorState::kTracking : SupervisorState::kHolding;
}

void Supervisor::pause() noexcept {
  if (!latched()) state_ = SupervisorState::kPaused;
}

void Supervisor::resume(bool moving) noexcept {
  if (state_ == SupervisorState::kPaused) state_ = moving ? SupervisorState::kTracking : SupervisorState::kHolding;
}

}  // namespace densort
