// densort/drive.hpp — the one boundary between the engine and a robot
// (ros2_control's hardware interface, with its lifecycle).
//
// Lifecycle: construct (configure: check the settings, allocate; never
// blocks), activate(timeout) (connect, the hello or set-up sequence; blocks
// at most timeout, throws naming the peer), read()/write() every cycle,
// deactivate() (motors off, leave the protocol; bounded time).
// read() gives what the RC7M's "Denso Read" gives (dissertation §6): joint
// angles [rad] (quantised encoders), motor currents [A], status and error
// words. write() takes a typed command: the joint torque [N m] for a drive
// that claims the torque interface, the joint position [rad] for one that
// claims the position interface; each drive converts to its own wire units
// inside itself (the RC7M stream: motor current i = tau / (G Kt), Table 6.1;
// b-CAP: degrees). Both are RT-safe in every implementation and return a
// status code. The simulated drive (SimDrive, below) is the mock hardware the
// tests and the in-process engine run on.
#pragma once

#include <cstdint>
#include <random>

#include "densort/controller.hpp"
#include "densort/plant.hpp"
#include "densort/types.hpp"

namespace densort {

struct DriveState {
  VectorJ q;                 ///< joint angles [rad], as the encoders report them
  VectorJ current;           ///< motor currents [A] ("effort")
  std::uint32_t status = 0;  ///< bit flags, kStatus*
  std::uint32_t error = 0;   ///< drive error code, 0 = none (b-CAP: the HRESULT)
  bool fresh = true;         ///< a new sample this cycle (false: q is the last one received)
  int age = 1;  ///< periods between this sample and the previous fresh one (>1 after lost or refused cycles); the
                ///< velocity step h = age * dt
  bool current_measured =
      false;  ///< `current` is measured by the drive (RC7M stream, b-CAP with current readback), not the last command
  std::int64_t stamp_us =
      -1;  ///< the drive's own clock at the newest sample [us] (b-CAP RC8 time stamp, unwrapped); -1 none
  std::uint32_t joint_status[kMaxJoints] = {};  ///< per-joint status word (kStatus* bits; stream: the frame's)
  std::uint32_t joint_error[kMaxJoints] = {};   ///< per-joint error code (0 none)
  explicit DriveState(int n = 0) : q(VectorJ::Zero(n)), current(VectorJ::Zero(n)) {}
};

struct DriveCommand {
  VectorJ tau;  ///< joint torque [N m]: the command of the torque interface
  VectorJ q;    ///< the reference q_d [rad]: the command of the position interface (a torque drive
                ///< with its own servo or a velocity mode uses it too)
  bool motor_on = false;
  explicit DriveCommand(int n = 0) : tau(VectorJ::Zero(n)), q(VectorJ::Zero(n)) {}
};

/// What read() and write() report.
enum class DriveResult : int {
  kOk = 0,
  kLinkDown = 1,   ///< no state could be had / the command could not be sent (the peer is gone)
  kNotActive = 2,  ///< before activate() or after deactivate()
};

/// Link counters of a remote drive (all zero for SimDrive).
struct DriveStats {
  std::uint64_t sent = 0;          ///< frames / packets sent
  std::uint64_t received = 0;      ///< valid frames received
  std::uint64_t missed = 0;        ///< cycles without a fresh state (none arrived in time)
  std::uint64_t lost = 0;          ///< state frames never received (gaps in their sequence numbers)
  std::uint64_t rejected = 0;      ///< frames refused: corrupt, stale, duplicate, out of order
  std::uint64_t resends = 0;       ///< b-CAP: slvMove resent after E_BUF_FULL
  std::uint64_t skipped = 0;       ///< b-CAP: targets dropped to shed a backlog (one at a time)
  std::uint64_t slave_misses = 0;  ///< b-CAP: slave cycles without a reply (the controller's cycle, 8 ms on RC8)
  std::uint64_t foreign = 0;       ///< replies / frames that answer no request of ours (another client on the link)
  double rtt_us = -1.0;            ///< last round trip: command sent -> the state (reply) that answers it [us]
  int consecutive_misses = 0;      ///< current run of cycles without a fresh state
  int max_consecutive_misses = 0;  ///< longest such run
};

inline constexpr std::uint32_t kStatusMotorOn = 1u << 0;
inline constexpr std::uint32_t kStatusCurrentSaturated = 1u << 1;
inline constexpr std::uint32_t kStatusFault = 1u << 2;
inline constexpr std::uint32_t kStatusEstop = 1u << 3;     ///< the e-stop input is active
inline constexpr std::uint32_t kStatusWatchdog = 1u << 4;  ///< the RC7M side's watchdog cut motor power

enum class DriveKind : int { kSim = 1, kStream = 2, kBcap = 3 };

/// The longest transport delay SimDrive models [periods] (Scenario::delay_cycles).
inline constexpr int kMaxDriveDelay = 16;

class Drive {
 public:
  virtual ~Drive() = default;
  virtual int dof() const noexcept = 0;
  /// The command interface this drive claims (CommandInterface, densort/controller.hpp).
  virtual CommandInterface interface() const noexcept = 0;
  /// Connect and reach the state where read()/write() work; blocks at most
  /// timeout_s [s]. Throws std::runtime_error naming the peer. Not RT.
  virtual void activate(double timeout_s) = 0;
  /// Motors off and leave the protocol, in bounded time (< 1 s). Not RT.
  virtual void deactivate() noexcept = 0;
  bool active() const noexcept { return active_; }
  /// Latest state. RT-safe.
  virtual DriveResult read(DriveState& state) noexcept = 0;
  /// Send one command. RT-safe.
  virtual DriveResult write(const DriveCommand& cmd) noexcept = 0;

