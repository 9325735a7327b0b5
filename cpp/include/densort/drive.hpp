// densort/drive.hpp — the one boundary between the engine and a robot.
//
// read() gives what the RC7M's "Denso Read" gives (SPEC §6): joint angles
// [rad] (quantised encoders), motor currents [A], status and error words.
// write() sends a command: feed-forward motor current per joint [A] and
// whether motor power is on. Joint torque tau = G Kt i (Table 6.1).
// Both are RT-safe in every implementation.
#pragma once

#include <cstdint>
#include <random>

#include "densort/plant.hpp"
#include "densort/types.hpp"

namespace densort {

struct DriveState {
  VectorJ q;                  ///< joint angles [rad], as the encoders report them
  VectorJ current;            ///< motor currents [A] ("effort")
  std::uint32_t status = 0;   ///< bit flags, kStatus*
  std::uint32_t error = 0;    ///< drive error code, 0 = none (b-CAP: the HRESULT)
  bool fresh = true;          ///< a new sample this cycle (false: q is the last one received)
  int age = 1;                ///< periods between this sample and the previous fresh one (>1 after lost or refused cycles); the velocity step h = age * dt
  explicit DriveState(int n = 0) : q(VectorJ::Zero(n)), current(VectorJ::Zero(n)) {}
};

struct DriveCommand {
  VectorJ current;            ///< feed-forward motor current [A]
  VectorJ q_target;           ///< position target [rad] (the reference q_d; position drives servo it)
  bool motor_on = false;
  explicit DriveCommand(int n = 0) : current(VectorJ::Zero(n)), q_target(VectorJ::Zero(n)) {}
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
  double rtt_us = -1.0;            ///< last round trip: command sent -> the state (reply) that answers it [us]
  int consecutive_misses = 0;      ///< current run of cycles without a fresh state
  int max_consecutive_misses = 0;  ///< longest such run
};

inline constexpr std::uint32_t kStatusMotorOn = 1u << 0;
inline constexpr std::uint32_t kStatusCurrentSaturated = 1u << 1;
inline constexpr std::uint32_t kStatusFault = 1u << 2;
inline constexpr std::uint32_t kStatusEstop = 1u << 3;      ///< the e-stop input is active
inline constexpr std::uint32_t kStatusWatchdog = 1u << 4;   ///< the RC7M side's watchdog cut motor power

enum class DriveKind : int { kSim = 1, kStream = 2, kBcap = 3 };

class Drive {
 public:
  virtual ~Drive() = default;
  virtual int dof() const noexcept = 0;
  /// Latest state; false if none could be had (link down). RT-safe.
  virtual bool read(DriveState& state) noexcept = 0;
  /// Send one command; false if it could not be sent. RT-safe.
  virtual bool write(const DriveCommand& cmd) noexcept = 0;

  virtual DriveKind kind() const noexcept = 0;
  /// True if the drive's state frames pace the loop (the RC7M side is the
  /// clock): the engine then waits on wait() instead of its own timer.
  virtual bool clocked() const noexcept { return false; }
  /// Block until a state may be readable or timeout_ns passes. RT-safe.
  virtual bool wait(long /*timeout_ns*/) noexcept { return false; }
  /// False for position-streaming drives (b-CAP slave mode): no torque or
  /// current commands; the engine refuses torque controllers on them.
  virtual bool accepts_torque() const noexcept { return true; }
  /// After the engine's RESET: clear the drive's own latched error (RC7M:
  /// ClearError / acknowledge the watchdog). RT-safe (non-blocking).
  virtual void recover() noexcept {}
  /// Clean stop at exit (not RT: may block briefly).
  virtual void shutdown() noexcept {}
  virtual DriveStats stats() const noexcept { return {}; }
};

/// The plant in-process. It reports what the RC7M reports — quantised encoder
/// positions and motor currents, never the true velocity. write() clamps the
/// current to each joint's limit (reported in status) and advances the plant
/// by one period dt; with motor power off the brakes hold the joints still.
class SimDrive final : public Drive {
 public:
  SimDrive(Plant& plant, double dt, bool quantise = true);
  int dof() const noexcept override { return plant_.dof(); }
  DriveKind kind() const noexcept override { return DriveKind::kSim; }
  bool read(DriveState& state) noexcept override;
  bool write(const DriveCommand& cmd) noexcept override;
  /// The torque applied over the last period [N m] (after saturation).
  const VectorJ& tau_applied() const noexcept { return tau_; }
  /// The motor current that flows differs from the (clamped) command by white
  /// Gaussian noise of standard deviation sigma [A] per joint (the current
  /// loop's ripple); read() reports the current that flowed. 0: none. Deterministic for a seed.
  void set_current_noise(double sigma, unsigned seed) {
    noise_ = sigma;
    rng_.seed(seed);
  }
  Plant& plant() noexcept { return plant_; }

 private:
  Plant& plant_;
  double dt_;
  bool quantise_;
  VectorJ current_, tau_;
  bool saturated_ = false, motor_on_ = false;
  double noise_ = 0.0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace densort
