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

bool Supervisor::check(const VectorJ& q, const VectorJ& qd, const VectorJ& tau, bool drive_fault) noexcept {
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
  return true;
}

void Supervisor::trip(Reason r) noexcept {
  if (latched()) return;
  state_ = SupervisorState::kFault;
  fault_ = r;
}

void Supervisor::estop() noexcept {
  state_ = SupervisorState::kEstop;
  fault_ = Reason::kEstopCommand;
}

void Supervisor::reset() noexcept {
  state_ = SupervisorState::kHolding;
  fault_ = Reason::kNone;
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
