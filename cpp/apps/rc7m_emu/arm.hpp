// The simulated VP6242 behind the emulated controller's amplifiers: the
// plant (densort/plant.hpp), the simulated drive that applies motor currents
// to it and reads its encoders (quantised, currents clamped, motor off =
// brakes; the scenario's current and encoder noise, as in the engine's
// in-process drive), the e-stop input, and the controller's own position servo
// that slave mode uses.
#pragma once

#include <cstdint>

#include "densort/drive.hpp"
#include "densort/engine.hpp"
#include "densort/plant.hpp"

namespace densort::emu {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// The e-stop input (SIGUSR1 presses, SIGUSR2 releases) and its latch: the
/// latch cuts motor power on both servers and stays until the input is
/// released and a stream command carries ACK.
struct Estop {
  bool input = false, latched = false;
  std::uint64_t presses = 0;
};

class Arm {
 public:
  explicit Arm(const EngineConfig& cfg);
  int joints() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }
  /// The last read: encoders [rad], currents [A], status words.
  const DriveState& state() const noexcept { return st_; }
  const Plant& plant() const noexcept { return plant_; }
  /// Joint speed limits of the model [rad/s].
  const VectorJ& qd_max() const noexcept { return qd_max_; }
  /// Joint ranges of the model [rad] (the drive file's position limits): the controller's software limits.
  const VectorJ& q_min() const noexcept { return q_min_; }
  const VectorJ& q_max() const noexcept { return q_max_; }

  /// One period with motor currents `current` [A] (motor off: brakes), then
  /// read the encoders.
  void apply(const VectorJ& current, bool motor_on) noexcept;

  /// The controller's own servo on a slave-mode target: computed torque with
  /// the true model, 20 Hz critically damped,
  ///   qdd = qdd_t + w^2 (q_t - q) + 2 w (qd_t - qd),  w = 2 pi 20 rad/s
  ///   (hold: qdd = w^2 (q_t - q) - 2 w qd),
  ///   tau = M(q) qdd + C(q, qd) qd + g(q) + friction,  i = tau / (G Kt).
  void servo_current(const VectorJ& q_t, const VectorJ& qd_t, const VectorJ& qdd_t, bool hold,
                     VectorJ& current) noexcept;

  /// Joint angles [deg], 8 values (unused joints 0).
  void angles_deg(double* out) const noexcept;
  /// P pose of the flange: X, Y, Z [mm], Rx, Ry, Rz [deg] (R = Rz Ry Rx), Fig; 7 values.
  void pose_p(double* out) const noexcept;
  /// T pose: X, Y, Z [mm], the orientation vector O (y axis), the approach
  /// vector A (z axis), Fig; 10 values.
  void pose_t(double* out) const noexcept;

 private:
  int n_;
  double dt_;
  RobotModel model_;
  Plant plant_;
  SimDrive sim_;
  DriveState st_;
  VectorJ qd_max_, q_min_, q_max_, acc_, tau_;
};

}  // namespace densort::emu
