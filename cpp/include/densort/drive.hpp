// densort/drive.hpp — the one boundary between the engine and a robot.
//
// read() gives what the RC7M's "Denso Read" gives (SPEC §6): joint angles
// [rad] (quantised encoders), motor currents [A], status and error words.
// write() sends a command: feed-forward motor current per joint [A] and
// whether motor power is on. Joint torque tau = G Kt i (Table 6.1).
// Both are RT-safe in every implementation.
#pragma once

#include <cstdint>

#include "densort/plant.hpp"
#include "densort/types.hpp"

namespace densort {

struct DriveState {
  VectorJ q;                  ///< joint angles [rad], as the encoders report them
  VectorJ current;            ///< motor currents [A] ("effort")
  std::uint32_t status = 0;   ///< bit flags, kStatus*
  std::uint32_t error = 0;    ///< drive error code, 0 = none
  explicit DriveState(int n = 0) : q(VectorJ::Zero(n)), current(VectorJ::Zero(n)) {}
};

struct DriveCommand {
  VectorJ current;            ///< feed-forward motor current [A]
  bool motor_on = false;
  explicit DriveCommand(int n = 0) : current(VectorJ::Zero(n)) {}
};

inline constexpr std::uint32_t kStatusMotorOn = 1u << 0;
inline constexpr std::uint32_t kStatusCurrentSaturated = 1u << 1;
inline constexpr std::uint32_t kStatusFault = 1u << 2;

class Drive {
 public:
  virtual ~Drive() = default;
  virtual int dof() const noexcept = 0;
  /// Latest state; false if none could be had (link down). RT-safe.
  virtual bool read(DriveState& state) noexcept = 0;
  /// Send one command; false if it could not be sent. RT-safe.
  virtual bool write(const DriveCommand& cmd) noexcept = 0;
};

/// The plant in-process. It reports what the RC7M reports — quantised encoder
/// positions and motor currents, never the true velocity. write() clamps the
/// current to each joint's limit (reported in status) and advances the plant
/// by one period dt; with motor power off the brakes hold the joints still.
class SimDrive final : public Drive {
 public:
  SimDrive(Plant& plant, double dt, bool quantise = true);
  int dof() const noexcept override { return plant_.dof(); }
  bool read(DriveState& state) noexcept override;
  bool write(const DriveCommand& cmd) noexcept override;
  /// The torque applied over the last period [N m] (after saturation).
  const VectorJ& tau_applied() const noexcept { return tau_; }
  Plant& plant() noexcept { return plant_; }

 private:
  Plant& plant_;
  double dt_;
  bool quantise_;
  VectorJ current_, tau_;
  bool saturated_ = false, motor_on_ = false;
};

}  // namespace densort