  virtual DriveKind kind() const noexcept = 0;
  /// True if the drive's state frames pace the loop (the RC7M side is the
  /// clock): the engine then waits on wait() instead of its own timer.
  virtual bool clocked() const noexcept { return false; }
  /// Block until a state may be readable or timeout_ns passes. RT-safe.
  virtual bool wait(long /*timeout_ns*/) noexcept { return false; }
  /// After the engine's RESET: clear the drive's own latched error (RC7M:
  /// ClearError / acknowledge the watchdog). RT-safe (non-blocking).
  virtual void recover() noexcept {}
  virtual DriveStats stats() const noexcept { return {}; }

 protected:
  bool active_ = false;
};

/// The plant in-process, the mock hardware (a torque drive). It reports what
/// the RC7M reports — quantised encoder positions and motor currents, never
/// the true velocity. write() clamps the torque to each joint's current limit
/// (tau_max = G Kt i_max, reported in status), reports the current i = tau /
/// (G Kt) its amplifiers would drive, and advances the plant by one period dt;
/// with motor power off the brakes hold the joints still.
class SimDrive final : public Drive {
 public:
  SimDrive(Plant& plant, double dt, bool quantise = true);
  int dof() const noexcept override { return plant_.dof(); }
  CommandInterface interface() const noexcept override { return CommandInterface::kJointTorque; }
  DriveKind kind() const noexcept override { return DriveKind::kSim; }
  void activate(double) override { active_ = true; }
  void deactivate() noexcept override { active_ = false; }
  DriveResult read(DriveState& state) noexcept override;
  DriveResult write(const DriveCommand& cmd) noexcept override;
  /// Apply motor currents [A] (the RC7M side's wire unit: tau = G Kt i), as write() does torque. RT-safe.
  DriveResult write_current(const VectorJ& current, bool motor_on) noexcept;
  /// The torque applied over the last period [N m] (after saturation).
  const VectorJ& tau_applied() const noexcept { return tau_; }
  /// The motor current that flows differs from the (clamped) command by white
  /// Gaussian noise of standard deviation sigma [A] per joint (the current
  /// loop's ripple); read() reports the current that flowed. 0: none. Deterministic for a seed.
  void set_current_noise(double sigma, unsigned seed) {
    noise_ = sigma;
    rng_.seed(seed);
  }
  /// A transport delay of `cycles` periods (0..kMaxDriveDelay): the torque
  /// written in period k acts over period k + cycles (a link or an amplifier
  /// that answers late); write_current() delays the current the same way (a
  /// drive uses one of the two). Until `cycles` commands have been written
  /// since the motors came on, the first one acts. Throws std::invalid_argument out of range.
  void set_delay(int cycles);
  /// White Gaussian noise of standard deviation sigma [encoder counts] on each
  /// reported position, added to the true angle before quantisation (read()).
  /// 0: none. Deterministic for a seed.
  void set_encoder_noise(double sigma_counts, unsigned seed) {
    enc_noise_ = sigma_counts;
    enc_rng_.seed(seed);
  }
  Plant& plant() noexcept { return plant_; }

 private:
  DriveResult step(bool motor_on) noexcept;
  /// The torque that acts this period: `t` delayed by delay_ periods (a ring of fixed size).
  VectorJ delayed(const VectorJ& t) noexcept;
  Plant& plant_;
  double dt_;
  bool quantise_;
  VectorJ current_, tau_;
  bool saturated_ = false, motor_on_ = false;
  bool joint_saturated_[kMaxJoints] = {};
  double noise_ = 0.0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  int delay_ = 0, ring_head_ = 0, ring_fill_ = 0;
  VectorJ ring_[kMaxDriveDelay + 1];
  double enc_noise_ = 0.0;
  std::mt19937_64 enc_rng_;
  std::normal_distribution<double> enc_normal_{0.0, 1.0};
};

}  // namespace densort
